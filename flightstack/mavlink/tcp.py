"""MAVLink 2 over TCP: the transport of PX4's simulator API (the simulator listens, the autopilot
connects; port 4560 + instance).

:class:`MavTcp` is one end of the stream with the subset of :class:`flightstack.mavlink.udp.MavUdp`'s
interface the two links use (``wait``, ``receive``, ``receive_single``, ``send``, ``send_packets``,
``resend``, the log calls, ``stats``, ``codec``, ``peer``, ``address``), so that a link class
written for the datagram endpoint runs on it unchanged:

- the stream is cut into packets here (magic, header length, CRC via
  :meth:`flightstack.mavlink.codec.Codec.decode`); bytes before a magic are counted as
  ``garbage``, a packet with a bad CRC as ``bad_crc`` and the parser resynchronises on the next
  magic byte; MAVLink 1 packets are refused (``garbage``: the API is MAVLink 2);
- the endpoint's ``hot_types`` come back as :class:`~flightstack.mavlink.codec.Fields` (values in
  wire order), everything else as pymavlink objects;
- a server (``listen``) accepts one client at a time; its :attr:`peer` is set by the client's
  first accepted packet (the autopilot speaks first with a HEARTBEAT). A client (``connect``)
  tries to connect at every :meth:`wait` until the server is there, as PX4 SITL does;
- TCP delivers or breaks: :meth:`resend` sends nothing; a closed or broken connection sets
  :attr:`closed` (and :attr:`close_reason`), and the owner decides what that means.
"""
from __future__ import annotations

import select
import socket
import time

import numpy as np

from flightstack.mavlink.codec import Codec, CodecError, Fields
from flightstack.mavlink.lanes import hot_layouts, message_ids
from flightstack.mavlink.protocol import HEADER_LEN, MAGIC_V1, MAGIC_V2
from flightstack.mavlink.udp import InputBudget, LinkStats

__all__ = ["MavTcp", "MAX_STREAM_BYTES"]

_CRC_LEN, _SIG_LEN, _SIGNED = 2, 13, 0x01
MAX_STREAM_BYTES = 1 << 16         # read per receive call at most (the rest waits in the socket)


class MavTcp:
    """A MAVLink 2 endpoint on a TCP stream.

    Why this class is large: it is :class:`flightstack.mavlink.udp.MavUdp`'s framing, logging and
    budget (the shared parts: ``lanes``, ``LinkStats``, ``InputBudget``) over a stream, plus the
    stream's own state: the listening or connecting socket, the retry time, the receive buffer and
    why the connection closed.

    Parameters
    ----------
    listen : (host, port) to listen on (the simulator's end), or None
    connect : (host, port) to connect to (the autopilot's end), or None; exactly one of the two
    system_id, component_id : this endpoint's ids
    accept_system : only packets of this system id are accepted (None: any but our own)
    tlog : TlogWriter or None: every accepted received and every sent packet is logged
    clock_us : callable, the log stamp (int microseconds since the epoch)
    log_only_types : message names only logged and counted, not returned
    hot_types : message names returned as ``Fields`` (float64 values in wire order)
    budget : InputBudget (packets per receive call; default no limit)
    """

    def __init__(self, listen=None, connect=None, system_id: int = 1, component_id: int = 1, accept_system=None,
                 tlog=None, clock_us=None, log_only_types=(), hot_types=(), budget: InputBudget | None = None):
        if (listen is None) == (connect is None):
            raise ValueError("MavTcp: give listen or connect")
        self.codec = Codec(system_id, component_id)
        self.log_codec = Codec(system_id, component_id)
        self.system_id, self.component_id = system_id, component_id
        self.accept_system = accept_system
        self.tlog = tlog
        self.clock_us = clock_us or (lambda: 0)
        self.budget = budget or InputBudget()
        self.stats = LinkStats()
        self._log_only = message_ids(log_only_types)
        self._hot = hot_layouts(hot_types)
        self._unpack = None                 # decode every id (the hot ones re-read as Fields)
        self._buf = bytearray()
        self._unlogged: list = []
        self.last_datagram = b""
        self.closed = False
        self.close_reason = ""
        self.peer = None
        self.sock = None
        self._server = None
        self._target = None
        self._next_try = 0.0
        if listen is not None:
            self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._server.bind(listen)
            self._server.listen(1)
            self._server.setblocking(False)
        else:
            self._target = (socket.gethostbyname(connect[0]), int(connect[1]))

    # ---------------------------------------------------------------- connection
    @property
    def address(self) -> tuple[str, int]:
        """(host, port): the listening socket's, or the server's a client connects to."""
        return self._server.getsockname() if self._server is not None else self._target

    @property
    def connected(self) -> bool:
        return self.sock is not None and not self.closed

    def _adopt(self, sock) -> None:
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)    # one tick's packets go at once
        self.sock = sock
        self._buf.clear()

    def _try_connect(self) -> None:
        """Client: one connection attempt (at most every 0.1 s) while not connected."""
        now = time.perf_counter()
        if self.sock is not None or self.closed or now < self._next_try:
            return
        self._next_try = now + 0.1
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.settimeout(0.1)
        try:
            s.connect(self._target)
        except OSError:
            s.close()
            return
        self._adopt(s)

    def connect_within(self, timeout_s: float) -> bool:
        """Client: try to connect until connected or ``timeout_s`` has passed; True if connected."""
        end = time.perf_counter() + timeout_s
        while not self.connected and not self.closed and time.perf_counter() < end:
            self._try_connect()
            if not self.connected:
                time.sleep(0.05)
        return self.connected

    def _try_accept(self) -> None:
        """Server: take a waiting client (one at a time)."""
        if self.sock is not None or self.closed:
            return
        try:
            s, _ = self._server.accept()
        except (BlockingIOError, InterruptedError):
            return
        self._adopt(s)

    def _broken(self, why: str) -> None:
        if not self.closed:
            self.closed = True
            self.close_reason = why

    # ---------------------------------------------------------------- out
    def send(self, *msgs, log: bool = True) -> None:
        """Messages in one write (logged unless ``log=False``)."""
        self.send_packets([self.codec.encode(m) for m in msgs], log=log)

    def send_packets(self, bufs: list, log: bool = True) -> bool:
        """Whole packets in one write; False (nothing sent) while not connected or after a break."""
        data = b"".join(bufs)
        self.last_datagram = data
        if not self.connected:
            return False
        try:
            self.sock.sendall(data)
        except BlockingIOError:             # the peer does not read: its buffers are full
            self.stats.send_errors += 1
            return False
        except OSError as exc:
            self.stats.send_errors += 1
            self._broken(f"send failed: {exc.strerror or exc}")
            return False
        self.stats.sent += 1
        if log and self.tlog is not None:
            stamp = self.clock_us()
            for p in bufs:
                self.tlog.write(stamp, p)
        return True

    def resend(self, datagram: bytes | None = None) -> None:
        """Nothing: a TCP stream delivers what was sent, or breaks."""

    # ---------------------------------------------------------------- log
    def log_only(self, msg) -> None:
        if self.tlog is not None:
            self.tlog.write(self.clock_us(), self.log_codec.encode(msg, sequence=False))

    def log_packet(self, pkt: bytes) -> None:
        if self.tlog is not None:
            self.tlog.write(self.clock_us(), pkt)

    def log_received(self, mark: int | None = None) -> None:
        """Write the received packets held back by ``receive(log=False)`` (at ``mark``, see
        ``TlogWriter.insert``, or at the end)."""
        if self.tlog is not None and self._unlogged:
            if mark is None:
                stamp = self.clock_us()
                for p in self._unlogged:
                    self.tlog.write(stamp, p)
            else:
                self.tlog.insert(mark, self.clock_us(), self._unlogged)
        self._unlogged = []

    def discard_unlogged(self) -> None:
        self._unlogged = []

    # ---------------------------------------------------------------- in
    def wait(self, timeout_s: float, spin_s: float = 0.0) -> bool:
        """True if input is waiting (a whole packet, bytes, or the peer's close) within
        ``timeout_s``; connects or accepts first. The tick's log records go to disk first."""
        if self.tlog is not None:
            self.tlog.flush()
        if self.closed:
            return False
        if self._server is not None:
            self._try_accept()
        else:
            self._try_connect()
        if self.sock is None:
            watch = [self._server] if self._server is not None else []
            if watch:
                r, _, _ = select.select(watch, [], [], max(timeout_s, 0.0))
                if r:
                    self._try_accept()
            else:
                time.sleep(min(max(timeout_s, 0.0), 0.1))
            return False
        if self._whole_packet_buffered():
            return True
        r, _, _ = select.select([self.sock], [], [], max(timeout_s, 0.0))
        return bool(r)

    def _whole_packet_buffered(self) -> bool:
        b = self._buf
        if len(b) < HEADER_LEN or b[0] != MAGIC_V2:
            return len(b) > 0 and b[0] != MAGIC_V2       # garbage to skip is input too
        n = HEADER_LEN + b[1] + _CRC_LEN + (_SIG_LEN if b[2] & _SIGNED else 0)
        return len(b) >= n

    def _read(self) -> None:
        """Bytes the socket holds, up to MAX_STREAM_BYTES, appended to the stream buffer."""
        if not self.connected:
            return
        got = 0
        while got < MAX_STREAM_BYTES:
            try:
                chunk = self.sock.recv(MAX_STREAM_BYTES - got)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                self._broken(f"connection lost: {exc.strerror or exc}")
                return
            if not chunk:
                self._broken("connection closed by the peer")
                return
            self.stats.datagrams += 1
            self._buf += chunk
            got += len(chunk)

    def receive_single(self, lay, values, log: bool = True):
        """As ``MavUdp.receive_single``, without the fast lane: always the list of messages."""
        return self.receive(log=log)

    def receive(self, log: bool = True, max_datagrams: int | None = None, metered: bool = True) -> list:
        """The accepted messages waiting (at most the budget's packets; the rest waits in the
        buffer), logged (or held for :meth:`log_received` with ``log=False``)."""
        t0 = time.perf_counter()
        self._read()
        out, kept = [], []
        b = self._buf
        i, n = 0, len(b)
        left = int(self.budget.max_packets)
        stats = self.stats
        while i < n and left > 0:
            if b[i] != MAGIC_V2:
                j = b.find(bytes([MAGIC_V2]), i + 1)
                j = n if j < 0 else j
                stats.garbage += 1                  # a run of bytes that is no MAVLink 2 packet
                if b[i] == MAGIC_V1:
                    stats.by_type["MAVLink 1 (refused)"] = stats.by_type.get("MAVLink 1 (refused)", 0) + 1
                i = j
                continue
            if n - i < HEADER_LEN:
                break
            end = i + HEADER_LEN + b[i + 1] + _CRC_LEN + (_SIG_LEN if b[i + 2] & _SIGNED else 0)
            if end > n:
                break
            pkt = bytes(b[i:end])
            left -= 1
            try:
                m = self.codec.decode(pkt)
            except CodecError as exc:
                setattr(stats, exc.reason if hasattr(stats, exc.reason) else "garbage",
                        getattr(stats, exc.reason if hasattr(stats, exc.reason) else "garbage") + 1)
                i += 1                              # resynchronise on the next magic byte
                continue
            i = end
            src, comp = pkt[5], pkt[6]
            if src == self.system_id and comp == self.component_id:
                stats.reflected += 1
                continue
            if self.accept_system is not None and src != self.accept_system:
                stats.wrong_system += 1
                continue
            stats.packets += 1
            name = m.get_type()
            stats.by_type[name] = stats.by_type.get(name, 0) + 1
            if self.peer is None:
                self.peer = self.sock.getpeername() if self.sock is not None else ("?", 0)
            kept.append(pkt)
            mid = pkt[7] | (pkt[8] << 8) | (pkt[9] << 16)
            if mid in self._log_only:
                continue
            lay = self._hot.get(mid)
            if lay is not None:
                m = Fields(lay, _values(lay, m), pkt)
            out.append(m)
        del b[:i]
        if kept:
            if log and self.tlog is not None:
                stamp = self.clock_us()
                for p in kept:
                    self.tlog.write(stamp, p)
            elif not log:
                self._unlogged.extend(kept)
        if metered:
            stats.input.add(time.perf_counter() - t0)
        return out

    def kernel_drops(self):
        """None: a stream drops nothing silently."""
        return None

    def close(self) -> None:
        for s in (self.sock, self._server):
            if s is not None:
                try:
                    s.close()
                except OSError:
                    pass
        self.sock = self._server = None
        self.closed = True


def _values(lay, m):
    """The float64 values of message ``m`` in wire order (``lay``'s), as the hot lane gives them."""
    vals = []
    for name in lay.index:
        v = getattr(m, name)
        if isinstance(v, (list, tuple)):
            vals.extend(float(x) for x in v)
        else:
            vals.append(float(v))
    return np.array(vals)
