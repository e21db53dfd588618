"""The flight-test mirror: plant and flight stack as two processes talking MAVLink over UDP."""
from __future__ import annotations

import random
import signal
import socket

import numpy as np
import pytest
from pymavlink import mavutil

from flightstack.mavlink.protocol import mavlink
from sitl.inprocess import fly, load_controller, load_scenario
from sitl.launcher import fly_mavlink, mavlink_history
from support import LossyRelay, scenario_copy, sensors_copy, tlog_records
from tools.flightdata import load_flight_data
from tools.metrics import flight_metrics

pytestmark = pytest.mark.slow   # two-process SITL flights


def test_lockstep_is_deterministic(tmp_path):
    """Same scenario and seed (noisy IMU, lossy Wi-Fi): byte-identical tlogs of both processes."""
    sc = scenario_copy(tmp_path, "flight_fault55", 1.5)
    a = fly_mavlink(str(sc), tmp_path / "a", timeout_s=120)
    b = fly_mavlink(str(sc), tmp_path / "b", timeout_s=120)
    assert a["sitl"]["ticks"] == b["sitl"]["ticks"] == 768
    # 1.5 s of 120 Hz poses over the 2 %-loss Wi-Fi: the same frames lost in both runs
    assert a["sitl"]["wifi_sent"] == b["sitl"]["wifi_sent"] == 180
    assert a["sitl"]["wifi_lost"] == b["sitl"]["wifi_lost"] > 0
    # an airborne start: the rotors stay at the hover trim until the stack takes over
    ph = load_flight_data(tmp_path / "a" / "plant_history.npz")
    np.testing.assert_allclose(ph["w_cmd"][0], ph["rotor_speed_rad_s"][0])
    assert np.all(np.abs(ph["rotor_speed_rad_s"][:8] / ph["rotor_speed_rad_s"][0] - 1.0) < 0.02)
    for log in ("flightstack.tlog", "sitl.tlog"):
        ta = (tmp_path / "a" / log).read_bytes()
        assert len(ta) > 100_000
        assert ta == (tmp_path / "b" / log).read_bytes(), log


def test_the_bridge_adds_nothing(tmp_path):
    """Ideal sensors, perfect link: the MAVLink flight follows the in-process flight of the same
    scenario. Stated tolerance: attitude within 0.1 deg, position within 5 mm (float32 fields,
    the INS integrating between 120 Hz mocap frames)."""
    sc_path = scenario_copy(tmp_path, "mav_check", 6.0)
    res = fly_mavlink(str(sc_path), tmp_path / "m", timeout_s=120)
    p = load_flight_data(tmp_path / "m" / "plant_history.npz")
    h = fly(load_scenario(sc_path), load_controller("indi_smc"))
    n = len(h.t)
    assert len(p.t) == n == 3072
    np.testing.assert_allclose(p.t, h.t, atol=1e-12)
    d_att = np.abs(np.rad2deg(p["euler_rad"] - h["euler_rad"])).max()
    d_pos = np.abs(p["position_ned_m"] - h["position_ned_m"]).max()
    assert d_att < 0.1
    assert d_pos < 5e-3
    # the flight went somewhere (the doublets), and the 50 % fault at 5 s happened in both: rotor 3
    # at half effectiveness from then on, and spun up to make up for it
    assert np.ptp(h["euler_rad"][:, 1]) > np.deg2rad(15)
    t = p.t
    assert (p["effectiveness_rotor3"][t < 5.0 - 1e-9] == 1.0).all() and (p["effectiveness_rotor3"][t >= 5.0] == 0.5).all()
    for w3 in (p["rotor_speed_rad_s"][:, 2], h["rotor_speed_rad_s"][:, 2]):
        assert w3[t > 5.5].mean() > 1.2 * w3[(t > 4.5) & (t < 5.0)].mean()
    assert res["flightstack"]["stop_reason"] == "end of flight"


def test_tlog_is_standard_and_complete(tmp_path):
    sc = scenario_copy(tmp_path, "flight_nofault", 1.0)
    res = fly_mavlink(str(sc), tmp_path / "t", timeout_s=120)
    for name in ("flightstack.tlog", "sitl.tlog"):
        path = tmp_path / "t" / name
        stamps, pkts = zip(*tlog_records(path))
        assert np.all(np.diff(stamps) >= 0)
        conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
        types = {}
        while (m := conn.recv_match()) is not None:
            types[m.get_type()] = types.get(m.get_type(), 0) + 1
        assert sum(types.values()) == len(pkts)          # every record is a valid packet
        assert types["HIL_SENSOR"] == 512 and types["HIL_ACTUATOR_CONTROLS"] == 512
    assert types.get("DEBUG_FLOAT_ARRAY") is None          # internals stay in the stack's log
    h = mavlink_history(res, load_scenario(sc))
    assert len(h.t) == 512 and np.isfinite(h["sigma"]).all()
    m = flight_metrics(h)
    assert m["controller"] == "indi-smc" and not m["crashed"]


def _garbage_packets():
    good = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = mavlink.MAVLink_heartbeat_message(2, 0, 0, 0, 4, 3).pack(good)
    bad_crc = bytearray(hb)
    bad_crc[-1] ^= 0xFF
    unknown = bytearray(hb)
    unknown[7] = 0xEE                                      # message id 0xEE (no such message)
    stranger = mavlink.MAVLink(None, srcSystem=77, srcComponent=1)
    sensor = mavlink.MAVLink_hil_sensor_message(0, 0, 0, -9.8, 50, 50, 50, 0, 0, 0, 0, 0, 0, 0, 0x3F, 0).pack(stranger)
    noise = random.Random(300).randbytes(300)
    return [b"\x00garbage\xff" * 5, bytes(bad_crc), bytes(unknown), sensor, hb[:9], b"", noise]


def test_bad_input_is_counted_never_acted_on(tmp_path):
    """Garbage, bad CRCs, unknown ids, a foreign system's sensor data and truncated packets on both
    ports, 40 rounds spread over the flight (paced: one round per 0.02 s of flight at most), from
    the peer's address (a relay between the two) and from another: the flight completes unchanged,
    every kind is counted, and whatever came from another address is refused unread."""
    sc = scenario_copy(tmp_path, "mav_check", 1.0)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    relay = LossyRelay()
    sent = {"n": 0, "at_s": []}
    garbage = _garbage_packets()

    def inject(flight):
        if flight.sim_s > 0.0 and flight.stack_port and sent["n"] < 40:      # the flight is on
            for pkt in garbage:
                for port in (flight.plant_port, flight.stack_port):
                    relay.sock.sendto(pkt, ("127.0.0.1", port))         # from each one's peer
                    sock.sendto(pkt, ("127.0.0.1", port))               # from a stranger
            sent["n"] += 1
            sent["at_s"].append(flight.sim_s)

    try:
        res = fly_mavlink(str(sc), tmp_path / "g", timeout_s=120, while_flying=inject, pace_s=0.02, via=relay.start)
    finally:
        relay.close()
    clean = fly_mavlink(str(sc), tmp_path / "c", timeout_s=120)
    sock.close()
    assert sent["n"] == 40 and sent["at_s"][-1] < 1.0          # every round landed during the flight
    for who in ("sitl", "flightstack"):
        st = res[who]["link"]
        assert st["garbage"] > 0 and st["bad_crc"] > 0 and st["unknown_id"] > 0 and st["wrong_system"] > 0
        assert st["truncated"] > 0
        assert st["wrong_address"] == 40 * len(garbage)
    assert res["sitl"]["ticks"] == clean["sitl"]["ticks"] == 512
    a = load_flight_data(tmp_path / "g" / "plant_history.npz")
    b = load_flight_data(tmp_path / "c" / "plant_history.npz")
    for key in ("euler_rad", "position_ned_m", "w_cmd"):
        np.testing.assert_array_equal(a[key], b[key])          # nothing refused was acted on


def test_mocap_outage_starts_failsafe_and_lands(tmp_path):
    sc = scenario_copy(tmp_path, "flight_nofault", 4.0)
    sens = sensors_copy(tmp_path, "bebop2_flight", wifi={"outages": [{"start_s": 1.0, "end_s": 100.0}]})
    res = fly_mavlink(str(sc), tmp_path / "f", sensors=str(sens), timeout_s=120)
    events = [e for e in res["flightstack"]["events"] if e["text"].startswith("FAILSAFE")]
    assert events[0]["text"].startswith("FAILSAFE: mocap lost")
    # last pose captured before 1 s, delivered ~14 ms later; timeout 0.5 s
    assert 1.4 < events[0]["t_s"] < 1.6
    assert any("landed" in e["text"] for e in events)
    assert res["sitl"]["landed"] and not res["sitl"]["stop_reason"].startswith("crashed")
    assert res["sitl"]["max_touchdown_speed_m_s"] < 2.0


def test_missing_esc_telemetry_falls_back_to_actuator_model(tmp_path):
    sens = sensors_copy(tmp_path, "bebop2_flight", esc={"rate_hz": 0.0})
    sc = scenario_copy(tmp_path, "flight_nofault", 2.0)
    res = fly_mavlink(str(sc), tmp_path / "e", sensors=str(sens), timeout_s=120)
    texts = [e["text"] for e in res["flightstack"]["events"]]
    assert "no ESC telemetry: actuator model for u0" in texts
    assert res["sitl"]["stop_reason"] == "end of flight"


@pytest.mark.parametrize("victim, sig", [("stack", signal.SIGTERM), ("plant", signal.SIGKILL)])
def test_a_process_gone_leaves_complete_logs(tmp_path, victim, sig):
    """Kill one process 1 s into the flight (paced, so it is 1 s of flight however fast the
    machine): the other says so and stops; both tlogs end on a whole record."""
    sc = scenario_copy(tmp_path, "flight_nofault", 30.0)
    done = {"at_s": None}

    def kill(flight):
        if flight.sim_s >= 1.0 and done["at_s"] is None:
            (flight.stack if victim == "stack" else flight.plant).send_signal(sig)
            done["at_s"] = flight.sim_s

    res = fly_mavlink(str(sc), tmp_path / "k", timeout_s=120, while_flying=kill, pace_s=0.05)
    assert 1.0 <= done["at_s"] < 1.1
    for name in ("flightstack.tlog", "sitl.tlog"):
        records = tlog_records(tmp_path / "k" / name)          # fails on a record cut short
        assert records[-1][0] >= records[0][0] + 0.9e6          # about a second of flight in each
    if victim == "stack":
        assert res["flightstack"]["stop_reason"] == "signal SIGTERM"
        assert res["sitl"]["stop_reason"].startswith("flight stack silent")
    else:
        assert res["flightstack"]["stop_reason"].startswith("plant silent")
        assert res["stack_rc"] == 1


def test_lockstep_retries_leave_the_flight_and_its_log_unchanged(tmp_path):
    """Datagrams lost each way on the plant link and an answer that comes late (a relay drops and
    holds back chosen ones): the plant re-sends the sample after 20 ms, the stack answers a repeated
    sample again without a second tick, the plant drops the second answer to a sample already
    answered; the flight (plant history) and both tlogs are byte-identical to the flight without
    losses."""
    sc = scenario_copy(tmp_path, "flight_nofault", 1.0)
    relay = LossyRelay(drop_to_stack=(100, 300), drop_to_plant=(200, 400), hold_to_plant=(250,))
    try:
        lossy = fly_mavlink(str(sc), tmp_path / "lossy", timeout_s=120, via=relay.start)
    finally:
        relay.close()
    clean = fly_mavlink(str(sc), tmp_path / "clean", timeout_s=120)
    assert relay.dropped == {"stack": 2, "plant": 2}
    lost_samples = sum(1 for d in relay.dropped_datagrams["stack"] if mavlink.MAVLINK_MSG_ID_HIL_SENSOR in d)
    lost_answers = sum(1 for d in relay.dropped_datagrams["plant"]
                       if mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS in d)
    assert lost_samples >= 1 and lost_answers >= 1             # the drops hit the lockstep exchange
    # a lost sample costs one retry; a lost answer one retry that the stack sees as a repeat; a
    # retry after an answer that was only slow (a loaded machine) counts like a lost answer
    retries, repeats = lossy["sitl"]["retries"], lossy["flightstack"]["duplicate_samples"]
    assert retries - repeats == lost_samples and repeats >= lost_answers, (retries, repeats)
    # the stack's second answer to a sample it had answered in time is dropped by the plant
    assert lossy["sitl"]["repeated_answers"] == repeats - lost_answers >= 1      # the late answer's repeat
    assert relay.delayed == [[mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS]]
    assert clean["sitl"]["retries"] == 0 and clean["flightstack"]["duplicate_samples"] == 0
    a = load_flight_data(tmp_path / "lossy" / "plant_history.npz")
    b = load_flight_data(tmp_path / "clean" / "plant_history.npz")
    for key in a.signals:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    for log in ("flightstack.tlog", "sitl.tlog"):                 # both logs independent of the retries
        assert (tmp_path / "lossy" / log).read_bytes() == (tmp_path / "clean" / log).read_bytes(), log


def test_a_signed_lockstep_flight_with_lost_samples_and_answers_completes(tmp_path):
    """Both links signed, datagrams lost both ways: every retry (the plant's sample, the stack's
    answer) is signed afresh, so none is refused as a replay; the flight completes, and its plant
    history is byte-identical to the same signed flight without losses."""
    key = tmp_path / "link.key"
    key.write_text(bytes(range(32)).hex())
    key.chmod(0o600)
    sc = scenario_copy(tmp_path, "flight_nofault", 1.0)
    relay = LossyRelay(drop_to_stack=(100, 300), drop_to_plant=(200, 400), hold_to_plant=(250,))
    try:
        lossy = fly_mavlink(str(sc), tmp_path / "lossy", timeout_s=120, via=relay.start, signing_key_file=key)
    finally:
        relay.close()
    clean = fly_mavlink(str(sc), tmp_path / "clean", timeout_s=120, signing_key_file=key)
    assert relay.dropped == {"stack": 2, "plant": 2}
    lost_answers = sum(1 for d in relay.dropped_datagrams["plant"]
                       if mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS in d)
    assert lost_answers >= 1 and lossy["flightstack"]["duplicate_samples"] >= lost_answers
    for res in (lossy, clean):
        assert res["sitl"]["stop_reason"] == "end of flight" and res["sitl"]["ticks"] == 512
        assert res["flightstack"]["link"]["refused"] == 0               # no retry taken for a replay
    assert clean["sitl"]["link"]["refused"] == 0
    # the one answer held back reaches the plant after the stack's re-signed copy of it: older
    # than the stream's newest, it is a replay (unsigned, it would count as a repeated answer)
    assert relay.delayed == [[mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS]]
    assert lossy["sitl"]["link"]["refused"] == lossy["sitl"]["link"]["replay"] <= 1
    assert lossy["sitl"]["retries"] >= 2
    a = load_flight_data(tmp_path / "lossy" / "plant_history.npz")
    b = load_flight_data(tmp_path / "clean" / "plant_history.npz")
    for k in a.signals:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.realtime
def test_realtime_imu_silence_sends_motors_to_idle(tmp_path):
    """Real time: the plant frozen (SIGSTOP) 1 s into the flight until the stack has said "IMU
    silent" -> the stack sends every rotor to idle (armed, controls 0: w_min) and says so, then
    resumes control when the IMU is back; the run ends normally."""
    sc = scenario_copy(tmp_path, "flight_nofault", 4.0)
    state = {"stopped": False, "resumed": False}
    stack_log = tmp_path / "rt" / "flightstack.tlog"

    def freeze(flight):
        if not state["stopped"] and flight.sim_s >= 1.0:
            flight.plant.send_signal(signal.SIGSTOP)
            state["stopped"] = True
        elif state["stopped"] and not state["resumed"] and b"IMU silent" in stack_log.read_bytes():
            flight.plant.send_signal(signal.SIGCONT)
            state["resumed"] = True

    res = fly_mavlink(str(sc), tmp_path / "rt", realtime=True, timeout_s=90, while_flying=freeze)
    texts = [e["text"] for e in res["flightstack"]["events"]]
    assert state["resumed"]
    assert "IMU silent: motors to idle" in texts and "IMU back" in texts
    assert texts.index("IMU silent: motors to idle") < texts.index("IMU back")
    assert res["flightstack"]["jitter_us"]["ticks"] > 100
    # what the stack sent while the IMU was silent: every rotor at idle, armed (the plant obeys)
    idle, phase = [], None
    for _, pkt in tlog_records(stack_log):
        m = mavlink.MAVLink(None).decode(bytearray(pkt))
        if m.get_type() == "STATUSTEXT":
            phase = {"IMU silent: motors to idle": "silent", "IMU back": "back"}.get(m.text, phase)
        elif m.get_type() == "HIL_ACTUATOR_CONTROLS" and phase == "silent":
            idle.append((tuple(m.controls[:4]), m.mode))
    assert idle and set(idle) == {((0.0, 0.0, 0.0, 0.0), mavlink.MAV_MODE_FLAG_SAFETY_ARMED)}


def test_an_error_in_the_callback_leaves_no_process_running(tmp_path):
    """A test's ``while_flying`` that raises (a failed assertion) ends the flight: the error
    reaches the caller, both processes are stopped, and the logs are closed on whole records."""
    sc = scenario_copy(tmp_path, "flight_nofault", 30.0)
    seen = {}

    def fail(flight):
        seen["procs"] = (flight.plant, flight.stack)
        if flight.sim_s >= 0.5:
            raise RuntimeError("an assertion of the test")

    with pytest.raises(RuntimeError, match="an assertion of the test"):
        fly_mavlink(str(sc), tmp_path / "e", timeout_s=120, while_flying=fail, pace_s=0.05)
    assert all(p.poll() is not None for p in seen["procs"])
    for name in ("flightstack.tlog", "sitl.tlog"):
        assert tlog_records(tmp_path / "e" / name)
