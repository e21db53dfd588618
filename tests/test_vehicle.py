"""A pymavlink ground station flies the SITL vehicle end to end (issue 4): connect, fetch the
parameters, arm, take off, change a gain in flight, fly an offboard position setpoint, inject the
50 % fault on rotor 3, land, disarm; and every refused command changes nothing."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from groundstation import GroundStation

from flightstack.mavlink.protocol import mavlink
from flightstack.schema import resolve
from flightstack.modes import LAND, LANDED, OFFBOARD, POSITION
from tools.flightdata import load_flight_data
from tools.tlog_flight import flight_from_tlog

pytestmark = pytest.mark.slow   # two-process SITL flights

TARGET = (1.0, 0.5, -1.2)          # NED, m


def test_fly_from_a_ground_station_end_to_end(tmp_path):
    gcs = GroundStation(tmp_path, "flight_gcs", duration_s=36.0)
    st = {"phase": "wait", "marks": {}}
    C = mavlink

    def mark(name):
        st["marks"][name] = gcs.t_ms / 1000.0

    def poll(flight):
        ph, lp = st["phase"], gcs.last.get("LOCAL_POSITION_NED")
        if gcs.addr is None or "HEARTBEAT" not in gcs.last or lp is None:
            return
        pos = (lp.x, lp.y, lp.z)
        healthy = gcs.last["SYS_STATUS"].onboard_control_sensors_health if "SYS_STATUS" in gcs.last else 0
        if ph == "wait" and healthy & C.MAV_SYS_STATUS_SENSOR_VISION_POSITION \
                and healthy & C.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS:
            gcs.send(C.MAVLink_param_request_list_message(1, 1))
            st["phase"] = "params"
        elif ph == "params" and gcs.param_count and len(gcs.params) == gcs.param_count:
            gcs.send(C.MAVLink_param_set_message(1, 1, b"SYS_FAILURE_EN", 1, C.MAV_PARAM_TYPE_REAL32))
            gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            st["phase"] = "arming"
        elif ph == "arming" and gcs.armed:
            mark("armed")
            gcs.command(C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0)
            st["phase"] = "takeoff"
        elif ph == "takeoff" and pos[2] < -0.9:
            mark("airborne")
            gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 0)          # in flight: refused
            gcs.send(C.MAVLink_param_set_message(1, 1, b"KS_R", 0.3, C.MAV_PARAM_TYPE_REAL32))
            st["phase"] = "offboard"
        elif ph in ("offboard", "tracking", "fault"):
            gcs.send(C.MAVLink_set_position_target_local_ned_message(
                gcs.t_ms, 1, 1, C.MAV_FRAME_LOCAL_NED, 0b110111111000, *TARGET, 0, 0, 0, 0, 0, 0, 0, 0))
            if ph == "offboard" and gcs.mode != OFFBOARD:
                gcs.command(C.MAV_CMD_DO_SET_MODE, C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, OFFBOARD)
            elif ph == "offboard":
                mark("offboard")
                st["phase"] = "tracking"
            elif ph == "tracking" and math.dist(pos, TARGET) < 0.15:
                mark("on_target")
                gcs.command(C.MAV_CMD_INJECT_FAILURE, C.FAILURE_UNIT_SYSTEM_MOTOR, C.FAILURE_TYPE_WRONG, 3, 0.5)
                st["phase"] = "fault"
            elif ph == "fault" and gcs.t_ms / 1000.0 > st["marks"]["on_target"] + 6.0:
                mark("stop_streaming")
                st["phase"] = "hold"                              # setpoints stop: hold, then we land
        elif ph == "hold" and gcs.mode == POSITION:
            mark("holding")
            gcs.command(C.MAV_CMD_NAV_LAND)
            st["phase"] = "landing"
        elif ph == "landing" and gcs.mode == LANDED:
            mark("landed")
            gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 0)
            st["phase"] = "disarming"
        elif ph == "disarming" and not gcs.armed:
            mark("disarmed")
            st["phase"] = "done"

    res = gcs.fly(tmp_path / "f", poll)
    assert st["phase"] == "done", (st["phase"], st["marks"], gcs.texts)
    acks = gcs.acks
    # every step accepted; the disarm in flight refused with a reason
    for cmd in (C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_DO_SET_MODE, C.MAV_CMD_INJECT_FAILURE, C.MAV_CMD_NAV_LAND):
        assert (cmd, C.MAV_RESULT_ACCEPTED) in acks, cmd
    assert acks.count((C.MAV_CMD_COMPONENT_ARM_DISARM, C.MAV_RESULT_ACCEPTED)) == 2
    assert (C.MAV_CMD_COMPONENT_ARM_DISARM, C.MAV_RESULT_DENIED) in acks
    texts = " | ".join(gcs.texts)
    assert "disarm refused: in flight" in texts and "FAULT: rotor 3 effectiveness 50 %" in texts
    assert "offboard setpoints stopped" in texts
    assert gcs.param_count == len(gcs.params) and gcs.params["KS_P"] == 20.0
    # the truth: the vehicle reached the target, held it with the damaged rotor, landed
    ph = load_flight_data(tmp_path / "f" / "plant_history.npz")
    mk = st["marks"]
    fault_t = res["sitl"]["injected_faults"][0]["t_s"]
    assert res["sitl"]["injected_faults"][0] == {"t_s": fault_t, "rotor": 3, "effectiveness": 0.5}
    mu3 = ph["effectiveness_rotor3"]
    at = np.abs(ph.t - fault_t) < 1e-6                             # t_s is stated to the microsecond
    assert at.sum() == 1 and (mu3[:np.argmax(at)] == 1.0).all() and (mu3[np.argmax(at):] == 0.5).all()
    held = (ph.t > fault_t + 2.0) & (ph.t < mk["stop_streaming"])
    err = np.linalg.norm(ph["position_ned_m"][held] - np.array(TARGET), axis=1)
    assert held.sum() > 500 and err.max() < 0.25, err.max()
    assert ph["position_ned_m"][-1, 2] > -0.05                  # on the ground at the end
    assert res["sitl"]["stop_reason"] == "end of flight"
    # the gain set in flight acted: |nu_eq,r| <= 0.3 from then on (logged internals)
    h = flight_from_tlog(tmp_path / "f" / "flightstack.tlog")
    t_set = next(e["t_s"] for e in res["flightstack"]["events"] if e["text"].startswith("param KS_R"))
    assert abs(h["nu_eq"][h.t > t_set + 0.01, 2]).max() <= 0.3 + 1e-6
    # the position controller's target as the vehicle streamed it (POSITION_TARGET_LOCAL_NED at
    # 10 Hz while a position is flown, armed): the take-off hold 1 m above where it armed, then
    # the offboard target for the 6 s and more it was held; the report draws it on the x-y track
    tgt = h.signals["position_c_ned_m"]
    hold = tgt.values[tgt.values[:, 2] == -1.0]
    assert len(hold) >= 5 and np.all(np.hypot(hold[:, 0], hold[:, 1]) < 0.1)
    assert np.all(np.isclose(tgt.values, TARGET), axis=1).sum() >= 60
    from tools.cli import main as fsa_main
    assert fsa_main(["report", str(tmp_path / "f" / "flightstack.tlog"), "--out", str(tmp_path / "r")]) == 0
    assert '"track target"' in next((tmp_path / "r").glob("*.html")).read_text()
    modes = set(np.round(h["mode"]).astype(int))
    assert {OFFBOARD, POSITION, LAND, LANDED} <= modes


def _sensors_with_mocap_outage(tmp_path, end_s):
    """The flight sensors with the mocap link out from 0 to ``end_s``."""
    data = yaml.safe_load(resolve("bebop2_flight", "sensors").read_text())
    data["wifi"]["outages"] = [{"start_s": 0.0, "end_s": end_s}]
    path = tmp_path / "outage.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_refused_commands_change_nothing(tmp_path):
    """Arming without a fix, take-off and OFFBOARD while disarmed, unknown and unselectable modes,
    bad fault injections, OFFBOARD without setpoints and malformed setpoints: each refused with
    a reason (COMMAND_ACK DENIED + STATUSTEXT, or counted), and the vehicle does not move."""
    gcs = GroundStation(tmp_path, "flight_gcs", duration_s=8.0)
    C = mavlink
    st = {"phase": 0}

    def poll(flight):
        if gcs.addr is None or "HEARTBEAT" not in gcs.last:
            return
        if st["phase"] == 0:                      # mocap still out: no fix yet
            gcs.send(C.MAVLink_param_set_message(1, 1, b"SYS_FAILURE_EN", 1, C.MAV_PARAM_TYPE_REAL32))
            gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            gcs.command(C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0)
            gcs.command(C.MAV_CMD_DO_SET_MODE, C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, OFFBOARD)
            gcs.command(C.MAV_CMD_DO_SET_MODE, C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 99)
            gcs.command(C.MAV_CMD_DO_SET_MODE, C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 1)      # FAILSAFE
            gcs.command(C.MAV_CMD_DO_SET_MODE, 0, POSITION)                               # no custom flag
            gcs.command(C.MAV_CMD_INJECT_FAILURE, C.FAILURE_UNIT_SYSTEM_MOTOR, C.FAILURE_TYPE_WRONG, 7, 0.5)
            gcs.command(C.MAV_CMD_INJECT_FAILURE, C.FAILURE_UNIT_SYSTEM_MOTOR, C.FAILURE_TYPE_WRONG, 3, 1.5)
            gcs.command(C.MAV_CMD_INJECT_FAILURE, C.FAILURE_UNIT_SENSOR_GYRO, C.FAILURE_TYPE_OFF, 1)
            st["phase"] = 1
        elif st["phase"] == 1 and gcs.t_ms > 3000:            # fix since 2 s: arm, then bad offboard input
            gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            gcs.command(C.MAV_CMD_DO_SET_MODE, C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, OFFBOARD)
            gcs.send(C.MAVLink_set_position_target_local_ned_message(0, 1, 1, C.MAV_FRAME_BODY_NED, 0b110111111000,
                                                                    5, 5, -3, 0, 0, 0, 0, 0, 0, 0, 0))
            gcs.send(C.MAVLink_set_attitude_target_message(0, 1, 1, 0, [math.nan, 0, 0, 0], 0, 0, 0, 0.9))
            gcs.send(C.MAVLink_set_attitude_target_message(0, 1, 1, 0, [1, 0, 0, 0], 0, 0, 0, 0.5))  # valid
            gcs.command(C.MAV_CMD_DO_SET_MODE, math.nan, math.nan)                    # NaN: refused, no crash
            st["phase"] = 2

    res = gcs.fly(tmp_path / "r", poll, sensors=_sensors_with_mocap_outage(tmp_path, 2.0))
    assert st["phase"] == 2
    D, A = C.MAV_RESULT_DENIED, C.MAV_RESULT_ACCEPTED
    acks = gcs.acks
    assert acks[:9] == [(C.MAV_CMD_COMPONENT_ARM_DISARM, D), (C.MAV_CMD_NAV_TAKEOFF, D)] + \
        [(C.MAV_CMD_DO_SET_MODE, D)] * 4 + [(C.MAV_CMD_INJECT_FAILURE, D)] * 3
    assert acks[9:] == [(C.MAV_CMD_COMPONENT_ARM_DISARM, A), (C.MAV_CMD_DO_SET_MODE, D), (C.MAV_CMD_DO_SET_MODE, D)]
    texts = " | ".join(gcs.texts)
    for why in ("arming refused: no position fix", "takeoff refused: disarmed", "mode OFFBOARD refused: disarmed",
                "mode 99: unknown", "mode FAILSAFE is not selectable", "only custom modes", "rotor 7",
                "param4 (mu) not in [0, 1]", "only motors", "no setpoints streaming",
                "DO_SET_MODE refused: param1 (base mode) NaN"):
        assert why in texts, why
    g = res["flightstack"]["gcs"]
    assert g["setpoints_refused"] == 2 and g["setpoints"] == 1 and g["refused_commands"] == 11
    assert res["flightstack"]["stop_reason"] == "end of flight"
    # nothing changed: no fault reached the plant, the vehicle stayed on the ground in POSITION
    assert res["sitl"]["injected_faults"] == []
    assert gcs.mode == POSITION
    ph = load_flight_data(tmp_path / "r" / "plant_history.npz")
    assert np.abs(ph["position_ned_m"]).max() < 0.05
    assert (ph["effectiveness_rotor3"] == 1.0).all()


KEY = bytes(range(100, 132))


def test_signed_links_refuse_unsigned_forged_and_replayed_commands(tmp_path):
    """With --signing-key both links are signed: the signed ground station arms and disarms; an
    unsigned, a wrongly signed and a replayed ARM are refused, counted and never acted on; the
    key appears in no log."""
    keyfile = tmp_path / "link.key"
    keyfile.write_text(KEY.hex())
    gcs = GroundStation(tmp_path, "flight_gcs", duration_s=8.0, key=KEY)
    C = mavlink
    unsigned = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    forger = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    forger.signing.secret_key, forger.signing.sign_outgoing = bytes(32), True
    forger.signing.timestamp = gcs.me.signing.timestamp
    arm = mavlink.MAVLink_command_long_message(1, 1, C.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    st = {"phase": 0, "armed_log": [], "signed_hb": 0, "acks": []}

    def poll(flight):
        for m in gcs.new:
            if m.get_type() == "HEARTBEAT":
                st["signed_hb"] += m.get_signed()
                st["armed_log"].append((st["phase"], bool(m.base_mode & C.MAV_MODE_FLAG_SAFETY_ARMED)))
            elif m.get_type() == "COMMAND_ACK":
                st["acks"].append((st["phase"], m.command, m.result))
        if gcs.addr is None or gcs.t_ms < 1500:
            return
        if st["phase"] == 0:
            gcs.sock.sendto(arm.pack(unsigned), gcs.addr)
            gcs.sock.sendto(arm.pack(forger), gcs.addr)
            st["phase"], st["t0"] = 1, gcs.t_ms
        elif st["phase"] == 1 and gcs.t_ms > st["t0"] + 1500:      # still disarmed: now the real one
            st["genuine"] = gcs.pack(arm)
            gcs.sock.sendto(st["genuine"], gcs.addr)
            st["phase"], st["t0"] = 2, gcs.t_ms
        elif st["phase"] == 2 and gcs.t_ms > st["t0"] + 1500:
            gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 0)
            st["phase"], st["t0"] = 3, gcs.t_ms
        elif st["phase"] == 3 and gcs.t_ms > st["t0"] + 1500:
            gcs.sock.sendto(st["genuine"], gcs.addr)                   # replay of the ARM
            st["phase"], st["t0"] = 4, gcs.t_ms

    res = gcs.fly(tmp_path / "s", poll, signing_key_file=keyfile)
    assert st["phase"] == 4 and st["signed_hb"] >= 3                 # the stack signs what it sends
    armed_in = {ph for ph, armed in st["armed_log"] if armed}
    assert 1 not in armed_in and 2 in armed_in                       # armed only by the genuine command
    assert not st["armed_log"][-1][1]                                 # the replay did not re-arm
    link = res["flightstack"]["gcs"]["link"]
    assert link["unsigned"] >= 1 and link["bad_signature"] >= 1 and link["replay"] >= 1
    assert [a for a in st["acks"] if a[1] == C.MAV_CMD_COMPONENT_ARM_DISARM] == \
        [(2, C.MAV_CMD_COMPONENT_ARM_DISARM, C.MAV_RESULT_ACCEPTED), (3, C.MAV_CMD_COMPONENT_ARM_DISARM, C.MAV_RESULT_ACCEPTED)]
    # the plant link is signed too, and the flight ran normally over it
    assert res["flightstack"]["link"]["refused"] == 0 and res["sitl"]["link"]["refused"] == 0
    raw = (tmp_path / "s" / "sitl.tlog").read_bytes()
    assert raw[8] == 0xFD and raw[10] & C.MAVLINK_IFLAG_SIGNED
    for f in (tmp_path / "s").iterdir():                              # the key is in no log
        data = f.read_bytes()
        assert KEY not in data and KEY.hex().encode() not in data, f.name


def test_a_fault_scheduled_from_the_ground_station_for_later_is_refused(tmp_path):
    """INJECT_FAILURE with param5 = 3.5 s sent before then, fault injection enabled: refused
    (DENIED, said), since the plant could not cancel it if SYS_FAILURE_EN went back to 0; the
    plant never applies it and the flight ends as scheduled."""
    gcs = GroundStation(tmp_path, "flight_nofault", duration_s=5.0)
    C = mavlink
    st = {"sent": False}

    def poll(flight):
        if gcs.addr and not st["sent"]:
            gcs.send(C.MAVLink_param_set_message(1, 1, b"SYS_FAILURE_EN", 1, C.MAV_PARAM_TYPE_REAL32))
            gcs.command(C.MAV_CMD_INJECT_FAILURE, C.FAILURE_UNIT_SYSTEM_MOTOR, C.FAILURE_TYPE_WRONG, 3, 0.5, 3.5)
            st["sent"] = True

    res = gcs.fly(tmp_path / "t", poll)
    assert (C.MAV_CMD_INJECT_FAILURE, C.MAV_RESULT_DENIED) in gcs.acks
    assert any("fault refused: start t = 3.5 s is later than now" in t for t in gcs.texts)
    assert res["sitl"]["injected_faults"] == []
    ph = load_flight_data(tmp_path / "t" / "plant_history.npz")
    assert (ph["effectiveness_rotor3"] == 1.0).all()
    assert res["sitl"]["stop_reason"] == "end of flight" and ph.t[-1] > 4.99
