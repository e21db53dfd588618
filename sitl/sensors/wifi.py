"""The Wi-Fi relay of the mocap poses: latency, jitter, independent loss, loss bursts, reordering.

Loss bursts follow a two-state (Gilbert-Elliott) model stepped per packet: in the bad state
every packet is lost; the mean burst and gap durations set the transition probabilities for the
packet rate. A packet not lost gets ``latency + Exp(jitter)`` of delay, plus one packet period
with probability ``reorder`` (so it arrives after its successor). Delivery order is by arrival
time, so jitter alone also reorders.
"""
from __future__ import annotations

import heapq

import numpy as np

from flightstack.jit import bound_kernel
from flightstack.mavlink.messages import att_pos_mocap_values
from flightstack.mavlink.protocol import layout, mavlink

from sitl.sensors.base import NOTHING, TrueState

__all__ = ["WifiLink"]

_MOCAP = layout(mavlink.MAVLink_att_pos_mocap_message)

#: a packet held back one period is also held this much longer, so that it arrives after a
#: successor offered exactly one period later with the same delay instead of tying with it (ties
#: leave in the order offered, and rounding of ``t + latency + period`` goes either way), s
_AFTER = 1e-9


class WifiLink:
    """The relay of the packets of a ``source`` model (the mocap, :class:`sitl.sensors.mocap.Mocap`),
    itself a :class:`sitl.sensors.base.SensorModel`: reads what its source reads; delivers the
    source's items that have arrived, in arrival order (``rate_hz``: the source's packet rate).

    Parameters: the validated ``wifi`` section, the packet rate (Hz), an RNG, and the source
    (a model that delivers ``(t_offered_s, item)``), or None for a link offered packets by
    :meth:`send`.
    """

    def __init__(self, cfg: dict, packet_rate_hz: float, rng: np.random.Generator, source=None):
        self.cfg, self.rng, self.source = cfg, rng, source
        self.rate_hz = packet_rate_hz
        self.period = 1.0 / packet_rate_hz
        self.bad = False
        if cfg["burst_mean_s"] > 0.0:
            self.p_good_to_bad = min(1.0, self.period / cfg["burst_gap_mean_s"])
            self.p_bad_to_good = min(1.0, self.period / cfg["burst_mean_s"])
        else:
            self.p_good_to_bad = 0.0
            self.p_bad_to_good = 1.0
        self._queue: list = []
        self._n = 0
        self.sent = 0
        self.lost = 0
        self._mocap_values = np.zeros(_MOCAP.n_values)
        self._encode_values = bound_kernel(att_pos_mocap_values, 0, np.zeros(4), np.zeros(3), self._mocap_values)

    def encode(self, pose, codec) -> bytes:
        """ATT_POS_MOCAP of a relayed pose ``(t_capture_us, q, p)`` (``flightstack.mavlink.messages``)."""
        cap_us, q, p = pose
        self._encode_values(cap_us, q, p, self._mocap_values)
        return codec.encode_array(_MOCAP, self._mocap_values)

    def prepare(self) -> None:
        """What the source does ahead (the link itself draws per packet)."""
        if self.source is not None:
            self.source.prepare()

    def step(self, t_s: float, truth: TrueState):
        """Tick ``t_s``: offer what the source delivers now (each at its time), and return the
        items that have arrived by ``t_s`` (:data:`NOTHING` if none)."""
        for t_offered_s, item in self.source.step(t_s, truth):
            self.send(t_offered_s, item)
        return self.deliver(t_s) if self.waiting(t_s) else NOTHING

    def send(self, t_s: float, item) -> None:
        """Offer ``item`` to the link at time ``t_s``."""
        c, r = self.cfg, self.rng
        self.sent += 1
        if self.bad:
            self.bad = r.random() >= self.p_bad_to_good
        else:
            self.bad = r.random() < self.p_good_to_bad
        outage = any(o["start_s"] <= t_s < o["end_s"] for o in c["outages"])
        if self.bad or outage or (c["loss"] > 0.0 and r.random() < c["loss"]):
            self.lost += 1
            return
        delay = c["latency_s"] + (r.exponential(c["jitter_s"]) if c["jitter_s"] > 0.0 else 0.0)
        if c["reorder"] > 0.0 and r.random() < c["reorder"]:
            delay += self.period + _AFTER
        self._n += 1
        heapq.heappush(self._queue, (t_s + delay, self._n, item))

    def waiting(self, t_s: float) -> bool:
        """True if an item has arrived by ``t_s`` (cheap: :meth:`deliver` only when it is)."""
        return bool(self._queue) and self._queue[0][0] <= t_s + 1e-12

    def deliver(self, t_s: float) -> list:
        """Items that have arrived by ``t_s``, in arrival order."""
        out = []
        while self._queue and self._queue[0][0] <= t_s + 1e-12:
            out.append(heapq.heappop(self._queue)[2])
        return out
