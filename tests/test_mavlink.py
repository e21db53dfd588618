"""The flight-test mirror: plant and flight stack as two processes talking MAVLink over UDP."""
from __future__ import annotations

import copy
import os
import signal
import socket
import struct

import numpy as np
import pytest
import yaml
from pymavlink import mavutil

from flightstack.config import load_sensors
from flightstack.link.mavio import mavlink
from flightstack.params import dump_yaml
from sitl.fly import fly, load_controller, load_scenario
from sitl.launch import fly_mavlink, free_udp_port, mavlink_history
from tools.history import load_history
from tools.metrics import flight_metrics


def _scenario_file(tmp_path, name, duration, **overrides):
    """A copy of a shipped scenario with a shorter duration (and other top-level overrides)."""
    data = yaml.safe_load(load_scenario(name).path.read_text())
    data["scenario"]["duration_s"] = duration
    for k, v in overrides.items():
        data[k] = v
    p = tmp_path / f"{name}_{duration:g}s.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _sensors_file(tmp_path, base, **wifi):
    s = load_sensors(base)
    s["wifi"].update(wifi)
    p = tmp_path / "sensors.yaml"
    p.write_text(dump_yaml(s))
    return p


def _records(path):
    """(stamps, packets) of a tlog, read with the format's own framing (8-byte BE stamp + packet)."""
    data = open(path, "rb").read()
    i, stamps, pkts = 0, [], []
    while i < len(data):
        stamps.append(struct.unpack(">Q", data[i:i + 8])[0])
        n = 12 + data[i + 9] + (13 if data[i + 10] & 1 else 0)
        pkts.append(data[i + 8:i + 8 + n])
        i += 8 + n
    assert i == len(data), "the tlog ends in the middle of a record"
    return stamps, pkts


def test_lockstep_is_deterministic(tmp_path):
    """Same scenario and seed (noisy IMU, lossy Wi-Fi): byte-identical stack tlogs."""
    sc = _scenario_file(tmp_path, "flight_fault55", 1.5)
    a = fly_mavlink(str(sc), tmp_path / "a", timeout_s=120)
    b = fly_mavlink(str(sc), tmp_path / "b", timeout_s=120)
    assert a["sitl"]["ticks"] == b["sitl"]["ticks"] == 768
    assert a["sitl"]["wifi_lost"] > 0 or a["sitl"]["wifi_sent"] > 0
    # an airborne start: the rotors stay at the hover trim until the stack takes over
    ph = load_history(tmp_path / "a" / "plant_history.npz")
    np.testing.assert_allclose(ph["w_cmd"][0], ph["rotor_speed_rad_s"][0])
    assert np.all(np.abs(ph["rotor_speed_rad_s"][:8] / ph["rotor_speed_rad_s"][0] - 1.0) < 0.02)
    ta = (tmp_path / "a" / "flightstack.tlog").read_bytes()
    assert len(ta) > 100_000
    assert ta == (tmp_path / "b" / "flightstack.tlog").read_bytes()


def test_the_bridge_adds_nothing(tmp_path):
    """Ideal sensors, perfect link: the MAVLink flight follows the in-process flight of the same
    scenario. Stated tolerance: attitude within 0.1 deg, position within 5 mm (float32 fields,
    the INS integrating between 120 Hz mocap frames)."""
    sc_path = _scenario_file(tmp_path, "mav_check", 6.0)
    res = fly_mavlink(str(sc_path), tmp_path / "m", timeout_s=120)
    p = load_history(tmp_path / "m" / "plant_history.npz")
    h = fly(load_scenario(sc_path), load_controller("indi_smc"))
    n = len(h.t)
    assert len(p.t) == n == 3072
    np.testing.assert_allclose(p.t, h.t, atol=1e-12)
    d_att = np.abs(np.rad2deg(p["euler_rad"] - h["euler_rad"])).max()
    d_pos = np.abs(p["position_ned_m"] - h["position_ned_m"]).max()
    assert d_att < 0.1
    assert d_pos < 5e-3
    # the fault really happened in both, and the flight went somewhere
    assert np.ptp(h["euler_rad"][:, 1]) > np.deg2rad(15)
    assert res["flightstack"]["stop_reason"] == "end of flight"


def test_tlog_is_standard_and_complete(tmp_path):
    sc = _scenario_file(tmp_path, "flight_nofault", 1.0)
    res = fly_mavlink(str(sc), tmp_path / "t", timeout_s=120)
    for name in ("flightstack.tlog", "sitl.tlog"):
        path = tmp_path / "t" / name
        stamps, pkts = _records(path)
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
    return [b"\x00garbage\xff" * 5, bytes(bad_crc), bytes(unknown), sensor, hb[:9], b"", os.urandom(300)]


def test_bad_input_is_counted_never_acted_on(tmp_path):
    """Garbage, bad CRCs, unknown ids, a foreign system's sensor data and truncated packets on both
    ports: the flight completes unchanged and every kind is counted."""
    sc = _scenario_file(tmp_path, "mav_check", 1.0)
    stack_port = free_udp_port()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent = {"n": 0}

    plant_log = tmp_path / "g" / "sitl.tlog"

    def inject(elapsed, plant, stack):
        flying = plant_log.exists() and plant_log.stat().st_size > 30_000      # the flight is on
        if flying and sent["n"] < 40:
            for pkt in _garbage_packets():
                for port in (res_port["plant"], stack_port):
                    sock.sendto(pkt, ("127.0.0.1", port))
            sent["n"] += 1

    res_port = {"plant": free_udp_port()}     # known in advance, to aim the garbage at it
    res = fly_mavlink(str(sc), tmp_path / "g", timeout_s=120, port=res_port["plant"], stack_port=stack_port,
                      while_flying=inject)
    clean = fly_mavlink(str(sc), tmp_path / "c", timeout_s=120)
    assert sent["n"] > 0
    for who in ("sitl", "flightstack"):
        st = res[who]["link"]
        assert st["garbage"] > 0 and st["bad_crc"] > 0 and st["unknown_id"] > 0 and st["wrong_system"] > 0
        assert st["truncated"] > 0
    assert res["sitl"]["ticks"] == 512
    a = load_history(tmp_path / "g" / "plant_history.npz")
    b = load_history(tmp_path / "c" / "plant_history.npz")
    np.testing.assert_array_equal(a["euler_rad"], b["euler_rad"])    # nothing refused was acted on


def test_mocap_outage_starts_failsafe_and_lands(tmp_path):
    sc = _scenario_file(tmp_path, "flight_nofault", 4.0)
    sens = _sensors_file(tmp_path, "bebop2_flight", outages=[{"start_s": 1.0, "end_s": 100.0}])
    res = fly_mavlink(str(sc), tmp_path / "f", sensors=str(sens), timeout_s=120)
    events = [e for e in res["flightstack"]["events"] if e["text"].startswith("FAILSAFE")]
    assert events[0]["text"].startswith("FAILSAFE: mocap lost")
    # last pose captured before 1 s, delivered ~14 ms later; timeout 0.5 s
    assert 1.4 < events[0]["t_s"] < 1.6
    assert any("landed" in e["text"] for e in events)
    assert res["sitl"]["landed"] and not res["sitl"]["stop_reason"].startswith("crashed")
    assert res["sitl"]["max_touchdown_speed_m_s"] < 2.0


def test_missing_esc_telemetry_falls_back_to_actuator_model(tmp_path):
    sens = load_sensors("bebop2_flight")
    sens["esc"]["rate_hz"] = 0.0
    (tmp_path / "noesc.yaml").write_text(dump_yaml(sens))
    sc = _scenario_file(tmp_path, "flight_nofault", 2.0)
    res = fly_mavlink(str(sc), tmp_path / "e", sensors=str(tmp_path / "noesc.yaml"), timeout_s=120)
    texts = [e["text"] for e in res["flightstack"]["events"]]
    assert "no ESC telemetry: actuator model for u0" in texts
    assert res["sitl"]["stop_reason"] == "end of flight"


@pytest.mark.parametrize("victim, sig", [("stack", signal.SIGTERM), ("plant", signal.SIGKILL)])
def test_a_process_gone_leaves_complete_logs(tmp_path, victim, sig):
    """Kill one process mid-flight: the other says so and stops; both tlogs end on a whole record."""
    sc = _scenario_file(tmp_path, "flight_nofault", 30.0)
    done = {"k": False}

    def kill(elapsed, plant, stack):
        if elapsed > 2.5 and not done["k"]:
            (stack if victim == "stack" else plant).send_signal(sig)
            done["k"] = True

    res = fly_mavlink(str(sc), tmp_path / "k", timeout_s=60, while_flying=kill)
    assert done["k"]
    for name in ("flightstack.tlog", "sitl.tlog"):
        stamps, pkts = _records(tmp_path / "k" / name)
        assert len(pkts) > 100
    if victim == "stack":
        assert res["flightstack"]["stop_reason"] == "signal SIGTERM"
        assert res["sitl"]["stop_reason"].startswith("flight stack silent")
    else:
        assert res["flightstack"]["stop_reason"].startswith("plant silent")
        assert res["stack_rc"] == 1


def test_realtime_imu_silence_sends_motors_to_idle(tmp_path):
    """Real time: the plant frozen for 0.3 s (SIGSTOP) -> the stack idles the motors and says so,
    then resumes when the IMU is back; the run ends normally."""
    sc = _scenario_file(tmp_path, "flight_nofault", 4.0)
    state = {"stopped": None, "resumed": False}

    tlog = tmp_path / "rt" / "sitl.tlog"

    def freeze(elapsed, plant, stack):
        flying = tlog.exists() and tlog.stat().st_size > 200_000     # about 1 s into the flight
        if state["stopped"] is None and flying:
            plant.send_signal(signal.SIGSTOP)
            state["stopped"] = elapsed
        elif state["stopped"] is not None and not state["resumed"] and elapsed > state["stopped"] + 0.3:
            plant.send_signal(signal.SIGCONT)
            state["resumed"] = True

    res = fly_mavlink(str(sc), tmp_path / "rt", realtime=True, timeout_s=90, while_flying=freeze)
    texts = [e["text"] for e in res["flightstack"]["events"]]
    assert state["resumed"]
    assert "IMU silent: motors to idle" in texts and "IMU back" in texts
    assert texts.index("IMU silent: motors to idle") < texts.index("IMU back")
    assert res["flightstack"]["jitter_us"]["ticks"] > 100
