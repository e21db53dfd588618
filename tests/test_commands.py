"""Ground-station commands, parameters and offboard setpoints, in process (``tests/inprocess.py``):
no plant process and no flight, so every promise of the README's "Flying from a ground station"
is a test of its own.

- MAV_CMD_INJECT_FAILURE: how the fault is read (OK, OFF, rotor 0, start time), what is relayed
  to the plant, the refusals, and the plant applying the relayed command to its rotors;
- the parameter microservice: read by index and by name against the files loaded, read-only and
  locked-while-armed refusals echoing the old value, and a set taking effect in the controller;
- offboard setpoints that are refused and counted, changing nothing;
- disarming in flight only when forced.
"""
from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
import yaml
from inprocess import InProcessVehicle, acks, of_type, pack, read_until_barrier, texts, udp_socket

from flightstack.estimation.measurement import MEAS_HEIGHT
from flightstack.mavlink.protocol import mavlink as C
from flightstack.schema import params_dir

MOTOR = C.FAILURE_UNIT_SYSTEM_MOTOR
INJECT = C.MAV_CMD_INJECT_FAILURE
REAL32, INT32 = C.MAV_PARAM_TYPE_REAL32, C.MAV_PARAM_TYPE_INT32
RATE_HZ = 512.0


@pytest.fixture
def fault_vehicle(vehicle):
    """The ground-station vehicle with fault injection enabled by its parameter (SYS_FAILURE_EN 1)."""
    vehicle.enable_fault_injection()
    return vehicle


@pytest.fixture
def armed_vehicle(tmp_path):
    """The same vehicle with the scripted flights' settings (``default.yaml``): armed from the start."""
    v = InProcessVehicle(tmp_path / "stack", stack="default")
    assert v.fs.modes.armed
    yield v
    v.close()


def _file_value(file: str, *path):
    """A value as the parameter file has it (read here, not through the project's loader)."""
    node = yaml.safe_load((params_dir() / file).read_text())
    for key in path:
        node = node[key]
    return node


def _registry_names() -> list:
    """The declared order: the controller's values (their table), then the registry file's."""
    from flightstack.control.tunables import mavlink_params
    return [e["name"] for e in mavlink_params()] + \
        [e["name"] for e in yaml.safe_load((params_dir() / "mavlink_parameters.yaml").read_text())["parameters"]]


# ---------------------------------------------------------------------------- fault injection
@pytest.mark.parametrize("kind, rotor, mu, at_s, relayed", [
    pytest.param(C.FAILURE_TYPE_OK, 3, 0.2, 0.0, (3, 1.0, 0.0), id="OK restores mu 1 whatever param4"),
    pytest.param(C.FAILURE_TYPE_OK, 0, math.nan, 0.0, (0, 1.0, 0.0), id="OK without param4 on all rotors"),
    pytest.param(C.FAILURE_TYPE_OFF, 2, math.nan, 0.0, (2, 0.0, 0.0), id="OFF without param4 is mu 0"),
    pytest.param(C.FAILURE_TYPE_WRONG, 3, 0.5, 0.0, (3, 0.5, 0.0), id="mu from param4"),
    pytest.param(C.FAILURE_TYPE_WRONG, 0, 0.5, 0.0, (0, 0.5, 0.0), id="rotor 0 is all rotors"),
    pytest.param(C.FAILURE_TYPE_WRONG, 3, 0.25, 3.5, (3, 0.25, 3.5), id="start time from param5"),
    pytest.param(C.FAILURE_TYPE_WRONG, 4, 0.0, -2.0, (4, 0.0, 0.0), id="a start in the past is now"),
])
def test_an_accepted_fault_is_relayed_to_the_plant(fault_vehicle, kind, rotor, mu, at_s, relayed):
    """The ground station's INJECT_FAILURE is ACCEPTED and relayed on the plant link as one
    COMMAND_LONG to the plant's system (100): param3 the rotor (0: all), param4 the remaining
    effectiveness mu, param5 the flight time it starts at (0 or past: now; sent when it is now)."""
    fault_vehicle.t_s = max(at_s, 0.0)                 # a start later than now is refused (test_gates)
    replies = fault_vehicle.command(INJECT, MOTOR, kind, rotor, mu, at_s)
    assert acks(replies) == [(INJECT, C.MAV_RESULT_ACCEPTED)]
    sent = of_type(fault_vehicle.from_plant_link(), "COMMAND_LONG")
    assert len(sent) == 1
    c = sent[0]
    assert (c.target_system, c.target_component, c.command, int(c.param1)) == (100, 1, INJECT, MOTOR)
    assert (int(c.param3), c.param4, c.param5) == relayed


@pytest.mark.parametrize("result, text", [
    (C.MAV_RESULT_ACCEPTED, "FAULT: rotor 3 effectiveness 50 %"),
    (C.MAV_RESULT_DENIED, f"fault injection refused by the plant ({C.MAV_RESULT_DENIED})"),
])
def test_the_plants_answer_to_a_fault_is_a_statustext(fault_vehicle, result, text):
    """Once the plant answers the relayed fault, a STATUSTEXT marks it for the ground station
    (and the logs): "FAULT: rotor 3 effectiveness 50 %", or that the plant refused it."""
    fault_vehicle.command(INJECT, MOTOR, C.FAILURE_TYPE_WRONG, 3, 0.5)
    fault_vehicle.from_plant_link()
    fault_vehicle.send_from_plant(pack(fault_vehicle.sim, C.MAVLink_command_ack_message(INJECT, result, 0, 0, 1, 1)))
    fs = fault_vehicle.fs
    fs.plant.dispatch(fs.plant.udp.receive(), fs.loop.t_s)
    assert texts(fault_vehicle.from_gcs_link()) == [text]
    assert fs.plant.faults.pending == []


@pytest.mark.parametrize("unit, kind, rotor, mu, why", [
    pytest.param(MOTOR, C.FAILURE_TYPE_WRONG, 7, 0.5, "fault refused: rotor 7 (0 all, 1..4)", id="rotor 7"),
    pytest.param(MOTOR, C.FAILURE_TYPE_WRONG, -1, 0.5, "fault refused: rotor -1 (0 all, 1..4)", id="rotor -1"),
    pytest.param(MOTOR, C.FAILURE_TYPE_WRONG, 3, 1.5, "fault refused: param4 (mu) not in [0, 1]", id="mu 1.5"),
    pytest.param(MOTOR, C.FAILURE_TYPE_WRONG, 3, -0.1, "fault refused: param4 (mu) not in [0, 1]", id="mu -0.1"),
    pytest.param(MOTOR, C.FAILURE_TYPE_WRONG, 3, math.nan, "fault refused: param4 (mu) not in [0, 1]",
                 id="no mu for a partial failure"),
    pytest.param(C.FAILURE_UNIT_SENSOR_GYRO, C.FAILURE_TYPE_OFF, 1, 0.0, "fault refused: only motors (param1 101)",
                 id="a gyro"),
])
def test_a_refused_fault_is_denied_with_its_reason_and_not_relayed(fault_vehicle, unit, kind, rotor, mu, why):
    """COMMAND_ACK DENIED, a STATUSTEXT naming why, counted; nothing goes to the plant."""
    replies = fault_vehicle.command(INJECT, unit, kind, rotor, mu)
    assert acks(replies) == [(INJECT, C.MAV_RESULT_DENIED)]
    assert texts(replies) == [why]
    assert of_type(fault_vehicle.from_plant_link(), "COMMAND_LONG") == []
    assert fault_vehicle.fs.plant.faults.pending == [] and fault_vehicle.gcs.refused_commands == 1


def _to_plant(p, sock, data: bytes) -> list:
    """``data`` to the plant's port; the plant handles it as its loop does; returns its answer."""
    sock.sendto(data, p.link.address)
    assert p.link.wait(10.0)
    p._handle(p.link.receive(), -1)
    return read_until_barrier(sock, p.link)


@pytest.mark.parametrize("kind, rotor, mu, at_s, columns, mu_after, k0", [
    pytest.param(C.FAILURE_TYPE_WRONG, 0, 0.5, 0.0, [0, 1, 2, 3], 0.5, 1, id="rotor 0 on all four"),
    pytest.param(C.FAILURE_TYPE_OFF, 0, math.nan, 0.0, [0, 1, 2, 3], 0.0, 1, id="all off"),
    pytest.param(C.FAILURE_TYPE_WRONG, 3, 0.25, 3.5, [2], 0.25, 1792, id="rotor 3 from t = 3.5 s"),
    pytest.param(C.FAILURE_TYPE_OK, 2, math.nan, 0.0, [1], 1.0, 1, id="rotor 2 restored"),
])
def test_the_plant_applies_the_relayed_fault(fault_vehicle, plant_process, kind, rotor, mu, at_s, columns, mu_after, k0):
    """The COMMAND_LONG the stack relays, delivered to the plant process: the plant ACCEPTS it
    and rotor param3 (0: all four) keeps the effectiveness param4 from its next tick, or from
    the tick of flight time param5, to the end of the flight; the other rotors are untouched."""
    p = plant_process
    p.sim.mu_grid[:, 1] = 0.6                        # rotor 2 damaged before (a restore shows)
    before = p.sim.mu_grid.copy()
    fault_vehicle.t_s = at_s                           # the stack relays a fault when it starts
    fault_vehicle.command(INJECT, MOTOR, kind, rotor, mu, at_s)
    relayed = of_type(fault_vehicle.from_plant_link(), "COMMAND_LONG")
    assert len(relayed) == 1
    sock = udp_socket()
    try:
        answer = _to_plant(p, sock, bytes(relayed[0].get_msgbuf()))
    finally:
        sock.close()
    assert acks(answer) == [(INJECT, C.MAV_RESULT_ACCEPTED)]
    expected = before.copy()
    expected[k0:, columns] = mu_after
    np.testing.assert_array_equal(p.sim.mu_grid, expected)
    assert p.fault_injection.injected == [{"t_s": round(k0 / RATE_HZ, 6), "rotor": rotor, "effectiveness": mu_after}]   # logged to 1 us


@pytest.mark.parametrize("unit, rotor, mu, at_s", [
    pytest.param(MOTOR, 7, 0.5, 0.0, id="rotor 7"),
    pytest.param(MOTOR, 3, 1.5, 0.0, id="mu 1.5"),
    pytest.param(MOTOR, 3, math.nan, 0.0, id="mu NaN"),
    pytest.param(MOTOR, 3, 0.5, math.inf, id="start time inf"),
    pytest.param(C.FAILURE_UNIT_SENSOR_GYRO, 1, 0.0, 0.0, id="a gyro"),
])
def test_the_plant_refuses_a_bad_fault_itself(plant_process, unit, rotor, mu, at_s):
    """The plant checks what reaches it too: DENIED, its rotors untouched."""
    p = plant_process
    before = p.sim.mu_grid.copy()
    stack = C.MAVLink(None, srcSystem=1, srcComponent=1)
    sock = udp_socket()
    try:
        answer = _to_plant(p, sock, pack(stack, C.MAVLink_command_long_message(
            100, 1, INJECT, 0, unit, C.FAILURE_TYPE_WRONG, rotor, mu, at_s, 0, 0)))
    finally:
        sock.close()
    assert acks(answer) == [(INJECT, C.MAV_RESULT_DENIED)]
    np.testing.assert_array_equal(p.sim.mu_grid, before)
    assert p.fault_injection.injected == []


# ---------------------------------------------------------------------------- parameters
CONTROLLER_FILE = "controllers/flight_indi_smc.yaml"


@pytest.mark.parametrize("name, file, path", [
    ("KS_P", CONTROLLER_FILE, ("inner_loop", "k_s", 0)),              # 20, the paper's Sec. 5.2 gain
    ("KS_R", CONTROLLER_FILE, ("inner_loop", "k_s", 2)),
    ("TAU_R", CONTROLLER_FILE, ("inner_loop", "tau_s", 2)),
    ("WASHOUT_HZ", CONTROLLER_FILE, ("estimation", "washout_cutoff_hz")),
    ("LOOP_RATE_HZ", "flightstack/gcs.yaml", ("stack", "loop_rate_hz")),
])
@pytest.mark.parametrize("by", ["index", "name"])
def test_a_parameter_reads_back_the_value_of_the_file_loaded(vehicle, name, file, path, by):
    """PARAM_REQUEST_READ by index (param_index >= 0) or by name (param_index -1) answers one
    PARAM_VALUE with the name, the index in the declared order, the count, and the value the
    stack loaded from its file."""
    names = _registry_names()
    i = names.index(name)
    vehicle.send(C.MAVLink_param_request_read_message(1, 1, b"" if by == "index" else name.encode(),
                                                      i if by == "index" else -1))
    values = of_type(vehicle.from_gcs_link(), "PARAM_VALUE")
    assert len(values) == 1
    v = values[0]
    assert (v.param_id, v.param_index, v.param_count) == (name, i, len(names))
    assert v.param_value == pytest.approx(_file_value(file, *path), rel=1e-7)      # REAL32 on the wire


@pytest.mark.parametrize("name, value", [("LOOP_RATE_HZ", 256.0), ("EST_HISTORY_S", 1.0)])
def test_a_read_only_parameter_is_refused_with_its_value_echoed(vehicle, name, value):
    """PARAM_SET of a read-only parameter: the value in force echoed, a STATUSTEXT, counted, and
    the stack's setting unchanged."""
    fs = vehicle.fs
    key = {"LOOP_RATE_HZ": ("stack", "loop_rate_hz"), "EST_HISTORY_S": ("estimator", "history_s")}[name]
    old = _file_value("flightstack/gcs.yaml", *key)
    vehicle.send(C.MAVLink_param_set_message(1, 1, name.encode(), value, REAL32))
    replies = vehicle.from_gcs_link()
    echo = of_type(replies, "PARAM_VALUE")
    assert [(e.param_id, e.param_value) for e in echo] == [(name, old)]
    assert texts(replies) == [f"param {name}: read-only"]
    assert fs.store.settings[key[0]][key[1]] == old and fs.loop.rate_hz == RATE_HZ and vehicle.gcs.params.refused == 1


def _gain(coef, f_hz, fs_hz=RATE_HZ) -> float:
    """|H| of the filter ``[b0, b1, b2, a1, a2]`` at ``f_hz``."""
    z = cmath.exp(-2j * math.pi * f_hz / fs_hz)                    # z^-1
    b0, b1, b2, a1, a2 = coef
    return abs((b0 + b1 * z + b2 * z * z) / (1.0 + a1 * z + a2 * z * z))


LOCKED = [("WASHOUT_HZ", 20.0, REAL32), ("RATE_CMD_DIFF", 0.0, REAL32), ("CTRL_TYPE", 0.0, REAL32)]


@pytest.mark.parametrize("name, value, ptype", LOCKED)
def test_a_parameter_locked_in_flight_is_refused_while_armed(armed_vehicle, name, value, ptype):
    """While armed: refused with the old value echoed and "locked while armed"; the controller's
    parameters (the tuple its step receives, the wash-out coefficients) are untouched."""
    fs = armed_vehicle.fs
    P = fs.controller.params
    coef = P.filter_coef.copy()
    old = {"WASHOUT_HZ": 10.0, "RATE_CMD_DIFF": 1.0, "CTRL_TYPE": 1.0}[name]     # flight_indi_smc.yaml
    armed_vehicle.send(C.MAVLink_param_set_message(1, 1, name.encode(), value, ptype))
    replies = armed_vehicle.from_gcs_link()
    assert [(e.param_id, e.param_value) for e in of_type(replies, "PARAM_VALUE")] == [(name, old)]
    assert texts(replies) == [f"param {name}: locked while armed"]
    assert fs.controller.params is P and (P.law, P.rate_cmd_derivative) == (1, 1)
    np.testing.assert_array_equal(P.filter_coef, coef)
    assert _gain(P.filter_coef, 10.0) == pytest.approx(1 / math.sqrt(2), rel=1e-9)     # still 10 Hz


@pytest.mark.parametrize("name, value, ptype", LOCKED)
def test_a_parameter_locked_in_flight_is_set_when_disarmed(vehicle, name, value, ptype):
    """Disarmed on the ground the same sets are accepted, echoed with the new value, and the
    controller's parameters change: the wash-out filter's -3 dB point moves to the new cut-off,
    the rate-command derivative and the law in the tuple the controller step receives."""
    fs = vehicle.fs
    assert not fs.modes.armed
    vehicle.send(C.MAVLink_param_set_message(1, 1, name.encode(), value, ptype))
    replies = vehicle.from_gcs_link()
    assert [(e.param_id, e.param_value) for e in of_type(replies, "PARAM_VALUE")] == [(name, value)]
    assert texts(replies) == [] and vehicle.gcs.params.refused == 0
    P = fs.controller.params
    if name == "WASHOUT_HZ":
        assert _gain(P.filter_coef, 20.0) == pytest.approx(1 / math.sqrt(2), rel=1e-9)
        assert _gain(P.filter_coef, 10.0) > 0.95                   # no longer the 10 Hz filter
        assert fs.store.controller_file["estimation"]["washout_cutoff_hz"] == 20.0
    elif name == "RATE_CMD_DIFF":
        assert P.rate_cmd_derivative == 0 and fs.store.controller_file["inner_loop"]["rate_command_derivative"] == "zero"
    else:
        assert P.law == 0 and fs.store.controller_file["controller"]["type"] == "ndi-smc"


# ---------------------------------------------------------------------------- offboard
def _attitude(q, mask=0):
    return C.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, 0, 0, 0, 0.5)


def _position(frame, mask):
    return C.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, 1.0, 2.0, -1.5, 0.1, 0, 0,
                                                           0, 0, 0, 0.3, 0)


POSITION_ONLY = 0b100111111000           # position and yaw used (velocity, acceleration, yaw rate ignored)
VELOCITY_ONLY = 0b100111000111           # velocity and yaw used, position ignored


@pytest.mark.parametrize("bad, good", [
    pytest.param(_attitude([0.9, 0, 0, 0]), _attitude([1, 0, 0, 0]), id="quaternion of norm 0.9"),
    pytest.param(_attitude([1, 0.2, 0, 0]), _attitude([math.cos(0.1), math.sin(0.1), 0, 0]),
                 id="quaternion of norm 1.02"),
    pytest.param(_attitude([1, 0, 0, 0], mask=128), _attitude([1, 0, 0, 0]), id="attitude ignored"),
    pytest.param(_position(C.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY), _position(C.MAV_FRAME_LOCAL_NED, POSITION_ONLY),
                 id="position-less mask"),
    pytest.param(_position(C.MAV_FRAME_BODY_NED, POSITION_ONLY), _position(C.MAV_FRAME_LOCAL_NED, POSITION_ONLY),
                 id="BODY_NED frame"),
    pytest.param(_position(C.MAV_FRAME_LOCAL_OFFSET_NED, POSITION_ONLY),
                 _position(C.MAV_FRAME_LOCAL_NED, POSITION_ONLY), id="LOCAL_OFFSET_NED frame"),
])
def test_a_malformed_setpoint_is_refused_counted_and_changes_nothing(vehicle, bad, good):
    """A setpoint with a non-unit quaternion, no attitude, no position, or in another frame than
    LOCAL_NED is counted as refused and leaves the modes' targets as they were; the same setpoint
    without the defect is taken."""
    modes, gcs = vehicle.fs.modes, vehicle.gcs
    vehicle.send(bad)
    assert (gcs.offboard.refused, gcs.offboard.setpoints) == (1, 0)
    assert modes.offboard.target is None and modes.offboard.last_t_s == -math.inf
    assert modes.attitude_hold.euler_rad.tolist() == [0, 0, 0]
    vehicle.send(good)
    assert (gcs.offboard.refused, gcs.offboard.setpoints) == (1, 1)
    assert modes.offboard.target is not None and modes.offboard.last_t_s == modes.t
    if good.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
        kind, p, v, yaw = modes.offboard.target
        assert kind == "position" and p.tolist() == [1.0, 2.0, -1.5] and yaw == pytest.approx(0.3)


# ---------------------------------------------------------------------------- arming
@pytest.mark.parametrize("param2, accepted", [(0, False), (21195, False), (21196, True)])
def test_a_disarm_in_flight_needs_the_force_code(armed_vehicle, param2, accepted):
    """COMPONENT_ARM_DISARM(0) with the estimate 1 m above the ground: refused ("in flight") and
    still armed, unless param2 is 21196 (PX4 and ArduPilot's force code)."""
    fs = armed_vehicle.fs
    fs.loop.meas[MEAS_HEIGHT] = 1.0                    # the estimated height: airborne
    replies = armed_vehicle.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 0, param2)
    result = C.MAV_RESULT_ACCEPTED if accepted else C.MAV_RESULT_DENIED
    assert acks(replies) == [(C.MAV_CMD_COMPONENT_ARM_DISARM, result)]
    assert fs.modes.armed is not accepted
    assert texts(replies) == ([] if accepted else ["disarm refused: in flight (force: param2 21196)"])
