"""The flight-stack process: ``flightstack run``.

Talks MAVLink to the plant (``sitl run``) over UDP and sees only what a Bebop 2 would give it:
the IMU (HIL_SENSOR), mocap poses over Wi-Fi (ATT_POS_MOCAP) and ESC rotor speeds. Each tick
(512 Hz): estimation (INS with delayed-mocap correction; wash-out Omega_dot_0 and synchronised u0
inside ``control_step``) -> mode logic and failsafes -> the same ``FlightController`` as the
in-process runner -> HIL_ACTUATOR_CONTROLS.

Lockstep (default): every HIL_SENSOR is answered before the plant steps; the clock is the plant's.
Real time (``--realtime``): a wall-clock loop at the loop rate uses the newest IMU sample.

Modes, arming, take-off and landing, offboard setpoints and the failsafes that land the vehicle
are ``flightstack.modes`` (a pure state machine this process feeds every tick); the
ground-station link is ``flightstack.gcs.link``. In real time, IMU silence sends the motors to a
safe state.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

from flightstack.config import load_controller, load_scenario, load_stack
from flightstack.control.model import build_controller_params
from flightstack.control.setpoints import setpoints_on_grid
from flightstack.frames import RPM_TO_RAD_S
from flightstack.estimation.ins import Ins, fill_measurement
from flightstack.jit import bound_kernel
from flightstack.mavlink.signing import Signing, load_signing_key
from flightstack.mavlink.tlog import TlogWriter
from flightstack.mavlink.udp import MavUdp, mavlink
from flightstack.runtime import LOG_EPOCH_UNIX_S, loop_process, parse_address, start_or_report, write_text_atomic
from flightstack.gcs.parameters import ParameterTable
from flightstack.mavlink.protocol import layout
from flightstack.mavlink.wire import encode_into
from flightstack.mavlink.fcs import DEBUG_LAYOUT, DEBUG_NAME
from flightstack.mavlink.messages import (END_OF_FLIGHT, controls_from_speeds,
                                        IMU_REFUSED, imu_from_hil_sensor, pose_from_att_pos_mocap,
                                        statustext_messages)
from flightstack.loop import LockstepClock, PeriodMeter, Scheduler, WallClock, pin_to_cpu
from flightstack.modes import FAILSAFE, LANDED, Modes
from flightstack.params import ParamError, dump_yaml, parse_ks
from flightstack.control.controller import MEAS_SIZE, OUTPUT_FIELDS, FlightController

__all__ = ["FlightStack", "main"]

_ACTUATORS = layout(mavlink.MAVLink_hil_actuator_controls_message)
_ACTUATORS_TABLE, _ACTUATORS_SIZE, _ACTUATORS_ID, _ACTUATORS_EXTRA = (_ACTUATORS.table, _ACTUATORS.size,
                                                                      _ACTUATORS.msg_id, _ACTUATORS.crc_extra)
_DEBUG = layout(mavlink.MAVLink_debug_float_array_message)
_ESC_RPM = layout(mavlink.MAVLink_esc_telemetry_1_to_4_message).index["rpm"]
_SENSOR = layout(mavlink.MAVLink_hil_sensor_message)
MAV_MODE_FLAG_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
MAX_CATCH_UP = 8                  # real time: waiting IMU samples flown one tick each, at most this many (16 ms)


@njit(cache=True)
def rotor_command(w_src, idle, w_min, w_max, u_act, actuator_gain, t_us, lockstep, active, w_cmd, values,
                  buf, seq, system, component):
    """The tick's rotor-speed command and its HIL_ACTUATOR_CONTROLS (wire order: time, flags,
    controls, mode; ``flightstack.mavlink.messages``).

    ``w_cmd`` (4,) = ``w_src`` (the controller's command or the held speeds), rad/s, or ``w_min``
    when ``idle``; the actuator model ``u_act`` (w^2) follows it with ``actuator_gain`` per tick;
    ``values`` (19,) get the time (us), the lockstep flag, the controls and the armed flag
    (``active``: commands count). With ``seq`` >= 0 (``Codec.kernel_sequence``) the packet is
    framed at ``buf`` and its length returned, else 0.
    """
    for i in range(4):
        w_cmd[i] = w_min if idle else w_src[i]
        u_act[i] += actuator_gain * (w_cmd[i] * w_cmd[i] - u_act[i])
    values[0] = t_us
    values[1] = 1.0 if lockstep else 0.0
    controls_from_speeds(w_cmd, w_min, w_max, values[2:6])
    values[-1] = MAV_MODE_FLAG_SAFETY_ARMED if active else 0
    if seq < 0:
        return 0
    return encode_into(buf, _ACTUATORS_TABLE, values, _ACTUATORS_SIZE, seq, system, component, _ACTUATORS_ID,
                       _ACTUATORS_EXTRA)


class FlightStack:
    """One flight-stack instance bound to a plant link.

    Parameters
    ----------
    scenario, controller, stack : names or paths (see ``flightstack.config``)
    plant : (host, port) of the plant process
    log_dir : folder for ``flightstack.tlog`` and ``flightstack_stats.json``
    realtime : bool
    ks : optional K_s override
    bind : (host, port) of the plant-link socket, or None (any free port)
    gcs : (host, port) of the ground station, or None (no ground-station link)
    signing_key : 32-byte MAVLink 2 signing key for both links, or None (unsigned)
    """

    def __init__(self, scenario, controller, stack, plant, log_dir, realtime=False, ks=None, bind=None, gcs=None,
                 signing_key=None):
        self.sc = load_scenario(scenario)
        self.ctrl_cfg = load_controller(controller or self.sc.data["controller"])
        self.cfg = load_stack(stack or self.sc.data["stack"])
        if self.ctrl_cfg["estimation"]["angular_acceleration"] == "ideal":
            raise ParamError(self.ctrl_cfg["_path"], "estimation.angular_acceleration",
                             "'washout' (an ideal angular acceleration is not measurable over MAVLink)",
                             "ideal")
        st = self.cfg["stack"]
        self.rate = st["loop_rate_hz"]
        self.dt = 1.0 / self.rate
        if abs(self.sc.data["scenario"]["control_rate_hz"] - self.rate) > 1e-9:
            raise ParamError(str(self.sc.path), "scenario.control_rate_hz",
                             f"the flight stack's loop rate ({self.rate:g} Hz)",
                             self.sc.data["scenario"]["control_rate_hz"])
        af = self.sc.airframe
        self.controller = FlightController(build_controller_params(
            self.ctrl_cfg, af, self.rate, self.sc.data["model_uncertainty"]["inertia_scale"], ks))
        if ks is not None:                     # the file dict holds the values in force
            self.ctrl_cfg["inner_loop"]["k_s"] = np.array(ks, dtype=float)
        self.g = af["environment"]["gravity_m_s2"]
        self.w_min = af["actuator"]["min_speed_rpm"] * RPM_TO_RAD_S
        self.w_max = af["actuator"]["max_speed_rpm"] * RPM_TO_RAD_S
        self.ins = Ins(self.cfg["estimator"], self.dt, self.g)
        self.realtime = realtime
        self.clock = WallClock(self.rate) if realtime else LockstepClock(LOG_EPOCH_UNIX_S)
        self.meter = PeriodMeter(self.rate)
        self.samples_skipped = 0
        self.duplicate_samples = 0
        self.rejected_values = 0
        self.last_tick_us = -1
        self._answer = b""
        self.clock_offset_us = None
        log_dir = Path(log_dir)
        log_dir.mkdir(parents=True, exist_ok=True)
        self.log_dir = log_dir
        self.tlog = TlogWriter(log_dir / "flightstack.tlog")
        self.link = MavUdp(bind, plant, st["system_id"], mavlink.MAV_COMP_ID_AUTOPILOT1,
                           accept_system=st["plant_system_id"], tlog=self.tlog, clock_us=self.clock.stamp_us,
                           log_only_types=("HIL_STATE_QUATERNION",),     # truth: for the log only
                           hot_types=("HIL_SENSOR", "ATT_POS_MOCAP", "ESC_TELEMETRY_1_TO_4"),
                           signing=Signing(signing_key, link_id=1) if signing_key else None)
        self.signing_key = signing_key     # for the ground-station link; never logged
        # state
        self.engaged = False
        self._faults_pending: list = []     # relayed to the plant, its COMMAND_ACK not seen yet
        self.t = 0.0
        self.last_mocap_t = None
        self.pending_mocap = []
        self.esc_speeds = None
        self.esc_time = -np.inf
        self.esc_fallback = False
        self.u_act = np.full(4, self.w_min ** 2)
        self.meas = np.zeros(MEAS_SIZE)
        self._imu = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -self.g])    # gyro rad/s, accel m/s^2 (FRD)
        self.gyro, self.accel = self._imu[0:3], self._imu[3:6]
        self._imu_from_hil_sensor = bound_kernel(imu_from_hil_sensor, np.zeros(16), 0, self._imu)
        self._pose_from_att_pos_mocap = bound_kernel(pose_from_att_pos_mocap, np.zeros(29), np.zeros(4), np.zeros(3))
        self.imu_time_us = 0
        self.imu_fresh = False
        self.stop_reason = ""
        self.running = True
        self.ticks = 0
        self.events: list = []
        self._warm_up()
        self.last_setpoint = np.zeros(9)
        self.sched = Scheduler(self.rate)
        self.sched.add("control", self.rate, self._control_task)
        self.sched.add("heartbeat", 1.0, self._heartbeat_task)
        self.param_table = ParameterTable(self)     # every tunable value as a MAVLink parameter
        self.gcs = None
        if gcs is not None:                    # the ground-station link (flightstack.gcs.link)
            from flightstack.gcs.link import GroundStationLink
            self.gcs = GroundStationLink(self, gcs)
            self.sched.add("ground station", self.rate, self.gcs.tick)
        self._fill_measurement = bound_kernel(fill_measurement, self.ins.q, self.ins.p, self.ins.v, self.gyro,
                                              self.ins.gyro_bias, self.accel, np.zeros(4), self.meas)
        # the per-tick messages' values (wire order) and kernels (hot lane: flightstack.mavlink.wire)
        self._actuator_values = np.zeros(_ACTUATORS.n_values)
        self._w_cmd = np.zeros(4)
        self._txbuf = np.zeros(300, dtype=np.uint8)
        self._rotor_command = bound_kernel(rotor_command, np.zeros(4), False, 0.0, 1.0, self.u_act, 0.0, 0, True,
                                           True, self._w_cmd, self._actuator_values, self._txbuf, 0, 0, 0)
        self._tick_mark = None
        self._sensor_in = np.zeros(_SENSOR.n_values)       # HIL_SENSOR values of the fast lane
        self._debug_values = np.zeros(_DEBUG.n_values)
        self._debug_values[_DEBUG.index["array_id"]] = 1
        name = _DEBUG.index["name"]
        self._debug_values[name.start:name.start + len(DEBUG_NAME)] = list(DEBUG_NAME)
        self._debug = self._debug_values[_DEBUG.index["data"]]
        # controller outputs copied into the debug array with one fancy-index assignment
        names = ("sigma", "s", "nu_eq", "omega_dot0", "u0", "du", "omega_c", "thrust_c", "u", "u_smc", "saturated")
        self._dbg_dst = np.concatenate([np.arange(DEBUG_LAYOUT[n].start, DEBUG_LAYOUT[n].stop) for n in names])
        self._dbg_src = np.concatenate([np.arange(OUTPUT_FIELDS[n][0].start, OUTPUT_FIELDS[n][0].stop) for n in names])
        # the mission's setpoints on the tick grid (the plant's ticks are multiples of dt)
        n = int(round(self.sc.data["scenario"]["duration_s"] * self.rate)) + 1
        self._mission = setpoints_on_grid(np.arange(n) * self.dt, self.sc.data["commands"])
        self.modes = Modes(self.cfg, self.sc.data["commands"], self._mission, self.dt, self.g)

    def _warm_up(self):
        """Compile (or load from numba's cache) every kernel before the plant is told we exist."""
        scratch = Ins(self.cfg["estimator"], self.dt, self.g)
        scratch.propagate(0.0, np.zeros(3), np.array([0.0, 0.0, -self.g]))
        scratch.mocap(0.0, np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))
        scratch.mocap(0.0, np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))
        fill_measurement(scratch.q, scratch.p, scratch.v, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(4),
                         np.zeros(MEAS_SIZE))
        FlightController(self.params).step(np.zeros(MEAS_SIZE), np.zeros(9))

    def save_controller_file(self) -> Path:
        """Write the parameter files with the values now in force: ``<log>/controller_saved.yaml``
        and ``<log>/flightstack_saved.yaml`` (each loads again with ``flightstack.config`` to the
        same values; the parameter service keeps the loaded file dicts current). Returns the
        controller file's path."""
        path = self.log_dir / "controller_saved.yaml"
        write_text_atomic(path, dump_yaml(self.ctrl_cfg))
        write_text_atomic(self.log_dir / "flightstack_saved.yaml", dump_yaml(self.cfg))
        return path

    @property
    def params(self):
        """The controller's ControllerParams in force (a parameter set may replace the tuple)."""
        return self.controller.params

    @property
    def mode(self) -> int:
        """The flight mode (``flightstack.modes``), as in HEARTBEAT ``custom_mode``."""
        return self.modes.mode

    @property
    def armed(self) -> bool:
        return self.modes.armed

    def health(self) -> dict:
        """Pre-arm health: position fix, mocap fresh, ESC telemetry fresh (booleans)."""
        mocap_ok = self.last_mocap_t is not None and self.t - self.last_mocap_t <= self.cfg["failsafe"]["mocap_timeout_s"]
        return {"fix": self.ins.initialised, "mocap": mocap_ok,
                "esc": self.esc_time > -np.inf and not self.esc_fallback}

    def relay_fault(self, rotor: int, effectiveness: float, at_s: float = 0.0) -> None:
        """Ask the plant to set rotor ``rotor``'s (1..4, 0: all) effectiveness mu from its next
        tick, or from flight time ``at_s`` if later (MAV_CMD_INJECT_FAILURE, param4 = mu,
        param5 = time); the plant's COMMAND_ACK becomes an event."""
        self.link.send(mavlink.MAVLink_command_long_message(
            self.cfg["stack"]["plant_system_id"], mavlink.MAV_COMP_ID_AUTOPILOT1, mavlink.MAV_CMD_INJECT_FAILURE, 0,
            mavlink.FAILURE_UNIT_SYSTEM_MOTOR, mavlink.FAILURE_TYPE_WRONG, rotor, effectiveness, at_s, 0, 0))
        self._faults_pending.append((rotor, effectiveness, at_s))

    # ---------------------------------------------------------------- messages
    def _heartbeat(self):
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        status = mavlink.MAV_STATE_CRITICAL if self.mode == FAILSAFE else (
            mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY)
        return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC,
                                                 base, self.mode, status, 3)

    def statustext(self, severity: int, text: str) -> None:
        """Send a STATUSTEXT (logged) and keep the event for the run summary."""
        self.events.append({"t_s": round(self.t, 6), "text": text})
        for msg in statustext_messages(severity, text):
            self.link.send(msg)
            if getattr(self, "gcs", None) is not None:
                self.gcs.link.send(msg)

    def _heartbeat_task(self, t_s):
        self.link.send(self._heartbeat())

    # ---------------------------------------------------------------- input
    def _dispatch(self, msgs) -> bool:
        """Handle received messages; True if a HIL_SENSOR came in."""
        got_imu = False
        for m in msgs:
            t = m.get_type()
            if t == "HIL_SENSOR":                  # hot lane: codec.Fields
                got_imu = self._imu_sample(m.values, got_imu) or got_imu
            elif t == "ATT_POS_MOCAP":             # hot lane
                q, p = np.empty(4), np.empty(3)
                if not self._pose_from_att_pos_mocap(m.values, q, p):
                    self.rejected_values += 1
                    continue
                self.pending_mocap.append((m.values[0] * 1e-6, q, p))
            elif t == "ESC_TELEMETRY_1_TO_4":      # hot lane
                self.esc_speeds = m.values[_ESC_RPM][:4] * RPM_TO_RAD_S
                if self.esc_time == -np.inf:
                    self.u_act[:] = self.esc_speeds ** 2    # the actuator model starts where the rotors are
                self.esc_time = self.t
            elif t == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_INJECT_FAILURE and self._faults_pending:
                rotor, mu, at_s = self._faults_pending.pop(0)       # the plant answers in order
                which = "all rotors" if rotor == 0 else f"rotor {rotor}"
                if m.result == mavlink.MAV_RESULT_ACCEPTED:
                    when = f" at t = {at_s:g} s" if at_s > self.t else ""
                    self.statustext(mavlink.MAV_SEVERITY_CRITICAL, f"FAULT: {which} effectiveness {mu * 100:.0f} %{when}")
                else:
                    self.statustext(mavlink.MAV_SEVERITY_ERROR, f"fault injection refused by the plant ({m.result})")
            elif t == "STATUSTEXT":
                text = m.text if isinstance(m.text, str) else bytes(m.text).decode(errors="replace")
                if text.startswith(END_OF_FLIGHT):
                    self.running = False
                    self.stop_reason = "end of flight"
        return got_imu

    def _imu_sample(self, values, superseding: bool = False) -> bool:
        """HIL_SENSOR values (wire order): the tick's IMU sample; True if it is a new one.
        Refused if not finite; a repeat of the sample just answered (the plant's lockstep retry)
        gets the same answer again; ``superseding``: a newer sample replaces one not flown."""
        t_us = self._imu_from_hil_sensor(values, self.last_tick_us if self.ticks else -1, self._imu)
        if t_us < 0:
            if t_us == IMU_REFUSED:
                self.rejected_values += 1
            else:
                self.duplicate_samples += 1
                self.link.resend(self._answer)
            return False
        if superseding:
            self.samples_skipped += 1
        self.imu_time_us = t_us
        return True

    # ---------------------------------------------------------------- one tick
    def _control_task(self, t_s):
        self.t = t_s
        ins = self.ins
        ins.propagate(t_s, self.gyro, self.accel)
        for tc, q, p in self.pending_mocap:
            if ins.mocap(tc, q, p):
                self.last_mocap_t = tc if self.last_mocap_t is None else max(self.last_mocap_t, tc)
        self.pending_mocap.clear()
        # rotor speeds: ESC telemetry, else the first-order actuator model (with a warning)
        esc_fresh = self.esc_speeds is not None and t_s - self.esc_time <= self.cfg["estimator"]["esc_timeout_s"]
        if esc_fresh:
            w = self.esc_speeds
            if self.esc_fallback:
                self.esc_fallback = False
                self.statustext(mavlink.MAV_SEVERITY_NOTICE, "ESC telemetry back")
        else:
            if not self.esc_fallback and t_s > self.cfg["estimator"]["esc_timeout_s"]:   # after start-up
                self.esc_fallback = True
                self.statustext(mavlink.MAV_SEVERITY_WARNING, "no ESC telemetry: actuator model for u0")
            w = np.sqrt(self.u_act)
        mocap_age = np.inf if self.last_mocap_t is None else t_s - self.last_mocap_t
        meas = self.meas
        self._fill_measurement(ins.q, ins.p, ins.v, self.gyro, ins.gyro_bias, self.accel, w, meas)
        modes = self.modes
        sp = modes.step(t_s, meas, ins.p, ins.v, mocap_age, float(self.controller.output[30]))
        for severity, text in modes.events:
            self.statustext(severity, text)
        modes.events.clear()
        self.last_setpoint = sp
        if modes.just_armed:                # a fresh controller for every flight from the ground
            modes.just_armed = False
            for a in self.controller.state:
                a[:] = 0.0
        if ins.initialised and modes.armed:
            if not self.engaged:
                self.engaged = True
                if meas[6] > 0.1 and self.esc_time == -np.inf:
                    # airborne without rotor telemetry: start the actuator model at hover thrust
                    self.u_act[:] = self.params.mass * self.g / float(np.sum(self.params.g_m[3]))
                    w = np.sqrt(self.u_act)
                    meas[9:13] = w
                if meas[6] > 0.1:           # first fix shows the vehicle airborne: bumpless engagement
                    self.controller.engage(meas, sp, w ** 2)
                    self.statustext(mavlink.MAV_SEVERITY_INFO, "controller engaged in flight (bumpless)")
            w_src = self.controller.step(meas, sp)
        else:                       # no position fix yet (or disarmed): hold the rotors where they are
            w_src = w
        # commands count (armed flag) only once the stack has a fix and has seen the rotors:
        # before that the plant keeps its own initial command (idle on the ground, trim in the air)
        est = self.cfg["estimator"]
        active = modes.armed and ins.initialised and (self.esc_time > -np.inf or t_s > est["esc_timeout_s"])
        codec = self.link.codec
        seq = codec.kernel_sequence(1)
        n = self._rotor_command(w_src, modes.mode == LANDED or not modes.armed, self.w_min, self.w_max, self.u_act,
                                est["actuator_model_gain"], self.imu_time_us, not self.realtime, active, self._w_cmd,
                                self._actuator_values, self._txbuf, seq, codec.system_id, codec.component_id)
        # a signed link: packed and signed by the codec
        answer = self._txbuf[:n].tobytes() if seq >= 0 else codec.encode_array(_ACTUATORS, self._actuator_values)
        sent = self.link.send_packets([answer], log=False)
        # the tick's log records once the answer is on its way: what came in (before whatever the
        # tick has logged so far), then the answer
        self.link.log_received(self._tick_mark)
        if sent:
            self.link.log_packet(answer)
        self._answer = self.link.last_datagram
        self.last_tick_us = self.imu_time_us
        self._log_internals(sp, meas, self._w_cmd, esc_fresh, mocap_age)
        self.ticks += 1

    def _log_internals(self, sp, meas, w_cmd, esc_fresh, mocap_age):
        d, L = self._debug, DEBUG_LAYOUT
        d[self._dbg_dst] = self.controller.output[self._dbg_src]
        d[L["euler_c_rad"]] = sp[0:3]
        d[L["height_c_m"]] = sp[6]
        d[L["mode"]] = self.mode
        d[L["euler_est_rad"]] = meas[3:6]
        d[L["height_est_m"]] = meas[6]
        d[L["height_rate_est_m_s"]] = meas[7]
        d[L["w_cmd"]] = w_cmd
        d[L["esc_fresh"]] = 1.0 if esc_fresh else 0.0
        d[L["mocap_age_s"]] = min(mocap_age, 1e6)
        self._debug_values[0] = self.imu_time_us
        self.link.log_packet(self.link.log_codec.encode_array(_DEBUG, self._debug_values))

    # ---------------------------------------------------------------- loops
    def _stop(self, signal_name: str) -> None:
        self.running = False
        self.stop_reason = f"signal {signal_name}"

    def run(self) -> int:
        """Fly until the plant ends the flight, goes silent, or a signal arrives. Returns 0/1."""
        with loop_process(self._stop):
            try:
                for i in range(len(self.param_table)):    # the parameters in force open the log
                    self.link.log_only(self.param_table.value_message(i))
                self.link.send(self._heartbeat())          # the stack speaks first
                if self.realtime:
                    self._run_realtime()
                else:
                    self._run_lockstep()
            finally:
                self._finish()                             # logs first, then the default handlers
        return 0 if self.stop_reason in ("end of flight",) or self.stop_reason.startswith("signal") else 1

    def _run_lockstep(self):
        """Lockstep: tick on every new HIL_SENSOR; silence is time without one, whatever else
        arrives; a repeated sample (the plant's retry after a loss) gets the same answer again."""
        timeout = self.cfg["failsafe"]["plant_timeout_s"]
        last_imu = time.perf_counter()
        last_hello = last_imu
        while self.running:
            now = time.perf_counter()
            if now - last_imu > timeout:
                self.stop_reason = f"plant silent for {timeout:g} s"
                print(f"flightstack: {self.stop_reason}; stopping", file=sys.stderr)
                return
            if not self.link.wait(0.5, spin_s=0.005):
                if time.perf_counter() - last_hello > 0.5:
                    last_hello = time.perf_counter()
                    if self.ticks == 0:
                        self.link.send(self._heartbeat(), log=False)   # plant not up yet: hello again
                    if self.gcs is not None:          # time stands still, but the vehicle is there
                        self.gcs.link.send(self._heartbeat())
                continue
            # one datagram at a time, one tick each; the usual one (a sample and the truth) takes
            # the link's fast lane
            msgs = self.link.receive_single(_SENSOR, self._sensor_in, log=False)
            repeats = self.duplicate_samples
            got = self._imu_sample(self._sensor_in) if msgs is None else self._dispatch(msgs)
            if got:
                self.clock.set(self.imu_time_us)
                self._tick_mark = self.tlog.mark()   # logged by the tick, after its answer is sent
            elif self.duplicate_samples == repeats:
                self.link.log_received()
            else:                     # only the plant's retry of a sample already logged: not logged
                self.link.discard_unlogged()     # again, so the log does not depend on retries
            if got:
                last_imu = time.perf_counter()
                self.sched.run_tick(self.imu_time_us * 1e-6)

    def _run_realtime(self):
        """Real time: the IMU drives the loop, one tick per HIL_SENSOR in the order they came
        (a sample that waited behind a late tick gets its own tick at once; beyond
        :data:`MAX_CATCH_UP` waiting samples only the newest is flown and the others count as
        skipped). Between samples the loop sleeps until shortly before the next one is due
        (the phase of the plant's schedule, learnt from the arrivals) and then polls, so its
        wake-up does not add the operating system's sleep latency. Silence beyond
        ``imu_timeout_s`` sends the motors to idle; TIMESYNC at 1 Hz measures the offset between
        the plant's and this process's clocks."""
        fs = self.cfg["failsafe"]
        meter = self.meter
        silent_since = time.perf_counter()
        safe = False
        next_sync = 0.0
        last_beat = silent_since
        phase = None                  # min over samples of (arrival - sample time), s: the plant's schedule
        while self.running:
            now = time.perf_counter()
            if now - silent_since > fs["plant_timeout_s"]:
                self.stop_reason = f"plant silent for {fs['plant_timeout_s']:g} s"
                print(f"flightstack: {self.stop_reason}; stopping", file=sys.stderr)
                return
            if now - silent_since > fs["imu_timeout_s"] and self.ticks:
                if not safe:
                    safe = True
                    self.statustext(mavlink.MAV_SEVERITY_EMERGENCY, "IMU silent: motors to idle")
                # controls 0: every rotor at its idle speed w_min; armed, or the plant keeps its command
                self.link.send(mavlink.MAVLink_hil_actuator_controls_message(
                    self.imu_time_us, [0.0] * 16, MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0, 0))
                if now - last_beat >= 1.0:             # still a vehicle to the ground station
                    last_beat = now
                    self.link.send(self._heartbeat())
            poll = self.cfg["stack"]["realtime_poll_s"]
            if phase is not None and not safe and poll > 0.0:   # sleep until just before the next
                due = phase + self.imu_time_us * 1e-6 + self.dt   # sample is due, then poll
                if due - poll > now and not self.link.wait(due - poll - now):
                    self.link.wait(fs["imu_timeout_s"] / 2, spin_s=2 * poll)
            if not self.link.wait(fs["imu_timeout_s"] / 2):
                continue
            arrived = time.perf_counter()
            msgs = self.link.receive()
            for m in msgs:
                if m.get_type() == "TIMESYNC" and m.tc1 != 0:
                    now_ns = time.perf_counter_ns()
                    rtt = now_ns - m.ts1
                    self.clock_offset_us = (m.tc1 - (m.ts1 + rtt / 2)) / 1000.0
            for sample in self._samples(msgs):
                if not self._dispatch(sample):
                    continue
                # the schedule's phase: the earliest arrival seen, creeping later by 1 us per sample
                # so that it follows a drift between the two clocks
                late = arrived - self.imu_time_us * 1e-6
                phase = late if phase is None else min(phase + 1e-6, late)
                silent_since = meter.start()
                if safe:
                    safe = False
                    self.statustext(mavlink.MAV_SEVERITY_NOTICE, "IMU back")
                self.sched.run_tick(self.imu_time_us * 1e-6)
                if silent_since >= next_sync:
                    next_sync = silent_since + 1.0
                    self.link.send(mavlink.MAVLink_timesync_message(0, time.perf_counter_ns()))
                meter.end()

    def _samples(self, msgs) -> list:
        """``msgs`` cut after each HIL_SENSOR: one group per tick (the plant sends a sample's
        other messages before it); with more than :data:`MAX_CATCH_UP` samples only the last
        group keeps its HIL_SENSOR, the older samples count as skipped."""
        groups, cur = [], []
        for m in msgs:
            cur.append(m)
            if m.get_type() == "HIL_SENSOR":
                groups.append(cur)
                cur = []
        if cur:
            groups.append(cur)
        n = sum(1 for g in groups if g[-1].get_type() == "HIL_SENSOR")
        if n <= MAX_CATCH_UP:
            return groups
        merged = [m for g in groups for m in g]       # _dispatch keeps the newest, counts the others
        return [merged]

    def _finish(self):
        stats = {"ticks": self.ticks, "stop_reason": self.stop_reason, "mode": self.mode,
                 "rejected_values": self.rejected_values, "duplicate_samples": self.duplicate_samples,
                 "events": self.events, "link": self.link.stats.as_dict(),
                 "mocap_rejected_old": self.ins.rejected_old,
                 "controller": self.ctrl_cfg["controller"]["type"],
                 "ks": [float(v) for v in self.params.k_s], "scenario": self.sc.name}
        if self.realtime:
            st = self.meter.stats()
            stats["jitter_us"] = {k: st[k] for k in ("p50", "p99", "max", "ticks")}
            stats["overruns"] = self.meter.overruns
            stats["late_ticks"] = st["missed_deadlines"]       # interval > 1.5 periods
            stats["missed_deadlines"] = self.samples_skipped   # IMU samples never given their own tick
            stats["clock_offset_us"] = self.clock_offset_us
        if self.gcs is not None:
            stats["gcs"] = {"link": self.gcs.link.stats.as_dict(), "commands": self.gcs.commands,
                            "sensor_messages_ignored": self.gcs.sensor_spoofs, "param_sets": self.gcs.param_sets,
                            "param_refused": self.gcs.param_refused, "refused_commands": self.gcs.refused_commands,
                            "setpoints": self.gcs.setpoints, "setpoints_refused": self.gcs.setpoints_refused}
            self.gcs.close()
        write_text_atomic(self.log_dir / "flightstack_stats.json", json.dumps(stats, indent=2))
        self.tlog.close()
        self.link.close()
        self.stats = stats


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="flightstack", description="The INDI-/NDI-SMC/SMDO flight stack (MAVLink).")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="fly against a plant process (sitl run)")
    r.add_argument("scenario", help="scenario name or path (commands, model uncertainty)")
    r.add_argument("--controller", help="controller name or path (default: the scenario's)")
    r.add_argument("--params", help="flight-stack settings name or path (default: the scenario's)")
    r.add_argument("--ks", help="K_s override KP,KQ,KR,KT")
    r.add_argument("--plant", default="127.0.0.1:14560", help="plant address HOST:PORT")
    r.add_argument("--bind", help="HOST:PORT of the stack's plant-link socket (default: any free port)")
    r.add_argument("--gcs", default="127.0.0.1:14550",
                   help="ground station HOST:PORT (default 127.0.0.1:14550, the usual; 'none': no ground-station link)")
    r.add_argument("--log", default="runs/flight", help="log folder")
    r.add_argument("--realtime", action="store_true")
    r.add_argument("--cpu", type=int, help="run on this CPU only (real time: not on the plant's)")
    r.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing key file (64 hex characters or a passphrase) for both links: "
                        "sign everything sent, refuse unsigned, wrongly signed and replayed input")
    a = p.parse_args(argv)

    def make():
        if a.cpu is not None:
            pin_to_cpu(a.cpu, "--cpu")
        try:
            ks = parse_ks(a.ks) if a.ks else None
        except ValueError as exc:
            raise ValueError(f"--ks: {exc}") from None
        return FlightStack(a.scenario, a.controller, a.params, parse_address(a.plant, "--plant"), a.log,
                           a.realtime, ks, parse_address(a.bind, "--bind", allow_any_port=True) if a.bind else None,
                           parse_address(a.gcs, "--gcs") if a.gcs and a.gcs != "none" else None,
                           load_signing_key(a.signing_key) if a.signing_key else None)
    fs = start_or_report("flightstack", a.bind, make)
    if fs is None:
        return 2
    host, port = fs.link.address
    print(f"flightstack: listening on {host}:{port}", flush=True)     # the plant link (--bind port 0: any)
    rc = fs.run()
    s = fs.stats
    print(f"flightstack: {s['ticks']} ticks, stopped: {s['stop_reason']}; refused input: {s['link']['refused']}"
          + (f"; jitter p99 {s['jitter_us']['p99']:.0f} us" if "jitter_us" in s and s["jitter_us"]["p99"] else ""))
    return rc


if __name__ == "__main__":
    sys.exit(main())
