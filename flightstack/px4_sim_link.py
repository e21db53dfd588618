"""The plant link on PX4's simulator MAVLink API: the flight stack as the simulator's client,
as PX4 SITL is (``flightstack run --simulator px4://HOST:4560``).

The simulator (Gazebo, jMAVSim, AirSim, RotorPy's ``PX4Multirotor``, ``sitl run --api px4``) is a
TCP server; this link connects to it (retrying until it is there), speaks MAVLink 2 and first
sends a HEARTBEAT. It has the interface of :class:`flightstack.plant_link.PlantLink`, which the
flight loop talks to, and nothing else knows which protocol flies:

In (simulator -> stack):
  HIL_SENSOR (107)            the tick's IMU: ``xacc..zacc`` m/s^2 and ``xgyro..zgyro`` rad/s, body
                              FRD; only the fields flagged in ``fields_updated`` are taken (accel
                              0b111, gyro 0b111000; the rest keep their last value; mag, baro are
                              logged); its ``time_usec`` is the stack's clock in lockstep and must
                              increase (a sample whose time goes backwards is refused and counted,
                              ``time_backwards``)
  ODOMETRY (331)              vision / mocap pose: ``frame_id`` MAV_FRAME_LOCAL_NED, ``child_frame_id``
                              MAV_FRAME_BODY_FRD, x, y, z m, ``q`` (w, x, y, z) body -> NED;
                              ``time_usec`` the capture time. When the simulator sends it, it is the
                              position and attitude source
  HIL_STATE_QUATERNION (115)  otherwise the pose: ``attitude_quaternion`` body -> NED, lat/lon degE7
                              (about the first fix: flat earth), ``alt`` mm (height above the ground
                              at ``ground_alt_m``)
  HIL_GPS (113)               logged (its position is the HIL_STATE_QUATERNION's with less precision)
  STATUSTEXT "sitl: end of flight", a closed connection: the end of the flight
Out (stack -> simulator):
  HEARTBEAT (0)               first, then at 1 Hz
  HIL_ACTUATOR_CONTROLS (93)  ``controls[j]`` for PX4 motor output j + 1 = the rotor the airframe's
                              ``simulator_api.px4_motor_rotors[j]`` names, normalised
                              ``(w - w_zero) / (w_full - w_zero)`` in 0..1 (``px4_control_zero_rpm``,
                              ``px4_control_full_rpm``); ``mode`` MAV_MODE_FLAG_SAFETY_ARMED while
                              armed; ``flags`` HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP in lockstep;
                              ``time_usec`` the HIL_SENSOR it answers
No ESC telemetry is part of the API: the rotor speeds come from the flight loop's actuator model
(its existing fallback, with its STATUSTEXT).

Why this file is long: it is the link and the parts only it has (the motor map's out lane, its
counts, the sensor period, the pose source), besides the message table above.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from urllib.parse import parse_qs, urlsplit

import numpy as np

from flightstack.frames import RPM_TO_RAD_S
from flightstack.mavlink.protocol import layout
from flightstack.mavlink.tcp import MavTcp
from flightstack.mavlink.protocol import mavlink
from flightstack.mavlink.udp import InputBudget
from flightstack.schema import ParamError
from flightstack.plant_link import ActuatorOut, LinkCounts, PlantLink

__all__ = ["PX4_SCHEME", "CONNECT_TIMEOUT_S", "RATE_SAMPLES", "parse_simulator_url", "Px4SimLink", "px4_motor_map",
           "FIELDS_ACCEL", "FIELDS_GYRO", "Px4Outputs", "Px4LinkCounts", "SensorRate", "SimulatorPose"]

PX4_SCHEME = "px4"
RATE_SAMPLES = 64                 # the sensor period: the shortest of the first intervals
CONNECT_TIMEOUT_S = 60.0           # the simulator must accept the connection within this (PX4 SITL waits)
FIELDS_ACCEL = 0b111               # HIL_SENSOR fields_updated: xacc, yacc, zacc
FIELDS_GYRO = 0b111000             # xgyro, ygyro, zgyro
_SENSOR = layout(mavlink.MAVLink_hil_sensor_message)
_S = _SENSOR.index
_S_TIME, _S_FIELDS = _S["time_usec"].start, _S["fields_updated"].start
_S_ACC, _S_GYRO = _S["xacc"].start, _S["xgyro"].start
_ACTUATORS = layout(mavlink.MAVLink_hil_actuator_controls_message)
_A = _ACTUATORS.index
_A_CONTROLS = _A["controls"]
_R_EARTH = 6378137.0
_LOCKSTEP = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def parse_simulator_url(text: str) -> dict:
    """``px4://HOST:PORT[?ground_alt_m=X]`` -> {'host', 'port', 'ground_alt_m'}; ValueError naming
    what was expected."""
    u = urlsplit(text)
    if u.scheme != PX4_SCHEME or not u.hostname or u.port is None:
        raise ValueError(f"--simulator: expected px4://HOST:PORT (PX4's simulator API, port 4560 + instance), "
                         f"got {text!r}")
    q = parse_qs(u.query)
    extra = set(q) - {"ground_alt_m"}
    if extra:
        raise ValueError(f"--simulator {text}: unknown option {sorted(extra)[0]!r} (known: ground_alt_m)")
    try:
        ground = float(q.get("ground_alt_m", ["0"])[0])
    except ValueError:
        raise ValueError(f"--simulator {text}: ground_alt_m: expected a number (m)") from None
    if not math.isfinite(ground):
        raise ValueError(f"--simulator {text}: ground_alt_m: expected a finite number (m)")
    return {"host": u.hostname, "port": u.port, "ground_alt_m": ground}


def px4_motor_map(airframe: dict, source: str = "airframe"):
    """(rotor index (0..3) of PX4 output 1..4, w_zero rad/s, w_full rad/s) from the airframe's
    ``simulator_api`` section; ParamError if the map is missing or not a permutation of 1..4."""
    api = airframe["simulator_api"]
    rotors = api["px4_motor_rotors"]
    key = "simulator_api.px4_motor_rotors"
    if rotors is None:
        raise ParamError(source, key, "the rotor (1..4) on each PX4 motor output, e.g. [2, 4, 1, 3] for a quad X "
                         "numbered front-left, front-right, rear-right, rear-left", "missing value")
    idx = [int(r) - 1 for r in rotors]
    if sorted(idx) != [0, 1, 2, 3] or any(float(r) != int(r) for r in rotors):
        raise ParamError(source, key, "a permutation of 1, 2, 3, 4", list(rotors))
    full = api["px4_control_full_rpm"] or airframe["actuator"]["max_speed_rpm"]
    zero = api["px4_control_zero_rpm"]
    if not full > zero:
        raise ParamError(source, "simulator_api.px4_control_full_rpm", f"more than px4_control_zero_rpm ({zero:g})",
                         full)
    return np.array(idx), zero * RPM_TO_RAD_S, full * RPM_TO_RAD_S


class Px4Outputs(ActuatorOut):
    """The out lane on PX4's simulator API: :class:`ActuatorOut` with the airframe's motor map
    (the controls are PX4 motor outputs 1..4, normalised between ``w_zero`` and ``w_full``).

    Parameters
    ----------
    w_min, w_max : rotor-speed limits, rad/s (the actuator model's and the idle speed)
    motor_map : :func:`px4_motor_map`'s tuple

    Attributes
    ----------
    output_rotor : (4,) the rotor index (0..3) of PX4 outputs 1..4
    w_zero, w_full : rad/s, the rotor speeds of controls 0 and 1
    """

    def __init__(self, w_min: float, w_max: float, motor_map):
        super().__init__(w_min, w_max)
        self.output_rotor, self.w_zero, self.w_full = motor_map

    def controls(self, w_cmd, out) -> None:
        """``out[0:4]``: the controls of PX4 outputs 1..4 from rotor-speed commands ``w_cmd`` (4,) rad/s
        (this airframe's order), clipped to 0..1."""
        span = self.w_full - self.w_zero
        for j in range(4):
            out[j] = min(max((w_cmd[self.output_rotor[j]] - self.w_zero) / span, 0.0), 1.0)


@dataclass
class Px4LinkCounts(LinkCounts):
    """:class:`LinkCounts` and what the PX4-API link refuses besides.

    Attributes
    ----------
    time_backwards : HIL_SENSOR samples refused for a time before the last sample's
    refused_odometry_frame : ODOMETRY refused for its frames (not LOCAL_NED / BODY_FRD)
    """

    time_backwards: int = 0
    refused_odometry_frame: int = 0


class SensorRate:
    """The simulator's HIL_SENSOR period, measured: the shortest of the first :data:`RATE_SAMPLES`
    intervals (a real-time simulator may skip samples); said once if it is not the loop's (the
    controller's dt is the loop's).

    Parameters
    ----------
    loop_rate_hz : the loop's rate (``stack.loop_rate_hz``), Hz
    events : ``flightstack.vehicle.FlightEvents`` (the warning)

    Attributes
    ----------
    period_us : the measured period, us (None: no interval yet)
    samples : the intervals measured so far (at most :data:`RATE_SAMPLES`)
    """

    def __init__(self, loop_rate_hz: float, events):
        self.loop_rate_hz, self.events = loop_rate_hz, events
        self.period_us = None
        self.samples = 0
        self._said = False

    def interval(self, period_us: int, t_s: float) -> None:
        """One interval between samples, ``period_us`` us, at flight time ``t_s``."""
        self.samples += 1
        if self.period_us is None or period_us < self.period_us:
            self.period_us = period_us
        loop_us = 1e6 / self.loop_rate_hz
        if self.samples == RATE_SAMPLES and abs(self.period_us - loop_us) > 0.1 * loop_us and not self._said:
            self._said = True
            self.events.say(mavlink.MAV_SEVERITY_WARNING, f"HIL_SENSOR every {self.period_us} us, the loop is "
                            f"built for {loop_us:.0f} us (stack.loop_rate_hz)", t_s)


class SimulatorPose:
    """The simulator's pose for the estimator: ODOMETRY when the simulator sends it, else
    HIL_STATE_QUATERNION about its first fix (module docstring).

    Parameters
    ----------
    ground_alt_m : the ground's altitude, m (HIL_STATE_QUATERNION's ``alt`` less this is the height)
    pending : the link's ``pending_mocap`` (each pose is appended: (capture time s, q, p NED m))
    counts : the link's :class:`Px4LinkCounts` (refused poses)

    Attributes
    ----------
    source : "ODOMETRY" or "HIL_STATE_QUATERNION", the first seen (None: none yet)
    origin_latlon : (lat, lon) deg of the first fix: the local NED origin (None: none yet)
    """

    def __init__(self, ground_alt_m: float, pending: list, counts: Px4LinkCounts):
        self.ground_alt_m, self.pending, self.counts = ground_alt_m, pending, counts
        self.source = None
        self.origin_latlon = None

    def odometry(self, m) -> None:
        """An ODOMETRY ``m``: its pose, if in LOCAL_NED / BODY_FRD and valid."""
        if m.frame_id != mavlink.MAV_FRAME_LOCAL_NED or m.child_frame_id not in (mavlink.MAV_FRAME_BODY_FRD, 0):
            self.counts.refused_odometry_frame += 1
            return
        q, p = np.array(m.q, dtype=float), np.array([m.x, m.y, m.z], dtype=float)
        if not self._ok(q, p):
            return
        self.source = "ODOMETRY"
        self.pending.append((m.time_usec * 1e-6, q, p))

    def state(self, m) -> None:
        """A HIL_STATE_QUATERNION ``m``: its pose (flat earth about the first fix), unless ODOMETRY is the source."""
        if self.source == "ODOMETRY":
            return
        lat, lon = m.lat * 1e-7, m.lon * 1e-7
        origin = self.origin_latlon
        if origin is None:
            origin = self.origin_latlon = (lat, lon)
        lat0, lon0 = origin
        p = np.array([math.radians(lat - lat0) * _R_EARTH,
                      math.radians(lon - lon0) * _R_EARTH * math.cos(math.radians(lat0)),
                      -(m.alt * 1e-3 - self.ground_alt_m)])
        q = np.array(m.attitude_quaternion, dtype=float)
        if not self._ok(q, p):
            return
        self.source = "HIL_STATE_QUATERNION"
        self.pending.append((m.time_usec * 1e-6, q, p))

    def _ok(self, q, p) -> bool:
        """True if ``q`` is a finite unit quaternion (within 0.01) and ``p`` finite, else counted refused."""
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(p)) and abs(np.linalg.norm(q) - 1.0) < 0.01):
            self.counts.rejected_values += 1
            return False
        return True


class Px4SimLink(PlantLink):
    """The flight stack's end of PX4's simulator API (a TCP client): :class:`PlantLink`'s
    interface on other messages (module docstring).

    Parameters
    ----------
    simulator : :func:`parse_simulator_url`'s dict
    motor_map : :func:`px4_motor_map`'s tuple
    The others as :class:`PlantLink` (``bind`` is not used: a client's port is the system's choice;
    ``signing_key`` must be None: PX4's simulator link is unsigned).

    Parts besides :class:`PlantLink`'s: :attr:`actuator_out` is a :class:`Px4Outputs` (the motor map),
    :attr:`counts` a :class:`Px4LinkCounts`, :attr:`rate` (:class:`SensorRate`, the simulator's sensor
    period), :attr:`pose` (:class:`SimulatorPose`, the pose source).
    """

    def __init__(self, simulator: dict, motor_map, settings: dict, tlog, w_min: float, w_max: float, gravity: float,
                 realtime: bool, events, signing_key: bytes | None = None):
        if signing_key is not None:
            raise ValueError("--signing-key: PX4's simulator API is unsigned (sign the ground-station links with "
                             "--gcs-signing-key)")
        self.simulator = simulator
        super().__init__(None, (simulator["host"], simulator["port"]), settings, tlog, w_min, w_max, gravity,
                         realtime, events, None, actuator_out=Px4Outputs(w_min, w_max, motor_map),
                         counts=Px4LinkCounts())
        self.events = events
        self.url = f"px4://{simulator['host']}:{simulator['port']}"
        self.pose = SimulatorPose(simulator["ground_alt_m"], self.pending_mocap, self.counts)
        self.rate = SensorRate(settings["stack"]["loop_rate_hz"], events)
        self._close_said = False
        self._connect_tried = False

    def _endpoint(self, bind, plant, st: dict, tlog, signing_key):
        return MavTcp(connect=plant, system_id=st["system_id"], component_id=mavlink.MAV_COMP_ID_AUTOPILOT1,
                      tlog=tlog, clock_us=self.clock.stamp_us, hot_types=("HIL_SENSOR",), budget=InputBudget())

    @property
    def address(self) -> tuple[str, int]:
        return self.udp.address

    # ---------------------------------------------------------------- out
    def send(self, *msgs, log: bool = True) -> None:
        """As :meth:`PlantLink.send`; the first call waits for the simulator to accept the
        connection (at most :data:`CONNECT_TIMEOUT_S`, as PX4 SITL waits for its simulator)."""
        if not self._connect_tried:
            self._connect_tried = True
            if not self.udp.connect_within(CONNECT_TIMEOUT_S):
                print(f"flightstack: no PX4-API simulator at {self.url} (no connection within {CONNECT_TIMEOUT_S:g} s)",
                      file=sys.stderr, flush=True)
        self.udp.send(*msgs, log=log)

    def answer(self, w_src, idle: bool, active: bool, actuator_gain: float) -> np.ndarray:
        """The tick's HIL_ACTUATOR_CONTROLS for sample :attr:`imu_time_us` (the actuator model as
        the own link's), sent; then the tick's log records: what came in, then the answer."""
        out, udp = self.actuator_out, self.udp
        values, w_cmd, t_us, lockstep = out.values, out.w_cmd, self.imu_time_us, self.lockstep
        out.frame(w_src, idle, out.w_min, out.w_max, out.u_act, actuator_gain, t_us, lockstep, active, w_cmd,
                  values, out.txbuf, -1, 0, 0)
        values[_A_CONTROLS] = 0.0
        out.controls(w_cmd, values[_A_CONTROLS.start:_A_CONTROLS.start + 4])
        values[_A["flags"].start] = _LOCKSTEP if lockstep else 0
        pkt = udp.codec.encode_array(_ACTUATORS, values)
        sent = udp.send_packets([pkt], log=False)
        udp.log_received(out.tick_mark)
        if sent:
            udp.log_packet(pkt)
        out.datagram = pkt
        self.last_tick_us = t_us
        return w_cmd

    def send_idle(self, armed: bool) -> None:
        """Every rotor at idle (w_min), in the API's controls; ``armed`` as given."""
        c, out = np.zeros(16), self.actuator_out
        out.controls(np.full(4, out.w_min), c)
        self.udp.send(mavlink.MAVLink_hil_actuator_controls_message(
            self.imu_time_us, c.tolist(), _ARMED if armed else 0, _LOCKSTEP if self.lockstep else 0))

    def send_timesync(self) -> None:
        """Nothing: the API's clock is HIL_SENSOR's ``time_usec``."""

    def relay_fault(self, rotor: int, effectiveness: float, at_s: float = 0.0) -> None:
        """MAV_CMD_INJECT_FAILURE to the simulator (this project's plant in PX4-API mode applies it;
        another simulator may ignore it: the fault is then never confirmed)."""
        super().relay_fault(rotor, effectiveness, at_s)

    # ---------------------------------------------------------------- in
    def wait(self, timeout_s: float, spin_s: float = 0.0) -> bool:
        """True if input is waiting within ``timeout_s``, or the connection has closed (the loop
        then reads :attr:`end_of_flight`)."""
        got = self.udp.wait(timeout_s, spin_s)
        if self.udp.closed:
            self._closed()
            return True
        return got

    def _closed(self) -> None:
        """The simulator closed the connection (or it broke): the end of the flight, said once."""
        self.end_of_flight = True
        if not self._close_said:
            self._close_said = True
            print(f"flightstack: {self.url}: {self.udp.close_reason} after {self.imu_time_us * 1e-6:.3f} s of "
                  f"simulated time; stopping", file=sys.stderr, flush=True)

    def receive_lockstep(self, t_s: float) -> bool:
        """Lockstep: the waiting messages; True if a new HIL_SENSOR came (the clock then shows
        its time). With several samples waiting (a simulator that does not wait for the answer),
        each but the last counts as skipped."""
        self.udp.budget.max_packets = int(self._input["plant_max_packets"])
        msgs = self.udp.receive(log=False)
        got = self.dispatch(msgs, t_s)
        if self.udp.closed:
            self._closed()
        if got:
            self.clock.set(self.imu_time_us)
            self.actuator_out.tick_mark = self.tlog.mark()
        else:
            self.udp.log_received()
        return got

    def receive_realtime(self) -> list:
        budget, cfg = self.udp.budget, self._input
        budget.max_packets = int(cfg["plant_max_packets"])
        msgs = self.udp.receive()
        if self.udp.closed:
            self._closed()
            return self.sample_groups(msgs) + [[]]      # an empty group: the loop reads end_of_flight
        return self.sample_groups(msgs)

    def dispatch(self, msgs, t_s: float) -> bool:
        """Handle the simulator's messages at flight time ``t_s``; True if a new HIL_SENSOR came."""
        got_imu = False
        for m in msgs:
            t = m.get_type()
            if t == "HIL_SENSOR":
                got_imu = self.imu_sample(m.values, got_imu) or got_imu
            elif t == "ODOMETRY":
                self.pose.odometry(m)
            elif t == "HIL_STATE_QUATERNION":
                self.pose.state(m)
            elif t in ("COMMAND_ACK", "STATUSTEXT"):
                super().dispatch([m], t_s)
        return got_imu

    def imu_sample(self, values, superseding: bool = False) -> bool:
        """HIL_SENSOR values (wire order): True if a new sample (its time later than the last);
        only the fields ``fields_updated`` flags are taken; not finite: refused."""
        t_us = int(values[_S_TIME]) if math.isfinite(values[_S_TIME]) else -1
        if t_us < 0:
            self.counts.rejected_values += 1
            return False
        last_us = self.imu_time_us
        if t_us <= last_us and self.last_tick_us >= 0:
            counts = self.counts
            if t_us == last_us:
                counts.duplicate_samples += 1          # the same sample again: answered again
                answer = self.actuator_out.datagram
                if self.lockstep and answer:
                    self.udp.send_packets([answer], log=False)
            else:
                counts.time_backwards += 1
                if counts.time_backwards == 1:
                    self.events.say(mavlink.MAV_SEVERITY_ERROR, f"HIL_SENSOR time_usec went backwards "
                                    f"({t_us} us after {last_us} us): refused", last_us * 1e-6)
            return False
        flags = int(values[_S_FIELDS]) if math.isfinite(values[_S_FIELDS]) else 0
        acc, gyro = values[_S_ACC:_S_ACC + 3], values[_S_GYRO:_S_GYRO + 3]
        take_acc = flags & FIELDS_ACCEL == FIELDS_ACCEL
        take_gyro = flags & FIELDS_GYRO == FIELDS_GYRO
        if (take_acc and not np.all(np.isfinite(acc))) or (take_gyro and not np.all(np.isfinite(gyro))):
            self.counts.rejected_values += 1
            return False
        if take_gyro:
            self.gyro[:] = gyro
        if take_acc:
            self.accel[:] = acc
        if superseding:
            self.counts.samples_skipped += 1
        rate = self.rate
        if rate.samples < RATE_SAMPLES and self.last_tick_us >= 0:
            rate.interval(t_us - last_us, last_us * 1e-6)
        self.imu_time_us = t_us
        return True

    def protocol_stats(self) -> dict:
        """What this link adds to the stack's stats."""
        counts = self.counts
        return {"simulator": self.url, "pose_source": self.pose.source, "time_backwards": counts.time_backwards,
                "refused_odometry_frame": counts.refused_odometry_frame, "sensor_period_us": self.rate.period_us,
                "closed": self.udp.close_reason or None}
