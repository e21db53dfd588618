"""ESC rotor-speed telemetry: sampled at ``rate_hz`` on the tick grid, relative white noise,
rounded to whole rpm (``flightstack.mavlink.messages.esc_rpm_into``), delivered ``delay_s`` later."""
from __future__ import annotations

import math

import numpy as np

from flightstack.jit import bound_kernel
from flightstack.mavlink.messages import esc_rpm_into

from sitl.sensors.noise import NormalBlocks

__all__ = ["Esc"]


class Esc:
    """Parameters: the validated ``esc`` section of a sensors file, an RNG."""

    def __init__(self, cfg: dict, rng: np.random.Generator):
        self.rate, self.delay, self.noise = cfg["rate_hz"], cfg["delay_s"], cfg["noise_rel"]
        self._draws = NormalBlocks(rng, 4, 64)
        self._no_draws = np.zeros(4)
        self._queue: list = []
        self._next = 0
        self._rpm_into = bound_kernel(esc_rpm_into, np.zeros(4), np.zeros(4), 0.0, np.zeros(4))

    def step(self, t_s: float, speeds_rad_s: np.ndarray) -> list:
        """Sample the rotor speeds ``speeds_rad_s`` (4,), rad/s, if a sample is due at this tick;
        return the measurements (rpm, (4,) each) that arrive by ``t_s``, oldest first (empty
        without telemetry, ``rate_hz`` 0)."""
        if self.rate <= 0.0:
            return []
        if t_s * self.rate + 1e-9 >= self._next:
            self._next = int(math.floor(t_s * self.rate + 1e-9)) + 1
            rpm = np.empty(4)
            z = self._draws.next() if self.noise else self._no_draws      # no noise: no draw
            self._rpm_into(speeds_rad_s, z, self.noise, rpm)
            self._queue.append((t_s + self.delay, rpm))
        out = []
        while self._queue and self._queue[0][0] <= t_s + 1e-12:
            out.append(self._queue.pop(0)[1])
        return out
