"""The FCS record: the flight stack's internals of every tick, as DEBUG_FLOAT_ARRAY (350), name
"FCS", array_id 1, ``time_usec`` the tick's IMU sample time. Written to the stack's tlog every
tick; sent to a ground station that asks for message 350 (``flightstack.gcs.link``).
"""
from __future__ import annotations

__all__ = ["DEBUG_NAME", "DEBUG_LAYOUT", "DEBUG_SIZE"]

DEBUG_NAME = b"FCS"
#: name -> slice in the DEBUG_FLOAT_ARRAY data (channels p, q, r, T/m for 4-vectors)
DEBUG_LAYOUT = {
    "sigma": slice(0, 4), "s": slice(4, 8), "nu_eq": slice(8, 12), "omega_dot0": slice(12, 15),
    "u0": slice(15, 19), "du": slice(19, 23), "omega_c": slice(23, 26), "thrust_c": slice(26, 27),
    "euler_c_rad": slice(27, 30), "height_c_m": slice(30, 31), "mode": slice(31, 32),
    "u": slice(32, 36), "euler_est_rad": slice(36, 39), "height_est_m": slice(39, 40),
    "height_rate_est_m_s": slice(40, 41), "w_cmd": slice(41, 45), "u_smc": slice(45, 49),
    "saturated": slice(49, 53), "esc_fresh": slice(53, 54), "mocap_age_s": slice(54, 55),
}
DEBUG_SIZE = 55
