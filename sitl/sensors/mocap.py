"""OptiTrack-like motion capture: poses captured on the camera's frame grid, with noise.

A frame is due at every tick at or after ``k / rate_hz``; the pose is the true attitude turned
by a body-frame rotation vector of independent N(0, ``attitude_noise_rad``^2) components and the
true position plus N(0, ``position_noise_m``^2) per axis. The pose leaves the camera system
``latency_s`` after its capture (the Wi-Fi relay, :mod:`sitl.sensors.wifi`, adds its own delay).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from flightstack.jit import bound_kernel

from sitl.sensors.base import NOTHING, TrueState

__all__ = ["Mocap", "perturbed"]


@njit(cache=True)
def perturbed(q, r, out):
    """``q`` (w, x, y, z) turned by the small body-frame rotation vector ``r`` (rad), into ``out``."""
    ang = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    if ang < 1e-15:
        out[:] = q
        return
    c, sn = math.cos(ang / 2), math.sin(ang / 2) / ang
    w1, x1, y1, z1 = c, r[0] * sn, r[1] * sn, r[2] * sn
    w0, x0, y0, z0 = q[0], q[1], q[2], q[3]
    out[0] = w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1
    out[1] = w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1
    out[2] = w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1
    out[3] = w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1
    n = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    for i in range(4):
        out[i] /= n


class Mocap:
    """A :class:`sitl.sensors.base.SensorModel`: reads the attitude and the position; delivers,
    at each camera frame (``rate_hz``), the pose captured then, stamped with the time it leaves
    the camera system (capture + ``latency_s``) for the relay (:class:`sitl.sensors.wifi.WifiLink`):
    ``(t_leave_s, (t_capture_us, q (4,), p (3,)))``.

    Parameters: the validated ``mocap`` section of a sensors file, an RNG.
    """

    def __init__(self, cfg: dict, rng: np.random.Generator):
        self.rng = rng
        self.rate_hz, self.latency = cfg["rate_hz"], cfg["latency_s"]
        self.noise_att, self.noise_pos = cfg["attitude_noise_rad"], cfg["position_noise_m"]
        self._next_frame = 0
        self._perturbed = bound_kernel(perturbed, np.zeros(4), np.zeros(3), np.zeros(4))

    def prepare(self) -> None:
        """Nothing to do ahead (a pose draws its noise when captured)."""

    def step(self, t_s: float, truth: TrueState):
        """The pose captured at tick ``t_s`` if a camera frame is due, with the time it leaves
        the camera system: ``((t_leave_s, (t_capture_us, q, p)),)``, else :data:`NOTHING`."""
        if t_s * self.rate_hz + 1e-9 < self._next_frame:
            return NOTHING
        q, p = self.capture(t_s, truth.q, truth.position_ned_m)
        return ((t_s + self.latency, (int(round(t_s * 1e6)), q, p)),)

    def capture(self, t_s: float, q_true: np.ndarray, position_ned_m: np.ndarray):
        """The pose ``(q (4,), p (3,))`` measured at ``t_s`` of the true attitude ``q_true``
        (w, x, y, z) and position (NED, m) if a camera frame is due at this tick, else None."""
        if t_s * self.rate_hz + 1e-9 < self._next_frame:
            return None
        self._next_frame = int(math.floor(t_s * self.rate_hz + 1e-9)) + 1
        q = q_true.copy()
        if self.noise_att > 0.0:
            self._perturbed(q_true, self.rng.standard_normal(3) * self.noise_att, q)
        p = position_ned_m + (self.rng.standard_normal(3) * self.noise_pos if self.noise_pos else 0.0)
        return q, p
