"""MAVLink 2 framing and message definitions in one place: the dialect, the header constants,
the CRC-16/MCRF4XX, the ``CRC_EXTRA`` table and the message layouts.

Everything here comes from pymavlink's ardupilotmega dialect (:data:`mavlink`); the codec
(:mod:`flightstack.mavlink.codec`), the compiled hot lane (:mod:`flightstack.mavlink.wire`) and the
tlog reader (:mod:`flightstack.mavlink.tlog`) all frame, check and lay out packets with these.

A MAVLink 2 packet (``../shared/reference/mavlink.md``): magic :data:`MAGIC_V2`, payload length,
incompatibility flags (:data:`IFLAG_SIGNED`), compatibility flags, sequence, system id,
component id, 24-bit message id (little-endian) -- :data:`HEADER_LEN` bytes, packed by
:data:`HEADER` -- then the payload (trailing zero bytes cut, at least one byte kept), the
:data:`CRC_LEN`-byte CRC and, if signed, the :data:`SIGNATURE_LEN`-byte signature. A MAVLink 1
packet (magic :data:`MAGIC_V1`) has a :data:`HEADER_LEN_V1`-byte header and an 8-bit message id.

The CRC is CRC-16/MCRF4XX (MAVLink's "X.25": reflected polynomial 0x8408, initial 0xFFFF) of the
packet from the length byte to the end of the payload, continued with the message's
``CRC_EXTRA`` byte. It is computed in two ways, one per calling context, both tested to give
pymavlink's bytes for every message:

- :func:`crc_bytes` (fastcrc, C) for Python-level packing and decoding of one packet: 0.16 us
  for a 60-byte packet, against 0.73 us for calling the compiled kernel below from Python (the
  numpy view and the call cost more than the CRC);
- :func:`crc_accumulate`, :func:`crc_byte` and :func:`crc_matches` (numba, byte table) inside
  compiled kernels.

:class:`Layout` is one parse of a message class's ``struct`` format: the wire table the compiled
kernels pack and unpack with, the names of the values, and the numpy structured dtype the tlog
reader decodes payloads with.
"""
from __future__ import annotations

import re
import struct
from functools import lru_cache

import numpy as np
from fastcrc import crc16
from numba import njit
from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["mavlink", "MAGIC_V2", "MAGIC_V1", "HEADER_LEN", "HEADER_LEN_V1", "CRC_LEN", "SIGNATURE_LEN",
           "IFLAG_SIGNED", "MAX_PAYLOAD_LEN", "MAX_PACKET_LEN", "HEADER", "CRC", "N_MSG_IDS", "CRC_EXTRA",
           "crc_bytes", "crc_byte", "crc_accumulate", "crc_matches", "msg_id_v2", "Layout", "layout",
           "TYPE_U8", "TYPE_U64", "TYPE_F32", "TYPE_F64"]

MAGIC_V2 = mavlink.PROTOCOL_MARKER_V2                  # 0xFD
MAGIC_V1 = mavlink.PROTOCOL_MARKER_V1                  # 0xFE
HEADER_LEN = 10                                        #: MAVLink 2 header: magic .. message id
HEADER_LEN_V1 = mavlink.HEADER_LEN_V1                  #: MAVLink 1 header: magic .. message id
CRC_LEN = 2
SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN    #: link id, 48-bit timestamp, 6-byte signature
IFLAG_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED            #: the only incompatibility flag
MAX_PAYLOAD_LEN = 255
MAX_PACKET_LEN = HEADER_LEN + MAX_PAYLOAD_LEN + CRC_LEN + SIGNATURE_LEN
#: the MAVLink 2 header: magic, length, incompat flags, compat flags, seq, system, component,
#: message id (low 16 bits, high 8 bits)
HEADER = struct.Struct("<BBBBBBBHB")
CRC = struct.Struct("<H")                              #: the CRC after the payload

#: message ids 0 .. N_MSG_IDS - 1 index the per-id tables
N_MSG_IDS = max(mavlink.mavlink_map) + 1


def _crc_extra_table() -> np.ndarray:
    t = np.full(N_MSG_IDS, -1, dtype=np.int16)
    for mid, cls in mavlink.mavlink_map.items():
        t[mid] = cls.crc_extra
    t.flags.writeable = False
    return t


#: ``CRC_EXTRA`` by message id (int16, read-only; -1: an id the dialect does not know)
CRC_EXTRA = _crc_extra_table()

#: CRC-16/MCRF4XX of a bytes-like ``data``, continued from ``initial`` (default 0xFFFF): the
#: Python-level CRC (``crc_bytes(extra_byte, crc_bytes(packet[1:payload_end]))``)
crc_bytes = crc16.mcrf4xx


def _crc_table() -> np.ndarray:
    """The byte table of CRC-16/MCRF4XX (reflected polynomial 0x8408)."""
    t = np.zeros(256, dtype=np.uint16)
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x8408 if c & 1 else c >> 1
        t[i] = c
    return t


_CRC_TABLE = _crc_table()


@njit(cache=True)
def crc_byte(b, crc):
    """The CRC ``crc`` continued with the one byte ``b`` (e.g. a ``CRC_EXTRA``)."""
    return (crc >> 8) ^ np.int64(_CRC_TABLE[(crc ^ b) & 0xFF])


@njit(cache=True)
def crc_accumulate(buf, start, stop, crc):
    """CRC-16/MCRF4XX of ``buf[start:stop]`` (uint8) continued from ``crc`` (0xFFFF: a new one)."""
    for i in range(start, stop):
        crc = (crc >> 8) ^ np.int64(_CRC_TABLE[(crc ^ np.int64(buf[i])) & 0xFF])
    return crc


@njit(cache=True)
def crc_matches(buf, packet, payload_end, crc_extra):
    """True if the MAVLink 2 or 1 packet at ``buf[packet:]`` (uint8), its payload ending at
    ``payload_end``, carries the CRC of its header (magic excluded) and payload with ``crc_extra``."""
    crc = crc_byte(crc_extra, crc_accumulate(buf, packet + 1, payload_end, 0xFFFF))
    return crc == (np.int64(buf[payload_end]) | (np.int64(buf[payload_end + 1]) << 8))


@njit(cache=True)
def msg_id_v2(buf, packet):
    """The 24-bit message id of the MAVLink 2 packet at ``buf[packet:]`` (uint8)."""
    return np.int64(buf[packet + 7]) | (np.int64(buf[packet + 8]) << 8) | (np.int64(buf[packet + 9]) << 16)


# wire type codes of the compiled kernels: integers 0..7 are (1, 1, 2, 2, 4, 4, 8, 8) bytes,
# odd ones signed; a char is one unsigned byte
TYPE_U8, TYPE_U64, TYPE_F32, TYPE_F64 = 0, 6, 8, 9
# struct letter of pymavlink's formats -> (wire type code, numpy type, bytes)
_TYPES = {"B": (TYPE_U8, "u1", 1), "s": (TYPE_U8, "S", 1), "c": (TYPE_U8, "S", 1), "b": (1, "i1", 1),
          "H": (2, "<u2", 2), "h": (3, "<i2", 2), "I": (4, "<u4", 4), "i": (5, "<i4", 4),
          "Q": (TYPE_U64, "<u8", 8), "q": (7, "<i8", 8), "f": (TYPE_F32, "<f4", 4), "d": (TYPE_F64, "<f8", 8)}


class Layout:
    """A message's payload, from one parse of its pymavlink ``struct`` format.

    Attributes
    ----------
    cls : the pymavlink message class; name : its message name; msg_id, crc_extra : ints
    size : payload length before truncation, bytes
    table : (n_values, 2) int64, per value in wire order (arrays flattened, a ``char[n]`` field
        as n bytes): byte offset in the payload, wire type code
    index : field name -> slice of the values (one value: a slice of length 1)
    arrays : names of the array fields
    dtype : numpy structured dtype of the payload (pymavlink field names in wire order; arrays
        as sub-arrays, ``char[n]`` as ``S<n>``)
    """

    def __init__(self, cls):
        self.cls, self.name, self.msg_id, self.crc_extra = cls, cls.msgname, cls.id, cls.crc_extra
        tokens = re.findall(r"(\d*)([a-zA-Z])", cls.unpacker.format)
        if len(tokens) != len(cls.ordered_fieldnames):
            raise ValueError(f"{cls.msgname}: format {cls.unpacker.format} does not match its fields")
        rows, fields, off = [], [], 0
        self.index, self.arrays = {}, set()
        for name, length, (count, letter) in zip(cls.ordered_fieldnames, cls.array_lengths, tokens):
            code, np_type, width = _TYPES[letter]
            n = int(count or 1)
            self.index[name] = slice(len(rows), len(rows) + n)
            if length:
                self.arrays.add(name)
            if np_type == "S":
                fields.append((name, f"S{n}"))
            else:
                fields.append((name, np_type, (n,)) if n > 1 else (name, np_type))
            for _ in range(n):
                rows.append((off, code))
                off += width
        self.size = off
        self.table = np.array(rows, dtype=np.int64).reshape(-1, 2)
        self.dtype = np.dtype(fields)
        if off != cls.unpacker.size or self.dtype.itemsize != off:
            raise ValueError(f"{cls.msgname}: layout {off} bytes, dtype {self.dtype.itemsize}, "
                             f"struct {cls.unpacker.size}")

    @property
    def n_values(self) -> int:
        return self.table.shape[0]


@lru_cache(maxsize=None)
def layout(cls) -> Layout:
    """The :class:`Layout` of a pymavlink message class (built once)."""
    return Layout(cls)
