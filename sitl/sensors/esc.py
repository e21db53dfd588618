"""ESC rotor-speed telemetry: sampled at ``rate_hz`` on the tick grid, with relative white noise,
delivered ``delay_s`` later (the ESC_TELEMETRY_1_TO_4 encoder, ``flightstack.mavlink.messages``,
rounds the measured speeds to whole rpm)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from flightstack.jit import bound_kernel
from flightstack.mavlink.messages import esc_rpm_into
from flightstack.mavlink.protocol import layout, mavlink

from sitl.sensors.base import NOTHING, TrueState
from sitl.sensors.noise import NormalBlocks

__all__ = ["Esc"]

_ESC = layout(mavlink.MAVLink_esc_telemetry_1_to_4_message)


@njit(cache=True)
def _measured(speeds_rad_s, z, noise_rel, out):
    """Rotor speeds (4,), rad/s, measured with the relative error ``z[i] * noise_rel`` (``z``:
    unit normal draws), into ``out``."""
    for i in range(4):
        out[i] = speeds_rad_s[i] * (1.0 + z[i] * noise_rel)


class Esc:
    """A :class:`sitl.sensors.base.SensorModel`: reads the rotor speeds; samples them at
    ``rate_hz`` (none at 0) and delivers each measurement (4,), rad/s, at the first tick at or
    after ``delay_s`` past its sample.

    Parameters: the validated ``esc`` section of a sensors file, an RNG.
    """

    def __init__(self, cfg: dict, rng: np.random.Generator):
        self.rng = rng
        self.rate_hz, self.delay, self.noise = cfg["rate_hz"], cfg["delay_s"], cfg["noise_rel"]
        self._draws = NormalBlocks(rng, 4, 64)
        self._no_draws = np.zeros(4)
        self._queue: list = []
        self._next = 0
        self._measured = bound_kernel(_measured, np.zeros(4), np.zeros(4), 0.0, np.zeros(4))
        self._esc_values = np.zeros(_ESC.n_values)
        self._esc_rpm = self._esc_values[_ESC.index["rpm"]]            # the other fields stay 0
        self._esc_rpm_into = bound_kernel(esc_rpm_into, np.zeros(4), self._esc_rpm)

    def encode(self, speeds_rad_s, codec) -> bytes:
        """ESC_TELEMETRY_1_TO_4 of measured rotor speeds (4,), rad/s (whole rpm)."""
        self._esc_rpm_into(speeds_rad_s, self._esc_rpm)
        return codec.encode_array(_ESC, self._esc_values)

    def prepare(self) -> None:
        """Nothing to do ahead: a block of noise lasts 64 samples (0.5 s at 128 Hz) and is drawn
        when the last is used up."""

    def step(self, t_s: float, truth: TrueState):
        """The measurements that arrive at tick ``t_s`` (see :meth:`measure`)."""
        return self.measure(t_s, truth.rotor_speed_rad_s)

    def measure(self, t_s: float, speeds_rad_s: np.ndarray):
        """Sample the rotor speeds ``speeds_rad_s`` (4,), rad/s, if a sample is due at this tick;
        return the measurements ((4,), rad/s, each) that arrive by ``t_s``, oldest first
        (:data:`NOTHING` if none)."""
        if self.rate_hz <= 0.0:
            return NOTHING
        if t_s * self.rate_hz + 1e-9 >= self._next:
            self._next = int(math.floor(t_s * self.rate_hz + 1e-9)) + 1
            w = np.empty(4)
            z = self._draws.next() if self.noise else self._no_draws      # no noise: no draw
            self._measured(speeds_rad_s, z, self.noise, w)
            self._queue.append((t_s + self.delay, w))
        if not self._queue or self._queue[0][0] > t_s + 1e-12:
            return NOTHING
        out = []
        while self._queue and self._queue[0][0] <= t_s + 1e-12:
            out.append(self._queue.pop(0)[1])
        return out
