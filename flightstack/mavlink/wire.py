"""Compiled MAVLink 2 framing: the hot lane of the per-tick messages.

Every tick the plant sends HIL_STATE_QUATERNION and HIL_SENSOR and the stack answers with
HIL_ACTUATOR_CONTROLS (and logs DEBUG_FLOAT_ARRAY). Packing and checking those in Python costs
more than the physics; these numba kernels do it on byte buffers instead, from pymavlink's own
definitions (the ``struct`` format and ``CRC_EXTRA`` of each message class), byte for byte what
pymavlink packs (tested on every message):

- :func:`layout` turns a message class into a :class:`Layout`: per value in wire order (arrays
  flattened, a ``char[n]`` field as n bytes) its payload offset and wire type;
- :func:`pack_payload` writes float64 values into a payload with those types (integers given
  as integral floats, exact up to 2^53: microsecond times for 285 years);
- :func:`frame` puts the MAVLink 2 header and CRC round a payload, with the trailing-zero
  truncation of MAVLink 2;
- :func:`scan` cuts a datagram into packets and checks each one's CRC; :func:`unpack_payload`
  reads a (possibly truncated) payload back into float64 values.

Signing is not done here: a signed link packs the payload with these kernels and signs in
:mod:`flightstack.mavlink.codec`.
"""
from __future__ import annotations

import re
from functools import lru_cache

import numpy as np
from numba import njit

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["Layout", "layout", "pack_payload", "frame", "encode_into", "scan", "unpack_payload", "crc_extra_table",
           "PACKET_OK", "PACKET_BAD_CRC", "PACKET_UNKNOWN_ID", "PACKET_HOT", "RECORD_FIELDS",
           "KIND_OTHER", "KIND_HOT", "KIND_LOG_ONLY",
           "hot_lane_tables"]

# wire type codes (struct letters of pymavlink's formats)
_CODE = {"B": 0, "s": 0, "c": 0, "b": 1, "H": 2, "h": 3, "I": 4, "i": 5, "Q": 6, "q": 7, "f": 8, "d": 9}
_SIZE = np.array([1, 1, 2, 2, 4, 4, 8, 8, 4, 8], dtype=np.int64)
HEADER_LEN = 10                   # MAVLink 2: magic .. msgid (3 bytes)
SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN

PACKET_OK, PACKET_BAD_CRC, PACKET_UNKNOWN_ID, PACKET_HOT = 0, 1, 2, 3
KIND_OTHER, KIND_HOT, KIND_LOG_ONLY = 0, 1, 2
#: columns of :func:`scan`'s records
RECORD_FIELDS = ("start", "length", "msg_id", "status", "system", "component", "values_at")


class Layout:
    """A message's payload as a kernel sees it.

    Attributes
    ----------
    cls : the pymavlink message class; name : its message name; msg_id, crc_extra : ints
    size : payload length before truncation, bytes
    table : (n_values, 2) int64, per value in wire order: byte offset in the payload, type code
    index : name -> slice of the values (one value: a slice of length 1)
    arrays : names of the array fields
    """

    def __init__(self, cls):
        self.cls, self.name, self.msg_id, self.crc_extra = cls, cls.msgname, cls.id, cls.crc_extra
        rows, off = [], 0
        for count, letter in re.findall(r"(\d*)([a-zA-Z])", cls.unpacker.format):
            code, n = _CODE[letter], int(count or 1)
            for _ in range(n):
                rows.append((off, code))
                off += int(_SIZE[code])
        if off != cls.unpacker.size:
            raise ValueError(f"{cls.msgname}: layout {off} bytes, struct {cls.unpacker.size}")
        self.size = off
        self.table = np.array(rows, dtype=np.int64).reshape(-1, 2)
        self.index, i = {}, 0
        self.arrays = {name for name, n in zip(cls.ordered_fieldnames, cls.array_lengths) if n}
        for name, n in zip(cls.ordered_fieldnames, cls.array_lengths):   # char[n]: n bytes
            width = n if n else 1
            self.index[name] = slice(i, i + width)
            i += width
        if i != len(rows):
            raise ValueError(f"{cls.msgname}: {i} fields, {len(rows)} values")

    @property
    def n_values(self) -> int:
        return self.table.shape[0]


@lru_cache(maxsize=None)
def layout(cls) -> Layout:
    """The :class:`Layout` of a pymavlink message class (built once)."""
    return Layout(cls)


def crc_extra_table() -> np.ndarray:
    """CRC_EXTRA by message id (int16, -1: unknown id), for :func:`scan`."""
    t = np.full(max(mavlink.mavlink_map) + 1, -1, dtype=np.int16)
    for mid, cls in mavlink.mavlink_map.items():
        t[mid] = cls.crc_extra
    return t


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
def _crc_byte(b, crc):
    return (crc >> 8) ^ np.int64(_CRC_TABLE[(crc ^ b) & 0xFF])


@njit(cache=True)
def _crc(buf, start, stop, crc):
    """CRC-16/MCRF4XX (MAVLink's X.25) of ``buf[start:stop]`` continued from ``crc``."""
    for i in range(start, stop):
        crc = (crc >> 8) ^ np.int64(_CRC_TABLE[(crc ^ np.int64(buf[i])) & 0xFF])
    return crc


@njit(cache=True)
def pack_payload(buf, pos, table, values):
    """Write ``values`` (float64, wire order) at ``buf[pos:]`` (uint8) with the wire types of
    ``table`` (:attr:`Layout.table`); floats round to nearest, integers are given integral."""
    f4 = np.empty(1, np.float32)
    f8 = np.empty(1, np.float64)
    b4 = f4.view(np.uint8)
    b8 = f8.view(np.uint8)
    for j in range(table.shape[0]):
        off = pos + table[j, 0]
        code = table[j, 1]
        v = values[j]
        if code == 8:
            f4[0] = v
            for k in range(4):
                buf[off + k] = b4[k]
        elif code == 9:
            f8[0] = v
            for k in range(8):
                buf[off + k] = b8[k]
        else:
            n = 1 << (code >> 1)                    # 1, 2, 4, 8 bytes
            if code == 6:
                u = np.uint64(v)
            else:
                u = np.uint64(np.int64(v))          # two's complement of a negative value
            for k in range(n):
                buf[off + k] = np.uint8(u & np.uint64(0xFF))
                u = u >> np.uint64(8)


@njit(cache=True)
def frame(buf, pos, size, seq, system, component, msg_id, crc_extra, signed):
    """Header and CRC round the payload at ``buf[pos + 10 : pos + 10 + size]``: trailing zero
    bytes cut (one kept), the signed flag set if ``signed`` (the signature is the caller's).
    Returns the end of the packet (before any signature)."""
    p = pos + HEADER_LEN
    n = size
    while n > 1 and buf[p + n - 1] == 0:
        n -= 1
    buf[pos] = 0xFD
    buf[pos + 1] = n
    buf[pos + 2] = 1 if signed else 0
    buf[pos + 3] = 0
    buf[pos + 4] = seq & 0xFF
    buf[pos + 5] = system
    buf[pos + 6] = component
    buf[pos + 7] = msg_id & 0xFF
    buf[pos + 8] = (msg_id >> 8) & 0xFF
    buf[pos + 9] = (msg_id >> 16) & 0xFF
    crc = _crc_byte(crc_extra, _crc(buf, pos + 1, p + n, 0xFFFF))
    buf[p + n] = crc & 0xFF
    buf[p + n + 1] = crc >> 8
    return p + n + 2


@njit(cache=True)
def encode_into(buf, table, values, size, seq, system, component, msg_id, crc_extra):
    """:func:`pack_payload` then :func:`frame` (unsigned) of one packet at ``buf[0:]``; returns
    its length."""
    pack_payload(buf, HEADER_LEN, table, values)
    return frame(buf, 0, size, seq, system, component, msg_id, crc_extra, False)


@njit(cache=True)
def scan(buf, start, n, crc_extras, kinds, hot_tables, accept_system, plain_ok, records, values, counts):
    """Cut ``buf[start:n]`` (a datagram, or the rest of one) into MAVLink 2 packets, check their
    CRCs and unpack the hot-lane ones.

    ``kinds`` ((max id + 1, 3) int64, :func:`hot_lane_tables`) per message id: start and length
    of its :attr:`Layout.table` in ``hot_tables`` and its kind (KIND_OTHER, KIND_HOT,
    KIND_LOG_ONLY). Writes one row of ``records`` ((max, 7) int64, columns
    :data:`RECORD_FIELDS`) per whole packet: status PACKET_OK, PACKET_HOT (CRC good and its
    values unpacked into ``values`` (float64) from the row's ``values_at``), PACKET_BAD_CRC or
    PACKET_UNKNOWN_ID. Stops at a byte that does not start a MAVLink 2 packet, at a packet cut
    short, or when ``records`` or ``values`` is full (then ``full``: scan on from the offset).

    Returns (packets, offset of the unscanned rest, values used, plain, full). ``plain`` (never
    unless ``plain_ok``; a signed link passes False): the whole datagram is unsigned packets
    with good CRCs, each of a hot or log-only kind, from ``accept_system`` (< 0: any); then,
    and only then, ``counts[id]`` is incremented per packet (the receiver needs no further check
    of such a datagram).
    """
    i = start
    k = 0
    v = 0
    plain = plain_ok and start == 0
    full = False
    while i < n:
        if k == records.shape[0]:
            full = True
            break
        if buf[i] != 0xFD or i + 12 > n:
            break
        mlen = np.int64(buf[i + 1])
        signed = buf[i + 2] & 1
        length = 12 + mlen + (SIGNATURE_LEN if signed else 0)
        if i + length > n:
            break
        mid = np.int64(buf[i + 7]) | (np.int64(buf[i + 8]) << 8) | (np.int64(buf[i + 9]) << 16)
        status = PACKET_UNKNOWN_ID
        at = -1
        if mid < crc_extras.shape[0] and crc_extras[mid] >= 0:
            crc = _crc_byte(np.int64(crc_extras[mid]), _crc(buf, i + 1, i + 10 + mlen, 0xFFFF))
            got = np.int64(buf[i + 10 + mlen]) | (np.int64(buf[i + 11 + mlen]) << 8)
            status = PACKET_OK if crc == got else PACKET_BAD_CRC
            if status == PACKET_OK and kinds[mid, 2] == KIND_HOT:
                nv = kinds[mid, 1]
                if v + nv > values.shape[0]:
                    full = True
                    break
                t0 = kinds[mid, 0]
                unpack_payload(buf, i + HEADER_LEN, mlen, hot_tables[t0:t0 + nv], values[v:v + nv])
                status = PACKET_HOT
                at = v
                v += nv
        if status == PACKET_BAD_CRC or status == PACKET_UNKNOWN_ID or signed or kinds[mid, 2] == KIND_OTHER \
                or (accept_system >= 0 and buf[i + 5] != accept_system):
            plain = False
        records[k, 0] = i
        records[k, 1] = length
        records[k, 2] = mid
        records[k, 3] = status
        records[k, 4] = buf[i + 5]
        records[k, 5] = buf[i + 6]
        records[k, 6] = at
        k += 1
        i += length
    plain = plain and i == n and k > 0
    if plain:
        for j in range(k):
            counts[records[j, 2]] += 1
    return k, i, v, plain, full


def hot_lane_tables(hot=(), log_only=()) -> tuple:
    """(kinds, hot_tables) of :func:`scan` for these :class:`Layout` s (hot) and message ids
    (log-only)."""
    kinds = np.zeros((max(mavlink.mavlink_map) + 1, 3), dtype=np.int64)
    tables, start = [np.zeros((0, 2), dtype=np.int64)], 0
    for lay in hot:
        kinds[lay.msg_id] = (start, lay.n_values, KIND_HOT)
        tables.append(lay.table)
        start += lay.n_values
    for mid in log_only:
        kinds[mid, 2] = KIND_LOG_ONLY
    return kinds, np.ascontiguousarray(np.concatenate(tables))


@njit(cache=True)
def unpack_payload(buf, pos, mlen, table, values):
    """Read the payload at ``buf[pos : pos + mlen]`` into ``values`` (float64, wire order) with
    the wire types of ``table``; bytes past ``mlen`` (MAVLink 2 truncation) read as zero."""
    raw = np.zeros(264, dtype=np.uint8)            # the payload, zero-padded (255 + 8 < 264)
    raw[:mlen] = buf[pos:pos + mlen]
    f4 = np.empty(1, np.float32)
    f8 = np.empty(1, np.float64)
    b4 = f4.view(np.uint8)
    b8 = f8.view(np.uint8)
    for j in range(table.shape[0]):
        off = table[j, 0]
        code = table[j, 1]
        if code == 0:
            values[j] = raw[off]
        elif code == 8:
            for k in range(4):
                b4[k] = raw[off + k]
            values[j] = f4[0]
        elif code == 9:
            for k in range(8):
                b8[k] = raw[off + k]
            values[j] = f8[0]
        else:
            nb = 1 << (code >> 1)
            u = np.uint64(0)
            for k in range(nb):
                u |= np.uint64(raw[off + k]) << np.uint64(8 * k)
            if code & 1:                                   # signed: sign-extend
                bits = 8 * nb
                if bits == 64:
                    values[j] = np.float64(np.int64(u))
                elif u >= (np.uint64(1) << np.uint64(bits - 1)):
                    values[j] = np.float64(np.int64(u) - (np.int64(1) << bits))
                else:
                    values[j] = np.float64(u)
            else:
                values[j] = np.float64(u)
