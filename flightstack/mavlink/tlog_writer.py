"""The tlog writer both processes log with, off the control path (format and reader:
``flightstack.mavlink.tlog``)."""
from __future__ import annotations

import os
import struct
import threading

__all__ = ["TlogWriter", "WRITE_INTERVAL_S", "MAX_BACKLOG_BYTES"]

_STAMP = struct.Struct(">Q")

WRITE_INTERVAL_S = 0.05
"""How often the writer thread of a :class:`TlogWriter` hands what the loop logged to the disk, s."""

MAX_BACKLOG_BYTES = 64 << 20
"""Records waiting for a disk slower than the loop beyond this many bytes: logging off."""


class TlogWriter:
    """Append-only ``.tlog`` writer, off the control path.

    The loop's records of a tick are joined into one block at :meth:`flush` and queued (a list
    append: no system call, no lock); a writer thread hands the queued blocks to the disk every
    :data:`WRITE_INTERVAL_S` with one ``os.write`` (to a file opened without user-space
    buffering), and :meth:`close` writes the rest. The file therefore only ever grows by whole
    ticks of records, in the order logged: a lockstep flight gives the same bytes as a writer
    in the loop would.

    A disk that fails (full, an I/O error) or falls behind by more than
    :data:`MAX_BACKLOG_BYTES` turns logging off, once: the file is cut back to the last whole
    block written (so it stays a sequence of whole records, readable by ``fsa`` and
    mavlogdump), ``error`` says why (the loop that owns the writer says so, once), and
    everything logged afterwards is dropped (``dropped_records``). The
    flight goes on: nothing here raises into the loop. A SIGKILL of the process loses at most the
    records of the last :data:`WRITE_INTERVAL_S`.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o644)
        self.records = 0
        self.dropped_records = 0
        self.error = ""                      # why logging is off ("" while it is on)
        self._pending = []
        self._queue: list = []               # blocks for the writer thread (list.append/pop are atomic)
        self._bytes_queued = self._bytes_taken = 0   # totals, each counted by one thread only
        self._written = 0                    # bytes of whole blocks on disk
        self._closing = threading.Event()
        self._write_lock = threading.Lock()
        self._thread = threading.Thread(target=self._write_loop, name=f"tlog {os.path.basename(self.path)}",
                                        daemon=True)
        self._thread.start()

    def write(self, stamp_us: int, packet: bytes) -> None:
        """One record: ``stamp_us`` (int, microseconds since the Unix epoch) and a raw packet;
        queued for the disk at the next :meth:`flush`."""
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

    def discard_from(self, mark: int) -> None:
        """Forget the records written since ``mark`` (:meth:`mark`, before the next flush)."""
        self.records -= (len(self._pending) - mark) // 2
        del self._pending[mark:]

    def flush(self) -> None:
        """Queue the pending records for the writer thread, as one block."""
        if not self._pending:
            return
        if self.error:
            self.dropped_records += len(self._pending) // 2
            self._pending.clear()
            return
        data = b"".join(self._pending)
        self._pending.clear()
        self._bytes_queued += len(data)
        self._queue.append(data)
        backlog = self._bytes_queued - self._bytes_taken
        if backlog > MAX_BACKLOG_BYTES:
            self._fail(f"the disk is {backlog >> 20} MB behind the flight")

    def sync(self) -> None:
        """Flush and write everything queued now, from the calling thread (a reader in the same
        process, a test, reads the file next)."""
        self.flush()
        self._write_queued()

    def _write_loop(self) -> None:
        while not self._closing.wait(WRITE_INTERVAL_S):
            self._write_queued()

    def _write_queued(self) -> None:
        """Write the queued blocks (the writer thread, :meth:`sync`, :meth:`close`; one at a time)."""
        with self._write_lock:
            self._write_blocks()

    def _write_blocks(self) -> None:
        if not self._queue:
            return
        n = len(self._queue)
        blocks = self._queue[:n]
        del self._queue[:n]
        data = b"".join(blocks)
        self._bytes_taken += len(data)
        if self.error:
            return
        view = memoryview(data)
        try:
            while view:
                view = view[os.write(self._fd, view):]
            self._written += len(data)
        except OSError as exc:
            try:
                os.ftruncate(self._fd, self._written)   # back to the last whole record
            except OSError:
                pass
            self._fail(f"{exc.strerror or exc}")

    def _fail(self, why: str) -> None:
        if self.error:
            return
        self.error = f"{self.path}: {why}: logging off"
        self._queue.clear()

    def close(self) -> None:
        """Write what is queued and close the file (logging off: what it wrote stays)."""
        if self._fd >= 0:
            self.flush()
            self._closing.set()
            if self._thread.is_alive() and self._thread is not threading.current_thread():
                self._thread.join()
            self._write_queued()
            os.close(self._fd)
            self._fd = -1
