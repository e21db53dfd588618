"""MAVLink telemetry logs (``.tlog``): the writer both processes log with, and a fast, streaming,
damage-tolerant reader.

:class:`TlogWriter` (``flightstack.mavlink.tlog_writer``) writes the standard format: per packet an 8-byte big-endian
microseconds-since-epoch stamp and the raw MAVLink packet. The records of one tick are queued as
one block before the process waits for its next input (``MavUdp.wait``) and a writer thread
hands them to the disk (off the control path: a slow, full or failing disk turns logging off,
never the flight), so a log is complete up to the last packet and readable after Ctrl-C, SIGTERM
or a crash of the other process; SIGKILL of the writer loses at most the records of the last
:data:`WRITE_INTERVAL_S`.

The reader:

A tlog is a sequence of records: an 8-byte big-endian time stamp (microseconds since the Unix
epoch) followed by one raw MAVLink packet (v2: magic 0xFD, 10-byte header, payload, CRC,
optional 13-byte signature; v1: magic 0xFE, 6-byte header, payload, CRC). This reader

- reads the file in fixed-size chunks (bounded memory: a chunk plus the decoded arrays of the
  message types asked for), frames and checks every record in a compiled loop
  (:mod:`flightstack.mavlink.tlog_scan`): a record
  is accepted when its stamp lies in 2001-2100, its magic and header are well formed and its
  CRC-16/MCRF4XX (with the message's ``CRC_EXTRA`` from pymavlink's ardupilotmega dialect)
  matches; a record of a message id the dialect does not know is accepted when the next record
  is valid;
- on a record that fails, marks the start of a damaged region and resynchronises byte by byte
  on the next valid record, and reports each region (:class:`Damage`: byte offset, length, the
  flight time of the last good record before it); an incomplete last record is reported as a
  truncation;
- decodes the payloads of the requested message types with the numpy structured dtypes of
  their layouts (:class:`flightstack.mavlink.protocol.Layout`, from pymavlink's message
  definitions; MAVLink 2 trailing-zero truncation undone), one array per
  type, each with the record stamps, record indices, system and component ids; each chunk's
  records are appended in place to columnar arrays that grow geometrically (``ndarray.resize``:
  a large block is remapped, not copied) and are trimmed at the end, so the peak memory of a
  read is the decoded arrays themselves, not twice them (no list of chunks concatenated);
- keeps a message type whose decoded records pass ``spill_bytes`` (64 MB: a long log's per-tick
  types) in an unnamed temporary file instead of memory (:class:`SpilledRecords`, in the page
  cache, not in the process): its fields and column groups are read back in blocks when asked
  for, so the memory of reading a long log grows with what the analysis uses, not with the log.

``read_tlog`` raises :class:`TlogError` for a file that is missing, unreadable, empty or holds
no valid record at all (not a tlog).

Why this file is long: the writer, the reader and the reader's two stores of decoded records (in
memory, growing; on disk, :class:`SpilledRecords`) are one format's two ends, kept together.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flightstack.mavlink.protocol import CRC_EXTRA, layout, mavlink
from flightstack.mavlink.tlog_scan import MAX_RECORD_LEN, MIN_RECORD_LEN, gather_payloads, scan_records
from flightstack.mavlink.tlog_writer import MAX_BACKLOG_BYTES, WRITE_INTERVAL_S, TlogWriter



__all__ = ["TlogWriter", "WRITE_INTERVAL_S", "MAX_BACKLOG_BYTES", "TlogError", "Damage", "MessageArrays", "TlogData",
           "read_tlog", "CHUNK_BYTES", "OWN_TIME", "SpilledRecords", "SPILL_BYTES"]

CHUNK_BYTES = 8 << 20                        #: bytes read per pass
SPILL_BYTES = 64 << 20                       #: decoded records of one type beyond this go to a temporary file
_BLOCK_ROWS = 1 << 16                        #: rows read back from a spilled file at a time


class SpilledRecords:
    """Decoded records of one message type in an unnamed temporary file (the rows of a numpy
    structured ``dtype``, in file order): a read-only stand-in for the structured array.

    ``r["field"]`` reads that field of every record (one pass, block by block); ``r[a:b]``,
    ``r[int_array]``, ``r[bool_mask]`` read those rows as a structured array; ``r[k]`` one row;
    :meth:`columns` a column group of an array field as one C-ordered array. Nothing of the file
    is mapped into the process, so only what is read back takes memory."""

    def __init__(self, dtype, f, n: int):
        self.dtype, self._f, self._n = np.dtype(dtype), f, int(n)
        self.shape, self.ndim = (self._n,), 1
        self.nbytes_on_disk = self._n * self.dtype.itemsize

    def __len__(self) -> int:
        return self._n

    def _rows(self, a: int, b: int) -> np.ndarray:
        out = np.empty(max(b - a, 0), self.dtype)
        if out.size:
            self._f.seek(a * self.dtype.itemsize)
            self._f.readinto(memoryview(out.view(np.uint8)))
        return out

    def _blocks(self):
        for a in range(0, self._n, _BLOCK_ROWS):
            b = min(self._n, a + _BLOCK_ROWS)
            yield a, b, self._rows(a, b)

    def columns(self, field: str, cols: slice) -> np.ndarray:
        """``field[:, cols]`` of every record, (n, k) C-ordered (an array field's column group)."""
        sub = self.dtype[field]
        k = len(range(*cols.indices(sub.shape[0])))
        out = np.empty((self._n, k), sub.base)
        for a, b, rows in self._blocks():
            out[a:b] = rows[field][:, cols]
        return out

    def __getitem__(self, key):
        if isinstance(key, str):
            sub = self.dtype[key]
            out = np.empty((self._n,) + sub.shape, sub.base)
            for a, b, rows in self._blocks():
                out[a:b] = rows[key]
            return out
        if isinstance(key, slice):
            a, b, step = key.indices(self._n)
            rows = self._rows(a, b)
            return rows[::step] if step != 1 else rows
        if isinstance(key, (int, np.integer)):
            k = int(key) + (self._n if key < 0 else 0)
            return self._rows(k, k + 1)[0]
        key = np.asarray(key)
        idx = np.flatnonzero(key) if key.dtype == bool else key.astype(np.int64)
        out = np.empty(idx.size, self.dtype)
        if not idx.size:
            return out
        order = np.argsort(idx, kind="stable")
        srt = idx[order]
        for a in range(0, self._n, _BLOCK_ROWS):          # blocks that hold wanted rows only
            lo, hi = np.searchsorted(srt, [a, a + _BLOCK_ROWS])
            if hi > lo:
                rows = self._rows(a, min(self._n, a + _BLOCK_ROWS))
                out[order[lo:hi]] = rows[srt[lo:hi] - a]
        return out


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

    @property
    def spilled(self) -> bool:
        """The records are in a temporary file (:class:`SpilledRecords`), not in memory."""
        return isinstance(self.data, SpilledRecords)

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


def read_tlog(path: str | os.PathLike, types=None, progress=None, chunk_bytes: int = CHUNK_BYTES,
              spill_bytes: int | None = SPILL_BYTES) -> TlogData:
    """Read a tlog (see the module docstring).

    Parameters
    ----------
    path : the tlog file
    types : message type names to decode (e.g. ``{"ATTITUDE", "STATUSTEXT"}``), ``None`` for all;
        every type is counted either way
    progress : callable ``progress(bytes_done, bytes_total)`` called after each chunk, or None
    chunk_bytes : bytes per read
    spill_bytes : decoded records of one type beyond this many bytes are kept in a temporary file
        (:class:`SpilledRecords`); None: all in memory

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
    parts: dict[int, _Growing] = {}
    counts: dict[int, int] = {}
    damage: list[Damage] = []
    cap = (chunk_bytes + 2 * MAX_RECORD_LEN) // MIN_RECORD_LEN + 2
    rec_off = np.empty(cap, np.int64)
    rec_id = np.empty(cap, np.int32)
    rec_plen = np.empty(cap, np.int32)
    rec_hdr = np.empty(cap, np.int32)
    rec_stamp = np.empty(cap, np.int64)
    rec_sys = np.empty(cap, np.uint8)
    rec_comp = np.empty(cap, np.uint8)
    dmg = np.empty((cap, 3), np.int64)
    buf = np.empty(chunk_bytes + 2 * MAX_RECORD_LEN, np.uint8)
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
            nr, nd, used, still, cur_start, cur_nrec, unk, trunc = scan_records(
                buf, n, final, CRC_EXTRA, in_damage, rec_off, rec_id, rec_plen, rec_hdr, rec_stamp,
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
                    dt = layout(cls).dtype
                    rows = np.empty((sel.size, dt.itemsize), np.uint8)
                    gather_payloads(buf, rec_off[sel], rec_hdr[sel], rec_plen[sel], dt.itemsize, rows)
                    g = parts.get(mid)
                    if g is None:
                        g = parts[mid] = _Growing(dt, spill_bytes)
                    g.append(rows.view(dt).ravel(), rec_stamp[sel], sel.astype(np.int64) + n_records, rec_sys[sel],
                             rec_comp[sel])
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
    for mid, g in parts.items():
        cls = mavlink.mavlink_map[mid]
        name = cls.msgname
        out.messages[name] = MessageArrays(name, mid, *g.finish())
    for name, m in out.messages.items():          # own clocks first: the flight clock is one of them
        own = OWN_TIME.get(name)
        if own is not None and own[0] in m.data.dtype.names:
            m.t_s = m.data[own[0]].astype(np.float64) * own[1]
    _set_clock(out)
    for name, m in out.messages.items():
        if m.t_s is None:
            m.t_s = out.flight_time(m.index, m.stamp_us)
    for d in damage:
        if d.stamp_us is not None:
            d.t_s = float(out.flight_time(np.array([max(d.record_index - 1, 0)]), np.array([d.stamp_us]))[0])
    return out


class _Growing:
    """The columns of one message type's records (payload, stamp, index, sysid, compid), appended
    a chunk at a time into arrays that double when full (``ndarray.resize``: realloc, which
    remaps a large block instead of copying it) and are trimmed to their length at the end."""

    def __init__(self, dtype, spill_bytes=None):
        self.n = 0
        self.dtype, self.spill_bytes, self.file = np.dtype(dtype), spill_bytes, None
        self.cols = [np.empty(0, dtype), np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0, np.uint8),
                     np.empty(0, np.uint8)]

    def append(self, *parts) -> None:
        k = len(parts[0])
        if self.file is None and self.spill_bytes is not None and (self.n + k) * self.dtype.itemsize > self.spill_bytes:
            import tempfile
            self.file = tempfile.TemporaryFile(prefix="tlog-records-")     # unnamed: gone when closed
            self.file.write(memoryview(self.cols[0][:self.n].view(np.uint8)))
            self.cols[0] = np.empty(0, self.dtype)
        if self.file is not None:
            self.file.write(memoryview(np.ascontiguousarray(parts[0]).view(np.uint8)))
            parts = (np.empty(0, self.dtype),) + parts[1:]
        if self.n + k > len(self.cols[1]):
            cap = max(2 * len(self.cols[1]), self.n + k, 1024)
            for c in self.cols[0 if self.file is None else 1:]:
                c.resize((cap,), refcheck=False)
        for c, v in zip(self.cols[0 if self.file is None else 1:], parts[0 if self.file is None else 1:]):
            c[self.n:self.n + k] = v
        self.n += k

    def finish(self) -> list:
        for c in self.cols[0 if self.file is None else 1:]:
            c.resize((self.n,), refcheck=False)
        if self.file is not None:
            self.file.flush()
            self.cols[0] = SpilledRecords(self.dtype, self.file, self.n)
        return self.cols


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
        t = m.t_s if m.t_s is not None else m.data[fld].astype(np.float64) * scale       # (its own time, OWN_TIME)
        if np.all(m.index[1:] > m.index[:-1]):     # in file order (as read): the record arrays themselves, no copies
            out._clock_index, out._clock_stamp = m.index, m.stamp_us
        else:
            order = np.argsort(m.index, kind="stable")
            out._clock_index, out._clock_stamp, t = m.index[order], m.stamp_us[order], t[order]
        out._clock_t = t if np.all(t[1:] >= t[:-1]) else np.maximum.accumulate(t)      # monotone: t itself
        d = np.diff(out._clock_stamp)
        out.clock_by_stamp = bool(d.size and np.all(d > 0))
        out.clock_source = f"{name}.{fld}" + (" (by log stamp)" if out.clock_by_stamp else " (by record order)")
        return
    out.clock_source = "log stamps"
