"""A campaign's results: one row per run in a Parquet dataset under ``DIR/results/``.

Layout::

    DIR/results/part-<ms>-<hex>.parquet    rows, one file per batch, written aside and renamed
    DIR/results/pending-<hex>.jsonl        this session's rows not yet in a part: one JSON line
                                           each, appended as each result arrives

A row is appended to the session's journal the moment its result arrives, and a batch of rows
becomes a part file (written to ``.tmp`` and renamed: never a half file); the journal is then
started afresh. A campaign killed at any moment keeps every finished run: at the next start the
journals left behind become part files (:meth:`ResultStore.recover`). A run is never stored
twice: the writer skips a run id already stored, and reading keeps the first row of each id.

A part that cannot be read whole (truncated, damaged) is quarantined by the first reader: renamed
``part-....parquet.damaged`` (out of the dataset, kept for inspection) with a warning naming it
on stderr; its runs are then not stored, so the next session flies them again, and ``sitl
campaign report`` reports the rest (:meth:`ResultStore.quarantine`).

One client writes a folder at a time: :class:`FolderLock` (``DIR/campaign.lock``).

Each part's schema metadata holds the campaign (``sitl.campaign``: its name, file, validated
settings and size), so that ``sitl campaign report`` needs only the stored results.

Columns: ``run_id``, ``index`` (position in the campaign's plan), ``label`` (the controller
label), ``scenario``, ``controller_type``, ``mode``, ``status`` (``ok``, ``crashed``,
``error``), ``error`` (the message), ``wall_s`` (the run on its worker), ``worker``,
``config_json`` (the resolved configuration, ``sitl.campaign.factors``), ``factor.<name>`` for
every factor, ``sliding_held``, and every ``metrics.json`` key flattened (:func:`flatten`):
``rms_error_post_fault_deg.phi``, ``sliding_lost_s.p``, ``rotor_saturated_s.r1``, ...
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import sys
import signal
import threading
import time
import uuid
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["ResultStore", "ResultWriter", "FolderLock", "FolderInUse", "flatten", "CHANNEL_KEYS", "METADATA_KEY", "column_max"]

METADATA_KEY = b"sitl.campaign"
CHANNEL_KEYS = ("p", "q", "r", "T")
_PART_GLOB, _JOURNAL_GLOB = "part-*.parquet", "pending-*.jsonl"


def flatten(d: dict, prefix: str = "") -> dict:
    """A nested metrics dict as flat columns: ``a.b`` for mappings, ``a.p .. a.T`` for the
    4-channel lists (``a.r1 .. a.r4`` for ``rotor_*`` lists), ``a.0 ..`` for other lists;
    ``None`` stays one null column."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        elif isinstance(v, (list, tuple)):
            names = ([f"r{i + 1}" for i in range(len(v))] if str(k).startswith("rotor_")
                     else CHANNEL_KEYS if len(v) == 4 else [str(i) for i in range(len(v))])
            for n, x in zip(names, v):
                out[f"{key}.{n}"] = x
        else:
            out[key] = v
    return out


def column_max(row: dict, name: str):
    """``row[name]`` where it has a value, else the largest non-null value of the columns
    ``name.*`` (a metric that is a dict in metrics.json, flattened; its null form, ``name``
    alone, is a column too once any run had it null); None if none."""
    if row.get(name) is not None:
        return row[name]
    vals = [v for k, v in row.items() if k.startswith(name + ".") and isinstance(v, (int, float))
            and not isinstance(v, bool) and v == v]
    return max(vals) if vals else None


def _table(rows: list, meta: dict) -> pa.Table:
    cols = {}
    for r in rows:                          # every key of every row, in first-seen order
        for k in r:
            cols.setdefault(k, None)
    t = pa.Table.from_pylist([{k: r.get(k) for k in cols} for r in rows])
    return t.replace_schema_metadata({METADATA_KEY: json.dumps(meta).encode()})


class ResultStore:
    """The results of one campaign folder ``DIR`` (module docstring)."""

    def __init__(self, out_dir: str | Path):
        self.out = Path(out_dir)
        self.dir = self.out / "results"
        self.quarantined: list = []          # the damaged parts this store moved aside
        self._checked = False

    def parts(self) -> list:
        """The readable part files (the damaged ones quarantined first, see :meth:`quarantine`)."""
        if not self._checked:
            self.quarantine()
        return sorted(self.dir.glob(_PART_GLOB)) if self.dir.is_dir() else []

    def quarantine(self) -> list:
        """Read every part whole; rename each that fails (truncated, damaged, not Parquet) to
        ``NAME.damaged``, with a warning naming it on stderr. Returns the new paths."""
        self._checked = True
        moved = []
        for p in sorted(self.dir.glob(_PART_GLOB)) if self.dir.is_dir() else []:
            try:
                pq.read_table(p)
            except (OSError, ValueError, pa.ArrowException) as exc:
                dest = p.with_name(p.name + ".damaged")
                os.replace(p, dest)
                why = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
                print(f"sitl: warning: {p}: damaged ({why}); moved aside to {dest.name}; "
                      f"its runs are not stored and will be flown again", file=sys.stderr, flush=True)
                moved.append(dest)
        self.quarantined += moved
        return moved

    def journals(self) -> list:
        return sorted(self.dir.glob(_JOURNAL_GLOB)) if self.dir.is_dir() else []

    def run_ids(self) -> set:
        """The ids of every stored run (parts and journals)."""
        ids = set()
        for p in self.parts():
            ids.update(pq.read_table(p, columns=["run_id"]).column("run_id").to_pylist())
        for j in self.journals():
            ids.update(r["run_id"] for r in _journal_rows(j))
        return ids

    def rows_of(self, ids) -> list:
        """The stored rows (with their configuration) of the run ids ``ids``, once each."""
        ids = set(ids)
        rows = []
        for p in self.parts():
            rows += pq.read_table(p, filters=[("run_id", "in", sorted(ids))]).to_pylist() if ids else []
        for j in self.journals():
            rows += [r for r in _journal_rows(j) if r["run_id"] in ids]
        seen, out = set(), []
        for r in rows:
            if r["run_id"] not in seen:
                seen.add(r["run_id"])
                out.append(r)
        return out

    def write_part(self, rows: list, meta: dict) -> Path | None:
        """Write ``rows`` as a new part file (aside, then renamed); None for no rows."""
        if not rows:
            return None
        self.dir.mkdir(parents=True, exist_ok=True)
        name = f"part-{int(time.time() * 1000):013d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.dir / f".{name}.tmp"
        pq.write_table(_table(rows, meta), tmp, compression="zstd")
        os.replace(tmp, self.dir / name)
        return self.dir / name

    def recover(self, meta: dict) -> int:
        """Turn the journals a killed campaign left into part files (runs already stored
        skipped) and remove unfinished ``.tmp`` files; returns the rows recovered."""
        if not self.dir.is_dir():
            return 0
        for tmp in self.dir.glob(".part-*.tmp"):
            tmp.unlink(missing_ok=True)
        journals = self.journals()
        if not journals:
            return 0
        stored = set()
        for p in self.parts():
            stored.update(pq.read_table(p, columns=["run_id"]).column("run_id").to_pylist())
        rows = []
        for j in journals:
            for r in _journal_rows(j):
                if r["run_id"] not in stored:
                    stored.add(r["run_id"])
                    rows.append(r)
        self.write_part(rows, meta)
        for j in journals:
            j.unlink(missing_ok=True)
        return len(rows)

    def read(self, with_config: bool = True) -> tuple:
        """``(rows, meta)``: every stored run once (the first row of each id, parts in the order
        written, then journals), and the campaign metadata of the newest part (None without);
        ``with_config=False`` leaves out the largest column, ``config_json``."""
        tables, meta = [], None
        for p in self.parts():
            f = pq.ParquetFile(p)
            md = f.schema_arrow.metadata or {}
            if METADATA_KEY in md:
                meta = json.loads(md[METADATA_KEY])
            cols = [c for c in f.schema_arrow.names if with_config or c != "config_json"]
            tables.append(f.read(columns=cols))
        rows = pa.concat_tables(tables, promote_options="permissive").to_pylist() if tables else []
        for j in self.journals():
            rows += [r if with_config else {k: v for k, v in r.items() if k != "config_json"}
                     for r in _journal_rows(j)]
        seen, out = set(), []
        for r in rows:
            if r["run_id"] not in seen:
                seen.add(r["run_id"])
                out.append(r)
        return out, meta

    def writer(self, meta: dict, flush_rows: int = 64) -> "ResultWriter":
        return ResultWriter(self, meta, flush_rows)


@contextlib.contextmanager
def _signals_held():
    """SIGINT and SIGTERM held back (delivered on leaving) in the main thread."""
    held = {signal.SIGINT, signal.SIGTERM}
    main = threading.current_thread() is threading.main_thread() and hasattr(signal, "pthread_sigmask")
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held) if main else None
    try:
        yield
    finally:
        if main:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _journal_rows(path: Path) -> list:
    """The complete JSON lines of a journal (a line cut by a kill is left out)."""
    rows = []
    try:
        with open(path, "rb") as f:
            for line in f:
                if not line.endswith(b"\n"):
                    break
                try:
                    rows.append(json.loads(line))
                except ValueError:
                    break
    except FileNotFoundError:
        pass
    return rows


class ResultWriter:
    """Stores a session's rows as they arrive: journal line at once, part file per
    ``flush_rows`` rows and at :meth:`close`."""

    def __init__(self, store: ResultStore, meta: dict, flush_rows: int):
        self.store, self.meta, self.flush_rows = store, meta, max(1, int(flush_rows))
        self.stored = store.run_ids()
        self.buffer = []
        self.written = 0
        self._journal = None

    def _open_journal(self):
        self.store.dir.mkdir(parents=True, exist_ok=True)
        self._journal_path = self.store.dir / f"pending-{uuid.uuid4().hex[:12]}.jsonl"
        self._journal = os.open(self._journal_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)

    def add(self, row: dict) -> bool:
        """Store ``row`` unless its run is stored already; returns whether it was stored."""
        if row["run_id"] in self.stored:
            return False
        if self._journal is None:
            self._open_journal()
        os.write(self._journal, (json.dumps(row) + "\n").encode())     # one write: a whole line
        self.stored.add(row["run_id"])
        self.buffer.append(row)
        self.written += 1
        if len(self.buffer) >= self.flush_rows:
            self.flush()
        return True

    def flush(self) -> None:
        """Write the buffered rows as a part file, then start a fresh journal (Ctrl-C and SIGTERM
        held meanwhile, so that an interrupted campaign never writes a batch twice)."""
        if not self.buffer:
            return
        with _signals_held():
            rows, self.buffer = self.buffer, []
            self.store.write_part(rows, self.meta)
            os.close(self._journal)
            self._journal_path.unlink(missing_ok=True)     # a kill just before this: recover() dedupes
            self._journal = None

    def close(self) -> None:
        self.flush()


class FolderInUse(ValueError):
    """Another campaign client holds the folder (the message says who: host, pid, since)."""


class FolderLock:
    """One writer per campaign folder: ``DIR/campaign.lock``, an exclusive ``flock`` held for the
    session, the file holding the owner (``host pid started_unix_s``).

    The operating system releases the lock when its process ends, however it ends (SIGKILL, a
    crash): a lock file left by a dead client is stale and the next client takes it over (the
    lock is free; it rewrites the owner). A second live client is refused with
    :class:`FolderInUse` naming the owner. (``flock`` is per host: two hosts writing one folder
    on a network file system are not excluded, the host in the file says who wrote it.)
    """

    NAME = "campaign.lock"

    def __init__(self, out_dir: str | Path):
        self.path = Path(out_dir) / self.NAME
        self._fd = -1

    def acquire(self) -> "FolderLock":
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 200, 0).decode(errors="replace").split()
            os.close(fd)
            who = (f"host {owner[0]}, pid {owner[1]}, since "
                   f"{time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(float(owner[2])))}"
                   if len(owner) >= 3 else "owner unknown")
            raise FolderInUse(f"{self.path.parent}: in use by another campaign client ({who}); "
                              f"wait for it to end or give another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{socket.gethostname()} {os.getpid()} {time.time():.0f}\n".encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd >= 0:
            os.ftruncate(self._fd, 0)          # no owner: a reader sees the folder free
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = -1

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
