"""The ground-station link: a pymavlink client sees a real vehicle (first part of issue 4)."""
from __future__ import annotations

import numpy as np
import pytest
from groundstation import GroundStation

from flightstack.mavlink.protocol import mavlink

pytestmark = pytest.mark.slow   # two-process SITL flights


def test_ground_station_sees_a_quadrotor_and_can_change_a_rate(tmp_path):
    gcs = GroundStation(tmp_path)
    seen = {"asked": False, "att_times": [], "debug_us": []}

    def poll(flight):
        for m in gcs.new:
            if m.get_type() == "ATTITUDE":
                seen["att_times"].append(m.time_boot_ms)
            elif m.get_type() == "DEBUG_FLOAT_ARRAY":
                seen["debug_us"].append(m.time_usec)
        if gcs.addr and not seen["asked"] and len(seen["att_times"]) > 20:
            seen["asked"] = True
            seen["switch_ms"] = seen["att_times"][-1]
            for cmd in (mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                             mavlink.MAVLINK_MSG_ID_ATTITUDE, 100000, 0, 0, 0, 0, 0),
                        mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                             mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0),
                        mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_PARACHUTE, 0, 0, 0, 0, 0, 0, 0, 0),
                        mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                             mavlink.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY, 1953, 0, 0, 0, 0, 0),
                        mavlink.MAVLink_hil_sensor_message(0, 0, 0, 0, 9, 9, 9, 0, 0, 0, 0, 0, 0, 0, 0x3F, 0)):
                gcs.send(cmd)

    res = gcs.fly(tmp_path / "f", poll)
    hb = gcs.last["HEARTBEAT"]
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
    assert hb.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1 and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    for t in ("SYS_STATUS", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "ATTITUDE_TARGET", "SERVO_OUTPUT_RAW"):
        assert gcs.counts.get(t, 0) > 0, t
    # every command answered; the interval change took effect (50 Hz -> 10 Hz of simulated time)
    assert (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_RESULT_ACCEPTED) in gcs.acks
    assert (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_RESULT_ACCEPTED) in gcs.acks
    assert (mavlink.MAV_CMD_DO_PARACHUTE, mavlink.MAV_RESULT_UNSUPPORTED) in gcs.acks
    assert gcs.counts["AUTOPILOT_VERSION"] == 1
    # the controller internals at the loop rate once asked (off before): one per 512 Hz tick
    d = np.diff(seen["debug_us"])
    # (a datagram may be lost on a loaded machine: then one interval spans two ticks)
    assert len(d) > 1000 and np.all(d >= 1953) and np.mean(d <= 1954) > 0.99, np.unique(d, return_counts=True)
    before = [t for t in seen["att_times"] if t <= seen["switch_ms"]]
    after = [t for t in seen["att_times"] if t > seen["switch_ms"] + 200]
    assert 19 <= min(b - a for a, b in zip(before, before[1:])) <= 21     # 50 Hz on a 512 Hz tick grid
    assert min(b - a for a, b in zip(after, after[1:])) >= 98            # 10 Hz
    # the sensor message on the ground-station port was ignored and counted; the flight ended normally
    assert res["flightstack"]["gcs"]["sensor_messages_ignored"] == 1
    assert res["sitl"]["stop_reason"] == "end of flight"


def test_parameters_list_read_set_and_refuse(tmp_path):
    """The parameter microservice: fetch all, set a gain in flight (echoed, takes effect: the
    logged |nu_eq,r| stays within the new K_s,r), and refusals echo the old value."""
    import math

    from tools.tlog_flight import flight_from_tlog
    gcs = GroundStation(tmp_path)
    st = {"values": {}, "phase": 0, "echo": []}
    real, i32 = mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT32
    send = gcs.send

    def poll(flight):
        for m in gcs.new:
            if m.get_type() == "PARAM_VALUE":
                st["values"][m.param_id] = (m.param_value, m.param_type, m.param_index)
                if st["phase"] >= 2:
                    st["echo"].append((m.param_id, m.param_value, m.param_index))
        if gcs.addr and st["phase"] == 0 and gcs.counts.get("HEARTBEAT", 0) >= 2:
            send(mavlink.MAVLink_param_request_list_message(1, 1))
            st["phase"] = 1
        elif st["phase"] == 1 and gcs.param_count and len(st["values"]) == gcs.param_count:
            st["phase"] = 2
            for name, value, ptype in (("KS_R", 0.2, real), ("KS_P", float("nan"), real), ("KS_Q", math.inf, real),
                                       ("KSIG_P", 1e9, real), ("NO_SUCH_GAIN", 1.0, real), ("KS_T", 1.0, i32),
                                       ("CTRL_TYPE", 0.0, real), ("EST_HISTORY_S", 1.0, real),
                                       ("POS_KP_XY", 1.5, real), ("MIN_TILT_COS", 0.6, real)):
                send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, ptype))
            send(mavlink.MAVLink_param_request_read_message(1, 1, b"", 5))          # by index
            send(mavlink.MAVLink_param_request_read_message(1, 1, b"KC_R", -1))     # by name
            send(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_PREFLIGHT_STORAGE, 0, 1, 0, 0, 0, 0, 0, 0))

    res = gcs.fly(tmp_path / "p", poll)
    assert st["phase"] == 2
    from flightstack.gcs.param_protocol import load_registry
    registry = load_registry()
    assert gcs.param_count == len(st["values"]) == len(registry)     # every declared parameter, in order
    assert [st["values"][r.name][2] for r in registry] == list(range(len(registry)))
    assert all(len(n) <= 16 and n.isupper() for n in st["values"])
    assert st["values"]["KS_P"][0] == 20.0 and st["values"]["CTRL_TYPE"][:2] == (1.0, real)   # a choice: a whole float
    echoes = {name: value for name, value, _ in st["echo"]}
    assert echoes["KS_R"] == pytest.approx(0.2)              # accepted, echoed
    assert echoes["KS_P"] == 20.0 and echoes["KS_Q"] == 20.0  # NaN, inf refused: old value echoed
    assert echoes["KSIG_P"] == 0.5 and echoes["KS_T"] == 1.0 and echoes["CTRL_TYPE"] == 1.0
    assert echoes["EST_HISTORY_S"] == 0.5                     # read-only: refused
    assert echoes["POS_KP_XY"] == 1.5 and echoes["MIN_TILT_COS"] == pytest.approx(0.6)   # settings and scalars
    assert "NO_SUCH_GAIN" not in echoes
    # read by index and by name: the declared parameter at that place, with the value in force
    assert [(n, v) for n, v, i in st["echo"] if i == 5] == [(registry[5].name, st["values"][registry[5].name][0])]
    kc_r = next(i for i, r in enumerate(registry) if r.name == "KC_R")
    assert [(v, i) for n, v, i in st["echo"] if n == "KC_R"] == [(st["values"]["KC_R"][0], kc_r)]
    texts = " ".join(gcs.texts)
    for why in ("not a finite number", "outside", "unknown name", "wrong type", "locked while armed", "read-only"):
        assert why in texts
    assert res["flightstack"]["gcs"]["param_refused"] == 7
    # written back to a controller file that loads again unchanged
    from sitl.inprocess import load_controller
    saved = load_controller(str(tmp_path / "p" / "controller_saved.yaml"))
    np.testing.assert_allclose(saved["inner_loop"]["k_s"], [20.0, 20.0, 0.2, 1.0])
    np.testing.assert_allclose(saved["inner_loop"]["k_sigma"], [0.5, 0.5, 0.5, 1.0])
    assert saved["controller"]["type"] == "indi-smc" and saved["outer_loop"]["min_tilt_cos"] == pytest.approx(0.6)
    from flightstack.config import load_stack
    assert load_stack(str(tmp_path / "p" / "flightstack_saved.yaml"))["position_control"]["k_p_xy"] == 1.5
    assert any("params saved" in t for t in gcs.texts)
    # the new gain acts from the next tick on: after the change |nu_eq,r| <= 0.2 (before: up to 1)
    h = flight_from_tlog(tmp_path / "p" / "flightstack.tlog")
    t_set = next(e["t_s"] for e in res["flightstack"]["events"] if e["text"].startswith("param KS_R"))
    after = h.t > t_set + 0.5
    assert after.any() and abs(h["nu_eq"][after, 2]).max() <= 0.2 + 1e-6


@pytest.mark.parametrize("gcs_bind, vehicle_host", [(None, "127.0.0.1"), ("127.0.0.3", "127.0.0.3")])
def test_a_ground_station_on_another_address(tmp_path, gcs_bind, vehicle_host):
    """A ground station on 127.0.0.2 (another host, as the routing table sees it: all of 127/8
    is the loopback): it hears the vehicle's HEARTBEAT, fetches a parameter, sets one and gets
    its command answered, and the stack reports it as its peer. The vehicle's endpoint is on the
    route's source address (127.0.0.1), or on ``--gcs-bind 127.0.0.3``: two hosts. Paced by
    simulated time."""
    gcs = GroundStation(tmp_path, duration_s=2.0, host="127.0.0.2")
    st = {"asked": False}

    def poll(flight):
        if gcs.addr and not st["asked"] and gcs.counts.get("HEARTBEAT", 0) >= 1:
            st["asked"] = True
            gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, b"KS_P", -1))
            gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"KS_R", 0.3, mavlink.MAV_PARAM_TYPE_REAL32))
            gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)

    res = gcs.fly(tmp_path / "f", poll, gcs_bind=gcs_bind)
    assert st["asked"] and gcs.addr[0] == vehicle_host
    assert gcs.last["HEARTBEAT"].type == mavlink.MAV_TYPE_QUADROTOR
    assert gcs.params["KS_P"] == 20.0 and gcs.params["KS_R"] == pytest.approx(0.3)
    assert (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_RESULT_ACCEPTED) in gcs.acks
    g = res["flightstack"]["gcs"]
    assert g["stations"][0]["peer"] == f"127.0.0.2:{gcs.port}" and g["param_sets"] == 1
    assert res["sitl"]["stop_reason"] == "end of flight"
