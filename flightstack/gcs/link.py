"""The ground-station link: a vehicle as ground stations expect it.

A separate MAVLink UDP endpoint of the flight stack. It sends, from component 1
(MAV_COMP_ID_AUTOPILOT1): HEARTBEAT at 1 Hz (MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_GENERIC, armed and
custom-mode flags, ``custom_mode`` = the stack's mode, system status), SYS_STATUS with sensor
health (gyro, accelerometer, mocap as VISION_POSITION, the ESC telemetry as MOTOR_OUTPUTS), and
ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, ATTITUDE_TARGET, SERVO_OUTPUT_RAW and
ESC_TELEMETRY_1_TO_4 at default rates that MAV_CMD_SET_MESSAGE_INTERVAL changes, and on request
(SET_MESSAGE_INTERVAL of DEBUG_FLOAT_ARRAY, up to the loop rate) the controller internals as the
stack logs them (the FCS record, ``flightstack.mavlink.fcs``); STATUSTEXT for
every event. It answers every COMMAND_LONG with a COMMAND_ACK (ACCEPTED, DENIED with a STATUSTEXT
saying why, or UNSUPPORTED): SET_MESSAGE_INTERVAL (511), REQUEST_MESSAGE (512, AUTOPILOT_VERSION or
a stream), PREFLIGHT_STORAGE (245, write the parameters to a file), COMPONENT_ARM_DISARM (400, with
the pre-arm checks of ``flightstack.modes``), DO_SET_MODE (176, custom modes), NAV_TAKEOFF (22,
param7 height), NAV_LAND (21) and INJECT_FAILURE (420, relayed to the plant). SET_MODE (11) is
obeyed too. Streams are timed on the stack's clock (simulated time in lockstep).

Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED with a position (type_mask
bits 0-2 clear; velocity bits 3-5 clear: velocity feed-forward; bit 10 clear: yaw) and
SET_ATTITUDE_TARGET with an attitude (bit 7 clear) and, unless bit 6 is set, ``thrust`` in [0, 1]
read as a climb-rate stick: 0.5 holds the height, 0 and 1 descend and climb at
``position_control.max_climb_m_s``. Anything else is refused and counted.

Sensor messages arriving here are never used: only the plant link feeds the estimator; they are
counted.

The link talks to the modes' public API (``flightstack.modes.Modes``), to a read-only view of the
vehicle (``flightstack.vehicle.VehicleView``), to the parameter service and store
(``flightstack.gcs.parameters``, ``flightstack.parameter_store``) and to the flight's events
(``flightstack.vehicle.FlightEvents``); a fault goes to the plant through the ``relay_fault`` it
is given.
"""
from __future__ import annotations

import math
import struct

import numpy as np

from flightstack.frames import euler_to_quat, quat_to_euler
from flightstack.modes import FORCE_DISARM
from flightstack.mavlink.signing import Signing
from flightstack.mavlink.udp import MavUdp, mavlink
from flightstack.mavlink.messages import esc_rpm

__all__ = ["DEFAULT_RATES_HZ", "GroundStationLink"]

#: message id -> default rate (Hz)
DEFAULT_RATES_HZ = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET: 50.0,
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
    mavlink.MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4: 10.0,
    mavlink.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY: 0.0,     # the controller internals: off until asked
}
#: command -> the params read as integers (they must be finite)
_INT_PARAMS = {mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: (1,), mavlink.MAV_CMD_PREFLIGHT_STORAGE: (1,),
               mavlink.MAV_CMD_REQUEST_MESSAGE: (1,), mavlink.MAV_CMD_COMPONENT_ARM_DISARM: (1, 2),
               mavlink.MAV_CMD_DO_SET_MODE: (1, 2), mavlink.MAV_CMD_INJECT_FAILURE: (1, 2, 3)}
_SENSOR_IDS = {mavlink.MAVLINK_MSG_ID_HIL_SENSOR, mavlink.MAVLINK_MSG_ID_ATT_POS_MOCAP,
               mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, mavlink.MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4}
_HEALTH_BITS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                | mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)


class GroundStationLink:
    """Ground-station endpoint of a flight stack.

    Parameters
    ----------
    peer : (host, port) of the ground station (14550 by convention)
    vehicle : ``flightstack.vehicle.VehicleView``, what is reported
    modes : ``flightstack.modes.Modes``, what the vehicle commands change
    parameters : ``flightstack.gcs.parameters.ParameterTable``, the parameter microservice
    store : ``flightstack.parameter_store.ParameterStore``, the values in force (its settings are
        read live; PREFLIGHT_STORAGE saves it)
    events : ``flightstack.vehicle.FlightEvents``; relay_fault : ``(rotor, mu, at_s)`` to the plant
    bind : (host, port) of this endpoint, or None for any free port
    signing_key : 32-byte MAVLink 2 signing key, or None (unsigned)
    """

    def __init__(self, peer, *, vehicle, modes, parameters, store, events, relay_fault, bind=None,
                 signing_key: bytes | None = None):
        self.vehicle, self.modes, self.parameters, self.store = vehicle, modes, parameters, store
        self.events, self.relay_fault = events, relay_fault
        self.link = MavUdp(bind, peer, store.settings["stack"]["system_id"], mavlink.MAV_COMP_ID_AUTOPILOT1,
                           signing=Signing(signing_key, link_id=2) if signing_key else None)
        self.interval_s = {mid: 1.0 / hz if hz > 0 else math.inf for mid, hz in DEFAULT_RATES_HZ.items()}
        self.next_due = {mid: 0.0 for mid in self.interval_s}
        self.sensor_spoofs = 0
        self.commands = 0
        self._param_queue: list = []          # indices still to stream after PARAM_REQUEST_LIST
        self.param_sets = 0
        self.param_refused = 0
        self.refused_commands = 0
        self.setpoints = 0
        self.setpoints_refused = 0

    @property
    def _settings(self) -> dict:
        return self.store.settings

    def send_heartbeat(self) -> None:
        self.link.send(self.vehicle.heartbeat())

    def stats(self) -> dict:
        """The link's counters for the run summary."""
        return {"link": self.link.stats.as_dict(), "kernel_drops": self.link.kernel_drops(), "commands": self.commands,
                "sensor_messages_ignored": self.sensor_spoofs, "param_sets": self.param_sets,
                "param_refused": self.param_refused, "refused_commands": self.refused_commands,
                "setpoints": self.setpoints, "setpoints_refused": self.setpoints_refused}

    # ------------------------------------------------------------------ telemetry
    def _message(self, mid: int, t_s: float):
        v = self.vehicle
        ms = int(t_s * 1000) & 0xFFFFFFFF
        if mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return v.heartbeat()
        if mid == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
            healthy = _HEALTH_BITS
            if v.mocap_age_s(t_s) > self._settings["failsafe"]["mocap_timeout_s"]:
                healthy &= ~mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION
            if v.esc_telemetry_lost:
                healthy &= ~mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
            return mavlink.MAVLink_sys_status_message(_HEALTH_BITS, _HEALTH_BITS, healthy, 0, 0xFFFF, -1, -1, 0,
                                                      self.link.stats.refused() % 65536, 0, 0, 0, 0)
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

    # ------------------------------------------------------------------ commands
    def _ack(self, command: int, result: int, m) -> None:
        self.link.send(mavlink.MAVLink_command_ack_message(command, result, 0, 0, m.get_srcSystem(),
                                                          m.get_srcComponent()))

    def _deny(self, m, why: str, t_s: float) -> None:
        """A vehicle command refused: COMMAND_ACK DENIED, counted, and a STATUSTEXT saying why."""
        self._ack(m.command, mavlink.MAV_RESULT_DENIED, m)
        self.refused_commands += 1
        self.events.say(mavlink.MAV_SEVERITY_WARNING, why, t_s)

    def _command(self, m, t_s: float) -> None:
        self.commands += 1
        if not self._for_us(m):
            return                                            # not for us: no answer (MAVLink rule)
        c = m.command
        own = self._settings["stack"]["system_id"]
        if any(not math.isfinite(getattr(m, f"param{i}")) for i in _INT_PARAMS.get(c, ())):
            self._deny(m, f"command {c} refused: param not finite", t_s)   # NaN or inf where a number is needed
            return
        if c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            mid, us = int(m.param1), m.param2
            if mid not in self.interval_s or not math.isfinite(us):
                self._ack(c, mavlink.MAV_RESULT_DENIED, m)
                return
            if us == -1:
                self.interval_s[mid] = math.inf               # stop the stream
            elif us == 0:
                hz = DEFAULT_RATES_HZ[mid]
                self.interval_s[mid] = 1.0 / hz if hz > 0 else math.inf
            elif us > 0:
                self.interval_s[mid] = max(us * 1e-6, self.vehicle.period_s)   # at most the loop rate
            else:
                self._ack(c, mavlink.MAV_RESULT_DENIED, m)
                return
            self.next_due[mid] = t_s
            self._ack(c, mavlink.MAV_RESULT_ACCEPTED, m)
        elif c == mavlink.MAV_CMD_PREFLIGHT_STORAGE:
            if int(m.param1) == 1:                            # write the parameters to a file
                try:
                    path = self.store.save()
                except OSError as exc:
                    self._ack(c, mavlink.MAV_RESULT_FAILED, m)
                    self.events.say(mavlink.MAV_SEVERITY_ERROR, f"param save failed: {exc.strerror}", t_s)
                    return
                self._ack(c, mavlink.MAV_RESULT_ACCEPTED, m)
                self.events.say(mavlink.MAV_SEVERITY_INFO, f"params saved: {path.name}", t_s)
            else:
                self._ack(c, mavlink.MAV_RESULT_UNSUPPORTED, m)
        elif c == mavlink.MAV_CMD_REQUEST_MESSAGE and int(m.param1) == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self._ack(c, mavlink.MAV_RESULT_ACCEPTED, m)
            cap = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                   | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                   | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
            self.link.send(mavlink.MAVLink_autopilot_version_message(cap, 0x00010000, 0, 0, 0, [0] * 8, [0] * 8,
                                                                     [0] * 8, 0, 0, own))
        elif c == mavlink.MAV_CMD_REQUEST_MESSAGE and int(m.param1) in self.interval_s:
            self._ack(c, mavlink.MAV_RESULT_ACCEPTED, m)
            self.link.send(self._message(int(m.param1), t_s))
        elif c in self._VEHICLE_COMMANDS:
            ok, why = self._VEHICLE_COMMANDS[c](self, m)
            if ok:
                self._ack(c, mavlink.MAV_RESULT_ACCEPTED, m)
            else:
                self._deny(m, why, t_s)
        else:
            self._ack(c, mavlink.MAV_RESULT_UNSUPPORTED, m)

    # vehicle commands: each returns (accepted, reason); the Modes decide
    def _arm(self, m):
        v = self.vehicle
        return self.modes.arm(m.param1 >= 0.5, int(m.param2) == FORCE_DISARM, v.health(), v.measurement,
                              v.position_ned_m, v.velocity_ned_m_s)

    def _set_mode(self, m):
        if not int(m.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return False, "mode refused: only custom modes (base flag 1)"
        return self.modes.set_mode(int(m.param2), self.vehicle.measurement, self.vehicle.position_ned_m)

    def _takeoff(self, m):
        return self.modes.takeoff(m.param7, self.vehicle.measurement, self.vehicle.position_ned_m)

    def _land(self, m):
        return self.modes.land(self.vehicle.measurement, self.vehicle.position_ned_m)

    def _inject_failure(self, m):
        """MAV_CMD_INJECT_FAILURE on a motor: param1 FAILURE_UNIT_SYSTEM_MOTOR, param2 the failure
        type (OK: mu = 1; OFF: mu = 0; any other with param4: mu = param4), param3 the rotor 1..4
        (0: all), param4 the remaining effectiveness mu in [0, 1], param5 the flight time (s) at
        which it starts, 0 or past: now (params 4 and 5: this project's convention)."""
        if int(m.param1) != mavlink.FAILURE_UNIT_SYSTEM_MOTOR:
            return False, "fault refused: only motors (param1 101)"
        rotor, kind, mu = int(m.param3), int(m.param2), m.param4
        if not 0 <= rotor <= 4:
            return False, f"fault refused: rotor {rotor} (0 all, 1..4)"
        if kind == mavlink.FAILURE_TYPE_OK:
            mu = 1.0
        elif kind == mavlink.FAILURE_TYPE_OFF and not math.isfinite(mu):
            mu = 0.0
        if not (math.isfinite(mu) and 0.0 <= mu <= 1.0):
            return False, "fault refused: param4 (mu) not in [0, 1]"
        at_s = m.param5 if math.isfinite(m.param5) and m.param5 > 0.0 else 0.0
        self.relay_fault(rotor, float(mu), float(at_s))
        return True, ""

    _VEHICLE_COMMANDS = {
        mavlink.MAV_CMD_COMPONENT_ARM_DISARM: _arm,
        mavlink.MAV_CMD_DO_SET_MODE: _set_mode,
        mavlink.MAV_CMD_NAV_TAKEOFF: _takeoff,
        mavlink.MAV_CMD_NAV_LAND: _land,
        mavlink.MAV_CMD_INJECT_FAILURE: _inject_failure,
    }

    def _set_mode_message(self, m, t_s: float) -> None:
        """SET_MODE (deprecated, still sent by some ground stations): like MAV_CMD_DO_SET_MODE, no ACK."""
        if m.target_system not in (0, self._settings["stack"]["system_id"]):
            return
        ok, why = (self.modes.set_mode(int(m.custom_mode), self.vehicle.measurement, self.vehicle.position_ned_m)
                   if m.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else
                   (False, "mode refused: only custom modes (base flag 1)"))
        if not ok:
            self.refused_commands += 1
            self.events.say(mavlink.MAV_SEVERITY_WARNING, why, t_s)

    def _offboard(self, m) -> None:
        """SET_POSITION_TARGET_LOCAL_NED and SET_ATTITUDE_TARGET (see module docstring)."""
        if not self._for_us(m):
            return
        modes = self.modes
        if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            mask = m.type_mask
            if m.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED or mask & 0b111:
                self.setpoints_refused += 1                   # needs a position in LOCAL_NED
                return
            p = (m.x, m.y, m.z)
            v = (0.0, 0.0, 0.0) if mask & 0b111000 else (m.vx, m.vy, m.vz)
            yaw = math.nan if mask & 1024 else m.yaw
            if not all(math.isfinite(x) for x in p + v):
                self.setpoints_refused += 1
                return
            modes.position_target(p, v, yaw)
        else:
            use_thrust = not m.type_mask & 64
            if m.type_mask & 128 or not all(map(math.isfinite, m.q)) or (use_thrust and not math.isfinite(m.thrust)) \
                    or abs(math.sqrt(sum(c * c for c in m.q)) - 1.0) > 0.01:
                self.setpoints_refused += 1                   # needs a finite unit quaternion
                return
            euler = np.empty(3)
            quat_to_euler(np.array(m.q, dtype=float), euler)
            climb = 0.0 if not use_thrust else \
                (min(max(m.thrust, 0.0), 1.0) - 0.5) * 2.0 * self._settings["position_control"]["max_climb_m_s"]
            modes.attitude_target(euler, climb)
        self.setpoints += 1

    def _for_us(self, m) -> bool:
        own = self._settings["stack"]["system_id"]
        return m.target_system in (0, own) and m.target_component in (0, mavlink.MAV_COMP_ID_AUTOPILOT1)

    def _parameter(self, m, t_s: float) -> None:
        """The parameter microservice: list, read by index or name, set with echo."""
        if not self._for_us(m):
            return
        t = m.get_type()
        if t == "PARAM_REQUEST_LIST":
            self._param_queue = list(range(len(self.parameters)))
            return
        name = m.param_id if isinstance(m.param_id, str) else bytes(m.param_id).decode(errors="replace")
        name = name.rstrip("\x00")
        if t == "PARAM_REQUEST_READ":
            i = m.param_index if m.param_index >= 0 else self.parameters.by_name.get(name)
            if i is not None and 0 <= i < len(self.parameters):
                self.link.send(self.parameters.value_message(i))
            return
        self.param_sets += 1
        i, why = self.parameters.set(name, float(m.param_value), m.param_type, self.modes.armed)
        if why is not None:
            self.param_refused += 1
            self.events.say(mavlink.MAV_SEVERITY_WARNING, why, t_s)
        if i is not None:
            echo = self.parameters.value_message(i)
            self.link.send(echo)
            if why is None:                                    # the change is in the flight log
                self.events.note(f"param {name} = {echo.param_value:g}", t_s, logged=echo)

    # ------------------------------------------------------------------ the task
    def tick(self, t_s: float) -> None:
        """Handle ground-station input within its budget (``input.gcs_*``) and send the streams
        that are due (a loop-rate task)."""
        budget, cfg = self.link.budget, self._settings["input"]
        budget.max_packets, budget.max_s = int(cfg["gcs_max_packets"]), cfg["gcs_max_s"]
        if self.link.wait(0.0):
            for m in self.link.receive():
                try:
                    self._handle(m, t_s)
                except (ValueError, OverflowError, TypeError, struct.error) as exc:   # refused: one
                    self.events.say(mavlink.MAV_SEVERITY_WARNING,                     # message never
                                    f"{m.get_type()} refused: {str(exc)[:60]}", t_s)  # stops the loop
        self._streams(t_s)

    def _handle(self, m, t_s: float) -> None:
        """One message from the ground station."""
        mid = m.get_msgId()
        if mid in _SENSOR_IDS:
            self.sensor_spoofs += 1                            # sensors come from the plant link only
        elif mid == mavlink.MAVLINK_MSG_ID_COMMAND_LONG:
            self._command(m, t_s)
        elif mid in (mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
                     mavlink.MAVLINK_MSG_ID_PARAM_SET):
            self._parameter(m, t_s)
        elif mid in (mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED, mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET):
            self._offboard(m)
        elif mid == mavlink.MAVLINK_MSG_ID_SET_MODE:
            self._set_mode_message(m, t_s)

    def _streams(self, t_s: float) -> None:
        """Parameters still to list, and the telemetry streams that are due."""
        if self._param_queue:                                  # paced: a few per tick
            batch, self._param_queue = self._param_queue[:8], self._param_queue[8:]
            self.link.send(*(self.parameters.value_message(i) for i in batch))
        due = [mid for mid, t in self.next_due.items() if t_s + 1e-6 >= t]   # stamps are whole us
        msgs = []
        for mid in due:
            self.next_due[mid] = (self.next_due[mid] + self.interval_s[mid]
                                  if t_s - self.next_due[mid] < self.interval_s[mid] else t_s + self.interval_s[mid])
            if np.isfinite(self.interval_s[mid]):
                msg = self._message(mid, t_s)
                if msg is not None:
                    msgs.append(msg)
        if msgs:
            self.link.send(*msgs)

    def close(self) -> None:
        self.link.close()
