"""What travels on the plant link, in one place: message choices, mappings, the debug layout.

Plant -> stack (one datagram per tick, HIL_SENSOR last):
  ATT_POS_MOCAP (138)        mocap pose as it arrives over the emulated Wi-Fi; ``time_usec`` is
                             the capture time (plant time); q body FRD -> NED (w, x, y, z);
                             x, y, z NED, m; ``covariance[0] = NaN`` (unknown)
  ESC_TELEMETRY_1_TO_4 (11030) measured rotor speeds in rpm (ardupilotmega; the pymavlink this
                             project uses no longer ships ESC_STATUS 291)
  HIL_STATE_QUATERNION (115) ground truth, for logs only: quaternion, body rates; lat/lon/alt
                             from NED x, y, -z about the reference point below; velocity cm/s
  HIL_SENSOR (107)           IMU: gyro rad/s and specific force m/s^2 (body FRD), fields 0x3F;
                             in lockstep its ``time_usec`` sets the stack's clock
  STATUSTEXT (253)           "sitl: end of flight" ends the run
Stack -> plant:
  HEARTBEAT (0)              first, then at 1 Hz (of simulated time in lockstep)
  HIL_ACTUATOR_CONTROLS (93) ``controls[i] = (w_cmd,i - w_min) / (w_max - w_min)`` in [0, 1] for
                             rotors i = 1..4 (indices 0..3); ``mode`` has MAV_MODE_FLAG_SAFETY_ARMED
                             when armed; ``flags`` bit 0 = lockstep; ``time_usec`` echoes HIL_SENSOR
  STATUSTEXT (253)           events (failsafe, ESC fallback, ...)
Stack tlog only (not sent):
  DEBUG_FLOAT_ARRAY (350), name "FCS", array_id 1: the controller internals of every tick with
  the layout :data:`DEBUG_LAYOUT`.
"""
from __future__ import annotations

import math

import numpy as np

from ..modes import MODE_NAMES
from .mavio import mavlink

__all__ = ["DEBUG_NAME", "DEBUG_LAYOUT", "DEBUG_SIZE", "MODES", "controls_from_speeds",
           "speeds_from_controls", "ned_to_latlon", "latlon_to_ned", "REF_LAT_DEG", "REF_LON_DEG",
           "END_OF_FLIGHT", "statustext_messages", "esc_rpm"]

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
MODES = MODE_NAMES          # custom_mode -> name (flightstack.modes)
END_OF_FLIGHT = "sitl: end of flight"

REF_LAT_DEG = 51.99    # TU Delft CyberZoo, the origin of NED for HIL_STATE_QUATERNION
REF_LON_DEG = 4.377
_R_EARTH = 6378137.0


def controls_from_speeds(w_cmd: np.ndarray, w_min: float, w_max: float, c: list | None = None) -> list:
    """HIL_ACTUATOR_CONTROLS ``controls`` (16 floats) from rotor-speed commands, rad/s
    (written into ``c`` when given)."""
    c = [0.0] * 16 if c is None else c
    for i in range(4):
        c[i] = float(min(max((w_cmd[i] - w_min) / (w_max - w_min), 0.0), 1.0))
    return c


def speeds_from_controls(controls, w_min: float, w_max: float) -> np.ndarray:
    """Rotor-speed commands (4,), rad/s, from HIL_ACTUATOR_CONTROLS ``controls``."""
    return np.array([w_min + min(max(controls[i], 0.0), 1.0) * (w_max - w_min) for i in range(4)])


def esc_rpm(speeds_rad_s) -> list:
    """ESC_TELEMETRY_1_TO_4 ``rpm`` values (uint16) of rotor speeds in rad/s."""
    return [max(0, min(65535, int(round(float(w) * 60.0 / (2.0 * math.pi))))) for w in speeds_rad_s]


def ned_to_latlon(x_m: float, y_m: float):
    """(lat, lon) in degE7 of a NED offset from the reference point (flat earth)."""
    lat = REF_LAT_DEG + math.degrees(x_m / _R_EARTH)
    lon = REF_LON_DEG + math.degrees(y_m / (_R_EARTH * math.cos(math.radians(REF_LAT_DEG))))
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def latlon_to_ned(lat_e7: int, lon_e7: int):
    """Inverse of :func:`ned_to_latlon` (m)."""
    x = math.radians(lat_e7 * 1e-7 - REF_LAT_DEG) * _R_EARTH
    y = math.radians(lon_e7 * 1e-7 - REF_LON_DEG) * _R_EARTH * math.cos(math.radians(REF_LAT_DEG))
    return x, y




_statustext_id = [0]


def statustext_messages(severity: int, text: str) -> list:
    """STATUSTEXT message(s) for ``text``: one if it fits in 50 characters, else MAVLink 2
    chunks (same ``id`` > 0, ``chunk_seq`` 0, 1, ...; a chunk shorter than 50 ends the text)."""
    raw = text.encode("ascii", errors="replace")
    if len(raw) <= 50:
        return [mavlink.MAVLink_statustext_message(severity, raw, 0, 0)]
    _statustext_id[0] = _statustext_id[0] % 65535 + 1
    chunks = [raw[i:i + 50] for i in range(0, len(raw), 50)]
    if len(chunks[-1]) == 50:
        chunks.append(b"")
    return [mavlink.MAVLink_statustext_message(severity, c, _statustext_id[0], k) for k, c in enumerate(chunks)]
