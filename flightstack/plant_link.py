"""The plant link: the HIL messages between the flight stack and the plant (``sitl run``).

In: HIL_SENSOR (the tick's IMU sample: gyro, accelerometer, its time), ATT_POS_MOCAP (mocap poses
over Wi-Fi, queued for the estimator), ESC_TELEMETRY_1_TO_4 (rotor speeds), the plant's
COMMAND_ACK of a relayed fault and its end-of-flight STATUSTEXT; HIL_STATE_QUATERNION (the truth)
is logged only. Non-finite values are refused and counted.

Out: each tick's HIL_ACTUATOR_CONTROLS, framed by the compiled :func:`rotor_command` together with
the first-order actuator model that stands in for missing ESC telemetry; heartbeats, the fault
relay (MAV_CMD_INJECT_FAILURE), TIMESYNC and, in real time, the idle command of an IMU silence.

Parts of the link (:class:`PlantLink` keeps what the flight loop reads every tick): the in lane's
buffers and compiled unpackers (:class:`SensorIn`), the out lane with the actuator model and the
answer last sent (:class:`ActuatorOut`), the refusal counts (:class:`LinkCounts`), the TIMESYNC
clock offset (:class:`ClockSync`) and the relayed faults (:class:`FaultRelay`).

Lockstep: one datagram at a time (:meth:`PlantLink.receive_lockstep`); the usual one (a sample
and the truth) takes the link's fast lane; a repeated sample (the plant's retry after a loss) gets
the same answer again, and the log does not depend on retries. Real time:
:meth:`PlantLink.receive_realtime` gives the waiting messages as one group per tick.

Why this file is long: it is the link and the parts it owns (nothing else uses them), and the
out lane's compiled framing kernel; the parts share the link's hot path, which binds them once.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from flightstack.aiding import AIDS
from flightstack.frames import RPM_TO_RAD_S
from flightstack.jit import bound_kernel
from flightstack.loop import LockstepClock, WallClock
from flightstack.mavlink.protocol import layout
from flightstack.mavlink.signing import Signing
from flightstack.mavlink.messages import (END_OF_FLIGHT, IMU_ACCEL, IMU_GYRO, IMU_REFUSED, IMU_SIZE,
                                        controls_from_speeds, imu_from_hil_sensor, pose_from_att_pos_mocap)
from flightstack.mavlink.protocol import mavlink
from flightstack.mavlink.udp import InputBudget, MavUdp
from flightstack.mavlink.wire import encode_into
from flightstack.runtime import LOG_EPOCH_UNIX_S

__all__ = ["MAX_CATCH_UP", "rotor_command", "FaultRelay", "LinkCounts", "ClockSync", "SensorIn", "ActuatorOut",
           "PlantLink"]

_ACTUATORS = layout(mavlink.MAVLink_hil_actuator_controls_message)
_ACTUATORS_TABLE, _ACTUATORS_SIZE, _ACTUATORS_ID, _ACTUATORS_EXTRA = (_ACTUATORS.table, _ACTUATORS.size,
                                                                      _ACTUATORS.msg_id, _ACTUATORS.crc_extra)
_A_TIME, _A_FLAGS, _A_MODE = (_ACTUATORS.index[n].start for n in ("time_usec", "flags", "mode"))
_A_CONTROLS = slice(_ACTUATORS.index["controls"].start, _ACTUATORS.index["controls"].start + 4)
_ESC_RPM = layout(mavlink.MAVLink_esc_telemetry_1_to_4_message).index["rpm"]
_MOCAP_TIME = layout(mavlink.MAVLink_att_pos_mocap_message).index["time_usec"].start
_SENSOR = layout(mavlink.MAVLink_hil_sensor_message)
_SENSOR_TIME = _SENSOR.index["time_usec"].start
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
    values[_A_TIME] = t_us
    values[_A_FLAGS] = 1.0 if lockstep else 0.0
    controls_from_speeds(w_cmd, w_min, w_max, values[_A_CONTROLS])
    values[_A_MODE] = MAV_MODE_FLAG_SAFETY_ARMED if active else 0
    if seq < 0:
        return 0
    return encode_into(buf, _ACTUATORS_TABLE, values, _ACTUATORS_SIZE, seq, system, component, _ACTUATORS_ID,
                       _ACTUATORS_EXTRA)


class FaultRelay:
    """The rotor faults relayed to the plant (MAV_CMD_INJECT_FAILURE) and the plant's answers.

    Parameters
    ----------
    udp : the plant link's endpoint; plant_system_id : the plant's system id
    events : ``flightstack.vehicle.FlightEvents`` (each answer becomes an event)

    Attributes
    ----------
    pending : the relayed faults (rotor, mu, at_s) whose COMMAND_ACK the plant has not sent yet
    """

    def __init__(self, udp, plant_system_id: int, events):
        self.udp, self.plant_system_id, self.events = udp, plant_system_id, events
        self.pending: list = []

    def relay(self, rotor: int, effectiveness: float, at_s: float = 0.0) -> None:
        """Ask the plant to set rotor ``rotor``'s (1..4, 0: all) effectiveness mu from its next
        tick, or from flight time ``at_s`` if later (param4 = mu, param5 = time)."""
        self.udp.send(mavlink.MAVLink_command_long_message(
            self.plant_system_id, mavlink.MAV_COMP_ID_AUTOPILOT1, mavlink.MAV_CMD_INJECT_FAILURE, 0,
            mavlink.FAILURE_UNIT_SYSTEM_MOTOR, mavlink.FAILURE_TYPE_WRONG, rotor, effectiveness, at_s, 0, 0))
        self.pending.append((rotor, effectiveness, at_s))

    def answered(self, m, t_s: float) -> None:
        """A COMMAND_ACK ``m`` from the plant at flight time ``t_s``: the answer to the oldest
        fault relayed (the plant answers in order), said as an event; any other ACK is ignored."""
        if m.command != mavlink.MAV_CMD_INJECT_FAILURE or not self.pending:
            return
        rotor, mu, at_s = self.pending.pop(0)
        which = "all rotors" if rotor == 0 else f"rotor {rotor}"
        if m.result == mavlink.MAV_RESULT_ACCEPTED:
            when = f" at t = {at_s:g} s" if at_s > t_s else ""
            self.events.say(mavlink.MAV_SEVERITY_CRITICAL, f"FAULT: {which} effectiveness {mu * 100:.0f} %{when}", t_s)
        else:
            self.events.say(mavlink.MAV_SEVERITY_ERROR, f"fault injection refused by the plant ({m.result})", t_s)


@dataclass
class LinkCounts:
    """What the plant link refused or skipped (into the stack's stats).

    Attributes
    ----------
    rejected_values : messages refused for a value not finite
    duplicate_samples : HIL_SENSOR repeats of the sample answered (the plant's lockstep retries), answered again
    samples_skipped : real time: IMU samples superseded by a newer one before a tick flew them
    """

    rejected_values: int = 0
    duplicate_samples: int = 0
    samples_skipped: int = 0


class ClockSync:
    """Real time: the offset between the plant's clock and this process's (TIMESYNC).

    Parameters
    ----------
    udp : the plant link's endpoint

    Attributes
    ----------
    offset_us : the plant's clock less ours, us (None: not measured yet)
    """

    def __init__(self, udp):
        self.udp = udp
        self.offset_us = None

    def request(self) -> None:
        """A TIMESYNC request stamped with ``time.perf_counter_ns`` (the plant's answer sets :attr:`offset_us`)."""
        self.udp.send(mavlink.MAVLink_timesync_message(0, time.perf_counter_ns()))

    def answered(self, m) -> None:
        """A TIMESYNC ``m`` from the plant: an answer (``tc1`` != 0) to a request sets :attr:`offset_us`
        (the round trip taken as symmetric); a request is ignored."""
        if m.tc1 != 0:
            now_ns = time.perf_counter_ns()
            rtt = now_ns - m.ts1
            self.offset_us = (m.tc1 - (m.ts1 + rtt / 2)) / 1000.0


class SensorIn:
    """The in lane: the buffers the plant's sensor messages are unpacked into and their compiled
    unpackers (``flightstack.mavlink.messages``).

    Parameters
    ----------
    gravity : m/s^2 (the accelerometer's reading at rest before the first sample)

    Attributes
    ----------
    values : HIL_SENSOR values (wire order) of the link's fast lane
    imu : (IMU_SIZE,) the newest IMU sample: ``imu[IMU_GYRO]`` rad/s, ``imu[IMU_ACCEL]`` m/s^2, body FRD
        (level at rest until the first sample)
    imu_from : the compiled :func:`imu_from_hil_sensor` (values, repeat_us, imu) -> sample time us or a refusal
    pose_from : the compiled :func:`pose_from_att_pos_mocap` (values, q, p) -> False if not finite
    """

    def __init__(self, gravity: float):
        self.values = np.zeros(_SENSOR.n_values)
        self.imu = np.zeros(IMU_SIZE)
        self.imu[IMU_ACCEL][2] = -gravity
        self.imu_from = bound_kernel(imu_from_hil_sensor, np.zeros(16), 0, self.imu)
        self.pose_from = bound_kernel(pose_from_att_pos_mocap, np.zeros(29), np.zeros(4), np.zeros(3))


class ActuatorOut:
    """The out lane: each tick's answer to the plant, HIL_ACTUATOR_CONTROLS framed by the compiled
    :func:`rotor_command`, with the first-order actuator model that stands in for missing ESC
    telemetry, and the answer last sent (a retry of its sample gets it again).

    Parameters
    ----------
    w_min, w_max : rotor-speed limits, rad/s (the controls' range)

    Attributes
    ----------
    w_min, w_max : as given
    u_act : (4,) the actuator model, w^2 (rad/s)^2 (the link's ``u_act`` is this array)
    w_cmd : (4,) the rotor-speed command last sent, rad/s
    values : HIL_ACTUATOR_CONTROLS values (wire order) of the answer
    txbuf : the framed answer (uint8, the first ``rotor_command`` bytes)
    frame : the compiled :func:`rotor_command`
    tick_mark : the flight log's mark before the tick's received records (``TlogWriter.mark``): they are
        logged with the answer, before it
    datagram : the datagram of the answer last sent (b"": none yet), sent again for a repeated sample
    """

    def __init__(self, w_min: float, w_max: float):
        self.w_min, self.w_max = w_min, w_max
        self.u_act = np.full(4, w_min ** 2)
        self.w_cmd = np.zeros(4)
        self.values = np.zeros(_ACTUATORS.n_values)
        self.txbuf = np.zeros(300, dtype=np.uint8)
        self.frame = bound_kernel(rotor_command, np.zeros(4), False, 0.0, 1.0, self.u_act, 0.0, 0, True, True,
                                  self.w_cmd, self.values, self.txbuf, 0, 0, 0)
        self.tick_mark = None
        self.datagram = b""

    def preset(self, u) -> None:
        """Start the actuator model at ``u`` (w^2 per rotor, (rad/s)^2)."""
        self.u_act[:] = u


class PlantLink:
    """The flight stack's end of the plant link.

    Parameters
    ----------
    bind : (host, port) of the socket, or None (any free port)
    plant : (host, port) of the plant process
    settings : the flight-stack settings (``stack.system_id``, ``stack.plant_system_id``,
        ``stack.loop_rate_hz``; ``input``, the input budget, read live)
    tlog : the flight log (``TlogWriter``): everything in and out, stamped by the link's clock
    w_min, w_max : rotor-speed limits, rad/s (the controls' range)
    gravity : m/s^2 (the IMU's reading at rest before the first sample)
    realtime : False: lockstep (the clock is the plant's sample time)
    events : ``flightstack.vehicle.FlightEvents`` (the plant's answers to relayed faults)
    signing_key : 32-byte MAVLink 2 signing key, or None (unsigned)
    actuator_out : the out lane (None: :class:`ActuatorOut` on ``w_min``, ``w_max``; the PX4-API link's
        has its motor map)
    counts : the refusal counts (None: :class:`LinkCounts`; the PX4-API link counts more)

    Parts: :attr:`sensor_in` (:class:`SensorIn`, the in lane's buffers and unpackers), :attr:`actuator_out`
    (:class:`ActuatorOut`, the answer, the actuator model and the answer last sent), :attr:`counts`
    (:class:`LinkCounts`), :attr:`sync` (:class:`ClockSync`, real time), :attr:`faults` (:class:`FaultRelay`).

    Attributes read by the loop: :attr:`gyro`, :attr:`accel` (the newest sample, FRD, rad/s and
    m/s^2), :attr:`imu_time_us`, :attr:`pending_mocap` ((capture time s, q, p) poses for the
    estimator, consumed by the tick), :attr:`pending_aiding` (the aiding sensors' messages,
    ``flightstack.aiding``, consumed by the tick), :attr:`esc_speeds` (rad/s, None: none yet), :attr:`esc_time`
    (flight time of the newest, -inf: none yet), :attr:`u_act` (the actuator model, w^2),
    :attr:`end_of_flight`; :attr:`faults` (:class:`FaultRelay`: the rotor faults relayed to the
    plant and not yet answered). Also :attr:`lockstep`, :attr:`last_tick_us` (the sample last
    answered, us; -1: none yet).
    """

    def __init__(self, bind, plant, settings: dict, tlog, w_min: float, w_max: float, gravity: float,
                 realtime: bool, events, signing_key: bytes | None = None, actuator_out: ActuatorOut | None = None,
                 counts: LinkCounts | None = None):
        st = settings["stack"]
        self.lockstep = not realtime
        self.clock = WallClock(st["loop_rate_hz"]) if realtime else LockstepClock(LOG_EPOCH_UNIX_S)
        self.tlog = tlog
        self.udp = self._endpoint(bind, plant, st, tlog, signing_key)
        self._input = settings["input"]      # the input budget in force (read at every receive)
        # in: what the loop reads (views and lists of the parts, filled in place)
        self.sensor_in = SensorIn(gravity)
        self.gyro, self.accel = self.sensor_in.imu[IMU_GYRO], self.sensor_in.imu[IMU_ACCEL]  # rad/s, m/s^2 (FRD)
        self.imu_time_us = 0
        self.pending_mocap: list = []
        self.pending_aiding: list = []       # messages of flightstack.aiding.AIDS for the tick's estimator
        self.esc_speeds = None
        self.esc_time = -np.inf
        self.end_of_flight = False
        self.counts = LinkCounts() if counts is None else counts
        self.faults = FaultRelay(self.udp, st["plant_system_id"], events)
        self.sync = ClockSync(self.udp)
        # out: the tick's answer (hot lane: flightstack.mavlink.wire)
        self.actuator_out = ActuatorOut(w_min, w_max) if actuator_out is None else actuator_out
        self.u_act = self.actuator_out.u_act
        self.last_tick_us = -1               # the sample last answered, us (-1: none yet)

    def _endpoint(self, bind, plant, st: dict, tlog, signing_key):
        """The link's MAVLink endpoint: UDP, the own protocol (``flightstack.px4_sim_link``: TCP)."""
        return MavUdp(bind, plant, st["system_id"], mavlink.MAV_COMP_ID_AUTOPILOT1,
                      accept_system=st["plant_system_id"], tlog=tlog, clock_us=self.clock.stamp_us,
                      log_only_types=("HIL_STATE_QUATERNION",),     # truth: for the log only
                      hot_types=("HIL_SENSOR", "ATT_POS_MOCAP", "ESC_TELEMETRY_1_TO_4"),
                      signing=Signing(signing_key, link_id=1) if signing_key else None, budget=InputBudget())

    @property
    def address(self) -> tuple[str, int]:
        """(host, port) of the link's socket."""
        return self.udp.address

    # ---------------------------------------------------------------- out
    def send(self, *msgs, log: bool = True) -> None:
        """Messages to the plant in one datagram (logged unless ``log=False``)."""
        self.udp.send(*msgs, log=log)

    def log_only(self, msg) -> None:
        """Write ``msg`` to the flight log without sending it."""
        self.udp.log_only(msg)

    def log_array(self, lay, values) -> None:
        """Write the message of ``lay`` (``flightstack.mavlink.protocol.Layout``) with ``values`` (wire order) to the
        flight log without sending it."""
        self.udp.log_packet(self.udp.log_codec.encode_array(lay, values))

    def relay_fault(self, rotor: int, effectiveness: float, at_s: float = 0.0) -> None:
        """Ask the plant to set rotor ``rotor``'s (1..4, 0: all) effectiveness mu from its next
        tick, or from flight time ``at_s`` if later (MAV_CMD_INJECT_FAILURE, param4 = mu,
        param5 = time); the plant's COMMAND_ACK becomes an event (:class:`FaultRelay`)."""
        self.faults.relay(rotor, effectiveness, at_s)

    def preset_actuator_model(self, u) -> None:
        """Start the actuator model at ``u`` (w^2 per rotor, (rad/s)^2)."""
        self.actuator_out.preset(u)

    def answer(self, w_src, idle: bool, active: bool, actuator_gain: float) -> np.ndarray:
        """The tick's HIL_ACTUATOR_CONTROLS for the sample :attr:`imu_time_us` (see
        :func:`rotor_command`), sent; then the tick's log records: what came in (before whatever
        the tick has logged so far), then the answer. Returns the command, rad/s (``actuator_out.w_cmd``)."""
        out, udp = self.actuator_out, self.udp
        codec = udp.codec
        seq = codec.kernel_sequence(1)
        t_us, w_cmd, txbuf = self.imu_time_us, out.w_cmd, out.txbuf
        n = out.frame(w_src, idle, out.w_min, out.w_max, out.u_act, actuator_gain, t_us, self.lockstep, active, w_cmd,
                      out.values, txbuf, seq, codec.system_id, codec.component_id)
        # a signed link: packed and signed by the codec
        answer = txbuf[:n].tobytes() if seq >= 0 else codec.encode_array(_ACTUATORS, out.values)
        sent = udp.send_packets([answer], log=False)
        udp.log_received(out.tick_mark)
        if sent:
            udp.log_packet(answer)
        out.datagram = udp.last_datagram
        self.last_tick_us = t_us
        return w_cmd

    def send_idle(self, armed: bool) -> None:
        """Controls 0 (every rotor at its idle speed w_min); ``armed``, or the plant keeps its command."""
        self.udp.send(mavlink.MAVLink_hil_actuator_controls_message(
            self.imu_time_us, [0.0] * 16, MAV_MODE_FLAG_SAFETY_ARMED if armed else 0, 0))

    def send_timesync(self) -> None:
        """A TIMESYNC request (the plant's answer sets ``sync.offset_us``, :class:`ClockSync`)."""
        self.sync.request()

    # ---------------------------------------------------------------- in
    def wait(self, timeout_s: float, spin_s: float = 0.0) -> bool:
        """True if a datagram is waiting or arrives within ``timeout_s`` (see ``MavUdp.wait``)."""
        return self.udp.wait(timeout_s, spin_s)

    def receive_lockstep(self, t_s: float) -> bool:
        """Lockstep: one datagram (``t_s`` the flight time of the last tick); True if it brought a
        new sample, which the clock then shows; its records go to the log with the tick's answer.
        A repeated sample is answered again and its datagram not logged again."""
        # packets only: lockstep reads exactly the datagram the tick needs, whatever the time
        udp, values = self.udp, self.sensor_in.values
        udp.budget.max_packets = int(self._input["plant_max_packets"])
        msgs = udp.receive_single(_SENSOR, values, log=False)
        counts = self.counts
        repeats = counts.duplicate_samples
        if msgs is None:
            got = self.imu_sample(values)
        else:
            retry = self._repeated_sample(msgs)
            # the plant's retry of the sample answered is a copy of its whole datagram: its mocap
            # poses and ESC sample were taken with the first copy, only the answer goes again
            got = self.imu_sample(retry.values) if retry is not None else self.dispatch(msgs, t_s)
        if got:
            self.clock.set(self.imu_time_us)
            self.actuator_out.tick_mark = self.tlog.mark()   # logged by the tick, after its answer is sent
        elif counts.duplicate_samples == repeats:
            udp.log_received()
        else:                     # only the plant's retry of a sample already logged: not logged
            udp.discard_unlogged()     # again, so the log does not depend on retries
        return got

    def _repeated_sample(self, msgs):
        """The HIL_SENSOR of ``msgs`` (one datagram) if it is the sample last answered, else None."""
        for m in msgs:
            if m.get_type() == "HIL_SENSOR" and m.values[_SENSOR_TIME] == self.last_tick_us:
                return m
        return None

    def receive_realtime(self) -> list:
        """Real time: the waiting messages (logged), TIMESYNC answers taken, as
        :meth:`sample_groups`; at most the input budget (``input.plant_*``) per call, the rest
        waits for the next."""
        budget, cfg = self.udp.budget, self._input
        budget.max_packets, budget.max_s = int(cfg["plant_max_packets"]), cfg["plant_max_s"]
        msgs = self.udp.receive()
        for m in msgs:
            if m.get_type() == "TIMESYNC":
                self.sync.answered(m)
        return self.sample_groups(msgs)

    @staticmethod
    def sample_groups(msgs) -> list:
        """``msgs`` cut after each HIL_SENSOR: one group per tick (the plant sends a sample's
        other messages before it); with more than :data:`MAX_CATCH_UP` samples only the last
        group keeps its HIL_SENSOR, the older samples count as skipped (:meth:`dispatch`)."""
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
        return [[m for g in groups for m in g]]    # dispatch keeps the newest, counts the others

    def dispatch(self, msgs, t_s: float) -> bool:
        """Handle received messages at flight time ``t_s`` (the last tick's); True if a new
        HIL_SENSOR came in."""
        got_imu = False
        for m in msgs:
            t = m.get_type()
            if t == "HIL_SENSOR":                  # hot lane: codec.Fields
                got_imu = self.imu_sample(m.values, got_imu) or got_imu
            elif t == "ATT_POS_MOCAP":             # hot lane
                q, p, values = np.empty(4), np.empty(3), m.values
                if not self.sensor_in.pose_from(values, q, p):
                    self.counts.rejected_values += 1
                    continue
                self.pending_mocap.append((values[_MOCAP_TIME] * 1e-6, q, p))
            elif t == "ESC_TELEMETRY_1_TO_4":      # hot lane
                self.esc_speeds = m.values[_ESC_RPM][:4] * RPM_TO_RAD_S
                if self.esc_time == -np.inf:
                    self.u_act[:] = self.esc_speeds ** 2    # the actuator model starts where the rotors are
                self.esc_time = t_s
            elif t in AIDS:
                self.pending_aiding.append(m)
            elif t == "COMMAND_ACK":
                self.faults.answered(m, t_s)
            elif t == "STATUSTEXT":
                text = m.text if isinstance(m.text, str) else bytes(m.text).decode(errors="replace")
                if text.startswith(END_OF_FLIGHT):
                    self.end_of_flight = True
        return got_imu

    def imu_sample(self, values, superseding: bool = False) -> bool:
        """HIL_SENSOR values (wire order): the tick's IMU sample; True if it is a new one.
        Refused if not finite; a repeat of the sample just answered (the plant's lockstep retry)
        gets the same answer again; ``superseding``: a newer sample replaces one not flown."""
        sensor_in = self.sensor_in
        t_us = sensor_in.imu_from(values, self.last_tick_us, sensor_in.imu)
        if t_us < 0:
            if t_us == IMU_REFUSED:
                self.counts.rejected_values += 1
            else:
                self.counts.duplicate_samples += 1
                self.udp.resend(self.actuator_out.datagram)
            return False
        if superseding:
            self.counts.samples_skipped += 1
        self.imu_time_us = t_us
        return True

    def close(self) -> None:
        self.udp.close()
