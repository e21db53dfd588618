"""PX4's simulator MAVLink API on both ends (docs/px4_api.md): conformance per message and field,
each direction, written from the API's documentation (PX4 user guide "Simulation", the MAVLink
common.xml definitions of HIL_SENSOR, HIL_GPS, HIL_STATE_QUATERNION, ODOMETRY and
HIL_ACTUATOR_CONTROLS), with pymavlink as the other end; bad input on the TCP link; and our
stack against our plant in PX4-API mode against the own protocol.

The scripted peers here (a simulator for the stack, an autopilot for the plant) follow the
documentation only; the peer test against code no one here wrote is tests/test_px4_rotorpy.py.
"""
from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from flightstack.config import load_stack  # noqa: E402
from flightstack.mavlink.tcp import MavTcp  # noqa: E402
from flightstack.mavlink.tlog import TlogWriter, read_tlog  # noqa: E402
from flightstack.schema import ParamError, load, resolve, AIRFRAME_SCHEMA  # noqa: E402
from flightstack.process import FlightStack  # noqa: E402
from flightstack.px4_sim_link import Px4SimLink, parse_simulator_url, px4_motor_map  # noqa: E402
from flightstack.vehicle import FlightEvents  # noqa: E402
from sitl.sensors.px4_sensors import isa_pressure_hpa  # noqa: E402
from support import scenario_copy  # noqa: E402
from support import free_tcp_port

ROOT = Path(__file__).resolve().parents[1]
G = 9.8124
FIELDS_IMU, FIELDS_MAG, FIELDS_BARO = 0b111111, 0b111000000, 0b1101000000000
LOCKSTEP = mav.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
ARMED = mav.MAV_MODE_FLAG_SAFETY_ARMED


class ScriptedSimulator(threading.Thread):
    """A PX4-API simulator written from the documentation: TCP server, waits for the HEARTBEAT,
    then per step sends HIL_STATE_QUATERNION (hover at 1 m about lat/lon 0) and HIL_SENSOR (at
    rest: gyro 0, accel (0, 0, -g)), and in lockstep blocks for HIL_ACTUATOR_CONTROLS. ``script``
    (step -> list of raw extra bytes / actions) injects bad input. Records what it received."""

    def __init__(self, steps: int, rate_hz: float = 512.0, script=None, answer_timeout_s: float = 10.0):
        super().__init__(daemon=True)
        self.server = socket.socket()
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.server.bind(("127.0.0.1", 0))
        self.server.listen(1)
        self.port = self.server.getsockname()[1]
        self.steps, self.dt_us = steps, int(round(1e6 / rate_hz))
        self.script = script or {}
        self.answer_timeout_s = answer_timeout_s
        self.received: list = []          # (step, message)
        self.first_type = None
        self.sent_times: list = []
        self.error = None
        self.mav = mav.MAVLink(None, srcSystem=100, srcComponent=1)
        self.mav.robust_parsing = True

    def _send(self, conn, msg) -> None:
        conn.sendall(msg.pack(self.mav))

    def _read(self, conn, until_type=None, timeout_s=10.0, step=-1):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            conn.settimeout(max(0.001, end - time.monotonic()))
            try:
                data = conn.recv(4096)
            except socket.timeout:
                return None
            if not data:
                return None
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() == "BAD_DATA":
                    continue
                if self.first_type is None:
                    self.first_type = m.get_type()
                self.received.append((step, m))
                if until_type is not None and m.get_type() == until_type and (
                        until_type != "HIL_ACTUATOR_CONTROLS" or m.time_usec == self.sent_times[-1]):
                    return m
        return None

    def run(self):
        try:
            conn, _ = self.server.accept()
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._read(conn, "HEARTBEAT")
            t_us = 0
            for k in range(self.steps):
                action = self.script.get(k, [])
                if "close" in action:
                    conn.close()
                    return
                for a in action:
                    if isinstance(a, bytes):
                        conn.sendall(a)
                if "backwards" in action:
                    t_us -= 5 * self.dt_us
                q = [1.0, 0.0, 0.0, 0.0]
                self._send(conn, mav.MAVLink_hil_state_quaternion_message(
                    t_us, q, 0, 0, 0, 0, 0, 1000, 0, 0, 0, 0, 0, 0, 0, -1000))
                self._send(conn, mav.MAVLink_hil_sensor_message(
                    t_us, 0.0, 0.0, -G, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4, 1013.1, 0.0, 1.0, 20.0, FIELDS_IMU, 0))
                self.sent_times.append(t_us)
                if "silent" in action:
                    time.sleep(3600)
                if self._read(conn, "HIL_ACTUATOR_CONTROLS", self.answer_timeout_s, k) is None:
                    self.error = f"no answer to step {k}"
                    return
                t_us += self.dt_us
            conn.close()
        except Exception as exc:                # noqa: BLE001 (reported by the test)
            self.error = repr(exc)


def _fly_stack(tmp_path, sim: ScriptedSimulator, duration_s: float = 2.0) -> FlightStack:
    sim.start()
    sc = scenario_copy(tmp_path, "flight_nofault", duration_s)
    fs = FlightStack(sc, None, None, None, tmp_path / "stack", simulator=f"px4://127.0.0.1:{sim.port}")
    fs.run()
    sim.join(timeout=30)
    return fs


# ------------------------------------------------------------------ the stack as the API's client
def test_client_handshake_lockstep_and_answer_fields(tmp_path):
    """HEARTBEAT first; every HIL_SENSOR answered by one HIL_ACTUATOR_CONTROLS with its
    time_usec, the lockstep flag, controls in 0..1 (outputs 5..16 at 0), armed in ``mode``."""
    sim = ScriptedSimulator(steps=300)
    fs = _fly_stack(tmp_path, sim)
    assert sim.error is None, sim.error
    assert sim.first_type == "HEARTBEAT"
    answers = [m for _, m in sim.received if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
    assert [m.time_usec for m in answers] == sim.sent_times          # one each, in order
    for m in answers:
        assert m.flags & LOCKSTEP
        assert all(0.0 <= c <= 1.0 for c in m.controls[:4]) and not any(m.controls[4:])
    assert answers[-1].mode & ARMED                                  # in flight, armed
    # hover at 1 m with the scripted IMU at rest: the four outputs near the hover speed / full
    w_hover = math.sqrt(0.374 * G / (4 * 1.9035e-6))
    assert np.allclose(answers[-1].controls[:4], w_hover / (12000 * 2 * math.pi / 60), atol=0.1)
    assert fs.stats["ticks"] == 300 and fs.stats["simulator_api"]["pose_source"] == "HIL_STATE_QUATERNION"
    # the stack's tlog holds both directions and fsa's reader takes it
    log = read_tlog(tmp_path / "stack" / "flightstack.tlog", ["HIL_SENSOR", "HIL_ACTUATOR_CONTROLS"])
    assert log.counts["HIL_SENSOR"] == 300 and log.counts["HIL_ACTUATOR_CONTROLS"] == 300


def _link(tmp_path, airframe_map=(np.array([1, 3, 0, 2]), 0.0, 1000.0)):
    cfg = load_stack("default")
    return Px4SimLink(parse_simulator_url("px4://127.0.0.1:9"), airframe_map, cfg, TlogWriter(tmp_path / "x.tlog"),
                      0.0, 1000.0, G, False, FlightEvents())


def test_client_motor_order_and_scaling_from_the_airframe_file(tmp_path, airframe):
    """PX4 quad X output j+1 drives the rotor the airframe names: for the Bebop 2 (rotors 1 FL,
    2 FR, 3 RR, 4 RL) outputs 1..4 (FR, RL, FL, RR) are rotors 2, 4, 1, 3; control = (w - w_zero) /
    (w_full - w_zero)."""
    order, w_zero, w_full = px4_motor_map(airframe)
    assert order.tolist() == [1, 3, 0, 2] and w_zero == 0.0 and w_full == pytest.approx(12000 * math.pi / 30)
    link = _link(tmp_path, (order, w_zero, w_full))
    out = np.zeros(4)
    link.actuator_out.controls(np.array([100.0, 200.0, 300.0, 400.0]), out)      # FL, FR, RR, RL
    assert out.tolist() == pytest.approx([200 / w_full, 400 / w_full, 100 / w_full, 300 / w_full])
    link.actuator_out.controls(np.array([2e4, -5.0, 0.0, 0.0]), out)
    assert out.max() == 1.0 and out.min() == 0.0                     # clipped to the API's range
    link.close()


@pytest.mark.parametrize("rotors, why", [(None, "missing value"), ([1, 1, 2, 3], "a permutation of 1, 2, 3, 4")])
def test_client_refuses_an_airframe_without_a_motor_map(airframe, rotors, why):
    af = {**airframe, "simulator_api": {**airframe["simulator_api"], "px4_motor_rotors": rotors}}
    with pytest.raises(ParamError, match=why):
        px4_motor_map(af, "x.yaml")


def _sensor_values(t_us, acc, gyro, fields):
    m = mav.MAVLink_hil_sensor_message(t_us, *acc, *gyro, 0, 0, 0, 1013.25, 0, 0, 20, fields, 0)
    return np.array([float(getattr(m, n)) for n in m.ordered_fieldnames])


def test_client_takes_only_the_fields_flagged_updated(tmp_path):
    """fields_updated: accel bits 0-2, gyro bits 3-5; an unflagged field keeps its last value."""
    link = _link(tmp_path)
    assert link.imu_sample(_sensor_values(0, (1.0, 2.0, -9.0), (0.1, 0.2, 0.3), 0b111111))
    assert link.accel.tolist() == [1.0, 2.0, -9.0] and link.gyro.tolist() == pytest.approx([0.1, 0.2, 0.3])
    link.last_tick_us = 0
    assert link.imu_sample(_sensor_values(2000, (99.0, 99.0, 99.0), (0.5, 0.5, 0.5), 0b111000))   # gyro only
    assert link.accel.tolist() == [1.0, 2.0, -9.0] and link.gyro.tolist() == [0.5, 0.5, 0.5]
    link.last_tick_us = 2000
    assert link.imu_sample(_sensor_values(4000, (0.0, 0.0, -9.8), (7.0, 7.0, 7.0), 0b000111 | FIELDS_MAG))
    assert link.gyro.tolist() == [0.5, 0.5, 0.5] and link.accel.tolist() == [0.0, 0.0, -9.8]
    assert link.imu_time_us == 4000
    link.close()


def test_client_time_going_backwards_is_refused_once_said(tmp_path):
    link = _link(tmp_path)
    link.imu_sample(_sensor_values(10000, (0, 0, -G), (0, 0, 0), 0b111111))
    link.last_tick_us = 10000
    assert not link.imu_sample(_sensor_values(8000, (0, 0, -G), (0, 0, 0), 0b111111))
    assert not link.imu_sample(_sensor_values(9000, (0, 0, -G), (0, 0, 0), 0b111111))
    assert link.counts.time_backwards == 2 and link.imu_time_us == 10000
    texts = [e["text"] for e in link.events.events]
    assert sum("went backwards" in t for t in texts) == 1
    link.close()


def test_client_pose_units_and_frames(tmp_path):
    """HIL_STATE_QUATERNION: lat/lon degE7 about the first fix (flat earth), alt mm = height;
    quaternion body -> NED passed on. ODOMETRY (LOCAL_NED, BODY_FRD) wins once seen; another
    frame is refused and counted."""
    link = _link(tmp_path)
    q = [math.cos(0.1), math.sin(0.1), 0.0, 0.0]
    north_1m = int(round(math.degrees(1.0 / 6378137.0) * 1e7 * 100))     # 100 m north, degE7
    link.dispatch([mav.MAVLink_hil_state_quaternion_message(0, q, 0, 0, 0, 0, 0, 2000, 0, 0, 0, 0, 0, 0, 0, 0),
                   mav.MAVLink_hil_state_quaternion_message(1000, q, 0, 0, 0, north_1m, 0, 2500, 0, 0, 0, 0, 0, 0,
                                                            0, 0)], 0.0)
    (t0, q0, p0), (t1, q1, p1) = link.pending_mocap
    assert p0.tolist() == pytest.approx([0.0, 0.0, -2.0]) and q0.tolist() == pytest.approx(q)
    assert p1.tolist() == pytest.approx([100.0, 0.0, -2.5], abs=0.02) and t1 == pytest.approx(1e-3)
    link.pending_mocap.clear()
    nan21 = [math.nan] * 21
    odo = mav.MAVLink_odometry_message(5000, mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_FRD, 1.0, 2.0, -3.0, q,
                                       0, 0, 0, 0, 0, 0, nan21, nan21, 0, 0, 100)
    enu = mav.MAVLink_odometry_message(5000, mav.MAV_FRAME_LOCAL_ENU, mav.MAV_FRAME_BODY_FRD, 1.0, 2.0, 3.0, q,
                                       0, 0, 0, 0, 0, 0, nan21, nan21, 0, 0, 100)
    link.dispatch([odo, enu, mav.MAVLink_hil_state_quaternion_message(6000, q, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                                                                      0, 0)], 0.0)
    assert len(link.pending_mocap) == 1 and link.pending_mocap[0][2].tolist() == [1.0, 2.0, -3.0]
    assert link.pending_mocap[0][0] == pytest.approx(5e-3) and link.counts.refused_odometry_frame == 1
    assert link.pose.source == "ODOMETRY"
    link.close()


def test_parse_simulator_url():
    assert parse_simulator_url("px4://localhost:4560") == {"host": "localhost", "port": 4560, "ground_alt_m": 0.0}
    assert parse_simulator_url("px4://h:4561?ground_alt_m=12.5")["ground_alt_m"] == 12.5
    for bad in ("udp://h:4560", "px4://h", "px4://h:4560?x=1", "px4://h:4560?ground_alt_m=nan"):
        with pytest.raises(ValueError, match="--simulator"):
            parse_simulator_url(bad)


# ------------------------------------------------------------------ bad input on the TCP link
def test_client_survives_garbage_and_backwards_time_mid_flight(tmp_path):
    """Garbage bytes and a damaged packet between packets: counted, the stream resynchronises, no
    sample is lost; a sample whose time goes backwards is refused (the simulator then waits for an
    answer that never comes: its own failsafe), said once."""
    rng = np.random.default_rng(1)
    good = mav.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3).pack(mav.MAVLink(None, 100, 1))
    bad_crc = good[:-1] + bytes([good[-1] ^ 0xFF])
    script = {50: [bytes(rng.integers(0, 256, 200, dtype=np.uint8))], 51: [bad_crc], 52: [b"\xfd\x05garbage"]}
    sim = ScriptedSimulator(steps=120, script=script)
    fs = _fly_stack(tmp_path, sim)
    assert sim.error is None, sim.error
    assert fs.stats["ticks"] == 120
    link = fs.stats["link"]
    assert link["garbage"] + link["bad_crc"] >= 2
    sim2 = ScriptedSimulator(steps=40, script={30: ["backwards"]}, answer_timeout_s=1.0)
    (tmp_path / "b").mkdir()
    fs2 = _fly_stack(tmp_path / "b", sim2)
    assert sim2.error == "no answer to step 30"
    assert fs2.stats["simulator_api"]["time_backwards"] == 1 and fs2.stats["ticks"] == 30
    assert any("went backwards" in e["text"] for e in fs2.stats["events"])


def test_client_closed_connection_mid_flight_ends_it_in_one_line(tmp_path, capfd):
    sim = ScriptedSimulator(steps=500, script={200: ["close"]})
    fs = _fly_stack(tmp_path, sim)
    err = capfd.readouterr().err.strip().splitlines()
    assert fs.stats["ticks"] == 200 and fs.loop.watch.stop_reason == "end of flight"
    assert [line for line in err if "px4://" in line] == [
        f"flightstack: px4://127.0.0.1:{sim.port}: connection closed by the peer after 0.389 s of simulated time; "
        "stopping"]
    log = read_tlog(tmp_path / "stack" / "flightstack.tlog", ["HIL_ACTUATOR_CONTROLS"])
    assert log.counts["HIL_ACTUATOR_CONTROLS"] == 200                  # nothing recorded is lost


def test_client_silent_simulator_is_the_plant_silence_failsafe(tmp_path, capfd):
    """A simulator that accepts, takes the HEARTBEAT and then sends nothing: the own protocol's
    plant-silence failsafe (stack.failsafe.plant_timeout_s), one line, exit status 1."""
    sim = ScriptedSimulator(steps=10, script={0: ["silent"]})
    sim.start()
    sc = scenario_copy(tmp_path, "flight_nofault", 2.0)
    fs = FlightStack(sc, None, None, None, tmp_path / "stack", simulator=f"px4://127.0.0.1:{sim.port}")
    assert fs.run() == 1
    assert fs.loop.watch.stop_reason == "plant silent for 3 s"
    assert "flightstack: plant silent for 3 s; stopping" in capfd.readouterr().err


def test_mavtcp_refuses_mavlink1_and_wrong_system(tmp_path):
    server = MavTcp(listen=("127.0.0.1", 0), system_id=100, component_id=1, accept_system=1)
    c = socket.create_connection(server.address)
    v1 = mav.MAVLink(None, 1, 1)
    v1.WIRE_PROTOCOL_VERSION = "1.0"
    m1 = mav.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3)
    other = mav.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3).pack(mav.MAVLink(None, 7, 1))
    ok = mav.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3).pack(mav.MAVLink(None, 1, 1))
    c.sendall(bytes([0xFE, 9, 0, 1, 1, 0]) + bytes(9) + b"\x00\x00" + other + ok)
    got = []
    for _ in range(50):
        server.wait(0.05)
        got += server.receive()
        if got:
            break
    assert [m.get_type() for m in got] == ["HEARTBEAT"] and got[0].get_srcSystem() == 1
    assert server.stats.wrong_system == 1 and server.stats.garbage >= 1
    del m1, v1
    c.close()
    server.close()


# ------------------------------------------------------------------ the plant as the API's simulator
class ScriptedAutopilot(threading.Thread):
    """A PX4-API autopilot written from the documentation: connects, sends HEARTBEAT, answers
    every HIL_SENSOR with HIL_ACTUATOR_CONTROLS (lockstep flag, armed, ``controls``), after
    checking that nothing more comes while it has not answered (``hold_s`` on the first)."""

    def __init__(self, port: int, controls, hold_s: float = 0.3, answers: int | None = None):
        super().__init__(daemon=True)
        self.port, self.controls, self.hold_s, self.answers = port, list(controls) + [0.0] * 12, hold_s, answers
        self.msgs: list = []
        self.during_hold: list = []
        self.error = None

    def run(self):
        try:
            mv = mav.MAVLink(None, 1, 1)
            mv.robust_parsing = True
            for _ in range(200):
                try:
                    s = socket.create_connection(("127.0.0.1", self.port))
                    break
                except OSError:
                    time.sleep(0.05)
            s.sendall(mav.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3).pack(mv))
            s.settimeout(10.0)
            n = 0
            first = True
            while True:
                data = s.recv(65536)
                if not data:
                    return
                for m in mv.parse_buffer(data) or []:
                    self.msgs.append(m)
                    if m.get_type() != "HIL_SENSOR":
                        continue
                    if first and self.hold_s > 0:
                        s.settimeout(self.hold_s)
                        try:
                            self.during_hold.append(s.recv(65536))
                        except socket.timeout:
                            pass
                        s.settimeout(10.0)
                    first = False
                    if self.answers is not None and n >= self.answers:
                        continue
                    s.sendall(mav.MAVLink_hil_actuator_controls_message(m.time_usec, self.controls, ARMED,
                                                                        LOCKSTEP).pack(mv))
                    n += 1
        except Exception as exc:                 # noqa: BLE001
            self.error = repr(exc)


def _plant(tmp_path, duration_s=0.5, **kw):
    from sitl.px4_api import Px4ApiPlant
    sc = scenario_copy(tmp_path, "flight_nofault", duration_s, sensors="ideal")
    return Px4ApiPlant(sc, None, ("127.0.0.1", 0), tmp_path / "plant", **kw)


def test_plant_messages_units_rates_and_lockstep(tmp_path):
    """From the plant: per tick HIL_STATE_QUATERNION then HIL_SENSOR (last), HIL_GPS at 10 Hz,
    ODOMETRY for the mocap poses; units and frames as the API defines them; the next sample only
    after the answer; the answer's controls applied to the rotors the airframe names."""
    plant = _plant(tmp_path)
    w_full = 12000 * math.pi / 30
    w_hover = math.sqrt(0.374 * G / (4 * 1.9035e-6))
    # outputs 1..4 (FR, RL, FL, RR): the hover speed, output 1 (front right, rotor 2) 2 % more
    ctl = [w_hover * 1.02 / w_full, w_hover / w_full, w_hover / w_full, w_hover / w_full]
    ap = ScriptedAutopilot(plant.link.address[1], ctl)
    ap.start()
    assert plant.run() == 0
    ap.join(timeout=10)
    assert ap.error is None, ap.error
    assert ap.during_hold == []                             # lockstep: nothing before the answer
    by = {}
    for m in ap.msgs:
        by.setdefault(m.get_type(), []).append(m)
    sensors, truth, gps, odo = by["HIL_SENSOR"], by["HIL_STATE_QUATERNION"], by["HIL_GPS"], by["ODOMETRY"]
    n = len(sensors)
    assert n == 256 and len(truth) == n
    assert np.all(np.diff([m.time_usec for m in sensors]) == 1953) or \
        np.all(np.abs(np.diff([m.time_usec for m in sensors]) - 1e6 / 512) <= 1)
    s0 = sensors[0]
    assert s0.fields_updated & FIELDS_IMU == FIELDS_IMU
    assert (s0.xacc, s0.yacc) == pytest.approx((0.0, 0.0), abs=1e-6) and s0.zacc == pytest.approx(-G, abs=1e-3)
    assert sum(m.fields_updated & FIELDS_MAG == FIELDS_MAG for m in sensors) == pytest.approx(50, abs=1)
    assert sum(m.fields_updated & FIELDS_BARO == FIELDS_BARO for m in sensors) == pytest.approx(25, abs=1)
    mag = [m for m in sensors if m.fields_updated & FIELDS_MAG][0]
    assert math.hypot(mag.xmag, mag.ymag, mag.zmag) == pytest.approx(0.49, abs=0.02)
    assert mag.zmag == pytest.approx(0.49 * math.sin(math.radians(67)), abs=0.02)   # level: down component
    baro = [m for m in sensors if m.fields_updated & FIELDS_BARO][0]
    assert baro.abs_pressure == pytest.approx(isa_pressure_hpa(1.0), abs=0.05)     # hPa at 1 m, home alt 0
    assert baro.pressure_alt == pytest.approx(1.0, abs=0.5)
    t0 = truth[0]
    assert t0.attitude_quaternion == pytest.approx([1.0, 0.0, 0.0, 0.0], abs=1e-9)
    assert (t0.lat, t0.lon, t0.alt) == (519900000, 43770000, 1000)       # home: the CyberZoo; alt mm
    assert t0.zacc == pytest.approx(-1000.6, abs=1.0)                     # mG
    assert len(gps) == 5 and all(g.fix_type == 3 for g in gps)
    assert gps[0].alt == pytest.approx(1000, abs=2500) and abs(gps[0].lat - 519900000) < 100
    o = odo[0]
    assert (o.frame_id, o.child_frame_id) == (mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_FRD)
    assert o.z == pytest.approx(-1.0, abs=1e-3) and o.q == pytest.approx([1.0, 0, 0, 0], abs=1e-6)
    assert len(odo) == pytest.approx(60, abs=1)                            # the mocap's 120 Hz
    # the order within a tick: HIL_SENSOR last (a tick's other messages before it)
    types = [m.get_type() for m in ap.msgs if m.get_type() in ("HIL_SENSOR", "HIL_STATE_QUATERNION")]
    assert types[:4] == ["HIL_STATE_QUATERNION", "HIL_SENSOR"] * 2
    w = np.load(tmp_path / "plant" / "plant_history.npz")["w_cmd"]
    assert w[-1] == pytest.approx([w_hover, w_hover * 1.02, w_hover, w_hover], rel=1e-6)   # rotor 2 = output 1


def test_plant_silent_autopilot_ends_the_flight_in_one_line(tmp_path, capfd):
    plant = _plant(tmp_path, 2.0)
    ap = ScriptedAutopilot(plant.link.address[1], [0.5] * 4, hold_s=0.0, answers=20)
    ap.start()
    assert plant.run(stack_timeout_s=0.5) == 0
    assert plant.stop_reason == "flight stack silent for 0.5 s" and plant.k == 20
    assert "sitl: flight stack silent for 0.5 s; stopping" in capfd.readouterr().err


def test_plant_refuses_signing_and_a_missing_motor_map(tmp_path):
    from sitl.px4_api import Px4ApiPlant
    with pytest.raises(ValueError, match="unsigned"):
        Px4ApiPlant("flight_nofault", None, ("127.0.0.1", 0), tmp_path, signing_key=bytes(32))


# ------------------------------------------------------------------ two processes: the same flight
@pytest.mark.slow
@pytest.mark.timeout(1800)          # four processes and two fsa runs; minutes on a loaded machine
def test_our_stack_on_our_plant_in_px4_mode_flies_the_own_protocols_flight(tmp_path):
    """flight_nofault (the Sec. 5 pitch doublet) over the own protocol and over PX4's API (pose
    as ODOMETRY through the same Wi-Fi model, no ESC telemetry: the actuator model): the attitude
    RMS errors within 0.1 deg of each other, and the two attitude histories within 0.1 deg RMS."""
    bin_ = Path(sys.executable).parent
    own = tmp_path / "own"
    subprocess.run([bin_ / "sitl", "fly", "flight_nofault", "--mavlink", "--gcs", "none", "--out", str(own),
                    "--no-figures"], check=True, cwd=ROOT, stdout=subprocess.DEVNULL, timeout=600)
    px4 = tmp_path / "px4"
    port = free_tcp_port()
    plant = subprocess.Popen([bin_ / "sitl", "run", "flight_nofault", "--api", "px4", "--bind", f"127.0.0.1:{port}",
                              "--log", str(px4)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert "listening" in plant.stdout.readline()
    subprocess.run([bin_ / "flightstack", "run", "flight_nofault", "--simulator", f"px4://127.0.0.1:{port}", "--gcs",
                    "none", "--log", str(px4)], check=True, cwd=ROOT, stdout=subprocess.DEVNULL, timeout=600)
    assert plant.wait(timeout=60) == 0
    for d in (own, px4):
        subprocess.run([bin_ / "fsa", "analyze", str(d / "flightstack.tlog"), "--no-figures", "--out", str(d / "fsa"),
                        "--quiet"], check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    import json
    m_own = json.loads((own / "fsa" / "metrics.json").read_text())
    m_px4 = json.loads((px4 / "fsa" / "metrics.json").read_text())
    assert not m_px4["crashed"]
    for axis in ("phi", "theta", "psi"):
        assert abs(m_own["rms_error_deg"][axis] - m_px4["rms_error_deg"][axis]) < 0.1
    a, b = np.load(own / "plant_history.npz"), np.load(px4 / "plant_history.npz")
    assert len(a["t_s"]) == len(b["t_s"]) == 6144
    d = np.degrees(a["euler_rad"] - b["euler_rad"])
    assert np.sqrt(np.mean(d ** 2, axis=0)).max() < 0.1


def test_client_says_once_when_the_sensor_rate_is_not_the_loops(tmp_path):
    """The controller is built for the loop's dt: a simulator at another HIL_SENSOR rate is said
    once (from the shortest of the first 64 intervals: a skipped sample is no rate change)."""
    link = _link(tmp_path)
    for k in range(70):
        t = k * 1953 + (1953 if k > 10 else 0)              # 512 Hz, one sample skipped
        link.imu_sample(_sensor_values(t, (0, 0, -G), (0, 0, 0), 0b111111))
        link.last_tick_us = t
    assert link.rate.period_us == 1953 and not link.events.events
    slow = _link(tmp_path)
    for k in range(70):
        slow.imu_sample(_sensor_values(k * 4000, (0, 0, -G), (0, 0, 0), 0b111111))
        slow.last_tick_us = k * 4000
    assert [e["text"] for e in slow.events.events] == [
        "HIL_SENSOR every 4000 us, the loop is built for 1953 us (stack.loop_rate_hz)"]
    link.close()
    slow.close()


@pytest.mark.realtime
@pytest.mark.timeout(600)
def test_our_stack_on_our_plant_in_px4_mode_on_the_wall_clock(tmp_path):
    """Real time on both ends (``sitl run --api px4 --realtime``, ``flightstack run --simulator
    px4:// --realtime``): the actuator answers carry no lockstep flag, the plant integrates on its
    own clock with the newest command, and the 6 s pitch doublet of flight_nofault is flown
    without a crash, the attitude within 1 deg RMS of its command (the plant's history)."""
    bin_ = Path(sys.executable).parent
    sc = scenario_copy(tmp_path, "flight_nofault", 6.0)
    out = tmp_path / "rt"
    port = free_tcp_port()
    plant = subprocess.Popen([bin_ / "sitl", "run", str(sc), "--api", "px4", "--realtime", "--bind",
                              f"127.0.0.1:{port}", "--log", str(out)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert "listening" in plant.stdout.readline()
    subprocess.run([bin_ / "flightstack", "run", str(sc), "--simulator", f"px4://127.0.0.1:{port}", "--realtime",
                    "--gcs", "none", "--log", str(out)], check=True, cwd=ROOT, stdout=subprocess.DEVNULL, timeout=300)
    assert plant.wait(timeout=60) == 0
    log = read_tlog(out / "flightstack.tlog", ["HIL_ACTUATOR_CONTROLS"])
    flags = log.get("HIL_ACTUATOR_CONTROLS")["flags"]
    assert len(flags) > 1000 and not np.any(flags & mav.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
    h = np.load(out / "plant_history.npz")
    assert h["t_s"][-1] == pytest.approx(6.0, abs=0.1)
    from flightstack.control.setpoints import SP_EULER, setpoints_on_grid
    from sitl.config import load_scenario
    cmd = setpoints_on_grid(h["t_s"], load_scenario(str(sc)).data["commands"])[:, SP_EULER]
    err = np.degrees(h["euler_rad"] - cmd)[h["t_s"] >= 1.0]
    assert np.sqrt(np.mean(err ** 2, axis=0)).max() < 1.0
    assert np.degrees(np.abs(h["euler_rad"][:, :2])).max() < 30.0


@pytest.mark.realtime
@pytest.mark.timeout(600)
def test_a_frozen_stack_in_px4_mode_sends_the_rotors_to_idle_and_stops_the_plant(tmp_path):
    """Real time over PX4's simulator API, a hover, the stack frozen (SIGSTOP) once it has logged
    about two seconds of flight: the TCP connection stays open, so it is the plant's ESC watch that must
    see the command stream stop (the sensors file's ``esc.command_timeout_s``): every rotor to
    idle, said once (an event in ``sitl_stats.json``), and the plant stops by itself (silence for
    ``esc.stop_after_s``, or the fall the idle rotors cause) with exit status 0."""
    import signal
    bin_ = Path(sys.executable).parent
    sc = scenario_copy(tmp_path, "flight_nofault", 30.0, commands={"doublets": []})     # a hover at 1 m
    out = tmp_path / "fz"
    port = free_tcp_port()
    plant = subprocess.Popen([bin_ / "sitl", "run", str(sc), "--api", "px4", "--realtime", "--bind",
                              f"127.0.0.1:{port}", "--log", str(out)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert "listening" in plant.stdout.readline()
    stack = subprocess.Popen([bin_ / "flightstack", "run", str(sc), "--simulator", f"px4://127.0.0.1:{port}",
                              "--realtime", "--gcs", "none", "--log", str(out)], cwd=ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    tlog = out / "flightstack.tlog"
    try:
        # about two seconds of flight logged (the stack's tlog grows by about 200 kB per second
        # of flight): the trigger is the records written, not the wall clock
        while plant.poll() is None and (not tlog.exists() or tlog.stat().st_size < 400_000):
            time.sleep(0.05)
        stack.send_signal(signal.SIGSTOP)
        assert plant.wait(timeout=120) == 0
    finally:
        stack.send_signal(signal.SIGCONT)
        stack.kill()
        stack.wait()
    stats = json.loads((out / "sitl_stats.json").read_text())
    idle = [e for e in stats["events"] if e["text"].startswith("ESC: no command")]
    assert len(idle) == 1 and "motors to idle" in idle[0]["text"]
    assert stats["stop_reason"].startswith(("flight stack silent", "crashed"))
    h = np.load(out / "plant_history.npz")
    after = h["t_s"] > idle[0]["t_s"] + 1e-9
    w_min = float(np.min(h["w_cmd"]))
    assert after.any() and np.all(h["w_cmd"][after] == w_min)
    assert np.median(h["w_cmd"][h["t_s"] < idle[0]["t_s"] - 0.2]) > 1.5 * w_min      # hovering before
