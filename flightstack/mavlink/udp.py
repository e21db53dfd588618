"""MAVLink over UDP: the one network edge both processes use.

- :class:`MavUdp` is one endpoint: pymavlink's message classes and definitions for every message,
  packed and decoded by :mod:`flightstack.mavlink.codec` (byte-identical to pymavlink, faster, with
  MAVLink 2 signing), several packets per datagram, a fresh parse state per datagram, and
  counters for whatever is refused: garbage bytes, bad CRCs, unknown message ids, truncated
  packets, messages from an unexpected system id and, with signing, unsigned, wrongly signed and
  replayed packets, packets that carry this endpoint's own system and component id (a
  reflection), unknown incompatibility flags, datagrams from an address other than the peer.
  Refused input never raises. Each datagram is first cut and CRC-checked by the compiled scan of
  :mod:`flightstack.mavlink.wire`, which also unpacks the endpoint's ``hot_types`` (returned as
  :class:`~flightstack.mavlink.codec.Fields`); a lockstep loop takes its usual datagram through
  :meth:`MavUdp.receive_single`, straight into a value array. The scan's tables and arrays
  and the byte-wise MAVLink 1 parser of what it cannot cut are the endpoint's two parts
  (:mod:`flightstack.mavlink.lanes`).
- Input is bounded: a call reads at most :attr:`MavUdp.MAX_DATAGRAMS` datagrams and handles at
  most its :class:`InputBudget` (packets, and seconds of the calling loop: no datagram is
  started after them); the rest of a datagram beyond the packets, or after a refused packet or
  garbage, is dropped and counted, and datagrams not read wait in the socket for the next call
  (the kernel drops what overflows its buffer: :func:`kernel_drops`). :class:`InputMeter`
  measures the time every call takes.

Why this file is long: it is one endpoint's whole receive path (the compiled scan's calls, the
fast lane, the general parse with every refusal counted, the input budget and its meter) and its
logging, which share the socket, its receive buffer, the stats and the budget in the 512 Hz loop;
the parts with state of their own are in :mod:`flightstack.mavlink.lanes`.
"""
from __future__ import annotations

import math
import os
import select
import socket
import time
from dataclasses import dataclass, field

import numpy as np

from flightstack.mavlink import wire
from flightstack.mavlink.codec import Codec, CodecError, Fields, RawPacket
from flightstack.mavlink.lanes import HotLane, Mavlink1Lane
from flightstack.mavlink.protocol import CRC_EXTRA, N_MSG_IDS, mavlink
from flightstack.mavlink.signing import Signing
from flightstack.mavlink.tlog import TlogWriter

__all__ = ["InputBudget", "InputMeter", "LinkStats", "MavUdp", "kernel_drops"]

_NAMES = {mid: cls.msgname for mid, cls in mavlink.mavlink_map.items()}
_now, _cpu = time.perf_counter, time.thread_time
_INF = math.inf
#: a refused packet's status in the scan's records -> its counter
_SCAN_REFUSALS = {wire.PACKET_BAD_CRC: "bad_crc", wire.PACKET_UNKNOWN_ID: "unknown_id",
                  wire.PACKET_INCOMPAT: "incompat_flags"}


@dataclass
class InputBudget:
    """What one call of an endpoint's receive may handle: ``max_packets`` packets (accepted or
    refused, each one counts; the rest of a datagram beyond them is dropped) and ``max_s``
    seconds of the caller's loop (no datagram is started after them, and those not read wait for
    the next call). A call therefore takes at most ``max_s`` plus one datagram of at most
    ``max_packets`` packets. The default: no limit but :attr:`MavUdp.MAX_DATAGRAMS`. The owner
    of an endpoint may change both between calls (parameters set in flight).

    The call under way spends it: :class:`MavUdp` sets ``packets_left`` (packets it may still
    take) and ``deadline_s`` (``time.perf_counter`` s; infinite in lockstep) at its start, takes
    the packets it handles from ``packets_left`` and asks :meth:`spent` between datagrams and
    packets."""

    max_packets: int = 1 << 30
    max_s: float = math.inf
    packets_left: int = field(default=0, init=False, repr=False, compare=False)
    deadline_s: float = field(default=math.inf, init=False, repr=False, compare=False)

    def spent(self) -> bool:
        """The call's packets or its time are spent. Time is checked between datagrams and
        between the packets of the general path; a plain datagram (the plant's usual one) is
        taken whole, and :meth:`MavUdp.receive_single` (lockstep) never looks at the time: what
        it reads does not depend on how fast the machine is. Called only once a datagram is
        begun (after each datagram read, whatever it held: garbage, a truncated packet, a wrong
        address; and between the packets of one), so a datagram read is always begun and the
        time is looked at after every datagram (a datagram is read only while the budget lasts)."""
        return self.packets_left <= 0 or _now() >= self.deadline_s


class InputMeter:
    """The time an endpoint's receive calls take (s): calls, total, largest, and a histogram of
    10 us bins up to 20 ms for the percentiles. :class:`LinkStats` keeps two: ``input``, the wall
    time (``time.perf_counter``) of every call, and ``input_cpu``, the CPU time of this thread
    (``time.thread_time``) in the calls of :meth:`MavUdp.receive`: the work the budget bounds,
    without the time the process was not running (preempted by another on a shared core)."""

    BIN_S = 1e-5
    N_BINS = 2000

    __slots__ = ("calls", "total_s", "max_s", "hist")

    def __init__(self):
        self.calls, self.total_s, self.max_s = 0, 0.0, 0.0
        self.hist = [0] * (self.N_BINS + 1)

    def add(self, dt_s: float) -> None:
        self.calls += 1
        self.total_s += dt_s
        if dt_s > self.max_s:
            self.max_s = dt_s
        i = int(dt_s * 1e5)                      # 1 / BIN_S
        self.hist[i if i < self.N_BINS else self.N_BINS] += 1

    def percentile_us(self, q: float):
        """The upper edge of the bin holding the ``q``-th percentile (0..100) of the calls, us
        (None: no call)."""
        if not self.calls:
            return None
        need, seen = q / 100.0 * self.calls, 0
        for i, c in enumerate(self.hist):
            seen += c
            if seen >= need and c:
                return min((i + 1) * self.BIN_S, self.max_s) * 1e6
        return self.max_s * 1e6

    def as_dict(self) -> dict:
        return {"calls": self.calls, "total_s": self.total_s, "max_us": self.max_s * 1e6,
                "p50_us": self.percentile_us(50), "p99_us": self.percentile_us(99)}


def kernel_drops(sock: socket.socket):
    """Datagrams the kernel dropped because ``sock``'s receive buffer was full (Linux: the
    ``drops`` column of /proc/net/udp), or None where that is not known."""
    try:
        inode = str(os.fstat(sock.fileno()).st_ino)
        with open("/proc/net/udp") as f:
            for line in f.read().splitlines()[1:]:
                cols = line.split()
                if cols[9] == inode:
                    return int(cols[-1])
    except (OSError, ValueError, IndexError):
        pass
    return None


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
    reflected: int = 0          # this endpoint's own system and component id
    own_heartbeats: int = 0     # of those, HEARTBEATs: another vehicle with our ids (or a looped link)
    incompat_flags: int = 0     # an incompatibility flag other than signed (pymavlink drops them)
    wrong_address: int = 0      # datagrams from an address other than the peer
    cut_after_refusal: int = 0  # datagrams whose rest was dropped after a refused packet
    over_budget: int = 0        # datagrams whose rest was dropped when the call's budget ran out
    budget_spent: int = 0       # calls that stopped on their budget (more may have been waiting)
    most_packets: int = 0       # the most packets one call handled (accepted or refused)
    sent: int = 0
    resent: int = 0
    send_errors: int = 0        # datagrams the socket refused to send (peer gone, no route from our address)
    by_type: dict = field(default_factory=dict)
    #: accepted packets per message id counted by the compiled scan (plain datagrams)
    by_id: np.ndarray = field(default_factory=lambda: np.zeros(N_MSG_IDS, dtype=np.int64))
    input: InputMeter = field(default_factory=InputMeter)
    input_cpu: InputMeter = field(default_factory=InputMeter)

    def refused(self) -> int:
        return (self.bad_crc + self.garbage + self.truncated + self.unknown_id + self.wrong_system
                + self.unsigned + self.bad_signature + self.replay + self.reflected + self.incompat_flags
                + self.wrong_address)

    def as_dict(self) -> dict:
        d = dict(vars(self))
        by_type = dict(self.by_type)
        for mid in np.flatnonzero(self.by_id).tolist():
            by_type[_NAMES[mid]] = by_type.get(_NAMES[mid], 0) + int(self.by_id[mid])
        d["by_type"] = by_type
        del d["by_id"]
        d["input"] = self.input.as_dict()
        d["input_cpu"] = self.input_cpu.as_dict()
        d["refused"] = self.refused()
        return d


class MavUdp:
    """A MAVLink 2 endpoint on a UDP socket.

    The endpoint owns the socket, its receive buffer, the peer, the codecs, the log of what it
    sent and received, the stats and the input budget; its two parsers are parts:
    :attr:`lane` (:class:`~flightstack.mavlink.lanes.HotLane`, the compiled scan's tables and
    arrays) and :attr:`v1` (:class:`~flightstack.mavlink.lanes.Mavlink1Lane`, the byte-wise
    parser of what the scan cannot cut).

    Parameters
    ----------
    bind : (host, port) to bind, or None for an ephemeral port
    peer : (host, port) to send to; None: answer the sender of the first accepted packet. Once
        there is a peer, datagrams from any other address are refused (``wrong_address``)
    system_id, component_id : int, this endpoint's ids; a packet carrying both is a reflection
        of our own and refused
    accept_system : int or None, only messages from this system id are accepted
    tlog : TlogWriter or None; every accepted received packet and every sent packet is logged
    clock_us : callable returning the log stamp (int microseconds since the epoch)
    signing : Signing or None; with it every packet sent is signed and every packet
        received must be signed with the same key and new (see :mod:`flightstack.mavlink.signing`)
    log_only_types : message names this endpoint receives only to log them: checked, counted and
        logged, not unpacked, not returned by :meth:`receive`
    hot_types : message names this endpoint receives every tick: unpacked by the compiled hot
        lane and returned as :class:`~flightstack.mavlink.codec.Fields` (float64 values in wire order)
    budget : InputBudget of every receive call (default: none but :attr:`MAX_DATAGRAMS`)
    """

    MAX_DATAGRAMS = 64
    MAX_PACKETS = 256              # per scan of a datagram; a longer one is scanned on

    def __init__(self, bind, peer, system_id: int, component_id: int, accept_system=None,
                 tlog: TlogWriter | None = None, clock_us=None, signing: Signing | None = None,
                 log_only_types=(), hot_types=(), budget: InputBudget | None = None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind(bind if bind is not None else ("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.peer = None if peer is None else (socket.gethostbyname(peer[0]), int(peer[1]))
        self.codec = Codec(system_id, component_id, signing)
        self.log_codec = Codec(system_id, component_id)        # log-only packets: own sequence, unsigned
        self.budget = budget or InputBudget()
        self.accept_system = accept_system
        # the compiled lane takes a datagram whole only from one system that is not this one (no
        # reflection can pass it) on an unsigned link
        self.lane = HotLane(hot_types, log_only_types, accept_system,
                            signing is None and accept_system is not None and accept_system != system_id,
                            self.MAX_PACKETS)
        self.v1 = Mavlink1Lane(self.codec, accept_system, self.lane)
        self._rx = bytearray(65536)                            # the receive buffer and its array view
        self._rx_u8 = np.frombuffer(self._rx, dtype=np.uint8)
        self._held = None                                      # (n, addr) of a datagram wait() read
        self.tlog = tlog
        self.clock_us = clock_us or (lambda: 0)
        self._unlogged = []                                    # received with log=False, for log_received
        self.stats = LinkStats()
        self.last_datagram = b""

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    # ---------------------------------------------------------------- out
    def send(self, *msgs, log: bool = True) -> None:
        """Pack ``msgs`` (pymavlink message objects) into one datagram and send it to the peer."""
        if self.peer is not None:
            encode = self.codec.encode
            self.send_packets([encode(m) for m in msgs], log)

    def send_packets(self, bufs: list, log: bool = True) -> bool:
        """Send packets already encoded with :attr:`codec` (``codec.encode_values``, the hot
        path) as one datagram; False if it could not be sent (no peer yet, or the peer gone)."""
        peer = self.peer
        if peer is None:
            return False
        datagram = self.last_datagram = b"".join(bufs)
        try:
            self.sock.sendto(datagram, peer)
        except OSError:             # peer gone (ICMP unreachable), no route: the caller's timeout decides
            self.stats.send_errors += 1
            return False
        self.stats.sent += len(bufs)
        tlog = self.tlog
        if tlog is not None and log:
            stamp = self.clock_us()
            for b in bufs:
                tlog.write(stamp, b)
        return True

    def resend(self, datagram: bytes | None = None) -> None:
        """Send ``datagram`` (default: the last one) again, unlogged: a lockstep retry after a
        datagram was lost. Its packets are the same; on a signed link each is signed again with
        a fresh timestamp (:meth:`Codec.resign`), or the receiver would refuse it as a replay."""
        datagram = datagram or self.last_datagram
        if self.peer is not None and datagram:
            if self.codec.signing is not None:
                datagram = self.codec.resign(datagram)
            try:
                self.sock.sendto(datagram, self.peer)
                self.stats.resent += 1
            except OSError:
                self.stats.send_errors += 1

    # ---------------------------------------------------------------- log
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
        tlog, unlogged = self.tlog, self._unlogged
        if tlog is not None and unlogged:
            tlog.insert(tlog.mark() if mark is None else mark, self.clock_us(), unlogged)
        self._unlogged = []

    def discard_unlogged(self) -> None:
        """Forget the received packets :meth:`log_received` would have written."""
        self._unlogged = []

    def _log(self, pkts: list, now: bool) -> None:
        """Received packets to the tlog: ``now`` (``receive(log=True)``) or for :meth:`log_received`."""
        if now:
            tlog = self.tlog
            tlog.insert(tlog.mark(), self.clock_us(), pkts)
        else:
            self._unlogged.extend(pkts)

    # ---------------------------------------------------------------- in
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
            end = _now() + min(spin_s, timeout_s)
            recv, rx = self.sock.recvfrom_into, self._rx
            while _now() < end:
                try:
                    self._held = recv(rx)
                    return True
                except (BlockingIOError, InterruptedError):
                    pass
                except OSError:               # an ICMP error of an earlier send: receive() reads on
                    return True
        r, _, _ = select.select([self.sock], [], [], max(timeout_s, 0.0))
        return bool(r)

    def receive(self, log: bool = True, max_datagrams: int | None = None, metered: bool = True) -> list:
        """Accepted messages of the waiting datagrams, at most ``max_datagrams`` (default
        :attr:`MAX_DATAGRAMS`) and at most the budget (:class:`InputBudget`) per call, so a flood
        cannot hold the loop (never raises on bad input); at least one datagram is read. A
        lockstep loop that waits for one answer reads one datagram at a time. With ``log=False``
        the caller logs them with :meth:`log_received` (after setting its clock). With
        ``metered=False`` the call is not added to the input meters: the caller meters its input
        work, this call with it."""
        t0, cpu0 = _now(), _cpu()
        out = []
        st, budget, peer = self.stats, self.budget, self.peer
        budget.packets_left, budget.deadline_s = budget.max_packets, t0 + budget.max_s
        for _ in range(max_datagrams or self.MAX_DATAGRAMS):
            got = self._read()
            if got is None:
                break
            st.datagrams += 1
            if peer is not None and got[1] != peer:
                st.wrong_address += 1
            else:
                out.extend(self._parse(*got, log))
                peer = self.peer
            if budget.spent():
                st.budget_spent += 1
                break
        st.most_packets = max(st.most_packets, budget.max_packets - budget.packets_left)
        if metered:
            st.input.add(_now() - t0)
            st.input_cpu.add(_cpu() - cpu0)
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
        any log-only ones), copy that packet's values into ``values`` ((lay.n_values,) float64;
        nothing else is ever written there), count and log (or, ``log=False``, keep for
        :meth:`log_received`) the datagram and return None; otherwise return its accepted
        messages as :meth:`receive` does (``[]``: nothing was waiting). The budget's packets
        apply (one datagram is read)."""
        t0 = _now()
        got = self._read()
        st = self.stats
        if got is None:
            st.input.add(_now() - t0)
            return []
        n, addr = got
        st.datagrams += 1
        peer = self.peer
        if peer is not None and addr != peer:
            st.wrong_address += 1
            st.input.add(_now() - t0)
            return []
        budget, ln = self.budget, self.lane
        left = budget.packets_left = budget.max_packets
        budget.deadline_s = _INF
        records = ln.records
        k, end, used, plain, _ = ln.scan(self._rx_u8, 0, n, CRC_EXTRA, ln.kinds, ln.tables, ln.accept, ln.plain_ok,
                                         records if left >= self.MAX_PACKETS else ln.records_for(left),
                                         ln.values, st.by_id, values, lay.msg_id)
        if plain:
            rows = records[:k].tolist()
            if [r[2] for r in rows if r[3] == wire.PACKET_HOT] == [lay.msg_id]:
                self._accept_plain(n, rows, addr, log)
                if k > st.most_packets:
                    st.most_packets = k
                st.input.add(_now() - t0)
                return None
            for r in rows:                 # plain, but not the one expected: counted the usual way
                st.by_id[r[2]] -= 1
        out = self._parse(n, addr, log)
        st.most_packets = max(st.most_packets, left - budget.packets_left)
        st.input.add(_now() - t0)
        return out

    def _parse(self, n: int, addr, log: bool) -> list:
        """The accepted messages of the datagram of ``n`` bytes in the receive buffer, in order
        (logged now, or with ``log=False`` kept for :meth:`log_received`).

        Its whole MAVLink 2 packets are cut and CRC-checked by the compiled
        :func:`flightstack.mavlink.wire.scan`; hot-lane messages come back as
        :class:`~flightstack.mavlink.codec.Fields`, log-only ones are only logged, the others are
        pymavlink objects. The first refused packet ends the datagram (the rest is dropped and
        counted, ``cut_after_refusal``), so does the call's budget (``over_budget``); an unscanned
        tail goes to the MAVLink 1 lane (:attr:`v1`). A plain datagram (hot and log-only packets
        only, all checked and counted by the scan) is taken whole (:meth:`_accept_plain`); the
        others are checked packet by packet (:meth:`_check_scanned`) and delivered (:meth:`_deliver`).
        """
        st, budget, ln = self.stats, self.budget, self.lane
        left = budget.packets_left
        k, end, used, plain, full = ln.scan(self._rx_u8, 0, n, CRC_EXTRA, ln.kinds, ln.tables, ln.accept, ln.plain_ok,
                                            ln.records if left >= self.MAX_PACKETS else ln.records_for(left),
                                            ln.values, st.by_id, ln.no_single, -1)
        if plain:
            budget.packets_left = left - k
            return self._accept_plain(n, ln.records[:k].tolist(), addr, log, ln.values[:used].copy())
        buf, scan, kinds, tables, accept = self._rx_u8, ln.scan, ln.kinds, ln.tables, ln.accept
        data = bytes(self._rx[:n])
        checked = []                      # accepted messages, in datagram order
        while True:
            stop = self._check_scanned(data, n, k, used, accept, checked)
            if stop or not full:
                break
            if budget.spent():
                st.over_budget += 1
                stop = True
                break
            k, end, used, plain, full = scan(buf, end, n, CRC_EXTRA, kinds, tables, accept, False,
                                             ln.records_for(budget.packets_left), ln.values, st.by_id,
                                             ln.no_single, -1)
        if not stop and end < n:
            self.v1.parse(data, end, n, checked, st, budget)
        return self._deliver(checked, addr, log)

    def _check_scanned(self, data: bytes, n: int, k: int, used: int, accept: int, checked: list) -> bool:
        """The ``k`` packets of the last scan of the datagram ``data`` (``n`` bytes; their values
        the scan's first ``used``): each refused by the scan's status, as reflected, from a wrong
        system or by its signature, else accepted into ``checked`` (hot-lane: Fields; log-only:
        RawPacket; others: decoded). True if the datagram ends here: a packet refused (counted by
        its reason, and ``cut_after_refusal`` if more followed) or the budget spent
        (``over_budget``)."""
        st, codec, budget, ln = self.stats, self.codec, self.budget, self.lane
        signing = codec.signing is not None
        log_only, hot = ln.log_only, ln.hot
        own = (codec.system_id, codec.component_id)
        values = ln.values[:used].copy()
        for start, length, mid, status, system, component, at in ln.records[:k].tolist():
            if start and budget.spent():          # a datagram read is begun, whatever the time
                st.over_budget += 1
                return True
            budget.packets_left -= 1
            why = _SCAN_REFUSALS.get(status)
            if why is None:
                if (system, component) == own:
                    why = "reflected"
                    st.own_heartbeats += mid == 0
                elif accept >= 0 and system != accept:
                    why = "wrong_system"
            pkt = data[start:start + length]
            if why is None:
                if status == wire.PACKET_HOT or mid in log_only:
                    why = codec.signature_refusal(pkt) if signing else ""
                    if not why:
                        if status == wire.PACKET_HOT:
                            lay = hot[mid]
                            checked.append(Fields(lay, values[at:at + lay.n_values], pkt))
                        else:
                            checked.append(RawPacket(_NAMES[mid], pkt))
                else:
                    try:
                        checked.append(codec.decode(pkt))
                    except CodecError as exc:
                        why = "bad_crc" if exc.reason == "crc" else exc.reason
            if why:
                setattr(st, why, getattr(st, why) + 1)
                if start + length < n:
                    st.cut_after_refusal += 1
                return True
        return False

    def _deliver(self, checked: list, addr, log: bool) -> list:
        """The accepted messages ``checked`` of a datagram from ``addr``: counted, logged (the
        peer learnt from the first), returned (the log-only ones are logged only)."""
        st = self.stats
        good, pkts = [], []
        by_type = st.by_type
        for m in checked:
            t = m.get_type()
            st.packets += 1
            by_type[t] = by_type.get(t, 0) + 1
            pkts.append(m._msgbuf if type(m) in (RawPacket, Fields) else bytes(m.get_msgbuf()))
            if type(m) is not RawPacket:
                good.append(m)
        if pkts and self.peer is None:     # learn the peer once, from its first accepted packet
            self.peer = addr
        if self.tlog is not None and pkts:
            self._log(pkts, log)
        return good

    def _accept_plain(self, n: int, rows: list, addr, log: bool, values=None) -> list:
        """A plain datagram of ``n`` bytes (see :func:`flightstack.mavlink.wire.scan`), its scan
        records ``rows``: every packet is accepted and counted already; counted as received and
        logged here (now, or with ``log=False`` kept for :meth:`log_received`). Returns its hot
        packets as Fields of ``values`` (the scan's), or none if ``values`` is None (the caller
        took them)."""
        self.stats.packets += len(rows)
        if self.peer is None:
            self.peer = addr
        tlog = self.tlog
        if values is None and tlog is None:
            return []
        data = bytes(self._rx[:n])
        pkts = [data[r[0]:r[0] + r[1]] for r in rows]
        good = []
        if values is not None:
            hot = self.lane.hot
            for pkt, (_, _, mid, status, _, _, at) in zip(pkts, rows):
                if status == wire.PACKET_HOT:
                    lay = hot[mid]
                    good.append(Fields(lay, values[at:at + lay.n_values], pkt))
        if tlog is not None:
            if log:
                tlog.insert(tlog.mark(), self.clock_us(), pkts)
            else:
                self._unlogged.extend(pkts)
        return good

    def kernel_drops(self):
        """Datagrams the kernel dropped at this endpoint (:func:`kernel_drops`)."""
        return kernel_drops(self.sock)

    def close(self) -> None:
        self.sock.close()
