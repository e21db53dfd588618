"""Compiled MAVLink 2 framing: the hot lane of the per-tick messages.

Every tick the plant sends HIL_STATE_QUATERNION and HIL_SENSOR and the stack answers with
HIL_ACTUATOR_CONTROLS (and logs DEBUG_FLOAT_ARRAY). Packing and checking those in Python costs
more than the physics; these numba kernels do it on byte buffers instead, with the message
layouts, ``CRC_EXTRA`` and CRC of :mod:`flightstack.mavlink.protocol`, byte for byte what
pymavlink packs (tested on every message):

- :func:`pack_payload` writes float64 values into a payload with the wire types of a
  :class:`~flightstack.mavlink.protocol.Layout` (integers given as integral floats, exact up to
  2^53: microsecond times for 285 years);
- :func:`frame` puts the MAVLink 2 header and CRC round a payload, with the trailing-zero
  truncation of MAVLink 2;
- :func:`scan` cuts a datagram into packets and checks each one's CRC; :func:`unpack_payload`
  reads a (possibly truncated) payload back into float64 values;
- :func:`kernels` binds them to the one signature the codec and the link call them with.

Signing is not done here: a signed link packs the payload with these kernels and signs in
:mod:`flightstack.mavlink.codec`.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from flightstack.jit import bound_kernel
from flightstack.mavlink.protocol import (CRC_EXTRA, CRC_LEN, HEADER_LEN, IFLAG_SIGNED, MAGIC_V2, MAX_PACKET_LEN,
                                          N_MSG_IDS, SIGNATURE_LEN, TYPE_F32, TYPE_F64, TYPE_U8, TYPE_U64,
                                          crc_accumulate, crc_byte, crc_matches, msg_id_v2)

__all__ = ["pack_payload", "frame", "encode_into", "scan", "unpack_payload", "hot_lane_tables", "kernels",
           "PACKET_OK", "PACKET_BAD_CRC", "PACKET_UNKNOWN_ID", "PACKET_HOT", "PACKET_INCOMPAT", "RECORD_FIELDS",
           "KIND_OTHER", "KIND_HOT", "KIND_LOG_ONLY"]

PACKET_OK, PACKET_BAD_CRC, PACKET_UNKNOWN_ID, PACKET_HOT, PACKET_INCOMPAT = 0, 1, 2, 3, 4
KIND_OTHER, KIND_HOT, KIND_LOG_ONLY = 0, 1, 2
#: columns of :func:`scan`'s records
RECORD_FIELDS = ("start", "length", "msg_id", "status", "system", "component", "values_at")
_MIN_PACKET_LEN = HEADER_LEN + CRC_LEN             # an unsigned packet of an empty payload
_PADDED_PAYLOAD_LEN = 264                          # unpack_payload's copy: the longest payload, zero-padded


@njit(cache=True)
def pack_payload(buf, pos, table, values):
    """Write ``values`` (float64, wire order) at ``buf[pos:]`` (uint8) with the wire types of
    ``table`` (:attr:`~flightstack.mavlink.protocol.Layout.table`); floats round to nearest,
    integers are given integral."""
    f4 = np.empty(1, np.float32)
    f8 = np.empty(1, np.float64)
    b4 = f4.view(np.uint8)
    b8 = f8.view(np.uint8)
    for j in range(table.shape[0]):
        off = pos + table[j, 0]
        code = table[j, 1]
        v = values[j]
        if code == TYPE_F32:
            f4[0] = v
            for k in range(4):
                buf[off + k] = b4[k]
        elif code == TYPE_F64:
            f8[0] = v
            for k in range(8):
                buf[off + k] = b8[k]
        else:
            n = 1 << (code >> 1)                    # 1, 2, 4, 8 bytes
            if code == TYPE_U64:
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
    buf[pos] = MAGIC_V2
    buf[pos + 1] = n
    buf[pos + 2] = IFLAG_SIGNED if signed else 0
    buf[pos + 3] = 0
    buf[pos + 4] = seq & 0xFF
    buf[pos + 5] = system
    buf[pos + 6] = component
    buf[pos + 7] = msg_id & 0xFF
    buf[pos + 8] = (msg_id >> 8) & 0xFF
    buf[pos + 9] = (msg_id >> 16) & 0xFF
    crc = crc_byte(crc_extra, crc_accumulate(buf, pos + 1, p + n, 0xFFFF))
    buf[p + n] = crc & 0xFF
    buf[p + n + 1] = crc >> 8
    return p + n + CRC_LEN


@njit(cache=True)
def encode_into(buf, table, values, size, seq, system, component, msg_id, crc_extra):
    """:func:`pack_payload` then :func:`frame` (unsigned) of one packet at ``buf[0:]``; returns
    its length."""
    pack_payload(buf, HEADER_LEN, table, values)
    return frame(buf, 0, size, seq, system, component, msg_id, crc_extra, False)


@njit(cache=True)
def scan(buf, start, n, crc_extras, kinds, hot_tables, accept_system, plain_ok, records, values, counts, single,
         single_id):
    """Cut ``buf[start:n]`` (a datagram, or the rest of one) into MAVLink 2 packets, check their
    CRCs and unpack the hot-lane ones.

    ``kinds`` ((N_MSG_IDS, 3) int64, :func:`hot_lane_tables`) per message id: start and length
    of its layout table (:class:`~flightstack.mavlink.protocol.Layout`) in ``hot_tables`` and its
    kind (KIND_OTHER, KIND_HOT, KIND_LOG_ONLY). ``crc_extras``: :data:`~flightstack.mavlink.protocol.CRC_EXTRA`. Writes one row of ``records`` ((max, 7) int64, columns
    :data:`RECORD_FIELDS`) per whole packet: status PACKET_OK, PACKET_HOT (CRC good and its
    values unpacked into ``values`` (float64) from the row's ``values_at``), PACKET_BAD_CRC or
    PACKET_UNKNOWN_ID; a header with an incompatibility flag other than signed (a framing this
    scan does not know, so no length to trust) gets a last row PACKET_INCOMPAT covering the rest.
    Stops at a byte that does not start a MAVLink 2 packet, at a packet cut short, after a
    PACKET_INCOMPAT row, or when ``records`` or ``values`` is full (then ``full``: scan on from
    the offset; a receiver passes as many rows as it may take packets).

    Returns (packets, offset of the unscanned rest, values used, plain, full). ``plain`` (never
    unless ``plain_ok``; a signed link passes False): the whole datagram is unsigned packets
    with good CRCs, each of a hot or log-only kind, from ``accept_system`` (< 0: any); then,
    and only then, ``counts[id]`` is incremented per packet (the receiver needs no further check
    of such a datagram), and if its one hot packet is of message id ``single_id``, its values are
    copied into ``single`` (float64, that message's values): the caller's array gets checked
    values only (pass ``single_id`` -1 for none).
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
        if buf[i] != MAGIC_V2 or i + _MIN_PACKET_LEN > n:
            break
        if buf[i + 2] & ~IFLAG_SIGNED:
            records[k, 0] = i
            records[k, 1] = n - i
            records[k, 2] = msg_id_v2(buf, i)
            records[k, 3] = PACKET_INCOMPAT
            records[k, 4] = buf[i + 5]
            records[k, 5] = buf[i + 6]
            records[k, 6] = -1
            k += 1
            i = n
            plain = False
            break
        mlen = np.int64(buf[i + 1])
        signed = buf[i + 2] & IFLAG_SIGNED
        length = _MIN_PACKET_LEN + mlen + (SIGNATURE_LEN if signed else 0)
        if i + length > n:
            break
        mid = msg_id_v2(buf, i)
        status = PACKET_UNKNOWN_ID
        at = -1
        if mid < crc_extras.shape[0] and crc_extras[mid] >= 0:
            good = crc_matches(buf, i, i + HEADER_LEN + mlen, np.int64(crc_extras[mid]))
            status = PACKET_OK if good else PACKET_BAD_CRC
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
        hot = 0
        first = -1
        for j in range(k):
            counts[records[j, 2]] += 1
            if records[j, 3] == PACKET_HOT:
                hot += 1
                first = j if first < 0 else first
        if hot == 1 and records[first, 2] == single_id:
            at = records[first, 6]
            for j in range(single.shape[0]):
                single[j] = values[at + j]
    return k, i, v, plain, full


def hot_lane_tables(hot=(), log_only=()) -> tuple:
    """(kinds, hot_tables) of :func:`scan` for these layouts (hot,
    :class:`~flightstack.mavlink.protocol.Layout`) and message ids (log-only)."""
    kinds = np.zeros((N_MSG_IDS, 3), dtype=np.int64)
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
    raw = np.zeros(_PADDED_PAYLOAD_LEN, dtype=np.uint8)        # the payload, zero-padded
    raw[:mlen] = buf[pos:pos + mlen]
    f4 = np.empty(1, np.float32)
    f8 = np.empty(1, np.float64)
    b4 = f4.view(np.uint8)
    b8 = f8.view(np.uint8)
    for j in range(table.shape[0]):
        off = table[j, 0]
        code = table[j, 1]
        if code == TYPE_U8:
            values[j] = raw[off]
        elif code == TYPE_F32:
            for k in range(4):
                b4[k] = raw[off + k]
            values[j] = f4[0]
        elif code == TYPE_F64:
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


_KERNELS: dict = {}


def kernels() -> dict:
    """The kernels by name (``encode_into``, ``pack_payload``, ``unpack_payload``, ``scan``), each
    bound on first use to the one signature the codec and the link call it with
    (:func:`flightstack.jit.bound_kernel`): byte buffers uint8, layout tables int64, values float64."""
    if not _KERNELS:
        b, t, v = np.zeros(MAX_PACKET_LEN, dtype=np.uint8), np.zeros((1, 2), dtype=np.int64), np.zeros(1)
        _KERNELS["encode_into"] = bound_kernel(encode_into, b, t, v, 1, 0, 0, 0, 0, 0)
        _KERNELS["pack_payload"] = bound_kernel(pack_payload, b, HEADER_LEN, t, v)
        _KERNELS["unpack_payload"] = bound_kernel(unpack_payload, b, 0, 0, t, v)
        kinds, tables = hot_lane_tables()
        _KERNELS["scan"] = bound_kernel(scan, b, 0, 0, CRC_EXTRA, kinds, tables, 0, True,
                                        np.zeros((1, len(RECORD_FIELDS)), dtype=np.int64), np.zeros(1),
                                        np.zeros(1, dtype=np.int64), np.zeros(1), 0)
    return _KERNELS
