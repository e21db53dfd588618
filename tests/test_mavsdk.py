"""MAVSDK-Python 4.1 (the native binding; its C++ library runs in this process) flies the SITL
vehicle, as a new user of the most used SDK would: connect, telemetry, parameters, actions and
the failure plugin; and a MAVSDK ground station and a pymavlink one on two ports at once.

Paced lockstep flights (``fly_mavlink(..., pace_s=...)``): every step waits for what the vehicle
said (telemetry, an action's result) or for simulated time (``Flight.sim_s``), never for wall
time. MAVSDK's calls run on a worker thread (``tests/mavsdk_station.py``), so the flight goes on
while they wait.

MAVSDK reads a vehicle of MAV_AUTOPILOT_GENERIC so (the facts the test checks):
- ``flight_mode`` is UNKNOWN in every mode: MAVSDK decodes ``custom_mode`` for PX4 and ArduPilot
  only (the vehicle's mode is HEARTBEAT.custom_mode, ``flightstack.modes``);
- ``action.hold()`` sends DO_SET_MODE with PX4's AUTO.LOITER (param2 4, param3 3): custom mode 4,
  POSITION, which holds where the vehicle is (the take-off's target while it climbs);
- ``action.takeoff()`` sends NAV_TAKEOFF with MAVSDK's take-off altitude in param7 (its own
  setting, 2 m unless ``set_takeoff_altitude``) and NaN elsewhere;
- a refused parameter set is echoed with the old value; MAVSDK sends it again (5 times) and
  raises ParamError TIMEOUT; the reason arrives as a STATUSTEXT;
- Health: the gyro, accelerometer, local position, home and armable true once the pre-arm checks
  pass; magnetometer and global position false (the vehicle has neither: heading and position
  come from the mocap).
"""
from __future__ import annotations

import math
import signal

import numpy as np
import pytest

pytest.importorskip("mavsdk", minversion="4", reason="MAVSDK-Python 4 is not installed (test extra: pip install -e '.[test]')")

from mavsdk.plugins.failure import FailureError, FailureResult, FailureType, FailureUnit  # noqa: E402
from mavsdk.plugins.param import ParamError, ParamResult  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, LandedState  # noqa: E402
from mavsdk.plugins.action import ActionResult  # noqa: E402

from flightstack.mavlink.protocol import mavlink  # noqa: E402
from groundstation import GroundStation  # noqa: E402
from mavsdk_station import MavsdkStation  # noqa: E402
from sitl.launcher import fly_mavlink  # noqa: E402
from support import scenario_copy  # noqa: E402
from tools.flightdata import load_flight_data  # noqa: E402

pytestmark = pytest.mark.slow   # two-process SITL flights

PACE_S = 0.1          # simulated time the plant may fly between two looks of the test
HOLD_S = 2.0          # simulated time the vehicle is watched holding after MAVSDK's hold()
TAKEOFF_M = 1.0


def _in_order(seen, wanted) -> bool:
    """``wanted`` appear in ``seen`` in this order (other values may lie between)."""
    it = iter(seen)
    return all(w in it for w in wanted)


def test_mavsdk_flies_the_vehicle(tmp_path):
    ms = MavsdkStation()
    scenario = scenario_copy(tmp_path, "flight_gcs", 60.0)       # an upper bound: the test ends the flight
    st = {"step": "connect", "t": {}}

    def params():
        out = {"KS_P": ms.param.get_param_float("KS_P"), "CTRL_TYPE": ms.param.get_param_float("CTRL_TYPE")}
        ms.param.set_param_float("KS_R", 0.3)
        out["KS_R"] = ms.param.get_param_float("KS_R")
        try:
            ms.param.set_param_float("KSIG_P", 1e9)              # outside [0, 10000]: refused
        except ParamError as exc:
            out["refused"] = exc.result
        out["KSIG_P"] = ms.param.get_param_float("KSIG_P")
        ms.action.set_takeoff_altitude(TAKEOFF_M)
        return out

    def failures():
        ms.param.set_param_float("SYS_FAILURE_EN", 1)           # INJECT_FAILURE enabled, as PX4 wants it
        out = []
        for unit, kind in ((FailureUnit.SYSTEM_MOTOR, FailureType.OFF), (FailureUnit.SYSTEM_MOTOR, FailureType.OK),
                           (FailureUnit.SYSTEM_MOTOR, FailureType.STUCK), (FailureUnit.SENSOR_GYRO, FailureType.OFF)):
            try:
                out.append(ms.failure.inject(unit, kind, 3))
            except FailureError as exc:
                out.append(exc.result)
        return out

    def step(name, job, *args):
        st["step"] = name
        if job is not None:
            ms.start(name, job, *args)

    def landed(state) -> bool:
        return ms.latest.get("landed_state") == state

    def poll(flight):
        s, t = st["step"], flight.sim_s
        if s == "connect" and ms.ready():
            ms.system.enable_timesync()
            step("health", None)
        elif s == "health" and ms.healthy() and landed(LandedState.ON_GROUND):
            st["t"]["healthy"] = t
            step("params", params)
        elif s == "params" and ms.finished("params"):
            step("failures", failures)
        elif s == "failures" and ms.finished("failures"):
            step("arm", ms.action.arm)
        elif s == "arm" and ms.finished("arm") and ms.latest.get("armed"):
            step("disarm", ms.action.disarm)                       # on the ground: accepted
        elif s == "disarm" and ms.finished("disarm") and not ms.latest.get("armed"):
            step("arm again", ms.action.arm)
        elif s == "arm again" and ms.finished("arm again") and ms.latest.get("armed"):
            step("takeoff", ms.action.takeoff)
        elif s == "takeoff" and ms.finished("takeoff") and landed(LandedState.IN_AIR):
            st["t"]["climbed"] = t
            step("hold", ms.action.hold)
        elif s == "hold" and ms.finished("hold"):
            st["t"]["hold"] = t
            step("holding", None)
        elif s == "holding" and t > st["t"]["hold"] + HOLD_S:
            st["t"]["held"] = t
            st["held_position"] = ms.latest["position_velocity_ned"].position
            st["held_attitude"] = ms.latest["attitude_euler"]
            step("land", ms.action.land)
        elif s == "land" and ms.finished("land") and landed(LandedState.ON_GROUND):
            step("disarm after landing", ms.action.disarm)        # or LANDED did already: accepted
        elif s == "disarm after landing" and ms.finished("disarm after landing") and not ms.latest.get("armed"):
            step("done", None)
            flight.plant.send_signal(signal.SIGTERM)              # the plant ends the flight

    try:
        res = fly_mavlink(str(scenario), tmp_path / "f", timeout_s=180, gcs=f"127.0.0.1:{ms.port}",
                          while_flying=poll, pace_s=PACE_S)
    finally:
        ms.close()
    assert st["step"] == "done", (st, ms.results, ms.texts)
    r = ms.results
    assert not [name for name, x in r.items() if isinstance(x, Exception)], r     # no MAVSDK call failed

    # parameters: read, set and read back, a refused set (MAVSDK gives up) leaves the value
    p = r["params"]
    assert p["KS_P"] == 20.0 and p["CTRL_TYPE"] == 1.0                 # the files' values (indi-smc: 1)
    assert p["KS_R"] == pytest.approx(0.3)
    assert p["refused"] == ParamResult.TIMEOUT and p["KSIG_P"] == 0.5
    assert "param KSIG_P: 1e+09 outside [0, 10000]" in ms.texts
    # the failure plugin: motor OFF and OK accepted, other types and units refused with the reason
    assert r["failures"] == [FailureResult.SUCCESS, FailureResult.SUCCESS, FailureResult.DENIED, FailureResult.DENIED]
    assert "fault refused: failure type 2 on a motor (OK 0, OFF 1, WRONG 4 with param4)" in ms.texts
    assert "fault refused: only motors (param1 101)" in ms.texts
    assert [(f["rotor"], f["effectiveness"]) for f in res["sitl"]["injected_faults"]] == [(3, 0.0), (3, 1.0)]
    # every action accepted
    for name in ("arm", "disarm", "arm again", "takeoff", "hold", "land", "disarm after landing"):
        assert r[name] == ActionResult.SUCCESS, name

    # telemetry as MAVSDK saw it
    h = ms.history
    assert _in_order(h["armed"], [False, True, False, True, False]), h["armed"]
    assert _in_order(h["landed_state"], [LandedState.ON_GROUND, LandedState.TAKING_OFF, LandedState.IN_AIR,
                                         LandedState.LANDING, LandedState.ON_GROUND]), h["landed_state"]
    assert h["in_air"] == [False, True, False]
    assert set(h["flight_mode"]) == {FlightMode.UNKNOWN}
    health = ms.latest["health"]
    assert not health.is_magnetometer_calibration_ok and not health.is_global_position_ok
    held, att = st["held_position"], st["held_attitude"]
    assert held.down_m == pytest.approx(-TAKEOFF_M, abs=0.1) and math.hypot(held.north_m, held.east_m) < 0.1
    assert abs(att.roll_deg) < 3.0 and abs(att.pitch_deg) < 3.0
    home = ms.latest["home"]
    assert abs(home.local_down_m) < 0.05 and abs(home.relative_altitude_m) < 0.05   # home: where it armed
    assert _in_order(ms.texts, ["armed", "disarmed", "armed", f"take-off to {TAKEOFF_M:.2f} m",
                                "mode LAND: ground station", "mode LANDED: motors idle"]), ms.texts

    # the vehicle's side: its own record, its counters, the plant's truth
    fs = res["flightstack"]
    texts = [e["text"] for e in fs["events"]]
    assert _in_order(texts, ["param KS_R = 0.3", "FAULT: rotor 3 effectiveness 0 %", "FAULT: rotor 3 effectiveness 100 %",
                             "armed", "disarmed", "armed", "take-off to 1.00 m", "mode LAND: ground station",
                             "mode LANDED: motors idle"]), texts
    g = fs["gcs"]
    assert g["refused_commands"] == 2 and g["timesyncs"] > 0 and g["missions_refused"] == 0
    assert fs["ks"][2] == pytest.approx(0.3)
    ph = load_flight_data(tmp_path / "f" / "plant_history.npz")
    z = ph["position_ned_m"][:, 2]
    holding = (ph.t >= st["t"]["hold"]) & (ph.t <= st["t"]["held"])
    assert holding.sum() > 500 and np.abs(z[holding] + TAKEOFF_M).max() < 0.1
    assert z.min() > -TAKEOFF_M - 0.15 and z[-1] > -0.05                   # no overshoot; back on the ground
    k0, k1 = (int(np.argmin(np.abs(ph.t - f["t_s"]))) for f in res["sitl"]["injected_faults"])   # to 1 us
    mu3 = ph["effectiveness_rotor3"]
    assert (mu3[:k0] == 1.0).all() and (mu3[k0:k1] == 0.0).all() and (mu3[k1:] == 1.0).all()
    assert k0 < k1 and ph.t[k1] < st["t"]["climbed"]                    # restored before take-off


def test_two_ground_stations_at_once(tmp_path):
    """MAVSDK and a pymavlink ground station on two ports (``--gcs`` twice): each gets the streams
    and the answers to its own requests; a command from either is obeyed; a parameter set by one
    is echoed to the other, and both read the same values."""
    ms = MavsdkStation()
    gs = GroundStation(tmp_path, "flight_gcs", duration_s=60.0)
    C = mavlink
    st = {"step": "connect"}

    def set_ks_r():
        ms.param.set_param_float("KS_R", 0.25)

    def read_all():
        return ms.param.get_all_params()

    def poll(flight):
        gs.update()
        s = st["step"]
        if s == "connect" and ms.ready() and ms.healthy() and gs.addr is not None and "HEARTBEAT" in gs.last:
            gs.send(C.MAVLink_param_request_list_message(1, 1))
            st["step"] = "list"
        elif s == "list" and gs.param_count and len(gs.params) == gs.param_count:
            ms.start("set", set_ks_r)                               # MAVSDK sets ...
            st["step"] = "set"
        elif s == "set" and ms.finished("set") and gs.params["KS_R"] == pytest.approx(0.25):
            gs.send(C.MAVLink_param_set_message(1, 1, b"KS_P", 15.0, C.MAV_PARAM_TYPE_REAL32))   # ... and pymavlink
            st["step"] = "set by pymavlink"
        elif s == "set by pymavlink" and gs.params["KS_P"] == 15.0:
            gs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)            # pymavlink arms ...
            st["step"] = "arm"
        elif s == "arm" and ms.latest.get("armed"):
            ms.start("disarm", ms.action.disarm)                    # ... MAVSDK disarms
            st["step"] = "disarm"
        elif s == "disarm" and ms.finished("disarm") and not gs.armed:
            ms.start("read", read_all)
            st["step"] = "read"
        elif s == "read" and ms.finished("read"):
            st["step"] = "done"
            flight.plant.send_signal(signal.SIGTERM)

    try:
        res = fly_mavlink(str(gs.scenario), tmp_path / "f", timeout_s=180, while_flying=poll, pace_s=PACE_S,
                          gcs=[f"127.0.0.1:{ms.port}", f"127.0.0.1:{gs.port}"])
    finally:
        ms.close()
    assert st["step"] == "done", (st, ms.results, gs.texts)
    assert not [name for name, x in ms.results.items() if isinstance(x, Exception)], ms.results
    # both read the same values after the two sets (MAVSDK reads every parameter as a float)
    every = {p.name: p.value for p in ms.results["read"].float_params}
    assert ms.results["read"].int_params == [] and set(every) == set(gs.params)
    assert every == {name: pytest.approx(value) for name, value in gs.params.items()}
    assert every["KS_R"] == pytest.approx(0.25) and every["KS_P"] == 15.0
    # each command obeyed, each answered to its sender only
    assert gs.acks == [(C.MAV_CMD_COMPONENT_ARM_DISARM, C.MAV_RESULT_ACCEPTED)]
    assert ms.results["disarm"] == ActionResult.SUCCESS
    assert _in_order(ms.history["armed"], [False, True, False])
    # both got the streams
    for t in ("ATTITUDE", "LOCAL_POSITION_NED", "SYS_STATUS", "EXTENDED_SYS_STATE"):
        assert gs.counts.get(t, 0) > 0, t
    assert "attitude_euler" in ms.latest and "position_velocity_ned" in ms.latest
    fs = res["flightstack"]
    mavsdk_link, pymavlink_link = fs["gcs"]["stations"]
    assert pymavlink_link["commands"] == 1 and pymavlink_link["param_sets"] == 1
    assert mavsdk_link["param_sets"] == 1 and mavsdk_link["commands"] >= 1
    texts = [e["text"] for e in fs["events"]]
    assert _in_order(texts, ["param KS_R = 0.25", "param KS_P = 15", "armed", "disarmed"]), texts
