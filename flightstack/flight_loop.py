"""The flight loop: the work of every tick and the loops that drive it.

Each tick (512 Hz): estimation (INS with delayed-mocap correction; wash-out Omega_dot_0 and
synchronised u0 inside ``control_step``) -> mode logic and failsafes (``flightstack.modes``) ->
the same ``FlightController`` as the in-process runner -> HIL_ACTUATOR_CONTROLS
(``flightstack.plant_link``) -> the FCS record in the flight log (``flightstack.mavlink.fcs``).
Tasks at lower rates (HEARTBEAT, the ground-station link) share the tick (``flightstack.loop``).

Lockstep (default): every HIL_SENSOR is answered before the plant steps; the clock is the plant's.
Real time: the IMU drives the loop; its silence sends the motors to a safe state.

The loop's parts (``flightstack.flight_loop_parts``): ``Estimation`` (the INS, the mocap fix time,
the rotor-speed source and the measurement vector it fills), ``LoopWatch`` (how the run ends, the
real-time stalls, the period meter), ``TickLog`` (the FCS record and what the flight log gets
besides it). The tick (:meth:`FlightLoop.control_task`) reads their fields through locals: no call
into a part per tick.
"""
from __future__ import annotations

import time

import numpy as np

from flightstack.control.controller import OUTPUT_FIELDS, FlightController
from flightstack.estimation.measurement import MEAS_HEIGHT, MEAS_ROTOR_SPEEDS, MEAS_SIZE
from flightstack.control.setpoints import SETPOINT_SIZE
from flightstack.aiding import AIDS
from flightstack.estimation.ins import Ins
from flightstack.flight_loop_parts import Estimation, LoopWatch, TickLog
from flightstack.loop import Scheduler
from flightstack.mavlink.messages import POSITION_TARGET_RATE_HZ, position_target_message
from flightstack.mavlink.protocol import mavlink
from flightstack.modes import LANDED, POSITION_MODES
from flightstack.vehicle import heartbeat_message

__all__ = ["AIRBORNE_M", "FlightLoop"]

_THRUST_C = OUTPUT_FIELDS["thrust_c"].columns.start
AIRBORNE_M = 0.1                  # a first fix above this height: engaged in flight (bumpless)


class FlightLoop:
    """The per-tick work of one flight stack, and its lockstep and real-time loops.

    Parameters
    ----------
    plant : ``flightstack.plant_link.PlantLink``
    controller : FlightController
    ins : the estimator (``flightstack.estimation.ins.Ins``)
    modes : ``flightstack.modes.Modes``
    settings : the flight-stack settings in force (read live: parameter changes apply next tick)
    events : ``flightstack.vehicle.FlightEvents``
    gravity : m/s^2

    Attributes
    ----------
    estimation : :class:`Estimation` (the INS, the mocap fix time, the rotor-speed source, the
        measurement vector); ``ins`` and ``meas`` read its own
    watch : :class:`LoopWatch` (running, stop reason, stalls, period meter)
    tick_log : :class:`TickLog` (the tick's FCS record, the position-target log, logging off)
    setpoint : the tick's setpoint
    t_s : flight time of the last tick, s; ticks : ticks flown
    engaged : the controller was started (bumpless in flight, or from the ground)
    """

    def __init__(self, plant, controller: FlightController, ins: Ins, modes, settings: dict, events, gravity: float):
        self.plant, self.controller, self.modes = plant, controller, modes
        self.settings, self.events, self.gravity = settings, events, gravity
        self.rate_hz = settings["stack"]["loop_rate_hz"]
        self.dt = 1.0 / self.rate_hz
        self.estimation = Estimation(ins, plant)
        self.watch = LoopWatch(self.rate_hz)
        self.tick_log = TickLog()
        self.setpoint = np.zeros(SETPOINT_SIZE)
        self.t_s = 0.0
        self.ticks = 0
        self.engaged = False
        self._arm_count = modes.arm_count
        self._warm_up()
        self.sched = Scheduler(self.rate_hz)
        self.sched.add("control", self.rate_hz, self.control_task)
        self.sched.add("heartbeat", 1.0, self._heartbeat_task)
        self.gcs = None

    @property
    def ins(self) -> Ins:
        """The INS (``estimation.ins``)."""
        return self.estimation.ins

    @property
    def meas(self) -> np.ndarray:
        """The tick's measurement vector, (MEAS_SIZE,) (``estimation.meas``, filled in place)."""
        return self.estimation.meas

    def _warm_up(self):
        """Compile (or load from numba's cache) every kernel before the plant is told we exist."""
        self.estimation.warm_up(self.dt, self.gravity)
        FlightController(self.controller.params).step(np.zeros(MEAS_SIZE), np.zeros(SETPOINT_SIZE))

    def add_ground_station(self, gcs) -> None:
        """Run ``gcs.tick(t_s)`` every tick after the control task, and greet it while time stands still."""
        self.gcs = gcs
        self.sched.add("ground station", self.rate_hz, gcs.tick)

    def health(self) -> dict:
        """Pre-arm health: position fix, mocap fresh, ESC telemetry fresh (booleans)."""
        estimation = self.estimation
        return {"fix": estimation.ins.initialised,
                "mocap": estimation.mocap_fresh(self.t_s, self.settings["failsafe"]["mocap_timeout_s"]),
                "esc": self.plant.esc_time > -np.inf and not estimation.esc_fallback}

    def stop(self, reason: str) -> None:
        """End the loop at its next check (``watch.stop``)."""
        self.watch.stop(reason)

    def _say(self, severity: int, text: str) -> None:
        self.events.say(severity, text, self.t_s)

    def _heartbeat_task(self, t_s):
        self.plant.send(heartbeat_message(self.modes))
        self.tick_log.check_disk(self.plant.tlog, self._say)      # the disk failed: say it once

    # ---------------------------------------------------------------- one tick
    def control_task(self, t_s):
        """One tick at flight time ``t_s``: estimation -> modes -> controller -> answer -> record."""
        self.t_s = t_s
        plant, estimation, modes, settings, tick_log = self.plant, self.estimation, self.modes, self.settings, \
            self.tick_log
        ins = estimation.ins
        ins.propagate(t_s, plant.gyro, plant.accel)
        last_mocap_t = estimation.last_mocap_t
        for tc, q, p in plant.pending_mocap:
            if ins.mocap(tc, q, p):
                last_mocap_t = tc if last_mocap_t is None else max(last_mocap_t, tc)
                estimation.last_mocap_t = last_mocap_t
        plant.pending_mocap.clear()
        if plant.pending_aiding:                 # the aiding sensors (flightstack.aiding), after the mocap
            for m in plant.pending_aiding:
                AIDS[m.get_type()](ins, m)
            plant.pending_aiding.clear()
        est = settings["estimator"]
        # rotor speeds: ESC telemetry, else the first-order actuator model (with a warning)
        esc_fresh = plant.esc_speeds is not None and t_s - plant.esc_time <= est["esc_timeout_s"]
        if esc_fresh:
            w = plant.esc_speeds
            if estimation.esc_fallback:
                estimation.esc_back(self._say)
        else:
            if not estimation.esc_fallback and t_s > est["esc_timeout_s"]:   # after start-up
                estimation.esc_lost(self._say)
            w = np.sqrt(plant.u_act)
        mocap_age = np.inf if last_mocap_t is None else t_s - last_mocap_t
        meas = estimation.meas
        estimation.fill_measurement(ins.q, ins.p, ins.v, plant.gyro, ins.gyro_bias, plant.accel, w, meas)
        controller = self.controller
        sp = modes.step(t_s, meas, ins.p, ins.v, mocap_age, float(controller.output[_THRUST_C]))
        if modes.events:
            for severity, text in modes.pop_events():
                self._say(severity, text)
        self.setpoint = sp
        mode, armed = modes.mode, modes.armed       # the rest of the tick changes neither
        if armed and mode in POSITION_MODES and t_s >= tick_log.next_target_s:
            # the position flown, for the analysis (x-y track): at POSITION_TARGET_RATE_HZ while
            # there is one; only a position mode, armed, flies one (a MISSION, the paper's
            # flights, none: its log has none), so only there is it asked for, once
            target = modes.position_setpoint
            if target is not None:
                tick_log.next_target_s = t_s + 1.0 / POSITION_TARGET_RATE_HZ - 1e-9
                plant.log_only(position_target_message(target, t_s))
        if modes.arm_count != self._arm_count:       # a fresh controller for every flight from the ground
            self._arm_count = modes.arm_count
            controller.reset()
        if ins.initialised and armed:
            if not self.engaged:
                self._engage(meas, sp, w)
            w_src = controller.step(meas, sp)
        else:                       # no position fix yet (or disarmed): hold the rotors where they are
            w_src = w
        # commands count (armed flag) only once the stack has a fix and has seen the rotors:
        # before that the plant keeps its own initial command (idle on the ground, trim in the air)
        active = armed and ins.initialised and (plant.esc_time > -np.inf or t_s > est["esc_timeout_s"])
        w_cmd = plant.answer(w_src, mode == LANDED or not armed, active, est["actuator_model_gain"])
        record = tick_log.record
        record.fill(plant.imu_time_us, controller.output, sp, mode, meas, w_cmd, esc_fresh, mocap_age)
        plant.log_array(record.wire, record.values)
        self.ticks += 1

    def _engage(self, meas, sp, w):
        """The first tick with a fix, armed: in flight, a bumpless start of the controller."""
        self.engaged = True
        airborne = meas[MEAS_HEIGHT] > AIRBORNE_M
        if airborne and self.plant.esc_time == -np.inf:
            # airborne without rotor telemetry: start the actuator model at hover thrust
            P = self.controller.params
            self.plant.preset_actuator_model(P.mass * self.gravity / float(np.sum(P.g_m[3])))
            w = np.sqrt(self.plant.u_act)
            meas[MEAS_ROTOR_SPEEDS] = w
        if airborne:
            self.controller.engage(meas, sp, w ** 2)
            self._say(mavlink.MAV_SEVERITY_INFO, "controller engaged in flight (bumpless)")

    # ---------------------------------------------------------------- loops
    def run(self) -> None:
        """Fly until the plant ends the flight, goes silent, or :meth:`stop`."""
        if self.plant.lockstep:
            self._run_lockstep()
        else:
            self._run_realtime()

    def _run_lockstep(self):
        """Lockstep: tick on every new HIL_SENSOR; silence is time without one, whatever else
        arrives."""
        plant, watch, run_tick = self.plant, self.watch, self.sched.run_tick
        timeout = self.settings["failsafe"]["plant_timeout_s"]
        last_imu = time.perf_counter()
        last_hello = last_imu
        while watch.running:
            now = time.perf_counter()
            if now - last_imu > timeout:
                watch.plant_silent(timeout)
                return
            if not plant.wait(0.5, spin_s=0.005):
                if time.perf_counter() - last_hello > 0.5:
                    last_hello = time.perf_counter()
                    if self.ticks == 0:
                        plant.send(heartbeat_message(self.modes), log=False)   # plant not up yet: hello again
                    if self.gcs is not None:          # time stands still, but the vehicle is there
                        self.gcs.send_heartbeat()
                continue
            got = plant.receive_lockstep(self.t_s)
            if plant.end_of_flight:
                self.stop("end of flight")
            if got:
                last_imu = time.perf_counter()
                run_tick(plant.imu_time_us * 1e-6)

    def _run_realtime(self):
        """Real time: the IMU drives the loop, one tick per HIL_SENSOR in the order they came
        (a sample that waited behind a late tick gets its own tick at once; beyond
        ``plant_link.MAX_CATCH_UP`` waiting samples only the newest is flown and the others count
        as skipped). Between samples the loop sleeps until shortly before the next one is due
        (the phase of the plant's schedule, learnt from the arrivals) and then polls, so its
        wake-up does not add the operating system's sleep latency. A pass of the loop that
        comes more than ``failsafe.stall_s`` after the previous one is a stall (an event with its
        length, :meth:`LoopWatch.stalled`), once a tick has been flown before the previous pass (the first
        tick loads the compiled kernels: start-up, not a stall). Silence beyond
        ``imu_timeout_s`` sends the motors to idle; TIMESYNC at 1 Hz measures the offset between
        the plant's and this process's clocks."""
        plant, watch, run_tick = self.plant, self.watch, self.sched.run_tick
        meter = watch.meter
        fs = self.settings["failsafe"]
        silent_since = time.perf_counter()
        safe = False
        next_sync = 0.0
        last_beat = silent_since
        phase = None                  # min over samples of (arrival - sample time), s: the plant's schedule
        last_pass = None
        ticks_before_last_pass = 0
        while watch.running:
            now = time.perf_counter()
            if ticks_before_last_pass and now - last_pass > fs["stall_s"]:
                watch.stalled(self.t_s, now - last_pass, self._say)
            last_pass, ticks_before_last_pass = now, self.ticks
            if now - silent_since > fs["plant_timeout_s"]:
                watch.plant_silent(fs["plant_timeout_s"])
                return
            if now - silent_since > fs["imu_timeout_s"] and self.ticks:
                if not safe:
                    safe = True
                    self._say(mavlink.MAV_SEVERITY_EMERGENCY, "IMU silent: motors to idle")
                plant.send_idle(self.modes.armed)
                if now - last_beat >= 1.0:             # the plant link's heartbeat goes on
                    last_beat = now
                    plant.send(heartbeat_message(self.modes))
            poll = self.settings["stack"]["realtime_poll_s"]
            if phase is not None and not safe and poll > 0.0:   # sleep until just before the next
                due = phase + plant.imu_time_us * 1e-6 + self.dt   # sample is due, then poll
                if due - poll > now and not plant.wait(due - poll - now):
                    plant.wait(fs["imu_timeout_s"] / 2, spin_s=2 * poll)
            if not plant.wait(fs["imu_timeout_s"] / 2):
                continue
            arrived = time.perf_counter()
            for sample in plant.receive_realtime():
                got = plant.dispatch(sample, self.t_s)
                if plant.end_of_flight:
                    self.stop("end of flight")
                if not got:
                    continue
                # the schedule's phase: the earliest arrival seen, creeping later by 1 us per sample
                # so that it follows a drift between the two clocks
                late = arrived - plant.imu_time_us * 1e-6
                phase = late if phase is None else min(phase + 1e-6, late)
                silent_since = meter.start()
                if safe:
                    safe = False
                    self._say(mavlink.MAV_SEVERITY_NOTICE, "IMU back")
                run_tick(plant.imu_time_us * 1e-6)
                if silent_since >= next_sync:
                    next_sync = silent_since + 1.0
                    plant.send_timesync()
                meter.end()
