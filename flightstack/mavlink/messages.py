"""What travels on the plant link, in one place: message choices and mappings.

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
Stack tlog only (not sent): the FCS record (``flightstack.mavlink.fcs``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from flightstack.mavlink.protocol import layout, mavlink

__all__ = ["controls_from_speeds",
           "speeds_from_controls", "ned_to_latlon", "latlon_to_ned", "REF_LAT_DEG", "REF_LON_DEG",
           "END_OF_FLIGHT", "CRASHED", "NOT_FINITE", "is_crash_reason", "statustext_messages", "esc_rpm", "esc_rpm_into", "hil_state_values", "hil_sensor_values",
           "imu_from_hil_sensor", "IMU_REFUSED", "IMU_REPEAT", "IMU_GYRO", "IMU_ACCEL", "IMU_SIZE", "att_pos_mocap_values", "pose_from_att_pos_mocap",
           "POSITION_TARGET_RATE_HZ", "position_target_message"]

END_OF_FLIGHT = "sitl: end of flight"
#: the plant's stop reasons that are a crash (``sitl.world.crash_reason`` makes them; the launcher and
#: ``fsa`` read them back from ``"<END_OF_FLIGHT> (<reason>)"`` or ``sitl_stats.json``)
CRASHED = "crashed"
NOT_FINITE = "non-finite state"


def is_crash_reason(reason) -> bool:
    """Whether a plant stop reason (str or None) is a crash (:data:`CRASHED`, :data:`NOT_FINITE`)."""
    return bool(reason) and (reason == NOT_FINITE or reason == CRASHED or reason.startswith(CRASHED + ":"))

REF_LAT_DEG = 51.99    # TU Delft CyberZoo, the origin of NED for HIL_STATE_QUATERNION
REF_LON_DEG = 4.377
_R_EARTH = 6378137.0
_RAD_TO_DEG = 180.0 / math.pi                                      # as math.degrees
_LON_SCALE_M = _R_EARTH * math.cos(math.radians(REF_LAT_DEG))
_MG_PER_M_S2 = 1000.0 / 9.80665

#: the IMU sample both ends pass (the plant's IMU model, HIL_SENSOR, the stack's plant link):
#: (IMU_SIZE,) float64, body FRD, the gyro (rad/s) then the specific force (m/s^2)
IMU_GYRO = slice(0, 3)
IMU_ACCEL = slice(3, 6)
IMU_SIZE = 6
_I_GYRO, _I_ACCEL = IMU_GYRO.start, IMU_ACCEL.start

# wire positions of the fields the kernels below fill or read, from the messages' layouts
_MOCAP = layout(mavlink.MAVLink_att_pos_mocap_message).index
_M_TIME, _M_Q, _M_X, _M_COV = (_MOCAP[n].start for n in ("time_usec", "q", "x", "covariance"))
_SENSOR = layout(mavlink.MAVLink_hil_sensor_message).index
_S_TIME, _S_ACC, _S_GYRO, _S_MAG, _S_PRESSURE, _S_DIFF_PRESSURE, _S_PRESSURE_ALT, _S_TEMPERATURE, _S_FIELDS, _S_ID = (
    _SENSOR[n].start for n in ("time_usec", "xacc", "xgyro", "xmag", "abs_pressure", "diff_pressure", "pressure_alt",
                               "temperature", "fields_updated", "id"))
_STATE = layout(mavlink.MAVLink_hil_state_quaternion_message).index
_H_TIME, _H_Q, _H_RATES, _H_LAT, _H_LON, _H_ALT, _H_VEL, _H_IAS, _H_TAS, _H_ACC = (
    _STATE[n].start for n in ("time_usec", "attitude_quaternion", "rollspeed", "lat", "lon", "alt", "vx",
                              "ind_airspeed", "true_airspeed", "xacc"))


@njit(cache=True)
def controls_from_speeds(w_cmd, w_min, w_max, out):
    """HIL_ACTUATOR_CONTROLS ``controls[0:4]`` into ``out`` (4,) from rotor-speed commands (4,),
    rad/s."""
    for i in range(4):
        out[i] = min(max((w_cmd[i] - w_min) / (w_max - w_min), 0.0), 1.0)


@njit(cache=True)
def speeds_from_controls(controls, w_min, w_max, out):
    """Rotor-speed commands, rad/s, into ``out`` (4,) from HIL_ACTUATOR_CONTROLS ``controls``
    (its first 4 values); False, with ``out`` untouched, if one of them is not finite."""
    for i in range(4):
        if not math.isfinite(controls[i]):
            return False
    for i in range(4):
        out[i] = w_min + min(max(controls[i], 0.0), 1.0) * (w_max - w_min)
    return True


@njit(cache=True)
def esc_rpm_into(speeds_rad_s, out):
    """ESC_TELEMETRY_1_TO_4 ``rpm`` values (uint16, as floats) into ``out`` (4,) of the
    measured rotor speeds ``speeds_rad_s`` (4,), rad/s: whole rpm, clipped to [0, 65535]."""
    for i in range(4):
        out[i] = max(0.0, min(65535.0, np.rint(speeds_rad_s[i] * 60.0 / (2.0 * math.pi))))


def esc_rpm(speeds_rad_s) -> list:
    """ESC_TELEMETRY_1_TO_4 ``rpm`` values (uint16) of rotor speeds in rad/s."""
    out = np.empty(4)
    esc_rpm_into(np.asarray(speeds_rad_s, dtype=float), out)
    return [int(v) for v in out]


@njit(cache=True)
def _latlon_deg(x_m, y_m):
    """(lat, lon), deg, of a NED offset from the reference point (flat earth)."""
    return REF_LAT_DEG + (x_m / _R_EARTH) * _RAD_TO_DEG, REF_LON_DEG + (y_m / _LON_SCALE_M) * _RAD_TO_DEG


@njit(cache=True)
def att_pos_mocap_values(t_capture_us, q, p, values):
    """ATT_POS_MOCAP values in wire order into ``values`` (29,): capture time, q (w, x, y, z;
    body FRD -> NED), NED position, m; covariance unknown (NaN first, then zeros)."""
    values[_M_TIME] = t_capture_us
    values[_M_Q:_M_Q + 4] = q
    values[_M_X:_M_X + 3] = p
    values[_M_COV] = np.nan
    values[_M_COV + 1:] = 0.0


@njit(cache=True)
def pose_from_att_pos_mocap(values, q, p):
    """The inverse of :func:`att_pos_mocap_values`: q (4,) and NED position (3,) from
    ATT_POS_MOCAP values; False (``q``, ``p`` then meaningless) unless all are finite and
    ``|q|`` is within 0.01 of 1."""
    n2 = 0.0
    for i in range(4):
        q[i] = values[_M_Q + i]
        n2 += q[i] * q[i]
        if not math.isfinite(q[i]):
            return False
    for i in range(3):
        p[i] = values[_M_X + i]
        if not math.isfinite(p[i]):
            return False
    return abs(math.sqrt(n2) - 1.0) < 0.01


IMU_REFUSED, IMU_REPEAT = -1, -2          # imu_from_hil_sensor: not a new sample


@njit(cache=True)
def imu_from_hil_sensor(values, repeat_us, imu):
    """The inverse of :func:`hil_sensor_values`: the IMU sample (``IMU_GYRO``, ``IMU_ACCEL``) into
    ``imu`` (IMU_SIZE,) from HIL_SENSOR values. Returns the sample time, us, or, with ``imu``
    untouched, IMU_REFUSED (a value not finite) or IMU_REPEAT (the time is ``repeat_us``)."""
    for i in range(3):
        if not (math.isfinite(values[_S_ACC + i]) and math.isfinite(values[_S_GYRO + i])):
            return IMU_REFUSED
    t_us = np.int64(values[_S_TIME])
    if t_us == repeat_us:
        return IMU_REPEAT
    for i in range(3):
        imu[_I_GYRO + i] = values[_S_GYRO + i]
        imu[_I_ACCEL + i] = values[_S_ACC + i]
    return t_us


def ned_to_latlon(x_m: float, y_m: float):
    """(lat, lon) in degE7 of a NED offset from the reference point (flat earth)."""
    lat, lon = _latlon_deg(x_m, y_m)
    return int(round(lat * 1e7)), int(round(lon * 1e7))


@njit(cache=True)
def hil_state_values(t_us, position_ned_m, velocity_ned_m_s, q, rates_rad_s, specific_force_m_s2, values):
    """HIL_STATE_QUATERNION values in wire order (``flightstack.mavlink.wire``) into ``values``
    (18,): the true position (3,), NED, m (lat/lon about the reference point, alt = -z), the
    velocity (3,), NED, m/s (cm/s), the attitude q (4,; w, x, y, z, body FRD -> NED), the body
    rates (3,), rad/s, and the specific force (3,), m/s^2, body FRD (mG); airspeeds 0."""
    values[_H_TIME] = t_us
    for i in range(4):
        values[_H_Q + i] = q[i]                   # attitude_quaternion
    for i in range(3):
        values[_H_RATES + i] = rates_rad_s[i]     # rollspeed, pitchspeed, yawspeed
    lat, lon = _latlon_deg(position_ned_m[0], position_ned_m[1])
    values[_H_LAT] = np.rint(lat * 1e7)
    values[_H_LON] = np.rint(lon * 1e7)
    values[_H_ALT] = np.rint(-position_ned_m[2] * 1000.0)     # alt, mm
    for i in range(3):
        values[_H_VEL + i] = np.rint(velocity_ned_m_s[i] * 100.0)  # vx, vy, vz, cm/s
    values[_H_IAS] = 0.0
    values[_H_TAS] = 0.0
    for i in range(3):                            # xacc, yacc, zacc, mG
        values[_H_ACC + i] = max(-32768.0, min(32767.0, np.rint(specific_force_m_s2[i] * _MG_PER_M_S2)))


@njit(cache=True)
def hil_sensor_values(t_us, imu, values):
    """HIL_SENSOR values in wire order into ``values`` (16,): ``imu`` the IMU sample (``IMU_GYRO``,
    ``IMU_ACCEL``); no magnetometer, 1013.25 hPa, 20 degC; fields_updated 0x3F."""
    values[_S_TIME] = t_us
    for i in range(3):
        values[_S_ACC + i] = imu[_I_ACCEL + i]    # xacc, yacc, zacc
        values[_S_GYRO + i] = imu[_I_GYRO + i]    # xgyro, ygyro, zgyro
        values[_S_MAG + i] = 0.0
    values[_S_PRESSURE] = 1013.25
    values[_S_DIFF_PRESSURE] = 0.0
    values[_S_PRESSURE_ALT] = 0.0
    values[_S_TEMPERATURE] = 20.0
    values[_S_FIELDS] = 0x3F
    values[_S_ID] = 0.0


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


#: POSITION_TARGET_LOCAL_NED's rate while a position is flown, Hz: streamed to ground stations (their
#: default, MAV_CMD_SET_MESSAGE_INTERVAL changes it) and written to the flight log
POSITION_TARGET_RATE_HZ = 10.0
#: its type_mask: the position and yaw set, velocity, acceleration and yaw rate ignored
#: (POSITION_TARGET_TYPEMASK bits); z ignored too while LAND descends
_POSITION_ONLY = (mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
                  | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
                  | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
                  | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)


def position_target_message(target, t_s: float):
    """POSITION_TARGET_LOCAL_NED of the position controller's target ``(p_c NED m, psi_c rad,
    height_held)`` (``flightstack.modes.Modes.position_setpoint``) at flight time ``t_s``; None
    for no target (no position flown)."""
    if target is None:
        return None
    p, psi, height_held = target
    mask = _POSITION_ONLY | (0 if height_held else mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE)
    return mavlink.MAVLink_position_target_local_ned_message(
        int(t_s * 1000) & 0xFFFFFFFF, mavlink.MAV_FRAME_LOCAL_NED, mask, float(p[0]), float(p[1]), float(p[2]),
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(psi), 0.0)
