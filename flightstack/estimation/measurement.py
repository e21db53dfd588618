"""The measurement vector: what estimation hands the controller every tick (float64, MEAS_SIZE).

Body rates p, q, r (rad/s, body FRD); Euler angles phi, theta, psi (rad, ZYX); height h (m, up)
and its rate (m/s); specific thrust T/m = -(specific force along body z), m/s^2; rotor speeds
w_1..w_4 (rad/s); the ideal angular acceleration (rad/s^2, read only when
``estimation.angular_acceleration = ideal``: noise-free simulation).
"""
from __future__ import annotations

__all__ = ["MEAS_RATES", "MEAS_EULER", "MEAS_YAW", "MEAS_HEIGHT", "MEAS_HEIGHT_RATE", "MEAS_THRUST_PER_MASS",
           "MEAS_ROTOR_SPEEDS", "MEAS_OMEGA_DOT", "MEAS_SIZE"]

MEAS_RATES = slice(0, 3)
MEAS_EULER = slice(3, 6)
MEAS_YAW = 5
MEAS_HEIGHT = 6
MEAS_HEIGHT_RATE = 7
MEAS_THRUST_PER_MASS = 8
MEAS_ROTOR_SPEEDS = slice(9, 13)
MEAS_OMEGA_DOT = slice(13, 16)
MEAS_SIZE = 16
