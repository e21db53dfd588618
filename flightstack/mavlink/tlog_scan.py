"""The compiled framing of tlog records, for the reader of :mod:`flightstack.mavlink.tlog`.

A record is an 8-byte big-endian stamp (microseconds since the Unix epoch) and one MAVLink 2 or
MAVLink 1 packet (header, CRC, ``CRC_EXTRA`` and the CRC itself from
:mod:`flightstack.mavlink.protocol`). :func:`scan_records` frames a chunk of a file: it accepts a
record when its stamp lies in 2001-2100, its magic and header are well formed and its CRC
matches; a record of a message id the dialect does not know when the next record is valid; on
anything else it marks a damaged region and resynchronises byte by byte on the next valid
record. :func:`gather_payloads` copies the payloads of selected records into zero-padded rows.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from flightstack.mavlink.protocol import (CRC_LEN, HEADER_LEN, HEADER_LEN_V1, IFLAG_SIGNED, MAGIC_V1, MAGIC_V2,
                                          MAX_PACKET_LEN, SIGNATURE_LEN, crc_matches, msg_id_v2)

__all__ = ["scan_records", "gather_payloads", "STAMP_LEN", "MAX_RECORD_LEN", "MIN_RECORD_LEN"]

STAMP_LEN = 8
MAX_RECORD_LEN = STAMP_LEN + MAX_PACKET_LEN                 #: a signed MAVLink 2 packet of 255 bytes
MIN_RECORD_LEN = STAMP_LEN + HEADER_LEN_V1 + CRC_LEN         #: a MAVLink 1 packet of no payload
_STAMP_MIN_US = 978307200_000000             # 2001-01-01
_STAMP_MAX_US = 4102444800_000000            # 2100-01-01
_UNKNOWN_IFLAGS = 0xFF & ~IFLAG_SIGNED       # incompatibility flags a MAVLink 2 packet must not have


@njit(cache=True)
def _stamp(buf, i):
    """The 8-byte big-endian log stamp of the record at ``i``."""
    stamp = np.int64(0)
    for k in range(STAMP_LEN):
        stamp = (stamp << 8) | np.int64(buf[i + k])
    return stamp


@njit(cache=True)
def _close_damage(dmg, nd, start, end, nrec):
    """Write the damaged region ``start:end`` (``nrec`` good records before it) into row ``nd``
    of ``dmg``; the next free row."""
    dmg[nd, 0] = start
    dmg[nd, 1] = end
    dmg[nd, 2] = nrec
    return nd + 1


@njit(cache=True)
def _record_at(buf, i, n, extra_tab, stamp_lo, stamp_hi):
    """Length of the valid record at ``i``; 0: invalid; -1: needs bytes beyond ``n``;
    -2 - length: structurally sound record of an unknown message id."""
    p = i + STAMP_LEN                        # the packet
    if p + 1 > n:
        return -1
    stamp = _stamp(buf, i)
    if stamp < stamp_lo or stamp > stamp_hi:
        return 0
    magic = buf[p]
    if magic == MAGIC_V2:
        if p + HEADER_LEN > n:
            return -1
        plen = np.int64(buf[p + 1])
        inc = buf[p + 2]
        if inc & _UNKNOWN_IFLAGS:
            return 0
        total = STAMP_LEN + HEADER_LEN + plen + CRC_LEN + (SIGNATURE_LEN if inc & IFLAG_SIGNED else 0)
        msgid = msg_id_v2(buf, p)
        payload_end = p + HEADER_LEN + plen
    elif magic == MAGIC_V1:
        if p + HEADER_LEN_V1 > n:
            return -1
        plen = np.int64(buf[p + 1])
        total = STAMP_LEN + HEADER_LEN_V1 + plen + CRC_LEN
        msgid = np.int64(buf[p + 5])
        payload_end = p + HEADER_LEN_V1 + plen
    else:
        return 0
    if i + total > n:
        return -1
    if msgid >= extra_tab.size or extra_tab[msgid] < 0:
        return -2 - total
    if not crc_matches(buf, p, payload_end, np.int64(extra_tab[msgid])):
        return 0
    return total


@njit(cache=True)
def scan_records(buf, n, final, extra_tab, in_damage, rec_off, rec_id, rec_plen, rec_hdr, rec_stamp,
                 rec_sys, rec_comp, dmg):
    """Frame ``buf[:n]`` (``final``: the file ends at ``n``) with ``extra_tab``
    (:data:`~flightstack.mavlink.protocol.CRC_EXTRA`).

    Writes the accepted records into the ``rec_*`` arrays (offset, message id, payload length,
    header length, stamp, system, component) and each damaged region closed here into ``dmg``
    rows (start, end, good records before it; start = -1 for a region that began in an earlier
    chunk, ``in_damage`` on entry). Returns (records, regions closed, bytes consumed, still in a
    damaged region, its start (-1 if from an earlier chunk), good records before it,
    unknown-id records, offset of an incomplete last record or -1).
    """
    i = 0
    nr = 0
    nd = 0
    unknown = 0
    cur_start = -1
    cur_nrec = 0
    truncated_at = -1
    while True:
        r = _record_at(buf, i, n, extra_tab, _STAMP_MIN_US, _STAMP_MAX_US)
        if r == -1:
            if final and i < n:
                if in_damage:
                    nd = _close_damage(dmg, nd, cur_start, n, cur_nrec)
                    in_damage = False
                else:
                    truncated_at = i
                i = n
            break
        if r <= -2:                   # unknown id: accept if the next record is valid (or the file ends there)
            total = -2 - r
            nxt = _record_at(buf, i + total, n, extra_tab, _STAMP_MIN_US, _STAMP_MAX_US)
            if nxt == -1 and not final and i + total + MAX_RECORD_LEN > n:
                break                 # decide with the next chunk
            if nxt != 0 or i + total == n:
                r = total
                unknown += 1
            else:
                r = 0
        if r > 0:
            if in_damage:
                nd = _close_damage(dmg, nd, cur_start, i, cur_nrec)
                in_damage = False
            p = i + STAMP_LEN
            rec_off[nr] = i
            rec_plen[nr] = buf[p + 1]
            rec_stamp[nr] = _stamp(buf, i)
            if buf[p] == MAGIC_V2:
                rec_hdr[nr] = HEADER_LEN
                rec_id[nr] = msg_id_v2(buf, p)
                rec_sys[nr] = buf[p + 5]
                rec_comp[nr] = buf[p + 6]
            else:
                rec_hdr[nr] = HEADER_LEN_V1
                rec_id[nr] = buf[p + 5]
                rec_sys[nr] = buf[p + 3]
                rec_comp[nr] = buf[p + 4]
            nr += 1
            i += r
        else:
            if not in_damage:
                in_damage = True
                cur_start = i
                cur_nrec = nr
            i += 1
    return nr, nd, i, in_damage, cur_start, cur_nrec, unknown, truncated_at


@njit(cache=True)
def gather_payloads(buf, offs, hdrs, plens, size, out):
    """Copy the payload of each record at ``offs`` (header lengths ``hdrs``, payload lengths
    ``plens``) into a row of ``out`` (``size`` bytes wide), zero-padded: MAVLink 2 trims zeros."""
    for r in range(offs.size):
        start = offs[r] + STAMP_LEN + hdrs[r]
        m = min(plens[r], size)
        for k in range(m):
            out[r, k] = buf[start + k]
        for k in range(m, size):
            out[r, k] = 0
