"""MAVLink over UDP: the one network edge both processes use.

- :class:`MavUdp` is one endpoint: pymavlink's message classes and definitions for every message,
  packed and decoded by :mod:`flightstack.mavlink.codec` (byte-identical to pymavlink, faster, with
  MAVLink 2 signing), several packets per datagram, a fresh parse state per datagram, and
  counters for whatever is refused: garbage bytes, bad CRCs, unknown message ids, truncated
  packets, messages from an unexpected system id and, with signing, unsigned, wrongly signed and
  replayed packets. Refused input never raises. Each datagram is first cut and CRC-checked by
  the compiled scan of :mod:`flightstack.mavlink.wire`, which also unpacks the endpoint's
  ``hot_types`` (returned as :class:`~flightstack.mavlink.codec.Fields`); a lockstep loop takes its
  usual datagram through :meth:`MavUdp.receive_single`, straight into a value array.

Why this file is long: it is one endpoint's whole receive path (the compiled scan, the fast
lane, the general parse with every refusal counted) and its logging, which share state and read
best in one class.
"""
from __future__ import annotations

import select
import socket
import time
from dataclasses import dataclass, field

import numpy as np

from flightstack.mavlink import wire
from flightstack.mavlink.codec import Codec, CodecError, Fields, RawPacket
from flightstack.mavlink.protocol import CRC_EXTRA, N_MSG_IDS, layout, mavlink
from flightstack.mavlink.signing import Signing
from flightstack.mavlink.tlog import TlogWriter

__all__ = ["mavlink", "LinkStats", "MavUdp"]

_NAMES = {mid: cls.msgname for mid, cls in mavlink.mavlink_map.items()}


@dataclass
class LinkStats:
    """What an endpoint received and refused."""

    datagrams: int = 0
    packets: int = 0
    bad_crc: int = 0
    garbage: int = 0            # BAD_DATA other than CRC (bad prefix, junk bytes)
    truncated: int = 0          # a packet cut short at the end of a datagram
    unknown_id: int = 0
    wrong_system: int = 0       # from a system id other than the expected one
    unsigned: int = 0           # signing on: a packet without a signature (or MAVLink 1)
    bad_signature: int = 0      # signing on: a signature that does not match the key
    replay: int = 0             # signing on: a timestamp not newer than the stream's last
    sent: int = 0
    resent: int = 0
    by_type: dict = field(default_factory=dict)
    #: accepted packets per message id counted by the compiled scan (plain datagrams)
    by_id: np.ndarray = field(default_factory=lambda: np.zeros(N_MSG_IDS, dtype=np.int64))

    def refused(self) -> int:
        return (self.bad_crc + self.garbage + self.truncated + self.unknown_id + self.wrong_system
                + self.unsigned + self.bad_signature + self.replay)

    def as_dict(self) -> dict:
        d = dict(vars(self))
        by_type = dict(self.by_type)
        for mid in np.flatnonzero(self.by_id).tolist():
            by_type[_NAMES[mid]] = by_type.get(_NAMES[mid], 0) + int(self.by_id[mid])
        d["by_type"] = by_type
        del d["by_id"]
        d["refused"] = self.refused()
        return d


def _reset_parser(mav) -> None:
    """Forget any partial packet: UDP datagrams are independent."""
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = mavlink.HEADER_LEN_V1 + 2


class MavUdp:
    """A MAVLink 2 endpoint on a UDP socket.

    Parameters
    ----------
    bind : (host, port) to bind, or None for an ephemeral port
    peer : (host, port) to send to; None: answer the sender of the first accepted packet
    system_id, component_id : int, this endpoint's ids
    accept_system : int or None, only messages from this system id are accepted
    tlog : TlogWriter or None; every accepted received packet and every sent packet is logged
    clock_us : callable returning the log stamp (int microseconds since the epoch)
    signing : Signing or None; with it every packet sent is signed and every packet
        received must be signed with the same key and new (see :mod:`flightstack.mavlink.signing`)
    log_only_types : message names this endpoint receives only to log them: checked, counted and
        logged, not unpacked, not returned by :meth:`receive`
    hot_types : message names this endpoint receives every tick: unpacked by the compiled hot
        lane and returned as :class:`~flightstack.mavlink.codec.Fields` (float64 values in wire order)
    """

    def __init__(self, bind, peer, system_id: int, component_id: int, accept_system=None,
                 tlog: TlogWriter | None = None, clock_us=None, signing: Signing | None = None,
                 log_only_types=(), hot_types=()):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind(bind if bind is not None else ("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.peer = peer
        self.codec = Codec(system_id, component_id, signing)
        ids = {getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in log_only_types}
        self._log_only_ids = frozenset(ids)
        self._unlogged = []
        self._hot = {getattr(mavlink, f"MAVLINK_MSG_ID_{name}"): layout(mavlink.mavlink_map[
            getattr(mavlink, f"MAVLINK_MSG_ID_{name}")]) for name in hot_types}
        self._kinds, self._hot_tables = wire.hot_lane_tables(self._hot.values(), self._log_only_ids)
        self._records = np.zeros((self.MAX_PACKETS, len(wire.RECORD_FIELDS)), dtype=np.int64)
        self._values = np.zeros(self.MAX_PACKETS * 64)
        self._rx = bytearray(65536)                            # the receive buffer and its array view
        self._rx_u8 = np.frombuffer(self._rx, dtype=np.uint8)
        self._held = None                                      # (n, addr) of a datagram wait() read
        self._scan = wire.kernels()["scan"]
        self.log_codec = Codec(system_id, component_id)        # log-only packets: own sequence, unsigned
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True                         # MAVLink 1 and damaged datagram tails
        self.accept_system = accept_system
        self.tlog = tlog
        self.clock_us = clock_us or (lambda: 0)
        self.stats = LinkStats()
        self._log_now = True
        self.last_datagram = b""

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def send(self, *msgs, log: bool = True) -> None:
        """Pack ``msgs`` (pymavlink message objects) into one datagram and send it to the peer."""
        if self.peer is not None:
            encode = self.codec.encode
            self.send_packets([encode(m) for m in msgs], log)

    def send_packets(self, bufs: list, log: bool = True) -> bool:
        """Send packets already encoded with :attr:`codec` (``codec.encode_values``, the hot
        path) as one datagram; False if it could not be sent (no peer yet, or the peer gone)."""
        if self.peer is None:
            return False
        self.last_datagram = b"".join(bufs)
        try:
            self.sock.sendto(self.last_datagram, self.peer)
        except OSError:
            return False            # peer gone (ICMP unreachable): the caller's timeout decides
        self.stats.sent += len(bufs)
        if self.tlog is not None and log:
            stamp = self.clock_us()
            for b in bufs:
                self.tlog.write(stamp, b)
        return True

    def resend(self, datagram: bytes | None = None) -> None:
        """Send ``datagram`` (default: the last one) again, unchanged and unlogged: a lockstep
        retry after a datagram was lost."""
        datagram = datagram or self.last_datagram
        if self.peer is not None and datagram:
            try:
                self.sock.sendto(datagram, self.peer)
                self.stats.resent += 1
            except OSError:
                pass

    def log_only(self, msg) -> None:
        """Write ``msg`` to the tlog without sending it (stack internals for the analysis)."""
        if self.tlog is not None:
            self.tlog.write(self.clock_us(), self.log_codec.encode(msg))

    def log_packet(self, pkt: bytes) -> None:
        """Write a packet to the tlog now: one encoded with :attr:`log_codec` (logged, not sent),
        or one sent with ``send_packets(..., log=False)`` whose record the caller places."""
        if self.tlog is not None:
            self.tlog.write(self.clock_us(), pkt)

    def log_received(self, mark: int | None = None) -> None:
        """Write the packets received with ``log=False`` since the last call to the tlog, in the
        order they came: now, or at ``mark`` (:meth:`TlogWriter.mark`), before what was logged
        since."""
        if self.tlog is not None and self._unlogged:
            self.tlog.insert(self.tlog.mark() if mark is None else mark, self.clock_us(), self._unlogged)
        self._unlogged = []

    def discard_unlogged(self) -> None:
        """Forget the received packets :meth:`log_received` would have written."""
        self._unlogged = []

    def wait(self, timeout_s: float, spin_s: float = 0.0) -> bool:
        """True if a datagram is waiting (or arrives within ``timeout_s``).

        ``spin_s`` > 0 polls without sleeping for up to that long first: in lockstep the peer
        answers within a fraction of a millisecond, and a sleeping wake-up costs more than that.
        The poll is a non-blocking read (one system call per try, none more once the datagram is
        there): the datagram it gets is the first that :meth:`receive` returns.
        """
        if self.tlog is not None:
            self.tlog.flush()                 # this tick's records are on disk before we idle
        if self._held is not None:
            return True
        if spin_s > 0.0:
            end = time.perf_counter() + min(spin_s, timeout_s)
            recv, rx = self.sock.recvfrom_into, self._rx
            while time.perf_counter() < end:
                try:
                    self._held = recv(rx)
                    return True
                except (BlockingIOError, InterruptedError):
                    pass
                except OSError:               # an ICMP error of an earlier send: receive() reads on
                    return True
        r, _, _ = select.select([self.sock], [], [], max(timeout_s, 0.0))
        return bool(r)

    MAX_DATAGRAMS = 64
    MAX_PACKETS = 256              # per datagram; packets past it go to the robust parser

    def receive(self, log: bool = True, max_datagrams: int | None = None) -> list:
        """Accepted messages of the waiting datagrams, at most ``max_datagrams`` (default
        :attr:`MAX_DATAGRAMS`) per call so a flood cannot hold the loop (never raises on bad
        input). A lockstep loop that waits for one answer reads one datagram at a time. With
        ``log=False`` the caller logs them with :meth:`log_received` (after setting its clock)."""
        out = []
        self._log_now = log
        for _ in range(max_datagrams or self.MAX_DATAGRAMS):
            got = self._read()
            if got is None:
                return out
            self.stats.datagrams += 1
            out.extend(self._parse(*got))
        return out

    def _read(self):
        """The next datagram as (its length in the receive buffer, its sender), or None if none
        is waiting: the one :meth:`wait` read, else a non-blocking read."""
        if self._held is not None:
            held, self._held = self._held, None
            return held
        while True:
            try:
                return self.sock.recvfrom_into(self._rx)
            except ConnectionError:   # ICMP error of an earlier send, reported once: read on
                continue
            except OSError:           # nothing waiting (or interrupted, or closed)
                return None

    def receive_single(self, lay, values, log: bool = True):
        """The lockstep fast lane: read one datagram; if it is plain (see
        :func:`flightstack.mavlink.wire.scan`) with one hot-lane packet, of ``lay``'s message (and
        any log-only ones), unpack that packet into ``values`` ((lay.n_values,) float64), count
        and log (or, ``log=False``, keep for :meth:`log_received`) the datagram and return None;
        otherwise return its accepted messages as :meth:`receive` does (``[]``: nothing was
        waiting)."""
        self._log_now = log
        got = self._read()
        if got is None:
            return []
        n, addr = got
        st = self.stats
        st.datagrams += 1
        k, end, used, plain, _ = self._scan(self._rx_u8, 0, n, CRC_EXTRA, self._kinds, self._hot_tables,
                                            -1 if self.accept_system is None else self.accept_system,
                                            self.codec.signing is None, self._records, values, st.by_id)
        if plain:
            rows = self._records[:k].tolist()
            if [r[2] for r in rows if r[3] == wire.PACKET_HOT] == [lay.msg_id]:
                self._accept_plain(n, rows, addr)
                return None
            for r in rows:                 # plain, but not the one expected: counted the usual way
                st.by_id[r[2]] -= 1
        return self._parse(n, addr)

    def _log(self, pkts: list) -> None:
        """Received packets to the tlog: now (``receive(log=True)``) or for :meth:`log_received`."""
        if self._log_now:
            self.tlog.insert(self.tlog.mark(), self.clock_us(), pkts)
        else:
            self._unlogged.extend(pkts)

    def _parse(self, n: int, addr) -> list:
        """The accepted messages of the datagram of ``n`` bytes in the receive buffer, in order.

        Its whole MAVLink 2 packets are cut and CRC-checked by the compiled
        :func:`flightstack.mavlink.wire.scan`; hot-lane messages come back as
        :class:`~flightstack.mavlink.codec.Fields`, log-only ones are only logged, the others are
        pymavlink objects. An unscanned tail (garbage, MAVLink 1, a truncated packet) goes to
        pymavlink's robust byte-wise parser.
        """
        st, codec, buf = self.stats, self.codec, self._rx_u8
        signing = codec.signing is not None
        accept = -1 if self.accept_system is None else self.accept_system
        k, end, used, plain, full = self._scan(buf, 0, n, CRC_EXTRA, self._kinds, self._hot_tables, accept,
                                               not signing, self._records, self._values, st.by_id)
        if plain:             # hot and log-only packets only, all checked and counted by the scan
            return self._accept_plain(n, self._records[:k].tolist(), addr, self._values[:used].copy())
        data = bytes(self._rx[:n])
        checked = []                      # (message, its system id), in datagram order
        log_only = self._log_only_ids
        while True:
            values = self._values[:used].copy()
            for start, length, mid, status, system, _, at in self._records[:k].tolist():
                if status == wire.PACKET_BAD_CRC:
                    st.bad_crc += 1
                    continue
                if status == wire.PACKET_UNKNOWN_ID:
                    st.unknown_id += 1
                    continue
                pkt = data[start:start + length]
                if status == wire.PACKET_HOT or mid in log_only:
                    if signing:
                        why = codec.signature_refusal(pkt)
                        if why:
                            setattr(st, why, getattr(st, why) + 1)
                            continue
                    if status == wire.PACKET_HOT:
                        lay = self._hot[mid]
                        checked.append((Fields(lay, values[at:at + lay.n_values], pkt), system))
                    else:
                        checked.append((RawPacket(_NAMES[mid], pkt), system))
                    continue
                try:
                    checked.append((codec.decode(pkt), system))
                except CodecError as exc:
                    reason = "bad_crc" if exc.reason == "crc" else exc.reason
                    setattr(st, reason, getattr(st, reason) + 1)
            if not full:
                break
            k, end, used, plain, full = self._scan(buf, end, n, CRC_EXTRA, self._kinds, self._hot_tables, accept,
                                                   False, self._records, self._values, st.by_id)
        if end < n:
            try:
                tail = self.mav.parse_buffer(data[end:n]) or []
            except Exception:             # pymavlink raises on some malformed input despite robust mode
                tail = []
                st.garbage += 1
            if self.mav.buf_len() > 0:
                st.truncated += 1
            _reset_parser(self.mav)
            for m in tail:
                t = m.get_type()
                if t == "BAD_DATA":
                    if "CRC" in getattr(m, "reason", ""):
                        st.bad_crc += 1
                    else:
                        st.garbage += 1
                elif t.startswith("UNKNOWN"):
                    st.unknown_id += 1
                elif signing:                 # MAVLink 1 or after garbage: not verifiable
                    st.unsigned += 1
                else:
                    checked.append((self._light(m), m.get_srcSystem()))
        # accepted: from the expected system; counted, logged, returned (log-only: logged only)
        good, pkts = [], []
        accept, by_type = self.accept_system, st.by_type
        for m, system in checked:
            if accept is not None and system != accept:
                st.wrong_system += 1
                continue
            t = m.get_type()
            st.packets += 1
            by_type[t] = by_type.get(t, 0) + 1
            if self.peer is None:          # learn the peer once, from its first accepted packet
                self.peer = addr
            pkts.append(m._msgbuf if type(m) in (RawPacket, Fields) else bytes(m.get_msgbuf()))
            if type(m) is not RawPacket:
                good.append(m)
        if self.tlog is not None and pkts:
            self._log(pkts)
        return good

    def _light(self, m):
        """A pymavlink message of a hot-lane or log-only type (from the byte-wise parser) as the
        compiled lane gives it: Fields or RawPacket; any other message as it is."""
        mid = m.get_msgId()
        if mid in self._log_only_ids:
            return RawPacket(m.get_type(), bytes(m.get_msgbuf()))
        lay = self._hot.get(mid)
        if lay is None:
            return m
        payload = np.frombuffer(bytes(m.get_payload()), dtype=np.uint8)
        values = np.empty(lay.n_values)
        wire.kernels()["unpack_payload"](payload, 0, min(len(payload), lay.size), lay.table, values)
        return Fields(lay, values, bytes(m.get_msgbuf()))

    def _accept_plain(self, n: int, rows: list, addr, values=None) -> list:
        """A plain datagram of ``n`` bytes (see :func:`flightstack.mavlink.wire.scan`), its scan
        records ``rows``: every packet is accepted and counted already; counted as received and
        logged here. Returns its hot packets as Fields of ``values`` (the scan's), or none if
        ``values`` is None (the caller took them)."""
        self.stats.packets += len(rows)
        if self.peer is None:
            self.peer = addr
        if values is None and self.tlog is None:
            return []
        data = bytes(self._rx[:n])
        pkts = [data[r[0]:r[0] + r[1]] for r in rows]
        good = []
        if values is not None:
            hot = self._hot
            for pkt, (_, _, mid, status, _, _, at) in zip(pkts, rows):
                if status == wire.PACKET_HOT:
                    lay = hot[mid]
                    good.append(Fields(lay, values[at:at + lay.n_values], pkt))
        if self.tlog is not None:
            self._log(pkts)
        return good

    def close(self) -> None:
        self.sock.close()
