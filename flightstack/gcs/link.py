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

Also answered, each by a part of the link: the parameter microservice
(``flightstack.gcs.param_protocol.ParameterService``: list, read, set with echo to every ground
station, and the PREFLIGHT_STORAGE saves), the offboard setpoints
(``flightstack.gcs.offboard.OffboardIntake``: what is accepted, and what is refused and counted),
and the small services (``flightstack.gcs.services.SmallServices``: the mission protocol of a
vehicle without missions, ``flightstack.gcs.missions``, TIMESYNC and PING). The link reads each
message within its input budget, decides whether it is addressed to this vehicle and hands it to
the part; commands, SET_MODE, the duplicate-system-id watch and the streams are its own.

Sensor messages arriving here are never used: only the plant link feeds the estimator; they are
counted.

The link talks to the modes' public API (``flightstack.modes.Modes``), to a read-only view of the
vehicle (``flightstack.vehicle.VehicleView``), to the parameter service and store
(``flightstack.gcs.param_protocol``, ``flightstack.parameter_store``) and to the flight's events
(``flightstack.vehicle.FlightEvents``); a fault goes to the plant through the ``relay_fault`` it
is given.

Why this file is long: it is one endpoint's receive side (its input budget, the dispatch, every
command's method: ``flightstack.gcs.commands``) and the summing of several endpoints' counters.
"""
from __future__ import annotations

import math
import struct
import time
from collections import deque

from flightstack.gcs.commands import COMMANDS, command_int_params, command_name, read_params
from flightstack.gcs.missions import MISSION_IDS
from flightstack.gcs.offboard import OFFBOARD_IDS, OffboardIntake
from flightstack.gcs.param_protocol import ParameterService
from flightstack.gcs.services import SmallServices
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
    params : ``flightstack.gcs.param_protocol.ParameterService``, the link's side of the parameter
        microservice (listing, saves in flight, ``sets`` and ``refused``)
    offboard : ``flightstack.gcs.offboard.OffboardIntake``, the offboard setpoints (``setpoints``
        followed, ``refused``)
    services : ``flightstack.gcs.services.SmallServices``, mission, TIMESYNC and PING answers
        (``timesyncs``, ``missions_refused``)
    commands, refused_commands, sensor_messages_ignored, handling_deferred : counts (COMMAND_LONG
        and COMMAND_INT received; commands and SET_MODE refused; sensor messages not used; ticks
        that stopped handling on the time budget)
    """

    def __init__(self, peer, *, vehicle, modes, parameters, store, events, relay_fault, bind=None,
                 signing: Signing | None = None):
        self.vehicle, self.modes, self.store = vehicle, modes, store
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
        self.params = ParameterService(parameters, store, events, self.link)
        self.offboard = OffboardIntake(modes, store, events)
        self.services = SmallServices(self.link, events)
        self.commands = 0                     # COMMAND_LONG and COMMAND_INT received
        self.refused_commands = 0             # commands (and SET_MODE) refused
        self.sensor_messages_ignored = 0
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
        params, offboard, services = self.params, self.offboard, self.services
        counts = {"commands": self.commands, "refused_commands": self.refused_commands,
                  "sensor_messages_ignored": self.sensor_messages_ignored, "param_sets": params.sets,
                  "param_refused": params.refused, "setpoints": offboard.setpoints,
                  "setpoints_refused": offboard.refused, "missions_refused": services.missions_refused,
                  "timesyncs": services.timesyncs, "handling_deferred": self.handling_deferred}
        return {"peer": f"{host}:{port}", "link": self.link.stats.as_dict(), "kernel_drops": self.link.kernel_drops(),
                **{name: counts[name] for name in COUNTERS}}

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
        """MAV_CMD_PREFLIGHT_STORAGE: the parameters written to files, off the control path, one
        save in flight per ground station (:meth:`ParameterService.storage`)."""
        return self.params.storage(p)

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

    def _for_us(self, m) -> bool:
        own = self._settings["stack"]["system_id"]
        return m.target_system in (0, own) and m.target_component in (0, mavlink.MAV_COMP_ID_AUTOPILOT1)

    # ------------------------------------------------------------------ the task
    def tick(self, t_s: float) -> None:
        """Handle ground-station input within its budget (:meth:`_input`), say the saves that have
        ended, and send the parameters still to list and the streams that are due (a loop-rate
        task)."""
        self._input(t_s)
        if self.link.stats.own_heartbeats and not self.duplicate_id_said:
            self._duplicate_id(t_s)
        params = self.params
        if params.saving:
            params.saves_done(t_s, self.vehicle.lockstep)
        if params.listing:                                     # paced: a few per tick
            params.send_listing()
        msgs = self.streams.due(t_s)                           # TelemetryStreams.due
        if msgs:
            self.link.send(*msgs)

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
            if self._for_us(m):
                self.params.handle(m, t_s, self.modes, self.fellows)
        elif mid in OFFBOARD_IDS:
            if self._for_us(m):
                self.offboard.handle(m, t_s)
        elif mid == mavlink.MAVLINK_MSG_ID_SET_MODE:
            self._set_mode_message(m, t_s)
        elif mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT and m.get_srcSystem() == self._settings["stack"]["system_id"] \
                and m.type != mavlink.MAV_TYPE_GCS:                # another vehicle with our system id
            self.link.stats.own_heartbeats += 1
        elif mid in MISSION_IDS:
            if self._for_us(m):
                self.services.mission(m, t_s)
        elif mid == mavlink.MAVLINK_MSG_ID_TIMESYNC or mid == mavlink.MAVLINK_MSG_ID_PING:
            self.services.time_and_ping(m, t_s)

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
