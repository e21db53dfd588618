"""A flooding ground station: seeded traffic the vehicle must refuse or ignore, sent as fast as
a thread can (or at a given rate) at the stack's ground-station port.

:class:`Flood` binds a loopback port (give it to the stack as ``--gcs 127.0.0.1:PORT``), waits
for the vehicle's first HEARTBEAT and then, until :meth:`Flood.close`, sends datagrams drawn with
its seed from a pool of three kinds:

- ``bad_crc``: 1-20 MAVLink 2 frames of random messages (any id, random field values, NaN and
  infinity included where a field is a float) with one CRC byte flipped;
- ``garbage``: 1 byte to 64 KB of random bytes, a third of them starting with the MAVLink 2
  magic byte;
- ``wrong_signature``: 60 KB of tiny HEARTBEATs (26 bytes each: one payload byte after the
  MAVLink 2 truncation) with a good CRC and a signature of a key the vehicle does not have.

The same seed gives the same datagrams in the same order; only when each is sent depends on the
machine.
"""
from __future__ import annotations

import os
import random
import select
import socket
import threading
import time

from flightstack.mavlink.protocol import mavlink
from support import random_message

__all__ = ["KINDS", "flood_datagrams", "Flood"]

KINDS = ("bad_crc", "garbage", "wrong_signature")
_GCS_SYSTEM, _GCS_COMPONENT = 255, 190
_SIGNED_HEARTBEAT_LEN = 26            # header 10 + 1 payload byte + CRC 2 + signature 13


def _bad_crc_datagram(rng: random.Random, mav) -> bytes:
    classes = list(mavlink.mavlink_map.values())
    out = []
    for _ in range(rng.randint(1, 20)):
        cls = rng.choice(classes)
        m = random_message(cls, rng)
        for name, t in zip(cls.fieldnames, cls.fieldtypes):      # non-finite floats too
            if t == "float" and rng.random() < 0.3 and not isinstance(getattr(m, name), list):
                setattr(m, name, rng.choice((float("nan"), float("inf"), -float("inf"))))
        pkt = bytearray(m.pack(mav))
        mav.seq = (mav.seq + 1) % 256
        pkt[-1 - rng.randint(0, 1)] ^= 1 << rng.randint(0, 7)    # one bit of the CRC
        out.append(bytes(pkt))
    return b"".join(out)


def _garbage_datagram(rng: random.Random) -> bytes:
    n = rng.choice((rng.randint(1, 300), rng.randint(300, 4000), rng.randint(4000, 65000)))
    data = bytearray(rng.getrandbits(8) for _ in range(n))
    if rng.random() < 1 / 3:
        data[0] = mavlink.PROTOCOL_MARKER_V2
    return bytes(data)


def _wrong_signature_datagram(rng: random.Random, size: int = 60_000) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=_GCS_SYSTEM, srcComponent=_GCS_COMPONENT)
    mav.signing.secret_key = bytes(rng.getrandbits(8) for _ in range(32))
    mav.signing.sign_outgoing = True
    mav.signing.link_id = rng.randint(0, 255)
    mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    hb = mavlink.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 0)     # all zero: one payload byte on the wire
    out = []
    for _ in range(size // _SIGNED_HEARTBEAT_LEN):
        pkt = hb.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        assert len(pkt) == _SIGNED_HEARTBEAT_LEN
        out.append(pkt)
    return b"".join(out)


def flood_datagrams(seed: int, n_each: int = 8) -> list[tuple[str, bytes]]:
    """A pool of ``n_each`` datagrams of every kind of :data:`KINDS` (``(kind, datagram)``), made
    with the seed, in a seeded order."""
    rng = random.Random(seed)
    mav = mavlink.MAVLink(None, srcSystem=_GCS_SYSTEM, srcComponent=_GCS_COMPONENT)
    pool = []
    for _ in range(n_each):
        pool.append(("bad_crc", _bad_crc_datagram(rng, mav)))
        pool.append(("garbage", _garbage_datagram(rng)))
    for _ in range(min(n_each, 4)):                   # 60 KB each: a few, sent in turn
        pool.append(("wrong_signature", _wrong_signature_datagram(rng)))
    rng.shuffle(pool)
    return pool


class Flood:
    """A ground station that answers the vehicle's first HEARTBEAT with a continuous flood.

    Parameters
    ----------
    seed : the pool's seed (:func:`flood_datagrams`)
    rate_hz : datagrams per second, or None: as fast as the thread can send
    nice : the sending thread's niceness (Linux), or None: unchanged (a sender elsewhere on the
        network takes no CPU from the vehicle; on a test machine it shares the cores)

    Attributes
    ----------
    port : the loopback port to give the stack (``--gcs``)
    sent : datagrams sent per kind; bytes_sent : total
    vehicle : the vehicle's ground-station endpoint (host, port), once it has spoken
    """

    def __init__(self, seed: int = 0, rate_hz: float | None = None, nice: int | None = None):
        self.pool = flood_datagrams(seed)
        self.rate_hz, self.nice = rate_hz, nice
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 22)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.sent = {k: 0 for k in KINDS}
        self.bytes_sent = 0
        self.vehicle = None
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def address(self) -> str:
        """``127.0.0.1:PORT`` for ``--gcs``."""
        return f"127.0.0.1:{self.port}"

    def _wait_for_heartbeat(self) -> bool:
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        while self._running:
            if not select.select([self.sock], [], [], 0.1)[0]:
                continue
            data, addr = self.sock.recvfrom(65536)
            if any(m.get_type() == "HEARTBEAT" for m in parser.parse_buffer(data) or []):
                self.vehicle = addr
                return True
        return False

    def _run(self) -> None:
        if self.nice is not None:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), self.nice)
        if not self._wait_for_heartbeat():
            return
        self.sock.setblocking(False)
        period = None if self.rate_hz is None else 1.0 / self.rate_hz
        i, next_t = 0, time.perf_counter()
        while self._running:
            kind, data = self.pool[i % len(self.pool)]
            try:
                self.sock.sendto(data, self.vehicle)
                self.sent[kind] += 1
                self.bytes_sent += len(data)
                i += 1
            except BlockingIOError:
                select.select([], [self.sock], [], 0.01)
            except OSError:                       # the vehicle gone (ICMP unreachable): keep trying
                time.sleep(0.001)
            try:
                while True:
                    self.sock.recv(65536)         # drain what the vehicle sends
            except OSError:
                pass
            if period is not None:
                next_t += period
                rest = next_t - time.perf_counter()
                if rest > 0:
                    time.sleep(rest)

    def close(self) -> None:
        self._running = False
        self._thread.join()
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
