"""The one interface of the plant's sensor models, and the true state they read.

Every model (``sitl.sensors.imu.Imu``, ``mocap.Mocap``, ``wifi.WifiLink``, ``esc.Esc``,
``sonar.Sonar``) is stepped once per control tick, in tick order, with the tick's time and the
:class:`TrueState`, and returns what it delivers at that tick, oldest first (often nothing); a
model whose deliveries travel as messages of their own encodes each (``encode``: the packet
bytes, framed by the plant link's codec). Each draws its noise from
its own seeded stream (``rng``; ``sitl.sensors.suite`` spawns them from the scenario's seed), so
one model's draws never shift another's. Each model's docstring says what it reads of the truth,
what it delivers and when (``rate_hz``).
"""
from __future__ import annotations

from typing import Protocol, Sequence

import numpy as np

from sitl.vehicle import OUT_SPECIFIC_FORCE, X_POSITION, X_QUATERNION, X_RATES, X_ROTOR_SPEEDS, X_VELOCITY

__all__ = ["TrueState", "SensorModel", "NOTHING"]

NOTHING = ()
"""What a model delivers at a tick without a delivery."""


class TrueState:
    """The true quantities the sensors read, as views of the plant's arrays: valid for the whole
    flight (the plant updates its state ``x`` and its output ``plant_out`` in place).

    Attributes
    ----------
    position_ned_m, velocity_ned_m_s : (3,) NED, m and m/s
    q : (4,) attitude body FRD -> NED (w, x, y, z)
    rates_rad_s : (3,) body rates p, q, r
    rotor_speed_rad_s : (4,) rotor speeds
    specific_force_m_s2 : (3,) specific force, body FRD (what an accelerometer senses)
    """

    __slots__ = ("position_ned_m", "velocity_ned_m_s", "q", "rates_rad_s", "rotor_speed_rad_s",
                 "specific_force_m_s2")

    def __init__(self, x: np.ndarray, plant_out: np.ndarray):
        self.position_ned_m, self.velocity_ned_m_s = x[X_POSITION], x[X_VELOCITY]
        self.q, self.rates_rad_s, self.rotor_speed_rad_s = x[X_QUATERNION], x[X_RATES], x[X_ROTOR_SPEEDS]
        self.specific_force_m_s2 = plant_out[OUT_SPECIFIC_FORCE]


class SensorModel(Protocol):
    """What every sensor model has.

    Attributes
    ----------
    rate_hz : float, samples per second: a sample is taken at the first tick at or after each
        multiple of ``1 / rate_hz`` (the IMU: every tick)
    rng : numpy.random.Generator, the model's own seeded stream
    """

    rate_hz: float
    rng: np.random.Generator

    def step(self, t_s: float, truth: TrueState) -> Sequence:
        """Tick ``t_s``: sample what the model reads of ``truth`` if a sample is due, and return
        what it delivers now, oldest first (:data:`NOTHING` if nothing)."""

    def prepare(self) -> None:
        """Work the model may do ahead, where time is not critical (draw its next block of
        noise): a loop calls it after sending a tick's messages."""

    def encode(self, delivery, codec) -> bytes:
        """The MAVLink packet of one delivery (the models of ``Sensors.message_models``; the
        IMU's sample is the tick's HIL_SENSOR, ``sitl.plant_messages``)."""
