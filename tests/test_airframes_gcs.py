"""Each shipped airframe beyond the Bebop 2 flies over MAVLink with a pymavlink ground station
(issue 22, item 6): its Sec. 4 no-fault case at the stack's 512 Hz (``<airframe>_mav_nofault``,
with its own controller file), plant and stack as two processes, a pymavlink ground station on the
stack's ground-station link. The Bebop 2's ground-station flights are tests/test_gcs.py's."""
from __future__ import annotations

import numpy as np
import pytest
from groundstation import GroundStation

from flightstack.mavlink.protocol import mavlink
from sitl.campaign.schema import HELD_MAX_LOST_S
from sitl.inprocess import fly, load_controller, load_scenario
from sitl.launcher import mavlink_history
from tools.flightdata import load_flight_data
from tools.metrics import flight_metrics

AIRFRAMES = ["crazyflie2", "hummingbird", "px4_sihsim_quadx"]
HEIGHT_RMS_MAX_M = 0.02           # hover held: the height RMS error from 3 s (in process: 3-5 mm)
SLIDING_LOST_MAX_S = HELD_MAX_LOST_S   # sliding held: as sitl study / campaigns count it (0.1 s)
ATTITUDE_MATCH_DEG = 0.1          # the ground station's ATTITUDE against the plant's truth (ideal sensors)


@pytest.mark.parametrize("airframe", AIRFRAMES)
def test_airframe_flies_in_process(airframe):
    """The same scenario in process (``sitl fly <airframe>_mav_nofault``): no crash, hover and
    sliding held as over MAVLink."""
    sc = load_scenario(f"{airframe}_mav_nofault")
    m = flight_metrics(fly(sc, load_controller(sc.data["controller"])))
    assert not m["crashed"] and m["simulated_s"] == sc.data["scenario"]["duration_s"]
    assert m["height_rms_error_m"] < HEIGHT_RMS_MAX_M, m["height_rms_error_m"]
    assert max(m["sliding_lost_s"]) <= SLIDING_LOST_MAX_S, m["sliding_lost_s"]


@pytest.mark.slow   # two-process SITL flight, 12 s of flight
@pytest.mark.parametrize("airframe", AIRFRAMES)
def test_airframe_flies_over_mavlink_with_a_ground_station(airframe, tmp_path):
    """``<airframe>_mav_nofault`` (controller ``indi_smc_<airframe>``) over MAVLink, a pymavlink ground
    station listening: the flight ends normally, hover is held (height RMS error from 3 s within
    2 cm) and sliding held (no channel off its band longer than 0.1 s), the ground station heard a
    quadrotor's HEARTBEAT and ATTITUDE at 50 Hz whose angles are the plant's within 0.1 deg (the
    stack's estimate with ideal sensors, against the plant's truth at the message's tick)."""
    name = f"{airframe}_mav_nofault"
    gcs = GroundStation(tmp_path, scenario=name, duration_s=load_scenario(name).data["scenario"]["duration_s"])
    attitude = []                         # (time_boot_ms, roll, pitch, yaw) as the ground station got them

    def poll(flight):
        attitude.extend((m.time_boot_ms, m.roll, m.pitch, m.yaw) for m in gcs.new if m.get_type() == "ATTITUDE")

    res = gcs.fly(tmp_path / "f", poll, timeout_s=300)
    assert res["plant_rc"] == 0 and res["stack_rc"] == 0
    assert res["sitl"]["stop_reason"] == "end of flight"
    sc = load_scenario(gcs.scenario)
    m = flight_metrics(mavlink_history(res, sc))
    assert not m["crashed"]
    assert m["height_rms_error_m"] < HEIGHT_RMS_MAX_M, m["height_rms_error_m"]
    assert max(m["sliding_lost_s"]) <= SLIDING_LOST_MAX_S, m["sliding_lost_s"]
    hb = gcs.last["HEARTBEAT"]
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    # ATTITUDE: each message against the plant's attitude at its tick (time_boot_ms is the flight
    # time truncated to the millisecond: the tick within one control period before it + 1 ms)
    p = load_flight_data(tmp_path / "f" / "plant_history.npz")
    a = np.array(attitude)
    duration_s = sc.data["scenario"]["duration_s"]
    assert len(a) > 0.9 * 50 * duration_s, len(a)
    tick = np.searchsorted(p.t, a[:, 0] * 1e-3 + 1e-3, side="right") - 1
    assert np.all(np.abs(p.t[tick] - a[:, 0] * 1e-3) < 1e-3)
    err = np.angle(np.exp(1j * (a[:, 1:] - p["euler_rad"][tick])))
    assert np.rad2deg(np.abs(err)).max() < ATTITUDE_MATCH_DEG
    assert np.ptp(a[:, 1]) > np.deg2rad(10)           # the roll doublets, seen from the ground
