"""The conventions ground stations rely on, in process (``tests/inprocess.py``, no flight):

- command parameters as the MAVLink definitions give them: NaN in a parameter a command does not
  use is accepted (and means "default" or "no change" where the command defines it), a used one
  NaN or infinite is refused naming it; every command of the vehicle, by COMMAND_LONG and
  COMMAND_INT; exactly one COMMAND_ACK per command;
- health: SYS_STATUS's sensor bits and the pre-arm check, HOME_POSITION, EXTENDED_SYS_STATE,
  AUTOPILOT_VERSION's capabilities;
- the connect sequence: the mission protocol of a vehicle without missions, TIMESYNC, PING;
- two ground stations: answers to the sender, parameter echoes and texts to both;
- ``--gcs`` given more than once.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from inprocess import InProcessVehicle, acks, of_type, said

from flightstack.mavlink.protocol import mavlink as C
from flightstack.mavlink.messages import ned_to_latlon
from flightstack.process import gcs_peers

NAN, INF = math.nan, math.inf
ARM, MODE, TAKEOFF, LAND = (C.MAV_CMD_COMPONENT_ARM_DISARM, C.MAV_CMD_DO_SET_MODE, C.MAV_CMD_NAV_TAKEOFF,
                            C.MAV_CMD_NAV_LAND)
INTERVAL, REQUEST, STORAGE, INJECT = (C.MAV_CMD_SET_MESSAGE_INTERVAL, C.MAV_CMD_REQUEST_MESSAGE,
                                      C.MAV_CMD_PREFLIGHT_STORAGE, C.MAV_CMD_INJECT_FAILURE)
ACCEPTED, DENIED = C.MAV_RESULT_ACCEPTED, C.MAV_RESULT_DENIED
READY = {"fix": True, "mocap": True, "esc": True}
TAKEOFF_DEFAULT_M = 1.0          # params/flightstack/gcs.yaml: position_control.takeoff_height_m
POSITION, LAND_MODE = 4, 6


def _ready(v: InProcessVehicle, armed: bool = False) -> InProcessVehicle:
    """The vehicle with every pre-arm check passing (a fix, fresh mocap and ESC telemetry), on
    the ground at the origin; armed if asked."""
    v.fs.loop.health = lambda: dict(READY)
    v.fs.loop.estimation.last_mocap_t = 0.0
    if armed:
        assert acks(v.command(ARM, 1)) == [(ARM, ACCEPTED)]
    return v


@pytest.fixture
def vehicle(tmp_path):
    v = _ready(InProcessVehicle(tmp_path / "stack"))
    v.enable_fault_injection()                      # INJECT_FAILURE obeyed (SYS_FAILURE_EN 1)
    yield v
    v.close()


def _p(*given) -> list:
    """Command parameters 1..7: ``given``, then NaN (what MAVSDK sends in the unused ones)."""
    return list(given) + [NAN] * (7 - len(given))


def _state(v) -> tuple:
    """What a command can change: arming, mode, climb target, heading held, the stream intervals,
    faults for the plant, saved parameter files."""
    m, g = v.fs.modes, v.gcs
    return (m.armed, m.mode, m.climb_to, m.hold_psi, dict(g.streams.interval_s), list(v.fs.plant.faults.pending),
            sorted(p.name for p in v.fs.store.save_dir.glob("*_saved.yaml")))


# (armed first, command, params, what an accepted command did: a check on the vehicle and its replies)
ACCEPTED_WITH_NAN = [
    pytest.param(False, ARM, _p(1), lambda v, r: v.fs.modes.armed, id="ARM_DISARM arm"),
    pytest.param(True, ARM, _p(0), lambda v, r: not v.fs.modes.armed, id="ARM_DISARM disarm, param2 NaN: no force"),
    pytest.param(True, MODE, _p(C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, LAND_MODE),
                 lambda v, r: v.fs.modes.mode == LAND_MODE, id="DO_SET_MODE"),
    pytest.param(True, TAKEOFF, _p(), lambda v, r: v.fs.modes.climb_to == TAKEOFF_DEFAULT_M,
                 id="NAV_TAKEOFF all NaN: the default height, the heading held"),
    pytest.param(True, TAKEOFF, _p(NAN, NAN, NAN, 90.0, 0.0, 0.0, 1.5),
                 lambda v, r: v.fs.modes.climb_to == 1.5 and v.fs.modes.hold_psi == pytest.approx(math.pi / 2),
                 id="NAV_TAKEOFF height and yaw, latitude and longitude 0"),
    pytest.param(True, LAND, _p(), lambda v, r: v.fs.modes.mode == LAND_MODE, id="NAV_LAND all NaN"),
    pytest.param(False, INTERVAL, _p(C.MAVLINK_MSG_ID_ATTITUDE, 100000),
                 lambda v, r: v.gcs.streams.interval_s[C.MAVLINK_MSG_ID_ATTITUDE] == pytest.approx(0.1), id="SET_MESSAGE_INTERVAL"),
    pytest.param(False, REQUEST, _p(C.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
                 lambda v, r: len(of_type(r, "AUTOPILOT_VERSION")) == 1, id="REQUEST_MESSAGE"),
    pytest.param(False, STORAGE, _p(1), lambda v, r: (v.fs.store.save_dir / "controller_saved.yaml").exists(),
                 id="PREFLIGHT_STORAGE"),
    pytest.param(False, INJECT, _p(C.FAILURE_UNIT_SYSTEM_MOTOR, C.FAILURE_TYPE_OFF, 3),
                 lambda v, r: v.fs.plant.faults.pending != [], id="INJECT_FAILURE OFF, param4 and param5 NaN"),
]


@pytest.mark.parametrize("armed, command, params, did", ACCEPTED_WITH_NAN)
@pytest.mark.parametrize("kind", ["COMMAND_LONG", "COMMAND_INT"])
def test_nan_in_an_unused_or_defined_parameter_is_accepted(vehicle, armed, command, params, did, kind):
    """Every supported command with NaN wherever it does not use a parameter or defines what NaN
    means: one COMMAND_ACK ACCEPTED, no refusal text, and the command did what it says."""
    _ready(vehicle, armed)
    replies = _send(vehicle, kind, command, params)
    assert acks(replies) == [(command, ACCEPTED)]
    assert not [t for t in said(replies) if "refused" in t]
    assert did(vehicle, replies)


# (armed first, command, params, the refusal's text)
REFUSED = [
    pytest.param(False, ARM, _p(NAN), "COMPONENT_ARM_DISARM refused: param1 (arm) NaN", id="ARM_DISARM param1 NaN"),
    pytest.param(False, ARM, _p(INF), "COMPONENT_ARM_DISARM refused: param1 (arm) infinite", id="ARM_DISARM param1 inf"),
    pytest.param(True, ARM, _p(0, INF), "COMPONENT_ARM_DISARM refused: param2 (force) infinite", id="ARM_DISARM param2 inf"),
    pytest.param(True, MODE, _p(NAN, LAND_MODE), "DO_SET_MODE refused: param1 (base mode) NaN", id="DO_SET_MODE param1 NaN"),
    pytest.param(True, MODE, _p(1, NAN), "DO_SET_MODE refused: param2 (custom mode) NaN", id="DO_SET_MODE param2 NaN"),
    pytest.param(True, TAKEOFF, _p(NAN, NAN, NAN, NAN, NAN, NAN, INF), "NAV_TAKEOFF refused: param7 (height m) infinite",
                 id="NAV_TAKEOFF param7 inf"),
    pytest.param(True, TAKEOFF, _p(NAN, NAN, NAN, INF), "NAV_TAKEOFF refused: param4 (yaw deg) infinite",
                 id="NAV_TAKEOFF param4 inf"),
    pytest.param(True, TAKEOFF, _p(NAN, NAN, NAN, NAN, 52.0, 4.4, 1.0),
                 "NAV_TAKEOFF refused: param5 (latitude) 52: no global position, NaN or 0 only", id="NAV_TAKEOFF a latitude"),
    pytest.param(True, LAND, _p(NAN, NAN, NAN, INF), "NAV_LAND refused: param4 (yaw deg) infinite", id="NAV_LAND param4 inf"),
    pytest.param(True, LAND, _p(NAN, NAN, NAN, NAN, INF), "NAV_LAND refused: param5 (latitude) infinite",
                 id="NAV_LAND param5 inf"),
    pytest.param(False, INTERVAL, _p(C.MAVLINK_MSG_ID_ATTITUDE, NAN),
                 "SET_MESSAGE_INTERVAL refused: param2 (interval us) NaN", id="SET_MESSAGE_INTERVAL param2 NaN"),
    pytest.param(False, INTERVAL, _p(NAN, 1000), "SET_MESSAGE_INTERVAL refused: param1 (message id) NaN",
                 id="SET_MESSAGE_INTERVAL param1 NaN"),
    pytest.param(False, REQUEST, _p(NAN), "REQUEST_MESSAGE refused: param1 (message id) NaN", id="REQUEST_MESSAGE param1 NaN"),
    pytest.param(False, STORAGE, _p(NAN), "PREFLIGHT_STORAGE refused: param1 (parameter storage) NaN",
                 id="PREFLIGHT_STORAGE param1 NaN"),
    pytest.param(False, INJECT, _p(NAN, C.FAILURE_TYPE_OFF, 3), "INJECT_FAILURE refused: param1 (failure unit) NaN",
                 id="INJECT_FAILURE param1 NaN"),
    pytest.param(False, INJECT, _p(C.FAILURE_UNIT_SYSTEM_MOTOR, NAN, 3), "INJECT_FAILURE refused: param2 (failure type) NaN",
                 id="INJECT_FAILURE param2 NaN"),
    pytest.param(False, INJECT, _p(C.FAILURE_UNIT_SYSTEM_MOTOR, C.FAILURE_TYPE_OFF, NAN),
                 "INJECT_FAILURE refused: param3 (instance) NaN", id="INJECT_FAILURE param3 NaN"),
    pytest.param(False, INJECT, _p(C.FAILURE_UNIT_SYSTEM_MOTOR, C.FAILURE_TYPE_WRONG, 3, INF),
                 "INJECT_FAILURE refused: param4 (effectiveness) infinite", id="INJECT_FAILURE param4 inf"),
    pytest.param(False, INJECT, _p(C.FAILURE_UNIT_SYSTEM_MOTOR, C.FAILURE_TYPE_WRONG, 3, 0.5, INF),
                 "INJECT_FAILURE refused: param5 (start s) infinite", id="INJECT_FAILURE param5 inf"),
]


@pytest.mark.parametrize("armed, command, params, why", REFUSED)
def test_a_used_parameter_nan_or_infinite_is_refused_naming_it(vehicle, armed, command, params, why):
    """One COMMAND_ACK DENIED, the STATUSTEXT naming the command and the parameter, counted, and
    nothing changed."""
    _ready(vehicle, armed)
    before, refused = _state(vehicle), vehicle.gcs.refused_commands
    replies = vehicle.command(command, *params)
    assert acks(replies) == [(command, DENIED)]
    assert said(replies) == [why]
    assert _state(vehicle) == before and vehicle.gcs.refused_commands == refused + 1


def _send(v, kind, command, params, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT, x=None, y=None) -> list:
    """``command`` as COMMAND_LONG, or as COMMAND_INT (params 5, 6 as x, y: 0 for NaN, degE7 of a
    position command's latitude and longitude), to station 0; returns what it answered."""
    if kind == "COMMAND_LONG":
        v.send(C.MAVLink_command_long_message(1, 1, command, 0, *params))
    else:
        ints = [0 if math.isnan(c) else int(c * 1e7 if command in (TAKEOFF, LAND) else c) for c in params[4:6]]
        v.send(C.MAVLink_command_int_message(1, 1, frame, command, 0, 0, *params[:4],
                                             ints[0] if x is None else x, ints[1] if y is None else y, params[6]))
    return v.from_gcs_link()


@pytest.mark.parametrize("frame, x, accepted, why", [
    pytest.param(C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0, True, "", id="global relative, x y 0"),
    pytest.param(C.MAV_FRAME_GLOBAL, 2 ** 31 - 1, True, "", id="global, x INT32_MAX: not set"),
    pytest.param(C.MAV_FRAME_LOCAL_NED, 0, False, "NAV_TAKEOFF refused: frame 1 (global frames 0, 3, 5, 6 only)",
                 id="local frame"),
    pytest.param(C.MAV_FRAME_GLOBAL_RELATIVE_ALT, 520000000, False,
                 "NAV_TAKEOFF refused: param5 (latitude) 52: no global position, NaN or 0 only", id="a latitude"),
])
def test_a_takeoff_by_command_int_takes_the_global_frames_without_a_position(tmp_path, frame, x, accepted, why):
    """NAV_TAKEOFF as COMMAND_INT: z is the height (home on the floor); x, y 0 or INT32_MAX are
    "not set"; another frame or a real latitude is refused, naming it."""
    v = _ready(InProcessVehicle(tmp_path / "stack"), armed=True)
    try:
        replies = _send(v, "COMMAND_INT", TAKEOFF, _p(NAN, NAN, NAN, NAN, NAN, NAN, 1.5), frame=frame, x=x, y=0)
        assert acks(replies) == [(TAKEOFF, ACCEPTED if accepted else DENIED)]
        assert said(replies) == ([] if accepted else [why])
        assert v.fs.modes.climb_to == (1.5 if accepted else None)
    finally:
        v.close()


def test_an_unsupported_command_gets_one_ack_and_one_for_another_component_none(vehicle):
    """An unknown command: one COMMAND_ACK UNSUPPORTED, no text; a command to another component
    of the vehicle: no answer at all (the MAVLink rule), nothing done."""
    replies = vehicle.command(C.MAV_CMD_DO_PARACHUTE, 1)
    assert acks(replies) == [(C.MAV_CMD_DO_PARACHUTE, C.MAV_RESULT_UNSUPPORTED)] and said(replies) == []
    vehicle.send(C.MAVLink_command_long_message(1, C.MAV_COMP_ID_CAMERA, ARM, 0, *_p(1)))
    assert vehicle.from_gcs_link() == [] and not vehicle.fs.modes.armed


# ---------------------------------------------------------------------------- health
def _request(v, mid) -> list:
    """REQUEST_MESSAGE of ``mid``: what the vehicle answered."""
    return v.command(REQUEST, mid)


S = C.MAV_SYS_STATUS_SENSOR_3D_GYRO | C.MAV_SYS_STATUS_SENSOR_3D_ACCEL | C.MAV_SYS_STATUS_SENSOR_VISION_POSITION \
    | C.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | C.MAV_SYS_STATUS_PREARM_CHECK


@pytest.mark.parametrize("health, mocap_t, unhealthy", [
    pytest.param(READY, 0.0, 0, id="ready"),
    pytest.param({"fix": False, "mocap": True, "esc": True}, 0.0, C.MAV_SYS_STATUS_PREARM_CHECK, id="no fix"),
    pytest.param({"fix": True, "mocap": False, "esc": True}, None,
                 C.MAV_SYS_STATUS_PREARM_CHECK | C.MAV_SYS_STATUS_SENSOR_VISION_POSITION, id="no mocap"),
])
def test_sys_status_reports_the_sensors_and_the_pre_arm_check(vehicle, health, mocap_t, unhealthy):
    """SYS_STATUS: gyro, accelerometer, mocap (VISION_POSITION), ESC (MOTOR_OUTPUTS) and the pre-arm
    check present and enabled; healthy unless failing (the pre-arm check: while arming would be
    refused); no magnetometer, no GPS."""
    vehicle.fs.loop.health = lambda: dict(health)
    vehicle.fs.loop.estimation.last_mocap_t = mocap_t
    s = of_type(_request(vehicle, C.MAVLINK_MSG_ID_SYS_STATUS), "SYS_STATUS")[-1]     # the answer: after the streams
    assert s.onboard_control_sensors_present == s.onboard_control_sensors_enabled == S
    assert s.onboard_control_sensors_health == S & ~unhealthy
    assert not s.onboard_control_sensors_present & (C.MAV_SYS_STATUS_SENSOR_3D_MAG | C.MAV_SYS_STATUS_SENSOR_GPS)


def test_home_is_the_first_fix_then_every_arming(tmp_path):
    """HOME_POSITION: refused (TEMPORARILY_REJECTED) before the first position fix; then the
    position of the first fix, local and as latitude, longitude, altitude; moved by an arming;
    sent at once when it changes."""
    v = InProcessVehicle(tmp_path / "stack")
    try:
        assert acks(_request(v, C.MAVLINK_MSG_ID_HOME_POSITION)) == [(REQUEST, C.MAV_RESULT_TEMPORARILY_REJECTED)]
        modes, meas, zero = v.fs.modes, v.fs.loop.meas, np.zeros(3)
        modes.step(0.0, meas, np.array([0.3, -0.2, 0.0]), zero, math.inf, 9.81)     # no fix yet: no home
        assert acks(_request(v, C.MAVLINK_MSG_ID_HOME_POSITION)) == [(REQUEST, C.MAV_RESULT_TEMPORARILY_REJECTED)]
        modes.step(0.002, meas, np.array([0.3, -0.2, 0.0]), zero, 0.0, 9.81)          # the first fix
        r = _request(v, C.MAVLINK_MSG_ID_HOME_POSITION)
        h = of_type(r, "HOME_POSITION")[-1]
        assert acks(r) == [(REQUEST, ACCEPTED)]
        assert (h.x, h.y, h.z) == pytest.approx((0.3, -0.2, 0.0)) and h.altitude == 0
        assert (h.latitude, h.longitude) == ned_to_latlon(0.3, -0.2)
        _ready(v)
        v.fs.loop.ins.p[:] = (1.0, 2.0, 0.0)
        replies = v.command(ARM, 1)
        assert acks(replies) == [(ARM, ACCEPTED)]
        h = of_type(replies, "HOME_POSITION")                        # home changed: sent at once
        assert [(m.x, m.y, m.z) for m in h] == [pytest.approx((1.0, 2.0, 0.0))]
    finally:
        v.close()


def test_the_landed_state_follows_take_off_and_landing(tmp_path):
    """EXTENDED_SYS_STATE: ON_GROUND disarmed and armed on the ground, TAKEOFF while the take-off
    climbs, IN_AIR once there, LANDING in LAND; sent at once when it changes."""
    v = _ready(InProcessVehicle(tmp_path / "stack"))
    try:
        def state(replies=None):
            s = of_type(replies if replies is not None else _request(v, C.MAVLINK_MSG_ID_EXTENDED_SYS_STATE),
                        "EXTENDED_SYS_STATE")
            return s[-1].landed_state
        assert state() == C.MAV_LANDED_STATE_ON_GROUND
        assert acks(v.command(ARM, 1)) == [(ARM, ACCEPTED)] and state() == C.MAV_LANDED_STATE_ON_GROUND
        assert state(v.command(TAKEOFF, *_p())) == C.MAV_LANDED_STATE_TAKEOFF      # at once: a change
        modes, meas = v.fs.modes, v.fs.loop.meas
        meas[6] = TAKEOFF_DEFAULT_M                                                 # MEAS_HEIGHT: at the target
        modes.step(5.0, meas, np.array([0.0, 0.0, -TAKEOFF_DEFAULT_M]), np.zeros(3), 0.0, 9.81)
        assert modes.climb_to is None and state() == C.MAV_LANDED_STATE_IN_AIR
        assert state(v.command(LAND, *_p())) == C.MAV_LANDED_STATE_LANDING
    finally:
        v.close()


def test_autopilot_version_says_what_the_vehicle_supports(vehicle):
    """AUTOPILOT_VERSION (REQUEST_MESSAGE 148): MAVLink 2, COMMAND_INT, parameters as floats,
    SET_ATTITUDE_TARGET and SET_POSITION_TARGET_LOCAL_NED; no missions, no MAVLink FTP, no
    parameter bytewise encoding; ``uid`` the system id."""
    r = _request(vehicle, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert acks(r) == [(REQUEST, ACCEPTED)]
    (av,) = of_type(r, "AUTOPILOT_VERSION")
    has = {e.name.removeprefix("MAV_PROTOCOL_CAPABILITY_") for bit, e in C.enums["MAV_PROTOCOL_CAPABILITY"].items()
           if bit & av.capabilities and e.name != "MAV_PROTOCOL_CAPABILITY_ENUM_END"}
    assert has == {"MAVLINK2", "COMMAND_INT", "PARAM_FLOAT", "PARAM_ENCODE_C_CAST", "SET_ATTITUDE_TARGET",
                   "SET_POSITION_TARGET_LOCAL_NED"}
    assert av.uid == 1


# ---------------------------------------------------------------------------- the connect sequence
@pytest.mark.parametrize("msg, answer, result, why", [
    pytest.param(C.MAVLink_mission_request_list_message(1, 1, C.MAV_MISSION_TYPE_MISSION), "MISSION_COUNT", 0, "",
                 id="request list: count 0"),
    pytest.param(C.MAVLink_mission_request_list_message(1, 1, C.MAV_MISSION_TYPE_FENCE), "MISSION_COUNT", 0, "",
                 id="fence list: count 0"),
    pytest.param(C.MAVLink_mission_count_message(1, 1, 3, C.MAV_MISSION_TYPE_MISSION), "MISSION_ACK",
                 C.MAV_MISSION_UNSUPPORTED, "mission refused: this vehicle stores no missions", id="upload refused"),
    pytest.param(C.MAVLink_mission_item_int_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0),
                 "MISSION_ACK", C.MAV_MISSION_UNSUPPORTED, "mission refused: this vehicle stores no missions",
                 id="an item sent unasked"),
    pytest.param(C.MAVLink_mission_count_message(1, 1, 0, C.MAV_MISSION_TYPE_MISSION), "MISSION_ACK",
                 C.MAV_MISSION_ACCEPTED, "", id="empty upload accepted"),
    pytest.param(C.MAVLink_mission_clear_all_message(1, 1, C.MAV_MISSION_TYPE_ALL), "MISSION_ACK",
                 C.MAV_MISSION_ACCEPTED, "", id="clear all accepted"),
    pytest.param(C.MAVLink_mission_request_int_message(1, 1, 0, C.MAV_MISSION_TYPE_MISSION), "MISSION_ACK",
                 C.MAV_MISSION_INVALID_SEQUENCE, "mission item 0 refused: the vehicle has none", id="item 0: none"),
])
def test_the_mission_protocol_of_a_vehicle_without_missions(vehicle, msg, answer, result, why):
    """One answer each, to the sender, of the mission type asked: MISSION_COUNT 0 for a list, a
    MISSION_ACK naming the result otherwise; a refusal says why (STATUSTEXT) and is counted."""
    vehicle.send(msg)
    replies = vehicle.from_gcs_link()
    got = [m for m in replies if m.get_type().startswith("MISSION")]
    assert [m.get_type() for m in got] == [answer]
    a = got[0]
    assert (a.target_system, a.target_component, a.mission_type) == (255, 190, msg.mission_type)
    assert (a.count if answer == "MISSION_COUNT" else a.type) == result
    assert said(replies) == ([why] if why else []) and vehicle.gcs.services.missions_refused == (1 if why else 0)


def test_timesync_and_ping_are_answered(vehicle):
    """TIMESYNC with tc1 = 0 (a request): answered with tc1 the flight time (ns) and ts1 mirrored;
    one with tc1 set (an answer) is not answered; PING to all: answered to its sender."""
    vehicle.t_s = 2.5
    vehicle.send(C.MAVLink_timesync_message(0, 123456789))
    (ts,) = of_type(vehicle.from_gcs_link(), "TIMESYNC")
    assert (ts.tc1, ts.ts1) == (2_500_000_000, 123456789)
    vehicle.send(C.MAVLink_timesync_message(5, 123456789))
    assert of_type(vehicle.from_gcs_link(), "TIMESYNC") == [] and vehicle.gcs.services.timesyncs == 1
    vehicle.send(C.MAVLink_ping_message(777, 9, 0, 0))
    (p,) = of_type(vehicle.from_gcs_link(), "PING")
    assert (p.time_usec, p.seq, p.target_system, p.target_component) == (777, 9, 255, 190)


# ---------------------------------------------------------------------------- two ground stations
def test_two_ground_stations_share_the_vehicle(tmp_path):
    """Two links: a command's ACK goes to its sender only, the vehicle obeys either; an accepted
    parameter set is echoed to both, a refused one to its sender; STATUSTEXT reaches both."""
    v = _ready(InProcessVehicle(tmp_path / "stack", ground_stations=2))
    try:
        replies = v.command(ARM, 1, station=1)
        other = v.from_gcs_link(0)
        assert acks(replies) == [(ARM, ACCEPTED)] and acks(other) == [] and v.fs.modes.armed
        replies = v.command(ARM, NAN, station=1)                   # refused: the reason on both links
        other = v.from_gcs_link(0)
        assert acks(replies) == [(ARM, DENIED)] and acks(other) == []
        assert said(replies) == said(other) == ["COMPONENT_ARM_DISARM refused: param1 (arm) NaN"]
        v.send(C.MAVLink_param_set_message(1, 1, b"KS_R", 0.25, C.MAV_PARAM_TYPE_REAL32), station=0)
        for station in (0, 1):
            echo = of_type(v.from_gcs_link(station), "PARAM_VALUE")
            assert [(e.param_id, e.param_value) for e in echo] == [("KS_R", 0.25)], station
        v.send(C.MAVLink_param_set_message(1, 1, b"KS_R", 1e9, C.MAV_PARAM_TYPE_REAL32), station=0)
        assert [(e.param_id, e.param_value) for e in of_type(v.from_gcs_link(0), "PARAM_VALUE")] == [("KS_R", 0.25)]
        assert of_type(v.from_gcs_link(1), "PARAM_VALUE") == []
        assert v.stations[1].commands == 2 and v.stations[0].commands == 0
        total = v.fs.gcs.stats()                                    # the run summary: summed over the links
        assert total["commands"] == 2 and total["param_sets"] == 2 and total["param_refused"] == 1 and len(total["stations"]) == 2
        assert total["link"]["packets"] == sum(s.link.stats.packets for s in v.stations)
        assert total["link"]["input_cpu"]["calls"] == sum(s.link.stats.input_cpu.calls for s in v.stations)
        most = [s.link.stats.most_packets for s in v.stations]     # a largest per call: the largest
        assert min(most) > 0 and total["link"]["most_packets"] == max(most) < sum(most)
        assert total["link"]["input"]["max_us"] == max(s.link.stats.input.max_s for s in v.stations) * 1e6
    finally:
        v.close()


@pytest.mark.parametrize("given, peers", [
    (None, [("127.0.0.1", 14550)]),
    (["none"], []),
    (["127.0.0.1:14550", "127.0.0.1:14551"], [("127.0.0.1", 14550), ("127.0.0.1", 14551)]),
])
def test_gcs_given_once_or_more(given, peers):
    assert gcs_peers(given) == peers


@pytest.mark.parametrize("given, why", [
    (["127.0.0.1:14550", "127.0.0.1:14550"], "a ground station given twice"),
    (["none", "127.0.0.1:14550"], "'none' with other ground stations"),
])
def test_gcs_given_wrongly_is_refused(given, why):
    with pytest.raises(ValueError, match=why):
        gcs_peers(given)
