"""The Bebop 2's downward sonar: the plant's model (rate, latency, range, noise), its
DISTANCE_SENSOR as pymavlink reads it, off in the shipped flight sensors, and the INS holding
its height on it while the mocap is lost."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as pymav

from flightstack.aiding import AIDS
from flightstack.config import load_stack
from flightstack.estimation.ins import Ins
from flightstack.mavlink.codec import Codec
from sitl.config import load_sensors
from sitl.sensors.base import TrueState
from sitl.sensors.sonar import Sonar
from sitl.sensors.suite import Sensors
from sitl.vehicle import STATE_SIZE, OUT_SIZE, X_POSITION, X_QUATERNION

DT = 1.0 / 512.0
G = 9.81


def _truth(height_m=1.0, roll_rad=0.0):
    x, out = np.zeros(STATE_SIZE), np.zeros(OUT_SIZE)
    x[X_POSITION.start + 2] = -height_m
    x[X_QUATERNION] = [math.cos(roll_rad / 2), math.sin(roll_rad / 2), 0.0, 0.0]
    return x, out, TrueState(x, out)


def _sonar(**over):
    cfg = dict(load_sensors("bebop2_sonar")["sonar"], **over)
    return Sonar(cfg, DT, np.random.default_rng(3))


def _fly(sonar, truth, seconds):
    got = []
    for k in range(int(round(seconds / DT))):
        got += [(k * DT, r) for r in sonar.step(k * DT, truth)]
    return got


@pytest.mark.parametrize("name", ["bebop2_flight", "ideal"])
def test_the_shipped_flight_sensors_have_no_sonar(name):
    """The paper's sensor files leave the sonar off: the plant steps no sonar model, so their
    flights send what they sent before."""
    s = Sensors(load_sensors(name), DT, 1)
    assert not load_sensors(name)["sonar"]["enabled"]
    assert not any(isinstance(m, Sonar) for m in s.models)


def test_the_sonar_file_adds_the_sonar_after_the_other_models():
    s = Sensors(load_sensors("bebop2_sonar"), DT, 1)
    assert isinstance(s.message_models[-1], Sonar) and s.models[-1] is s.imu


def test_rate_latency_and_tilted_range():
    """100 readings a second, each delivered 20 ms after its sample, reading h / cos(tilt)."""
    x, out, truth = _truth(1.2, math.radians(20.0))
    got = _fly(_sonar(noise_m=0.0), truth, 1.0)
    assert len(got) == 98                                # samples at 0..0.99 s; the last two still in flight
    for t_arrive, (t_sample, r) in got:
        assert t_arrive - t_sample == pytest.approx(0.02, abs=DT)
        assert r == pytest.approx(1.2 / math.cos(math.radians(20.0)), rel=1e-12)
    gaps = np.diff([s for _, (s, _) in got])
    assert gaps == pytest.approx(0.01, abs=DT)


def test_noise_has_the_declared_spread():
    x, out, truth = _truth(2.0)
    r = np.array([v for _, (_, v) in _fly(_sonar(), truth, 20.0)])
    assert abs(r.mean() - 2.0) < 0.002 and r.std() == pytest.approx(0.01, rel=0.1)


@pytest.mark.parametrize("height, valid", [(0.05, False), (0.5, True), (6.9, True), (7.5, False)])
def test_out_of_range_is_no_reading_and_pymavlink_reads_the_message(height, valid):
    """A range outside [0.1, 7] m is sent as UINT16_MAX (unknown); DISTANCE_SENSOR decodes in
    pymavlink with the sonar's type, downward orientation, range limits and time."""
    x, out, truth = _truth(height)
    sonar = _sonar(noise_m=0.0)
    t_arrive, reading = _fly(sonar, truth, 0.05)[0]
    pkt = sonar.encode(reading, Codec(100, 1))
    m = pymav.MAVLink(None).decode(bytearray(pkt))
    assert m.get_type() == "DISTANCE_SENSOR"
    assert (m.type, m.orientation, m.min_distance, m.max_distance) == (
        pymav.MAV_DISTANCE_SENSOR_ULTRASOUND, pymav.MAV_SENSOR_ROTATION_PITCH_270, 10, 700)
    assert m.time_boot_ms == round(reading[0] * 1000)
    assert m.current_distance == (round(height * 100) if valid else 65535)


def _hover_ins(sonar_on: bool, outage_s=(2.0, 7.0), accel_bias=0.05):
    """An INS at 1 m hover, the accelerometer off by ``accel_bias`` m/s^2 (down), mocap poses at
    120 Hz except during ``outage_s``, and the sonar's DISTANCE_SENSOR (encoded by the plant's
    model, decoded by pymavlink) given to the flight stack's reader. Returns the largest
    |height error| during the outage, m."""
    cfg = load_stack("default")["estimator"]
    ins = Ins(cfg, DT, G)
    x, out, truth = _truth(1.0)
    sonar, codec, peer = _sonar(), Codec(100, 1), pymav.MAVLink(None)
    gyro, accel = np.zeros(3), np.array([0.0, 0.0, -G + accel_bias])
    q, p = np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0])
    worst = 0.0
    for k in range(int(round(outage_s[1] / DT))):
        t = k * DT
        ins.propagate(t, gyro, accel)
        if not outage_s[0] <= t < outage_s[1] and k % 4 == 0:       # ~128 Hz poses
            ins.mocap(t, q, p)
        for reading in sonar.step(t, truth):
            if sonar_on:
                m = peer.decode(bytearray(sonar.encode(reading, codec)))
                AIDS[m.get_type()](ins, m)
        if t >= outage_s[0]:
            worst = max(worst, abs(-ins.p[2] - 1.0))
    return worst


def test_the_ins_holds_height_on_the_sonar_while_the_mocap_is_lost():
    """5 s without mocap and a 0.05 m/s^2 accelerometer error: the INS alone drifts by about
    0.5 a t^2 (0.6 m); with the sonar its height stays within a few centimetres."""
    drift = _hover_ins(False)
    held = _hover_ins(True)
    assert drift > 0.4
    assert held < 0.05


def test_the_sonar_does_not_correct_while_the_mocap_is_fresh():
    """With mocap poses arriving, a sonar reading is refused: the mocap is the height reference."""
    ins = Ins(load_stack("default")["estimator"], DT, G)
    ins.propagate(0.0, np.zeros(3), np.array([0.0, 0.0, -G]))
    ins.mocap(0.0, np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]))
    ins.propagate(DT, np.zeros(3), np.array([0.0, 0.0, -G]))
    assert not ins.height_fix(DT, 1.5) and ins.p[2] == pytest.approx(-1.0, abs=1e-6)


def _height_errors(d):
    """Rows (t, the stack's estimated height (its FCS record, read with pymavlink from its tlog)
    less the plant's true height at the same tick, the true height), and the DISTANCE_SENSOR
    messages the stack logged."""
    from pymavlink import mavutil

    from flightstack.mavlink.fcs import DEBUG_LAYOUT
    from tools.flightdata import load_flight_data
    conn = mavutil.mavlink_connection(str(d / "flightstack.tlog"), dialect="ardupilotmega")
    est, n_sonar = {}, 0
    while (m := conn.recv_match()) is not None:
        if m.get_type() == "DEBUG_FLOAT_ARRAY" and m.name == "FCS":
            est[m.time_usec] = m.data[DEBUG_LAYOUT["height_est_m"].start]
        elif m.get_type() == "DISTANCE_SENSOR":
            n_sonar += 1
    truth = load_flight_data(d / "plant_history.npz")
    t, h = truth.t, -truth["position_ned_m"][:, 2]
    rows = [(tk, est[int(round(tk * 1e6))] - hk, hk) for tk, hk in zip(t, h) if int(round(tk * 1e6)) in est]
    return np.array(rows), n_sonar


@pytest.mark.slow
def test_in_a_lockstep_flight_the_stack_holds_its_height_on_the_sonar(tmp_path):
    """Two-process lockstep flights of flight_nofault with the mocap lost from 1 s: with the
    sonar file the stack logs its DISTANCE_SENSOR messages, and while the vehicle is in the air
    after the last pose's history has run out (the failsafe descent, above the sonar's 0.1 m
    minimum range) its height estimate stays closer to the truth than with the sonar off. (On
    the ground, below that range, the sonar reads nothing.)"""
    from sitl.launcher import fly_mavlink
    from support import scenario_copy, sensors_copy
    sc = scenario_copy(tmp_path, "flight_nofault", 3.0)
    outage = {"outages": [{"start_s": 1.0, "end_s": 100.0}]}
    worst = {}
    for name in ("bebop2_flight", "bebop2_sonar"):
        sens = sensors_copy(tmp_path, name, name=f"{name}.yaml", wifi=outage)
        fly_mavlink(str(sc), tmp_path / name, sensors=str(sens), timeout_s=600)
        err, n_sonar = _height_errors(tmp_path / name)
        assert (n_sonar > 150) == (name == "bebop2_sonar")      # 100 Hz over the 3 s in range
        lost = (err[:, 0] >= 1.6) & (err[:, 2] > 0.1)          # history run out, in the sonar's range
        worst[name] = float(np.abs(err[lost, 1]).max())
    assert worst["bebop2_sonar"] < 0.05 and worst["bebop2_sonar"] < worst["bebop2_flight"]
