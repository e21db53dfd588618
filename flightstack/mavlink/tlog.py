"""MAVLink telemetry logs (``.tlog``): the writer both processes log with, and a fast, streaming,
damage-tolerant reader.

:class:`TlogWriter` writes the standard format: per packet an 8-byte big-endian
microseconds-since-epoch stamp and the raw MAVLink packet. The records of one tick are written
with one ``os.write`` (to a file opened without user-space buffering) before the process waits
for its next input (``MavUdp.wait``) and on close, so a log is complete up to the last packet and
readable after Ctrl-C, SIGTERM or a crash of the other process; even SIGKILL of the writer loses
at most the records of the tick it was in.

The reader:

A tlog is a sequence of records: an 8-byte big-endian time stamp (microseconds since the Unix
epoch) followed by one raw MAVLink packet (v2: magic 0xFD, 10-byte header, payload, CRC,
optional 13-byte signature; v1: magic 0xFE, 6-byte header, payload, CRC). This reader

- reads the file in fixed-size chunks (bounded memory: a chunk plus the decoded arrays of the
  message types asked for), frames and checks every record in a compiled loop (numba): a record
  is accepted when its stamp lies in 2001-2100, its magic and header are well formed and its
  CRC-16/MCRF4XX (with the message's ``CRC_EXTRA`` from pymavlink's ardupilotmega dialect)
  matches; a record of a message id the dialect does not know is accepted when the next record
  is valid;
- on a record that fails, marks the start of a damaged region and resynchronises byte by byte
  on the next valid record, and reports each region (:class:`Damage`: byte offset, length, the
  flight time of the last good record before it); an incomplete last record is reported as a
  truncation;
- decodes the payloads of the requested message types with numpy structured dtypes built from
  pymavlink's message definitions (MAVLink 2 trailing-zero truncation undone), one array per
  type, each with the record stamps, record indices, system and component ids.

``read_tlog`` raises :class:`TlogError` for a file that is missing, unreadable, empty or holds
no valid record at all (not a tlog).
"""
from __future__ import annotations

import os
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit
from pymavlink.dialects.v20 import ardupilotmega as mavlink

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Append-only ``.tlog`` writer (see module docstring)."""

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o644)
        self.records = 0
        self._pending = []

    def write(self, stamp_us: int, packet: bytes) -> None:
        """One record: ``stamp_us`` (int, microseconds since the Unix epoch) and a raw packet;
        on disk at the next :meth:`flush`."""
        if self._fd >= 0:
            self._pending.append(_STAMP.pack(stamp_us))
            self._pending.append(packet)
            self.records += 1

    def mark(self) -> int:
        """A place in the pending records for :meth:`insert` (valid until the next flush)."""
        return len(self._pending)

    def insert(self, mark: int, stamp_us: int, packets) -> None:
        """Records of ``packets`` (one stamp) at ``mark``: before everything written since."""
        if self._fd >= 0 and packets:
            stamp = _STAMP.pack(stamp_us)
            self._pending[mark:mark] = [b for pkt in packets for b in (stamp, pkt)]
            self.records += len(packets)

    def flush(self) -> None:
        """Write the pending records (one system call)."""
        if self._pending and self._fd >= 0:
            data = b"".join(self._pending)
            self._pending.clear()
            while data:
                data = data[os.write(self._fd, data):]

    def close(self) -> None:
        if self._fd >= 0:
            self.flush()
            os.close(self._fd)
            self._fd = -1


__all__ = ["TlogWriter", "TlogError", "Damage", "MessageArrays", "TlogData", "read_tlog", "message_dtype",
           "CHUNK_BYTES", "OWN_TIME"]

CHUNK_BYTES = 8 << 20                        #: bytes read per pass
_STAMP_MIN_US = 978307200_000000             # 2001-01-01
_STAMP_MAX_US = 4102444800_000000            # 2100-01-01
_MAX_RECORD = 8 + 12 + 255 + 13              # stamp + MAVLink 2 frame + signature


class TlogError(Exception):
    """The file cannot be read as a tlog (message names the file and why)."""


@dataclass
class Damage:
    """A region of the file that is not a sequence of valid records.

    ``kind`` is ``"damaged"`` (bytes skipped until the next valid record) or ``"truncated"``
    (an incomplete record at the end of the file). ``t_s`` is the flight time of the last good
    record before the region (``None`` before the first one); ``stamp_us`` its log stamp.
    """

    kind: str
    offset: int
    length: int
    stamp_us: int | None = None
    t_s: float | None = None
    record_index: int = 0          # number of good records before the region


@dataclass
class MessageArrays:
    """All records of one message type: ``data`` (numpy structured array, pymavlink field
    names), ``stamp_us`` (log stamps), ``index`` (record number in the file), ``sysid``,
    ``compid``; ``t_s`` (flight time) is filled by the reader (see :meth:`TlogData.flight_time`)."""

    name: str
    msgid: int
    data: np.ndarray
    stamp_us: np.ndarray
    index: np.ndarray
    sysid: np.ndarray
    compid: np.ndarray
    t_s: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.data)

    def __getitem__(self, fieldname: str) -> np.ndarray:
        return self.data[fieldname]

    def select(self, mask: np.ndarray) -> "MessageArrays":
        """The records where ``mask`` is true."""
        return MessageArrays(self.name, self.msgid, self.data[mask], self.stamp_us[mask], self.index[mask],
                             self.sysid[mask], self.compid[mask], None if self.t_s is None else self.t_s[mask])


@dataclass
class TlogData:
    """What :func:`read_tlog` found: decoded ``messages`` by type name, record ``counts`` by type
    name (all types, decoded or not), ``damage`` regions, ``records`` (valid records),
    ``size_bytes``, ``unknown_ids`` (records of ids the dialect does not know), and the flight
    clock (see :meth:`flight_time`)."""

    path: Path
    size_bytes: int
    records: int
    messages: dict = field(default_factory=dict)
    counts: dict = field(default_factory=dict)
    damage: list = field(default_factory=list)
    unknown_ids: int = 0
    clock_source: str = ""
    clock_by_stamp: bool = False
    first_stamp_us: int = 0
    _clock_index: np.ndarray | None = None
    _clock_t: np.ndarray | None = None
    _clock_stamp: np.ndarray | None = None

    def get(self, name: str) -> MessageArrays | None:
        """Decoded records of message type ``name``, ``None`` if none (or not decoded)."""
        m = self.messages.get(name)
        return m if m is not None and len(m) else None

    def flight_time(self, index: np.ndarray, stamp_us: np.ndarray) -> np.ndarray:
        """Flight time (s) of records, interpolated between the records that carry the flight
        clock (see ``clock_source``): by log stamp when the clocked records have distinct stamps
        (the flight stack's own log: a record gets the time of the tick it was logged in), else
        by record ``index`` (a ground station stamping what it reads in batches: the order of
        arrival places a record between its clocked neighbours); extrapolated with the log stamps
        before the first and after the last clocked record; the log stamps alone (from the
        first record) when the log holds no clocked message."""
        index = np.asarray(index, dtype=np.int64)
        stamp_us = np.asarray(stamp_us, dtype=np.int64)
        ci, ct, cs = self._clock_index, self._clock_t, self._clock_stamp
        if ci is None or ci.size == 0:
            return (stamp_us - self.first_stamp_us) * 1e-6
        if self.clock_by_stamp:
            t = np.interp(stamp_us.astype(float), cs.astype(float), ct)
        else:
            t = np.interp(index.astype(float), ci.astype(float), ct)
        lo, hi = index < ci[0], index > ci[-1]
        t[lo] = ct[0] + (stamp_us[lo] - cs[0]) * 1e-6
        t[hi] = ct[-1] + (stamp_us[hi] - cs[-1]) * 1e-6
        return t


# --------------------------------------------------------------------------- dialect tables
def _crc_extra_table() -> np.ndarray:
    top = max(mavlink.mavlink_map)
    tab = np.full(top + 1, -1, dtype=np.int16)
    for mid, cls in mavlink.mavlink_map.items():
        tab[mid] = cls.crc_extra
    return tab


_CRC_EXTRA = _crc_extra_table()
_CODE = {"Q": "<u8", "q": "<i8", "I": "<u4", "i": "<i4", "H": "<u2", "h": "<i2", "B": "u1", "b": "i1",
         "f": "<f4", "d": "<f8"}


def message_dtype(cls) -> np.dtype:
    """numpy structured dtype of a pymavlink message class's wire payload (field order and
    types of its ``struct`` format; arrays as sub-arrays, char arrays as ``S<n>``)."""
    fmt = cls.unpacker.format
    fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
    tokens = re.findall(r"(\d*)([a-zA-Z?])", fmt.lstrip("<>=!@"))
    if len(tokens) != len(cls.ordered_fieldnames):
        raise ValueError(f"{cls.__name__}: format {fmt} does not match its fields")
    fields = []
    for name, (count, code) in zip(cls.ordered_fieldnames, tokens):
        n = int(count) if count else 1
        if code in ("s", "c"):
            fields.append((name, f"S{n}"))
        elif n > 1:
            fields.append((name, _CODE[code], (n,)))
        else:
            fields.append((name, _CODE[code]))
    dt = np.dtype(fields)
    if dt.itemsize != cls.unpacker.size:
        raise ValueError(f"{cls.__name__}: dtype size {dt.itemsize} != {cls.unpacker.size}")
    return dt


# --------------------------------------------------------------------------- compiled framing
@njit(cache=True)
def _crc16(buf, start, end, extra):
    crc = 0xFFFF
    for k in range(start, end + 1):
        b = np.int64(buf[k]) if k < end else np.int64(extra)
        tmp = (b ^ (crc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


@njit(cache=True)
def _stamp(buf, i):
    """The 8-byte big-endian log stamp of the record at ``i``."""
    stamp = np.int64(0)
    for k in range(8):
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
    if i + 9 > n:
        return -1
    stamp = _stamp(buf, i)
    if stamp < stamp_lo or stamp > stamp_hi:
        return 0
    magic = buf[i + 8]
    if magic == 0xFD:
        if i + 18 > n:
            return -1
        plen = np.int64(buf[i + 9])
        inc = buf[i + 10]
        if inc & 0xFE:
            return 0
        total = 20 + plen + (13 if inc & 1 else 0)
        msgid = np.int64(buf[i + 15]) | (np.int64(buf[i + 16]) << 8) | (np.int64(buf[i + 17]) << 16)
        crc_end = i + 18 + plen
    elif magic == 0xFE:
        if i + 14 > n:
            return -1
        plen = np.int64(buf[i + 9])
        total = 16 + plen
        msgid = np.int64(buf[i + 13])
        crc_end = i + 14 + plen
    else:
        return 0
    if i + total > n:
        return -1
    if msgid >= extra_tab.size or extra_tab[msgid] < 0:
        return -2 - total
    crc = _crc16(buf, i + 9, crc_end, extra_tab[msgid])
    if crc != (np.int64(buf[crc_end]) | (np.int64(buf[crc_end + 1]) << 8)):
        return 0
    return total


@njit(cache=True)
def _scan(buf, n, final, extra_tab, in_damage, rec_off, rec_id, rec_plen, rec_hdr, rec_stamp,
          rec_sys, rec_comp, dmg):
    """Frame ``buf[:n]`` (``final``: the file ends at ``n``).

    Writes the accepted records into the ``rec_*`` arrays and each damaged region closed here
    into ``dmg`` rows (start, end, good records before it; start = -1 for a region that began
    in an earlier chunk, ``in_damage`` on entry). Returns (records, regions closed, bytes
    consumed, still in a damaged region, its start (-1 if from an earlier chunk), good records
    before it, unknown-id records, offset of an incomplete last record or -1).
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
            if nxt == -1 and not final and i + total + _MAX_RECORD > n:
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
            magic = buf[i + 8]
            rec_off[nr] = i
            rec_plen[nr] = buf[i + 9]
            rec_stamp[nr] = _stamp(buf, i)
            if magic == 0xFD:
                rec_hdr[nr] = 10
                rec_id[nr] = np.int64(buf[i + 15]) | (np.int64(buf[i + 16]) << 8) | (np.int64(buf[i + 17]) << 16)
                rec_sys[nr] = buf[i + 13]
                rec_comp[nr] = buf[i + 14]
            else:
                rec_hdr[nr] = 6
                rec_id[nr] = buf[i + 13]
                rec_sys[nr] = buf[i + 11]
                rec_comp[nr] = buf[i + 12]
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
def _gather(buf, offs, hdrs, plens, size, out):
    """Copy each selected payload into a zero-padded row of ``out`` (MAVLink 2 trims zeros)."""
    for r in range(offs.size):
        start = offs[r] + 8 + hdrs[r]
        m = min(plens[r], size)
        for k in range(m):
            out[r, k] = buf[start + k]
        for k in range(m, size):
            out[r, k] = 0


# --------------------------------------------------------------------------- reader
_CLOCKED = {   # message -> (field, seconds per unit): the sender's flight clock
    "DEBUG_FLOAT_ARRAY": ("time_usec", 1e-6), "HIL_SENSOR": ("time_usec", 1e-6),
    "HIL_ACTUATOR_CONTROLS": ("time_usec", 1e-6), "HIL_STATE_QUATERNION": ("time_usec", 1e-6),
    "ATTITUDE": ("time_boot_ms", 1e-3), "ATTITUDE_QUATERNION": ("time_boot_ms", 1e-3),
    "LOCAL_POSITION_NED": ("time_boot_ms", 1e-3), "ATTITUDE_TARGET": ("time_boot_ms", 1e-3),
    "SERVO_OUTPUT_RAW": ("time_usec", 1e-6),
}
#: types whose own time field is the flight time of the record (ATT_POS_MOCAP: capture time)
OWN_TIME = dict(_CLOCKED, ATT_POS_MOCAP=("time_usec", 1e-6))


def _open(path: Path):
    if not path.exists():
        raise TlogError(f"{path}: no such file")
    if path.is_dir():
        raise TlogError(f"{path}: is a directory, not a tlog")
    try:
        f = open(path, "rb")
    except OSError as exc:
        raise TlogError(f"{path}: cannot read ({exc.strerror})") from None
    return f


def read_tlog(path: str | os.PathLike, types=None, progress=None, chunk_bytes: int = CHUNK_BYTES) -> TlogData:
    """Read a tlog (see the module docstring).

    Parameters
    ----------
    path : the tlog file
    types : message type names to decode (e.g. ``{"ATTITUDE", "STATUSTEXT"}``), ``None`` for all;
        every type is counted either way
    progress : callable ``progress(bytes_done, bytes_total)`` called after each chunk, or None
    chunk_bytes : bytes per read

    Returns
    -------
    TlogData

    Raises
    ------
    TlogError : missing, unreadable or empty file, or no valid record in it
    """
    path = Path(path)
    f = _open(path)
    size = os.fstat(f.fileno()).st_size
    if size == 0:
        f.close()
        raise TlogError(f"{path}: empty file, not a tlog")
    want_ids = None
    if types is not None:
        want_ids = {getattr(mavlink, f"MAVLINK_MSG_ID_{t}") for t in types if hasattr(mavlink, f"MAVLINK_MSG_ID_{t}")}
    parts: dict[int, list] = {}
    counts: dict[int, int] = {}
    damage: list[Damage] = []
    cap = (chunk_bytes + 2 * _MAX_RECORD) // 16 + 2
    rec_off = np.empty(cap, np.int64)
    rec_id = np.empty(cap, np.int32)
    rec_plen = np.empty(cap, np.int32)
    rec_hdr = np.empty(cap, np.int32)
    rec_stamp = np.empty(cap, np.int64)
    rec_sys = np.empty(cap, np.uint8)
    rec_comp = np.empty(cap, np.uint8)
    dmg = np.empty((cap, 3), np.int64)
    buf = np.empty(chunk_bytes + 2 * _MAX_RECORD, np.uint8)
    carry = 0                     # bytes kept from the previous chunk at the start of buf
    base = 0                      # file offset of buf[0]
    in_damage = False
    open_start = open_nrec = open_stamp = None     # a damaged region running across chunks
    n_records = 0
    unknown = 0
    last_stamp = None
    first_stamp = None
    with f:
        while True:
            got = f.readinto(memoryview(buf)[carry:carry + chunk_bytes])
            n = carry + got
            final = got == 0 or base + n >= size
            nr, nd, used, still, cur_start, cur_nrec, unk, trunc = _scan(
                buf, n, final, _CRC_EXTRA, in_damage, rec_off, rec_id, rec_plen, rec_hdr, rec_stamp,
                rec_sys, rec_comp, dmg)
            unknown += unk
            for k in range(nd):
                s0, s1, before = (int(v) for v in dmg[k])
                if s0 < 0:                                   # began in an earlier chunk
                    start_abs, idx_b, stamp_b = open_start, open_nrec, open_stamp
                else:
                    start_abs, idx_b = base + s0, n_records + before
                    stamp_b = int(rec_stamp[before - 1]) if before > 0 else last_stamp
                damage.append(Damage("damaged", start_abs, base + s1 - start_abs, stamp_b, record_index=idx_b))
            if still and cur_start >= 0:                     # opened here, still open
                open_start, open_nrec = base + cur_start, n_records + cur_nrec
                open_stamp = int(rec_stamp[cur_nrec - 1]) if cur_nrec > 0 else last_stamp
            in_damage = still
            if nr:
                ids = rec_id[:nr]
                uniq, cnt = np.unique(ids, return_counts=True)
                for mid, c in zip(uniq.tolist(), cnt.tolist()):
                    counts[mid] = counts.get(mid, 0) + c
                    if want_ids is not None and mid not in want_ids:
                        continue
                    cls = mavlink.mavlink_map.get(mid)
                    if cls is None:
                        continue
                    sel = np.flatnonzero(ids == mid)
                    dt = message_dtype(cls)
                    rows = np.empty((sel.size, dt.itemsize), np.uint8)
                    _gather(buf, rec_off[sel], rec_hdr[sel], rec_plen[sel], dt.itemsize, rows)
                    parts.setdefault(mid, []).append((rows.view(dt).ravel(), rec_stamp[sel],
                                                      sel.astype(np.int64) + n_records, rec_sys[sel],
                                                      rec_comp[sel]))
                if first_stamp is None:
                    first_stamp = int(rec_stamp[0])
                last_stamp = int(rec_stamp[nr - 1])
                n_records += nr
            if trunc >= 0:
                damage.append(Damage("truncated", base + int(trunc), n - int(trunc), last_stamp,
                                     record_index=n_records))
            if progress is not None:
                progress(min(size, base + used), size)
            if final:
                break
            rest = n - used
            buf[:rest] = buf[used:n]
            base += used
            carry = rest
    if n_records == 0:
        raise TlogError(f"{path}: not a MAVLink telemetry log (.tlog): no valid record in {size} bytes")
    out = TlogData(path=path, size_bytes=size, records=n_records, damage=damage, unknown_ids=unknown,
                   first_stamp_us=first_stamp)
    for mid, c in counts.items():
        cls = mavlink.mavlink_map.get(mid)
        out.counts[cls.msgname if cls is not None else f"UNKNOWN_{mid}"] = c
    for mid, plist in parts.items():
        cls = mavlink.mavlink_map[mid]
        name = cls.msgname
        cat = [np.concatenate([p[k] for p in plist]) for k in range(5)]
        plist.clear()
        out.messages[name] = MessageArrays(name, mid, *cat)
    _set_clock(out)
    for name, m in out.messages.items():
        own = OWN_TIME.get(name)
        if own is not None and own[0] in m.data.dtype.names:
            m.t_s = m.data[own[0]].astype(np.float64) * own[1]
        else:
            m.t_s = out.flight_time(m.index, m.stamp_us)
    for d in damage:
        if d.stamp_us is not None:
            d.t_s = float(out.flight_time(np.array([max(d.record_index - 1, 0)]), np.array([d.stamp_us]))[0])
    return out


def _set_clock(out: TlogData) -> None:
    """The flight clock: (record index, flight time) of every record of the clocked types,
    monotone (running maximum), preferring the flight stack's FCS debug records."""
    pref = ["DEBUG_FLOAT_ARRAY", "ATTITUDE", "LOCAL_POSITION_NED", "ATTITUDE_TARGET", "SERVO_OUTPUT_RAW",
            "HIL_SENSOR", "HIL_ACTUATOR_CONTROLS", "ATTITUDE_QUATERNION", "HIL_STATE_QUATERNION"]
    for name in pref:
        m = out.messages.get(name)
        if m is None or not len(m):
            continue
        fld, scale = _CLOCKED[name]
        t = m.data[fld].astype(np.float64) * scale
        order = np.argsort(m.index, kind="stable")
        out._clock_index = m.index[order]
        out._clock_t = np.maximum.accumulate(t[order])
        out._clock_stamp = m.stamp_us[order]
        d = np.diff(out._clock_stamp)
        out.clock_by_stamp = bool(d.size and np.all(d > 0))
        out.clock_source = f"{name}.{fld}" + (" (by log stamp)" if out.clock_by_stamp else " (by record order)")
        return
    out.clock_source = "log stamps"
