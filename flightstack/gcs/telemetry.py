"""What the ground-station link reports: each telemetry message, built from the vehicle view.

- SYS_STATUS: the sensors present, enabled and healthy as MAVSDK and QGroundControl read them:
  the gyro and the accelerometer (the IMU), the mocap pose as VISION_POSITION (unhealthy when
  older than ``failsafe.mocap_timeout_s``), the ESC telemetry as MOTOR_OUTPUTS (unhealthy while
  the actuator model stands in), and MAV_SYS_STATUS_PREARM_CHECK, healthy while the pre-arm
  checks pass (``flightstack.modes.Modes.prearm_failure``) and while armed. No magnetometer, no
  GPS: none is reported.
- HOME_POSITION: home in the local frame (x, y, z, NED m) and as latitude, longitude and altitude
  about the reference point of the local frame (``flightstack.mavlink.messages.ned_to_latlon``,
  altitude -z); none before the first position fix.
- EXTENDED_SYS_STATE: the landed state (``flightstack.modes.Modes.landed_state``), no VTOL state.
- AUTOPILOT_VERSION: :data:`CAPABILITIES`, what the vehicle supports: MAVLink 2, COMMAND_INT,
  parameters as floats (integers C-cast), SET_ATTITUDE_TARGET and SET_POSITION_TARGET_LOCAL_NED;
  not missions, not MAVLink FTP.
- the attitude, position, command, rotor and controller-internals streams.

Every message carries the vehicle's flight time (simulated time in lockstep).
"""
from __future__ import annotations

from flightstack.frames import euler_to_quat
from flightstack.mavlink.messages import POSITION_TARGET_RATE_HZ, esc_rpm, ned_to_latlon, position_target_message
from flightstack.mavlink.protocol import mavlink

__all__ = ["DEFAULT_RATES_HZ", "CAPABILITIES", "SENSORS", "telemetry_message", "autopilot_version_message"]

#: message id -> default rate (Hz); 0: on request only
DEFAULT_RATES_HZ = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,    # and at once when the landed state changes
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.5,         # and at once when home is set
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET: 50.0,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: POSITION_TARGET_RATE_HZ,   # only while a position is flown
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
    mavlink.MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4: 10.0,
    mavlink.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY: 0.0,     # the controller internals: off until asked
}
#: AUTOPILOT_VERSION capabilities: what the vehicle really supports
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)
#: SYS_STATUS sensors present and enabled (PREARM_CHECK: the pre-arm checks as one "sensor")
SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
           | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
FLIGHT_SW_VERSION = 0x00010000      # 0.1.0 (major, minor, patch, release type in the four bytes)


def autopilot_version_message(system_id: int):
    """AUTOPILOT_VERSION: :data:`CAPABILITIES`, the software version, ``uid`` the system id."""
    return mavlink.MAVLink_autopilot_version_message(CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8,
                                                     [0] * 8, 0, 0, system_id)


def _sys_status(v, t_s: float, mocap_timeout_s: float, errors_comm: int):
    healthy = SENSORS
    if v.mocap_age_s(t_s) > mocap_timeout_s:
        healthy &= ~mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION
    if v.esc_telemetry_lost:
        healthy &= ~mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    if not v.modes.armed and v.prearm_failure():
        healthy &= ~mavlink.MAV_SYS_STATUS_PREARM_CHECK
    return mavlink.MAVLink_sys_status_message(SENSORS, SENSORS, healthy, 0, 0xFFFF, -1, -1, 0, errors_comm % 65536,
                                              0, 0, 0, 0)


def _home_position(v, t_s: float):
    home = v.home_ned_m
    if home is None:
        return None
    x, y, z = (float(c) for c in home)
    lat, lon = ned_to_latlon(x, y)
    return mavlink.MAVLink_home_position_message(lat, lon, int(round(-z * 1000.0)), x, y, z, [1.0, 0.0, 0.0, 0.0],
                                                 0.0, 0.0, 0.0, int(t_s * 1e6))


def telemetry_message(v, mid: int, t_s: float, mocap_timeout_s: float, errors_comm: int = 0):
    """Message ``mid`` of the vehicle view ``v`` (``flightstack.vehicle.VehicleView``) at flight
    time ``t_s``, or None (not a telemetry message, or HOME_POSITION before the first fix).
    ``mocap_timeout_s``: the age at which the mocap is unhealthy; ``errors_comm``: the link's
    refused packets (SYS_STATUS)."""
    ms = int(t_s * 1000) & 0xFFFFFFFF
    if mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
        return v.heartbeat()
    if mid == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
        return _sys_status(v, t_s, mocap_timeout_s, errors_comm)
    if mid == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
        return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, v.landed_state)
    if mid == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
        return _home_position(v, t_s)
    if mid == mavlink.MAVLINK_MSG_ID_ATTITUDE:
        e, w = v.euler_rad, v.body_rates_rad_s
        return mavlink.MAVLink_attitude_message(ms, float(e[0]), float(e[1]), float(e[2]),
                                                float(w[0]), float(w[1]), float(w[2]))
    if mid == mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
        q, w = v.quaternion, v.body_rates_rad_s
        return mavlink.MAVLink_attitude_quaternion_message(ms, float(q[0]), float(q[1]), float(q[2]), float(q[3]),
                                                           float(w[0]), float(w[1]), float(w[2]))
    if mid == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        p, vel = v.position_ned_m, v.velocity_ned_m_s
        return mavlink.MAVLink_local_position_ned_message(ms, *(float(x) for x in p), *(float(x) for x in vel))
    if mid == mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET:
        oc = v.rate_command_rad_s
        thrust = float(min(max(v.thrust_command_m_s2 / (4.0 * v.gravity_m_s2), 0.0), 1.0))   # T_c/m over 4 g
        return mavlink.MAVLink_attitude_target_message(ms, 0, euler_to_quat(*v.attitude_command_rad).tolist(),
                                                       float(oc[0]), float(oc[1]), float(oc[2]), thrust)
    if mid == mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED:    # None in MISSION, ATTITUDE...
        return position_target_message(v.position_setpoint, t_s)
    if mid == mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW:
        w_min, w_max = v.rotor_speed_range
        pwm = [int(1000 + 1000 * min(max((wi - w_min) / (w_max - w_min), 0.0), 1.0))
               for wi in v.rotor_speed_commands_rad_s]
        return mavlink.MAVLink_servo_output_raw_message(int(t_s * 1e6) & 0xFFFFFFFF, 0, *pwm, 0, 0, 0, 0)
    if mid == mavlink.MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4:
        return mavlink.MAVLink_esc_telemetry_1_to_4_message([0] * 4, [0] * 4, [0] * 4, [0] * 4,
                                                            esc_rpm(v.rotor_speeds_rad_s), [0] * 4)
    if mid == mavlink.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY:        # the tick's FCS record
        return v.record.message()
    return None
