"""The ground-station link: a vehicle as ground stations expect it.

A MAVLink UDP endpoint of the flight stack per ground station (``--gcs``, given once or more:
:class:`GroundStations`), bound to the address of the interface that reaches that ground station
(127.0.0.1 for one on this host) or to ``--gcs-bind``. Each sends, from component 1 (MAV_COMP_ID_AUTOPILOT1), the telemetry of
``flightstack.gcs.telemetry`` (HEARTBEAT, SYS_STATUS with the sensors and the pre-arm checks,
EXTENDED_SYS_STATE, HOME_POSITION, attitude, position, commands, rotors) at default rates that
MAV_CMD_SET_MESSAGE_INTERVAL changes (the HEARTBEAT never slower than 1 Hz nor stopped), and on request (SET_MESSAGE_INTERVAL of DEBUG_FLOAT_ARRAY,
up to the loop rate) the controller internals as the stack logs them (the FCS record,
``flightstack.mavlink.fcs``); STATUSTEXT for every event, on every link. Streams are timed on the
stack's clock (simulated time in lockstep); what is due when is each link's
``flightstack.gcs.streams.TelemetryStreams``.

Commands (COMMAND_LONG, and COMMAND_INT read as COMMAND_LONG) are those of the one registry
``flightstack.gcs.commands.COMMANDS`` (each with the parameters it uses, what NaN means in them,
the method here that executes it and what it does; ``commands_text()`` lists them). Each is
answered with exactly one COMMAND_ACK, to the ground station that sent it: ACCEPTED, DENIED with
a STATUSTEXT saying why (a used parameter NaN or infinite too; refusal texts are rate-limited:
``flightstack.vehicle.FlightEvents.refuse``), TEMPORARILY_REJECTED (HOME_POSITION asked before
the first fix, PREFLIGHT_STORAGE while the last save is being written), FAILED, or UNSUPPORTED.
SET_MODE (11) is obeyed too.

Also answered: the parameter microservice (``flightstack.gcs.param_protocol``; an accepted set is
echoed to every ground station), the mission protocol of a vehicle without missions
(``flightstack.gcs.missions``), TIMESYNC (``tc1`` the flight time in ns, ``ts1`` mirrored) and
PING.

Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED with a position (type_mask
bits 0-2 clear; velocity bits 3-5 clear: velocity feed-forward; bit 10 clear: yaw) and
SET_ATTITUDE_TARGET with an attitude (bit 7 clear) and, unless bit 6 is set, ``thrust`` in [0, 1]
read as a climb-rate stick: 0.5 holds the height, 0 and 1 descend and climb at
``position_control.max_climb_m_s``. Anything else is refused and counted; so are a position
target outside the fence and an attitude target tilted beyond ``offboard.max_tilt_deg``
(``flightstack.modes``), which are said too.

Sensor messages arriving here are never used: only the plant link feeds the estimator; they are
counted.

The link talks to the modes' public API (``flightstack.modes.Modes``), to a read-only view of the
vehicle (``flightstack.vehicle.VehicleView``), to the parameter service and store
(``flightstack.gcs.param_protocol``, ``flightstack.parameter_store``) and to the flight's events
(``flightstack.vehicle.FlightEvents``); a fault goes to the plant through the ``relay_fault`` it
is given.

Why this file is long: it is one endpoint's whole receive side (commands, parameters, offboard
setpoints, the small services) and its streams, which share the link's state.
"""
from __future__ import annotations

import math
import struct
import time
from collections import deque

import numpy as np

from flightstack.frames import quat_to_euler
from flightstack.gcs.commands import COMMANDS, command_int_params, command_name, read_params
from flightstack.gcs.missions import MISSION_IDS, mission_answer
from flightstack.gcs.streams import TelemetryStreams
from flightstack.gcs.telemetry import autopilot_version_message
from flightstack.modes import FORCE_DISARM
from flightstack.mavlink.signing import Signing
from flightstack.mavlink.protocol import mavlink
from flightstack.mavlink.udp import MavUdp
from flightstack.runtime import console, local_address_to

__all__ = ["COUNTERS", "GroundStationLink", "GroundStations"]

#: what each link counts (its stats)
COUNTERS = ("commands", "refused_commands", "sensor_messages_ignored", "param_sets", "param_refused", "setpoints",
            "setpoints_refused", "missions_refused", "timesyncs", "handling_deferred")

_SENSOR_IDS = {mavlink.MAVLINK_MSG_ID_HIL_SENSOR, mavlink.MAVLINK_MSG_ID_ATT_POS_MOCAP,
               mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, mavlink.MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4}
_PARAM_IDS = {mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
              mavlink.MAVLINK_MSG_ID_PARAM_SET}
_OFFBOARD_IDS = {mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED, mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET}
_MOTOR_FAILURES = {mavlink.FAILURE_TYPE_OK: "OK", mavlink.FAILURE_TYPE_OFF: "OFF", mavlink.FAILURE_TYPE_WRONG: "WRONG"}
_MOTOR_FAILURE_LIST = ", ".join(f"{name} {kind}" for kind, name in _MOTOR_FAILURES.items()) + " with param4"
#: the ``LinkStats`` figures that are a largest value, not a count: over several links, their largest
_LINK_MAXIMA = ("most_packets",)
_now, _cpu = time.perf_counter, time.thread_time          # the input budget's clock and the CPU meter's


class GroundStationLink:
    """Ground-station endpoint of a flight stack.

    Parameters
    ----------
    peer : (host, port) of the ground station (14550 by convention)
    vehicle : ``flightstack.vehicle.VehicleView``, what is reported
    modes : ``flightstack.modes.Modes``, what the vehicle commands change
    parameters : ``flightstack.gcs.param_protocol.ParameterTable``, the parameter microservice
    store : ``flightstack.parameter_store.ParameterStore``, the values in force (its settings are
        read live; PREFLIGHT_STORAGE saves it)
    events : ``flightstack.vehicle.FlightEvents``; relay_fault : ``(rotor, mu, at_s)`` to the plant
    bind : (host, port) of this endpoint; None: any free port on the interface that reaches the
        peer (``flightstack.runtime.local_address_to``: 127.0.0.1 for a peer on this host), so the
        endpoint listens where the ground station is and nowhere else
    signing : ``flightstack.mavlink.signing.Signing`` or None (unsigned); the ground-station links
        of a vehicle share one (:class:`GroundStations`)

    Attributes
    ----------
    fellows : the other ground-station links of the vehicle (an accepted parameter set is echoed
        on them too)
    streams : ``flightstack.gcs.streams.TelemetryStreams``, the link's telemetry streams (their
        intervals and next times)
    """

    def __init__(self, peer, *, vehicle, modes, parameters, store, events, relay_fault, bind=None,
                 signing: Signing | None = None):
        self.vehicle, self.modes, self.parameters, self.store = vehicle, modes, parameters, store
        self.events, self.relay_fault = events, relay_fault
        given = bind is not None
        if not given:
            bind = (local_address_to(peer, "--gcs"), 0)
        try:
            self.link = MavUdp(bind, peer, store.settings["stack"]["system_id"], mavlink.MAV_COMP_ID_AUTOPILOT1,
                               signing=signing)
        except OSError as exc:                             # a --gcs-bind address not of this host
            raise ValueError(f"--gcs-bind {bind[0]}: {exc.strerror}") from None
        try:                                               # and one that reaches the ground station
            if given:
                local_address_to(peer, f"--gcs-bind {bind[0]}: ground station", source=bind[0])
        except ValueError:
            self.link.close()
            raise
        self.fellows: list = []
        self.duplicate_id_said = False
        self.streams = TelemetryStreams(vehicle, store, self.link.stats)
        self._param_queue: list = []          # indices still to stream after PARAM_REQUEST_LIST
        self._saving: list = []               # PREFLIGHT_STORAGE writes not yet said done (futures)
        self.commands = 0                     # COMMAND_LONG and COMMAND_INT received
        self.refused_commands = 0             # commands (and SET_MODE) refused
        self.sensor_messages_ignored = 0
        self.param_sets = 0
        self.param_refused = 0
        self.setpoints = 0
        self.setpoints_refused = 0
        self.missions_refused = 0
        self.timesyncs = 0                    # TIMESYNC requests answered
        self.handling_deferred = 0            # ticks that stopped handling on the time budget
        self._unhandled: deque = deque()      # messages read and not handled yet (at most the packet budget)

    @property
    def _settings(self) -> dict:
        return self.store.settings

    def send_heartbeat(self) -> None:
        self.link.send(self.vehicle.heartbeat())

    def stats(self) -> dict:
        """The link's counters for the run summary."""
        host, port = self.link.peer or ("", 0)
        return {"peer": f"{host}:{port}", "link": self.link.stats.as_dict(), "kernel_drops": self.link.kernel_drops(),
                **{name: getattr(self, name) for name in COUNTERS}}

    # ------------------------------------------------------------------ commands
    def _ack(self, command: int, result: int, m) -> None:
        self.link.send(mavlink.MAVLink_command_ack_message(command, result, 0, 0, m.get_srcSystem(),
                                                          m.get_srcComponent()))

    def _say(self, why: str, t_s: float) -> None:
        """A refusal's STATUSTEXT (rate-limited: ``FlightEvents.refuse``)."""
        self.events.refuse(why, t_s)

    def _command(self, m, t_s: float) -> None:
        """COMMAND_LONG or COMMAND_INT: executed, answered with one COMMAND_ACK, then what it asked
        for is sent."""
        self.commands += 1
        if not self._for_us(m):
            return                                            # not for us: no answer (MAVLink rule)
        c = m.command
        then = []
        if c not in COMMANDS:
            result, why = mavlink.MAV_RESULT_UNSUPPORTED, ""
        else:
            p, why = command_int_params(m) if m.get_type() == "COMMAND_INT" else \
                ([m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7], "")
            if not why:
                p, why = read_params(c, p)
            if why:
                result = mavlink.MAV_RESULT_DENIED
            else:
                try:
                    result, why, then = getattr(self, COMMANDS[c].execute)(p, t_s)
                except (ValueError, OverflowError, TypeError) as exc:
                    result, why = mavlink.MAV_RESULT_FAILED, f"{command_name(c)} failed: {str(exc)[:60]}"
        self._ack(c, result, m)
        if why:
            self.refused_commands += 1
            self._say(why, t_s)
        if then:
            self.link.send(*then)

    # the commands' methods (flightstack.gcs.commands.COMMANDS names each): each returns
    # (MAV_RESULT, the reason of a refusal or '', messages to send after the ACK); p[i - 1] is
    # param i as read_params gives it
    def _message_interval(self, p, t_s):
        result, why = self.streams.set_interval(int(p[0]), p[1], t_s)
        return result, why, []

    def _request_message(self, p, t_s):
        mid = int(p[0])
        if mid == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            msg = autopilot_version_message(self._settings["stack"]["system_id"])
        elif mid in self.streams.interval_s:
            msg = self.streams.message(mid, t_s)
            if msg is None:                                   # HOME_POSITION before the first fix
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "", []
        else:
            return mavlink.MAV_RESULT_UNSUPPORTED, "", []
        return mavlink.MAV_RESULT_ACCEPTED, "", [msg]

    def _storage(self, p, t_s):
        """Write the parameters to files, off the control path (``ParameterStore.save``): ACCEPTED
        when asked; "params saved" or "param save failed" said once written (:meth:`_saves_done`).
        One save in flight per ground station: asked again before the last one was said done (in
        the same tick; real time, until it is written), TEMPORARILY_REJECTED and said, so requests
        never pile up in the writer's queue (lockstep waits for each save within its tick: the
        answers are the same every run)."""
        if int(p[0]) != 1:                                    # only: write the parameters to a file
            return mavlink.MAV_RESULT_UNSUPPORTED, "", []
        if self._saving:
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "param save refused: the last save is being written", []
        self._saving.append(self.store.save())
        return mavlink.MAV_RESULT_ACCEPTED, "", []

    def _saves_done(self, t_s: float) -> None:
        """Say how the saves asked for have ended: those done (real time), or all of them, waited
        for (lockstep: the tick's answer is sent, the plant waits for nothing; the log is the same
        every run)."""
        wait = self.vehicle.lockstep
        pending = []
        for future in self._saving:
            if not (wait or future.done()):
                pending.append(future)
                continue
            try:
                self.events.say(mavlink.MAV_SEVERITY_INFO, f"params saved: {future.result().name}", t_s)
            except OSError as exc:
                self.events.say(mavlink.MAV_SEVERITY_WARNING, f"param save failed: {exc.strerror}", t_s)
        self._saving = pending

    @staticmethod
    def _vehicle(answer) -> tuple:
        """A Modes answer (accepted, reason) as a command result."""
        ok, why = answer
        return (mavlink.MAV_RESULT_ACCEPTED, "", []) if ok else (mavlink.MAV_RESULT_DENIED, why, [])

    def _arm(self, p, t_s):
        v = self.vehicle
        return self._vehicle(self.modes.arm(p[0] >= 0.5, int(p[1]) == FORCE_DISARM, v.health(), v.measurement,
                                            v.position_ned_m, v.velocity_ned_m_s))

    def _set_mode(self, p, t_s):
        if not int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_DENIED, "mode refused: only custom modes (base flag 1)", []
        return self._vehicle(self.modes.set_mode(int(p[1]), self.vehicle.measurement, self.vehicle.position_ned_m))

    def _takeoff(self, p, t_s):
        return self._vehicle(self.modes.takeoff(p[6], self.vehicle.measurement, self.vehicle.position_ned_m,
                                                math.radians(p[3])))

    def _land(self, p, t_s):
        return self._vehicle(self.modes.land(self.vehicle.measurement, self.vehicle.position_ned_m,
                                             math.radians(p[3])))

    def _inject_failure(self, p, t_s):
        """MAV_CMD_INJECT_FAILURE on a motor: param1 FAILURE_UNIT_SYSTEM_MOTOR, param2 the failure
        type (OK: mu = 1; OFF: mu = 0, or param4; WRONG: mu = param4), param3 the rotor 1..4 (0:
        all), param4 the remaining effectiveness mu in [0, 1], param5 the flight time (s) at which
        it starts, 0, NaN or past: now (params 4 and 5: this project's convention). Refused unless
        ``safety.fault_injection`` (SYS_FAILURE_EN) is 1, as PX4 does; refused too with a start
        later than now: the plant schedules a relayed fault and cannot cancel it, so a fault for
        later would still fire after SYS_FAILURE_EN is set back to 0."""
        refused = mavlink.MAV_RESULT_DENIED
        if not self._settings["safety"]["fault_injection"]:
            return refused, "fault refused: fault injection disabled (SYS_FAILURE_EN 0)", []
        if int(p[0]) != mavlink.FAILURE_UNIT_SYSTEM_MOTOR:
            return refused, "fault refused: only motors (param1 101)", []
        kind, rotor, mu = int(p[1]), int(p[2]), p[3]
        if kind not in _MOTOR_FAILURES:
            return refused, f"fault refused: failure type {kind} on a motor ({_MOTOR_FAILURE_LIST})", []
        if not 0 <= rotor <= 4:
            return refused, f"fault refused: rotor {rotor} (0 all, 1..4)", []
        if kind == mavlink.FAILURE_TYPE_OK:
            mu = 1.0
        elif kind == mavlink.FAILURE_TYPE_OFF and math.isnan(mu):
            mu = 0.0
        if not 0.0 <= mu <= 1.0:
            return refused, "fault refused: param4 (mu) not in [0, 1]", []
        if float(p[4]) > t_s:
            return refused, f"fault refused: start t = {float(p[4]):g} s is later than now ({t_s:g} s)", []
        self.relay_fault(rotor, float(mu), max(float(p[4]), 0.0))
        return mavlink.MAV_RESULT_ACCEPTED, "", []


    def _set_mode_message(self, m, t_s: float) -> None:
        """SET_MODE (deprecated, still sent by some ground stations): like MAV_CMD_DO_SET_MODE, no ACK."""
        if m.target_system not in (0, self._settings["stack"]["system_id"]):
            return
        ok, why = (self.modes.set_mode(int(m.custom_mode), self.vehicle.measurement, self.vehicle.position_ned_m)
                   if m.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else
                   (False, "mode refused: only custom modes (base flag 1)"))
        if not ok:
            self.refused_commands += 1
            self._say(why, t_s)

    def _offboard(self, m, t_s: float) -> None:
        """SET_POSITION_TARGET_LOCAL_NED and SET_ATTITUDE_TARGET (see module docstring)."""
        if not self._for_us(m):
            return
        modes = self.modes
        if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            mask = m.type_mask
            if m.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED or mask & 0b111:
                self.setpoints_refused += 1              # needs a position in LOCAL_NED
                return
            p = (m.x, m.y, m.z)
            v = (0.0, 0.0, 0.0) if mask & 0b111000 else (m.vx, m.vy, m.vz)
            yaw = math.nan if mask & 1024 else m.yaw
            if not all(math.isfinite(x) for x in p + v):
                self.setpoints_refused += 1
                return
            ok, why = modes.position_target(p, v, yaw)
        else:
            use_thrust = not m.type_mask & 64
            if m.type_mask & 128 or not all(map(math.isfinite, m.q)) or (use_thrust and not math.isfinite(m.thrust)) \
                    or abs(math.sqrt(sum(c * c for c in m.q)) - 1.0) > 0.01:
                self.setpoints_refused += 1              # needs a finite unit quaternion
                return
            euler = np.empty(3)
            quat_to_euler(np.array(m.q, dtype=float), euler)
            climb = 0.0 if not use_thrust else \
                (min(max(m.thrust, 0.0), 1.0) - 0.5) * 2.0 * self._settings["position_control"]["max_climb_m_s"]
            ok, why = modes.attitude_target(euler, climb)
        if not ok:
            self.setpoints_refused += 1                  # beyond a limit: not followed, said (rate-limited)
            self._say(why, t_s)
            return
        self.setpoints += 1

    def _for_us(self, m) -> bool:
        own = self._settings["stack"]["system_id"]
        return m.target_system in (0, own) and m.target_component in (0, mavlink.MAV_COMP_ID_AUTOPILOT1)

    def _parameter(self, m, t_s: float) -> None:
        """The parameter microservice: list, read by index or name, set with echo (an accepted
        set on every ground station)."""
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
        i, why = self.parameters.set(name, float(m.param_value), m.param_type, self.modes.flight_lock)
        if why is not None:
            self.param_refused += 1
            self._say(why, t_s)
        if i is not None:
            echo = self.parameters.value_message(i)
            for station in [self] if why is not None else [self, *self.fellows]:
                station.link.send(echo)
            if why is None:                                    # the change is in the flight log
                self.events.note(f"param {name} = {echo.param_value:g}", t_s, logged=echo)

    def _service(self, m, t_s: float) -> None:
        """The mission protocol, TIMESYNC and PING."""
        t = m.get_type()
        if t == "TIMESYNC":
            if m.tc1 == 0:                                     # a request (a reply has our time in tc1)
                self.timesyncs += 1
                self.link.send(mavlink.MAVLink_timesync_message(int(round(t_s * 1e9)), m.ts1))
        elif t == "PING":
            if m.target_system == 0:                           # a request to all
                self.link.send(mavlink.MAVLink_ping_message(m.time_usec, m.seq, m.get_srcSystem(),
                                                            m.get_srcComponent()))
        elif self._for_us(m):
            answer, why = mission_answer(m)
            self.link.send(answer)
            if why:
                self.missions_refused += 1
                self._say(why, t_s)

    # ------------------------------------------------------------------ the task
    def tick(self, t_s: float) -> None:
        """Handle ground-station input within its budget (:meth:`_input`) and send the streams
        that are due (a loop-rate task)."""
        self._input(t_s)
        if self.link.stats.own_heartbeats and not self.duplicate_id_said:
            self._duplicate_id(t_s)
        if self._saving:
            self._saves_done(t_s)
        self._streams(t_s)

    def _duplicate_id(self, t_s: float) -> None:
        """A vehicle's HEARTBEAT with this vehicle's system id came over the ground-station link
        (a ground station or router that relays between vehicles: another vehicle has the same
        id, and a command for one reaches both): a warning, once, as PX4 gives it."""
        self.duplicate_id_said = True
        sysid = self._settings["stack"]["system_id"]
        host, port = self.link.peer or ("?", 0)
        self.events.say(mavlink.MAV_SEVERITY_WARNING, f"duplicate system id {sysid} on the ground-station link", t_s)
        console(f"flightstack: warning: another vehicle with system id {sysid} on the ground-station link "
                f"{host}:{port} (its HEARTBEAT arrived here); give each vehicle its own stack.system_id")

    def _input(self, t_s: float) -> None:
        """The tick's input work within the budget ``input.gcs_*``: at most ``gcs_max_packets``
        packets read and, in real time, at most ``gcs_max_s`` seconds of reading and handling
        together: no datagram is started and no message handled after them (the tick's first
        message always is). Messages read and not handled are handled first by the next ticks,
        which read nothing new until they are done (so at most the packet budget waits, in order;
        ``handling_deferred`` counts the ticks that left some). In lockstep the budget counts
        packets only, as the plant link's: every message read is handled in its tick and the
        clock is not looked at, so what a tick does never depends on the machine's speed. The
        whole input work, reading and handling, is metered in the link's ``input`` (wall time)
        and ``input_cpu`` (CPU time) meters."""
        link, queue = self.link, self._unhandled
        if not queue and not link.wait(0.0):
            return
        t0, cpu0 = _now(), _cpu()
        budget, cfg = link.budget, self._settings["input"]
        budget.max_packets = int(cfg["gcs_max_packets"])
        budget.max_s = math.inf if self.vehicle.lockstep else cfg["gcs_max_s"]
        deadline = t0 + budget.max_s
        if not queue:
            queue.extend(link.receive(metered=False))
        handled = False
        while queue:
            if handled and deadline < math.inf and _now() >= deadline:
                self.handling_deferred += 1
                break
            m = queue.popleft()
            try:
                self._handle(m, t_s)
            except (ValueError, OverflowError, TypeError, struct.error) as exc:   # refused: one
                self.events.say(mavlink.MAV_SEVERITY_WARNING,                     # message never
                                f"{m.get_type()} refused: {str(exc)[:60]}", t_s)  # stops the loop
            handled = True
        link.stats.input.add(_now() - t0)
        link.stats.input_cpu.add(_cpu() - cpu0)

    def _handle(self, m, t_s: float) -> None:
        """One message from the ground station."""
        mid = m.get_msgId()
        if mid in _SENSOR_IDS:
            self.sensor_messages_ignored += 1                  # sensors come from the plant link only
        elif mid in (mavlink.MAVLINK_MSG_ID_COMMAND_LONG, mavlink.MAVLINK_MSG_ID_COMMAND_INT):
            self._command(m, t_s)
        elif mid in _PARAM_IDS:
            self._parameter(m, t_s)
        elif mid in _OFFBOARD_IDS:
            self._offboard(m, t_s)
        elif mid == mavlink.MAVLINK_MSG_ID_SET_MODE:
            self._set_mode_message(m, t_s)
        elif mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT and m.get_srcSystem() == self._settings["stack"]["system_id"] \
                and m.type != mavlink.MAV_TYPE_GCS:                # another vehicle with our system id
            self.link.stats.own_heartbeats += 1
        elif mid in MISSION_IDS or mid in (mavlink.MAVLINK_MSG_ID_TIMESYNC, mavlink.MAVLINK_MSG_ID_PING):
            self._service(m, t_s)

    def _streams(self, t_s: float) -> None:
        """Parameters still to list, and the telemetry streams that are due
        (:meth:`TelemetryStreams.due`)."""
        if self._param_queue:                                  # paced: a few per tick
            batch, self._param_queue = self._param_queue[:8], self._param_queue[8:]
            self.link.send(*(self.parameters.value_message(i) for i in batch))
        msgs = self.streams.due(t_s)
        if msgs:
            self.link.send(*msgs)

    def close(self) -> None:
        self.link.close()


_MISSING = [c.execute for c in COMMANDS.values() if not callable(getattr(GroundStationLink, c.execute, None))]
assert not _MISSING, f"flightstack.gcs.commands.COMMANDS names methods GroundStationLink lacks: {_MISSING}"


class GroundStations:
    """The ground-station links of one vehicle (``--gcs`` once or more): each has its own port,
    streams, answers and counters; all share the vehicle, its modes and its parameters, so a
    command from any is obeyed and an accepted parameter set is echoed to all. Signed, they share
    one signing state (as ArduPilot shares its signing across channels): one replay history, so a
    signed packet accepted on one link is a replay on every other, and one outgoing timestamp.

    Parameters
    ----------
    peers : (host, port) of each ground station
    bind_host : the address every station's endpoint binds (any free port each), or None: the
        interface that reaches that station (``--gcs-bind``)
    signing_key : 32-byte MAVLink 2 signing key of all the links, or None (unsigned)
    **kw : as :class:`GroundStationLink` takes them (``bind`` and ``signing`` excepted)
    """

    def __init__(self, peers, bind_host: str | None = None, signing_key: bytes | None = None, **kw):
        signing = Signing(signing_key, link_id=2) if signing_key else None
        self.stations = [GroundStationLink(peer, bind=None if bind_host is None else (bind_host, 0), signing=signing,
                                           **kw) for peer in peers]
        for s in self.stations:
            s.fellows = [o for o in self.stations if o is not s]

    def tick(self, t_s: float) -> None:
        for s in self.stations:
            s.tick(t_s)

    def send_heartbeat(self) -> None:
        for s in self.stations:
            s.send_heartbeat()

    def stats(self) -> dict:
        """Every counter summed over the stations (``link`` per key, ``by_type`` per type; a
        largest-per-call figure, ``most_packets``, and a meter's largest figures are the largest
        over the stations), and ``stations``: each station's own."""
        each = [s.stats() for s in self.stations]
        total = {k: sum(e[k] for e in each) for k in COUNTERS}
        drops = [e["kernel_drops"] for e in each if e["kernel_drops"] is not None]
        link = {}
        for e in each:
            for k, v in e["link"].items():
                if k == "by_type":
                    by = link.setdefault("by_type", {})
                    for t, n in v.items():
                        by[t] = by.get(t, 0) + n
                elif isinstance(v, dict):                      # an input-time meter: calls and time
                    met = link.setdefault(k, {})               # summed, the worst station's figures
                    for name, x in v.items():
                        if name in ("calls", "total_s"):
                            met[name] = met.get(name, 0) + x
                        elif met.get(name) is None or (x is not None and x > met[name]):
                            met[name] = x                      # None: a meter without calls
                elif k in _LINK_MAXIMA:
                    link[k] = max(link.get(k, v), v)
                else:
                    link[k] = link.get(k, 0) + v
        return {**total, "link": link, "kernel_drops": sum(drops) if drops else None, "stations": each}

    def close(self) -> None:
        for s in self.stations:
            s.close()
