"""The safety gates, in process (``tests/inprocess.py``): what a careless ground station (or
anyone on an unsigned ground-station port) cannot do, each refused with the old state kept and a
STATUSTEXT saying why.

- MAV_CMD_INJECT_FAILURE only while SYS_FAILURE_EN is 1 (off by default, as PX4);
- the failsafe, arming, offboard-timeout, limit and input-budget parameters locked while armed, and after a
  forced disarm in the air until the vehicle is down;
- a forced disarm (the kill switch) obeyed in flight and logged;
- the take-off height and offboard position targets inside the fence (GF_MAX_VER_DIST,
  GF_MAX_HOR_DIST), attitude targets no more tilted than OFB_MAX_TILT;
- the HEARTBEAT never stopped nor slowed below 1 Hz;
- the event list bounded and refusal texts rate-limited, on flight time;
- PREFLIGHT_STORAGE written by a writer thread, not the loop's;
- the ground-station endpoint bound to the interface that reaches the ground station.
"""
from __future__ import annotations

import math
import socket
import threading

import numpy as np
import pytest
from inprocess import TIMEOUT_S, acks, of_type, pack, said

import flightstack.parameter_store as parameter_store
from flightstack.config import load_controller, load_stack
from flightstack.control.setpoints import SP_HEIGHT
from flightstack.estimation.measurement import MEAS_HEIGHT
from flightstack.mavlink.protocol import mavlink as C
from flightstack.modes import ATTITUDE, LAND, POSITION
from flightstack.process import FlightStack
from flightstack.runtime import local_address_to
from flightstack.vehicle import MAX_EVENTS, REFUSAL_TEXTS_BURST, REFUSAL_TEXTS_PER_S, FlightEvents

DENIED, ACCEPTED = C.MAV_RESULT_DENIED, C.MAV_RESULT_ACCEPTED
INJECT, MOTOR = C.MAV_CMD_INJECT_FAILURE, C.FAILURE_UNIT_SYSTEM_MOTOR
ARM, TAKEOFF, INTERVAL = C.MAV_CMD_COMPONENT_ARM_DISARM, C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_SET_MESSAGE_INTERVAL
HEARTBEAT = C.MAVLINK_MSG_ID_HEARTBEAT


@pytest.fixture
def ready(vehicle):
    """The same vehicle with a fix, fresh mocap and ESC telemetry: it arms."""
    vehicle.fs.loop.health = lambda: {"fix": True, "mocap": True, "esc": True}
    return vehicle


@pytest.fixture
def flying(ready):
    """Armed, in POSITION, the estimate 1 m above home (home on the floor)."""
    assert acks(ready.command(ARM, 1)) == [(ARM, ACCEPTED)]
    ready.fs.loop.meas[MEAS_HEIGHT] = 1.0
    ready.fs.loop.ins.p[:] = (0.0, 0.0, -1.0)
    return ready


def _param(v, name: str) -> float:
    return v.fs.parameters.get(v.fs.parameters.by_name[name])


# ---------------------------------------------------------------------------- fault injection
def test_fault_injection_is_refused_until_its_parameter_enables_it(vehicle):
    """SYS_FAILURE_EN is 0 as loaded: INJECT_FAILURE (all motors off) is DENIED with a STATUSTEXT
    naming the parameter, counted, and nothing reaches the plant; after PARAM_SET SYS_FAILURE_EN 1
    the same command is ACCEPTED and relayed."""
    assert _param(vehicle, "SYS_FAILURE_EN") == 0.0
    replies = vehicle.command(INJECT, MOTOR, C.FAILURE_TYPE_OFF, 0)
    assert acks(replies) == [(INJECT, DENIED)]
    assert said(replies) == ["fault refused: fault injection disabled (SYS_FAILURE_EN 0)"]
    assert of_type(vehicle.from_plant_link(), "COMMAND_LONG") == [] and vehicle.fs.plant.faults.pending == []
    assert vehicle.gcs.refused_commands == 1
    vehicle.enable_fault_injection()
    assert acks(vehicle.command(INJECT, MOTOR, C.FAILURE_TYPE_OFF, 0)) == [(INJECT, ACCEPTED)]
    relayed = of_type(vehicle.from_plant_link(), "COMMAND_LONG")
    assert [(c.command, int(c.param3), c.param4) for c in relayed] == [(INJECT, 0, 0.0)]


def test_a_fault_for_later_is_refused_so_disabling_injection_leaves_none_pending(vehicle):
    """SYS_FAILURE_EN 1, INJECT_FAILURE on rotor 3 with param5 = 5 s at t = 1 s: DENIED, said, nothing
    relayed to the plant (it could not be cancelled there once SYS_FAILURE_EN is 0 again); the
    same fault at t = 5 s (now) is relayed."""
    vehicle.enable_fault_injection()
    vehicle.t_s = 1.0
    replies = vehicle.command(INJECT, MOTOR, C.FAILURE_TYPE_WRONG, 3, 0.5, 5.0)
    assert acks(replies) == [(INJECT, DENIED)]
    assert said(replies) == ["fault refused: start t = 5 s is later than now (1 s)"]
    assert of_type(vehicle.from_plant_link(), "COMMAND_LONG") == [] and vehicle.fs.plant.faults.pending == []
    vehicle.t_s = 5.0
    assert acks(vehicle.command(INJECT, MOTOR, C.FAILURE_TYPE_WRONG, 3, 0.5, 5.0)) == [(INJECT, ACCEPTED)]
    assert [c.param5 for c in of_type(vehicle.from_plant_link(), "COMMAND_LONG")] == [5.0]


# ---------------------------------------------------------------------------- locked in flight
# (name, a value inside its range, the section and key of the settings file)
LOCKED_LIMITS = [
    ("ARM_MAX_HEIGHT", 0.5, "arming", "max_ground_height_m"),
    ("ARM_MAX_SPEED", 1.0, "arming", "max_ground_speed_m_s"),
    ("ARM_AUTO_DISARM", 0.0, "arming", "auto_disarm_s"),
    ("FS_MOCAP_TIMEOUT", 60.0, "failsafe", "mocap_timeout_s"),
    ("FS_DESCENT_RATE", 10.0, "failsafe", "descent_rate_m_s"),
    ("FS_LANDED_RATIO", 0.0, "failsafe", "landed_thrust_ratio"),
    ("FS_LANDED_TIME", 10.0, "failsafe", "landed_time_s"),
    ("FS_LAND_MARGIN", 60.0, "failsafe", "landing_margin_s"),
    ("FS_IMU_TIMEOUT", 10.0, "failsafe", "imu_timeout_s"),
    ("FS_PLANT_TIMEOUT", 600.0, "failsafe", "plant_timeout_s"),
    ("OFB_TIMEOUT", 60.0, "offboard", "timeout_s"),
    ("OFB_HOLD", 600.0, "offboard", "hold_s"),
    ("OFB_MAX_TILT", 80.0, "offboard", "max_tilt_deg"),
    ("GF_MAX_HOR_DIST", 1000.0, "fence", "max_horizontal_m"),
    ("GF_MAX_VER_DIST", 1000.0, "fence", "max_height_m"),
    ("IN_GCS_S", 0.001, "input", "gcs_max_s"),
    ("IN_PLANT_S", 0.001, "input", "plant_max_s"),
    ("IN_GCS_PKTS", 4096, "input", "gcs_max_packets"),
    ("IN_PLANT_PKTS", 4096, "input", "plant_max_packets"),
]


@pytest.mark.parametrize("name, value, section, key", LOCKED_LIMITS)
def test_a_safety_limit_is_locked_while_armed(flying, name, value, section, key):
    """Armed: PARAM_SET of a failsafe, arming or limit parameter is refused, the value in force
    echoed, "locked while armed" said, and the setting the loop reads unchanged."""
    settings = flying.fs.store.settings
    old = settings[section][key]
    replies = flying.set_param(name, value)
    assert [(e.param_id, e.param_value) for e in of_type(replies, "PARAM_VALUE")] == [(name, pytest.approx(old))]
    assert said(replies) == [f"param {name}: locked while armed"]
    assert settings[section][key] == old and flying.gcs.params.refused == 1


@pytest.mark.parametrize("name, value, section, key", LOCKED_LIMITS[:4])
def test_a_safety_limit_is_set_on_the_ground_disarmed(vehicle, name, value, section, key):
    """Disarmed on the ground the same set is accepted and echoed with the new value."""
    replies = vehicle.set_param(name, value)
    assert [(e.param_id, e.param_value) for e in of_type(replies, "PARAM_VALUE")] == [(name, value)]
    assert said(replies) == [] and vehicle.fs.store.settings[section][key] == value


@pytest.mark.parametrize("name, key", [("IN_GCS_S", "gcs_max_s"), ("IN_PLANT_S", "plant_max_s")])
def test_an_input_time_budget_above_half_a_tick_is_refused(vehicle, name, key):
    """IN_GCS_S / IN_PLANT_S at 1.5 ms (three quarters of a 512 Hz tick) are refused, the value
    in force echoed and kept; 0.9 ms is accepted (1 ms, half a tick, is the maximum; the REAL32
    nearest 0.001 lies just above it)."""
    old = vehicle.fs.store.settings["input"][key]
    replies = vehicle.set_param(name, 0.0015)
    assert [(e.param_id, e.param_value) for e in of_type(replies, "PARAM_VALUE")] == [(name, pytest.approx(old))]
    assert said(replies) != [] and vehicle.fs.store.settings["input"][key] == old
    assert said(vehicle.set_param(name, 0.0009)) == []
    assert vehicle.fs.store.settings["input"][key] == pytest.approx(0.0009)


def test_after_a_forced_disarm_in_the_air_the_limits_stay_locked_and_it_is_logged(flying):
    """The kill switch: COMPONENT_ARM_DISARM(0, 21196) at 1 m is obeyed (disarmed) and, at the
    next tick, said and kept as an event ("disarmed (forced)"). Disarmed in the air, raising
    ARM_MAX_HEIGHT to re-arm there is refused ("locked in the air"), and so is arming."""
    fs = flying.fs
    assert acks(flying.command(ARM, 0, 21196)) == [(ARM, ACCEPTED)] and not fs.modes.armed
    fs.loop.control_task(fs.loop.dt)                    # the tick that says the modes' events
    fs.loop.meas[MEAS_HEIGHT] = 1.0                     # (the tick refilled the estimate: still up)
    assert [e["text"] for e in fs.events.events][-1] == "disarmed (forced)"
    assert "disarmed (forced)" in said(flying.from_gcs_link())
    old = fs.store.settings["arming"]["max_ground_height_m"]
    replies = flying.set_param("ARM_MAX_HEIGHT", 0.5)
    assert [(e.param_id, e.param_value) for e in of_type(replies, "PARAM_VALUE")] == [
        ("ARM_MAX_HEIGHT", pytest.approx(old))]
    assert said(replies) == ["param ARM_MAX_HEIGHT: locked in the air"]
    assert fs.store.settings["arming"]["max_ground_height_m"] == old
    replies = flying.command(ARM, 1)
    assert acks(replies) == [(ARM, DENIED)] and "not on the ground" in said(replies)[0] and not fs.modes.armed


def _tick(v, height_m, speed_m_s):
    """One mode tick with the estimate ``height_m`` above the floor, moving north at ``speed_m_s``;
    thrust command zero (a vehicle that has touched down)."""
    fs = v.fs
    fs.loop.meas[MEAS_HEIGHT] = height_m
    fs.loop.ins.p[:] = (0.0, 0.0, -height_m)
    fs.loop.ins.v[:] = (speed_m_s, 0.0, 0.0)
    fs.modes.step(fs.modes.t + fs.modes.dt, fs.loop.meas, fs.loop.ins.p, fs.loop.ins.v, 0.0, 0.0)


def test_the_ground_limits_cannot_be_raised_to_disarm_or_re_arm_in_the_air(ready):
    """ARM_MAX_HEIGHT 5 m and ARM_MAX_SPEED 5 m/s are out of range (at most 0.5 m, 1 m/s: a
    vehicle on its skids), refused; with both at their maximum, armed at 3 m and 2 m/s, then
    back down to 0.1 m at rest but not landed: the vehicle is still in the air (latched), so a
    plain disarm is refused, the limits stay locked and the landed state is IN_AIR; once LAND has
    detected the landing (LANDED) the plain disarm is accepted."""
    fs = ready.fs
    for name, too_high, highest in (("ARM_MAX_HEIGHT", 5.0, 0.5), ("ARM_MAX_SPEED", 5.0, 1.0)):
        assert said(ready.set_param(name, too_high)) != [] and _param(ready, name) != too_high
        assert said(ready.set_param(name, highest)) == [] and _param(ready, name) == pytest.approx(highest)
    assert acks(ready.command(ARM, 1)) == [(ARM, ACCEPTED)]
    _tick(ready, 3.0, 2.0)
    assert fs.modes.landed_state == C.MAV_LANDED_STATE_IN_AIR
    _tick(ready, 0.1, 0.0)                               # down, within the limits, not landed
    assert fs.modes.landed_state == C.MAV_LANDED_STATE_IN_AIR
    replies = ready.command(ARM, 0)
    assert acks(replies) == [(ARM, DENIED)] and fs.modes.armed and fs.modes.flight_lock == "while armed"
    assert said(ready.set_param("ARM_MAX_HEIGHT", 0.2)) == ["param ARM_MAX_HEIGHT: locked while armed"]
    assert acks(ready.command(C.MAV_CMD_NAV_LAND)) == [(C.MAV_CMD_NAV_LAND, ACCEPTED)]
    for _ in range(int(10.0 / fs.modes.dt)):            # LAND: at rest, thrust low -> LANDED
        _tick(ready, 0.1, 0.0)
        if fs.modes.mode != LAND:
            break
    assert fs.modes.landed_state == C.MAV_LANDED_STATE_ON_GROUND
    assert acks(ready.command(ARM, 0)) == [(ARM, ACCEPTED)] and not fs.modes.armed


# ---------------------------------------------------------------------------- take-off, fence, tilt
def test_a_take_off_above_the_fence_is_refused(flying):
    """NAV_TAKEOFF to 6 m with GF_MAX_VER_DIST 5 m: DENIED, said with the parameter, no climb
    started and the hold kept; to 4 m it is accepted."""
    modes = flying.fs.modes
    hold = modes.hold_p.copy()
    replies = flying.command(TAKEOFF, 0, 0, 0, math.nan, 0, 0, 6.0)
    assert acks(replies) == [(TAKEOFF, DENIED)]
    assert said(replies) == ["takeoff refused: 6.00 m above the fence (GF_MAX_VER_DIST 5 m)"]
    assert modes.climb_to is None and modes.hold_p.tolist() == hold.tolist()
    assert acks(flying.command(TAKEOFF, 0, 0, 0, math.nan, 0, 0, 4.0)) == [(TAKEOFF, ACCEPTED)]
    assert modes.climb_to == 4.0


def _position_target(x, y, z):
    return C.MAVLink_set_position_target_local_ned_message(0, 1, 1, C.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                           x, y, z, 0, 0, 0, 0, 0, 0, 0, 0)


@pytest.mark.parametrize("target, why", [
    pytest.param((8.0, 7.0, -1.0), "position target refused: 10.6 m from home (GF_MAX_HOR_DIST 10 m)",
                 id="10.6 m away"),
    pytest.param((1.0, 0.0, -5.5), "position target refused: 5.5 m above home (GF_MAX_VER_DIST 5 m)",
                 id="5.5 m high"),
])
def test_a_position_target_outside_the_fence_is_refused(flying, target, why):
    """A SET_POSITION_TARGET_LOCAL_NED outside the fence (from home, the floor's origin here) is
    counted as refused, said, and neither taken nor keeps OFFBOARD alive (the offboard time is
    not renewed); one inside is taken."""
    modes, gcs = flying.fs.modes, flying.gcs
    flying.send(_position_target(*target))
    assert said(flying.from_gcs_link()) == [why]
    assert (gcs.offboard.refused, gcs.offboard.setpoints) == (1, 0)
    assert modes.offboard.target is None and modes.offboard.last_t_s == -math.inf
    flying.send(_position_target(7.0, 7.0, -4.5))
    assert (gcs.offboard.refused, gcs.offboard.setpoints) == (1, 1) and modes.offboard.target[1].tolist() == [7.0, 7.0, -4.5]


@pytest.mark.parametrize("v_ned, limited", [
    pytest.param((1000.0, 0.0, -1000.0), (1.0, 0.0, -0.5), id="1000 m/s north and up"),
    pytest.param((3.0, 4.0, 2.0), (0.6, 0.8, 0.5), id="5 m/s north-east and down"),
    pytest.param((0.3, -0.4, 0.2), (0.3, -0.4, 0.2), id="within the limits"),
])
def test_a_velocity_feed_forward_is_clamped_to_the_position_loop_speeds(flying, v_ned, limited):
    """A position target at home with a velocity feed-forward beyond POS_MAX_SPEED (1 m/s
    horizontally) and POS_MAX_CLIMB (0.5 m/s vertically): taken with the horizontal part scaled
    to 1 m/s (its direction kept) and the vertical part clamped to 0.5 m/s; within them, as sent."""
    target = C.MAVLink_set_position_target_local_ned_message(0, 1, 1, C.MAV_FRAME_LOCAL_NED, 0b110111000000,
                                                             0.0, 0.0, -1.0, *v_ned, 0, 0, 0, 0, 0)
    flying.send(target)
    assert flying.gcs.offboard.setpoints == 1
    np.testing.assert_allclose(flying.fs.modes.offboard.target[2], limited, rtol=1e-6)


@pytest.mark.parametrize("thrust, bound_m", [(1.0, 5.0), (0.0, 0.0)])
def test_the_climb_stick_stops_at_the_fence_and_at_the_ground(flying, thrust, bound_m):
    """ATTITUDE at 1 m, SET_ATTITUDE_TARGET level with thrust 1 (climb at POS_MAX_CLIMB) or 0
    (descend) for 20 s of ticks: the height target stops at home + GF_MAX_VER_DIST (5 m, home on
    the floor) or at the ground (0 m) instead of climbing (11 m) or sinking (-9 m) on."""
    fs = flying.fs
    m, loop = fs.modes, fs.loop
    assert acks(flying.command(C.MAV_CMD_DO_SET_MODE, 1, ATTITUDE)) == [(C.MAV_CMD_DO_SET_MODE, ACCEPTED)]
    flying.send(C.MAVLink_set_attitude_target_message(0, 1, 1, 0b00000111, [1, 0, 0, 0], 0, 0, 0, thrust))
    assert flying.gcs.offboard.setpoints == 1
    for _ in range(int(20.0 / m.dt)):
        sp = m.step(m.t + m.dt, loop.meas, loop.ins.p, np.zeros(3), 0.0, 9.81)
    assert sp[SP_HEIGHT] == pytest.approx(bound_m)


def _attitude_target(roll_deg, pitch_deg):
    r, p = math.radians(roll_deg) / 2, math.radians(pitch_deg) / 2
    q = [math.cos(r) * math.cos(p), math.sin(r) * math.cos(p), math.cos(r) * math.sin(p), -math.sin(r) * math.sin(p)]
    return C.MAVLink_set_attitude_target_message(0, 1, 1, 0, q, 0, 0, 0, 0.5)


def test_an_attitude_target_tilted_beyond_the_limit_is_refused(flying):
    """SET_ATTITUDE_TARGET at 30 deg roll and 30 deg pitch (tilt 41.4 deg) with OFB_MAX_TILT
    35 deg: refused, said, counted, the attitude held unchanged; at 30 deg roll alone it is taken."""
    modes, gcs = flying.fs.modes, flying.gcs
    flying.send(_attitude_target(30.0, 30.0))
    assert said(flying.from_gcs_link()) == ["attitude target refused: tilt 41.4 deg (OFB_MAX_TILT 35 deg)"]
    assert (gcs.offboard.refused, gcs.offboard.setpoints) == (1, 0) and modes.offboard.target is None
    flying.send(_attitude_target(30.0, 0.0))
    assert gcs.offboard.setpoints == 1 and modes.offboard.target[1][0] == pytest.approx(math.radians(30.0))


# ---------------------------------------------------------------------------- HEARTBEAT
@pytest.mark.parametrize("interval_us, accepted", [
    (-1, False), (2e6, False), (1e6 + 1, False), (0, True), (5e5, True), (1e6, True),
])
def test_the_heartbeat_cannot_be_stopped_or_slowed(vehicle, interval_us, accepted):
    """SET_MESSAGE_INTERVAL for HEARTBEAT: stopping it (-1) or slower than 1 Hz is DENIED with a
    STATUSTEXT and the 1 s interval kept; the default (0), 2 Hz and 1 Hz are accepted."""
    replies = vehicle.command(INTERVAL, HEARTBEAT, interval_us)
    assert acks(replies) == [(INTERVAL, ACCEPTED if accepted else DENIED)]
    interval = vehicle.gcs.streams.interval_s[HEARTBEAT]
    if accepted:
        assert said(replies) == [] and interval == pytest.approx(max(interval_us, 0) * 1e-6 or 1.0)
    else:
        assert said(replies) == ["SET_MESSAGE_INTERVAL refused: HEARTBEAT stays at 1 Hz or faster"]
        assert interval == 1.0


# ---------------------------------------------------------------------------- events
class _Sent:
    def __init__(self):
        self.msgs = []

    def send(self, *msgs):
        self.msgs.extend(msgs)


def test_the_event_list_keeps_the_newest_and_every_text_is_sent():
    """Past MAX_EVENTS events the list keeps the newest MAX_EVENTS and counts the others; every
    one was sent as STATUSTEXT on the flight log's link (nothing the log records is lost)."""
    events, link = FlightEvents(), _Sent()
    events.attach(link, flight_log=True)
    n = MAX_EVENTS + 500
    for i in range(n):
        events.say(C.MAV_SEVERITY_INFO, f"event {i}", i * 0.01)
    assert len(events.events) == MAX_EVENTS and events.dropped == 500
    assert events.events[0]["text"] == "event 500" and events.events[-1]["text"] == f"event {n - 1}"
    assert [m.text for m in link.msgs] == [f"event {i}" for i in range(n)]


def test_refusal_texts_are_rate_limited_on_flight_time():
    """Refusals at one instant: a burst of REFUSAL_TEXTS_BURST said, the rest counted only; one
    second of flight time later REFUSAL_TEXTS_PER_S more are said."""
    events, link = FlightEvents(), _Sent()
    events.attach(link)
    said = [events.refuse(f"refused {i}", 5.0) for i in range(REFUSAL_TEXTS_BURST + 10)]
    assert said == [True] * REFUSAL_TEXTS_BURST + [False] * 10 and events.refusals_unsaid == 10
    assert len(link.msgs) == REFUSAL_TEXTS_BURST
    again = [events.refuse("later", 6.0) for _ in range(int(REFUSAL_TEXTS_PER_S) + 1)]
    assert again == [True] * int(REFUSAL_TEXTS_PER_S) + [False] and events.refusals_unsaid == 11


# ---------------------------------------------------------------------------- storage
def test_parameters_are_written_by_a_writer_thread(vehicle, monkeypatch):
    """PREFLIGHT_STORAGE: ACCEPTED, and both files written (atomically, whole) by a thread other
    than the one that runs the loop; they load again with the values in force."""
    writers = []
    write = parameter_store.write_text_atomic

    def recorded(path, text):
        writers.append(threading.get_ident())
        write(path, text)
    monkeypatch.setattr(parameter_store, "write_text_atomic", recorded)
    replies = vehicle.set_param("KS_R", 0.3) + vehicle.command(C.MAV_CMD_PREFLIGHT_STORAGE, 1)
    assert acks(replies) == [(C.MAV_CMD_PREFLIGHT_STORAGE, ACCEPTED)]
    assert "params saved: controller_saved.yaml" in said(replies)
    assert len(writers) == 2 and threading.get_ident() not in writers
    saved = vehicle.fs.store.save_dir
    assert load_controller(str(saved / "controller_saved.yaml"))["inner_loop"]["k_s"][2] == pytest.approx(0.3)
    assert load_stack(str(saved / "flightstack_saved.yaml"))["safety"]["fault_injection"] == 0


def test_one_save_at_a_time_and_the_rest_temporarily_rejected(vehicle, monkeypatch):
    """Three PREFLIGHT_STORAGE in one datagram (one tick): the first ACCEPTED, the two asked
    while it is being written TEMPORARILY_REJECTED and said; the files written once (two files);
    lockstep waits for the save within the tick, so the next tick's request is ACCEPTED."""
    writes = []
    write = parameter_store.write_text_atomic
    monkeypatch.setattr(parameter_store, "write_text_atomic", lambda path, text: (writes.append(path), write(path, text)))
    save = C.MAVLink_command_long_message(1, 1, C.MAV_CMD_PREFLIGHT_STORAGE, 0, 1, 0, 0, 0, 0, 0, 0)
    vehicle.send(save, save, save)
    replies = vehicle.from_gcs_link()
    STORAGE, LATER = C.MAV_CMD_PREFLIGHT_STORAGE, C.MAV_RESULT_TEMPORARILY_REJECTED
    assert acks(replies) == [(STORAGE, ACCEPTED), (STORAGE, LATER), (STORAGE, LATER)]
    assert said(replies).count("param save refused: the last save is being written") == 2
    assert len(writes) == 2 and vehicle.gcs.refused_commands == 2
    assert acks(vehicle.command(STORAGE, 1)) == [(STORAGE, ACCEPTED)] and len(writes) == 4


# ---------------------------------------------------------------------------- the endpoint's address
def test_the_ground_station_endpoint_listens_on_the_interface_that_reaches_it():
    """A ground station on 127.0.0.2: the route to it leaves from 127.0.0.1, the endpoint binds
    there (loopback only)."""
    assert local_address_to(("127.0.0.2", 14550), "--gcs") == "127.0.0.1"


def test_a_ground_station_on_another_host_is_sent_to(tmp_path):
    """A ground station reached through a network interface (a TEST-NET-2 address, RFC 5737, by
    the default route): the endpoint binds that interface's address, not the loopback, so the
    HEARTBEAT is sent (from 127.0.0.1 the kernel refuses it: EINVAL)."""
    peer = ("198.51.100.7", 14550)
    try:
        source = local_address_to(peer, "--gcs")
    except ValueError:
        pytest.skip("no route off this host")
    if source.startswith("127."):
        pytest.skip("the route leaves from the loopback")
    plant = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    plant.bind(("127.0.0.1", 0))
    fs = FlightStack("flight_gcs", None, None, plant.getsockname(), tmp_path, gcs=[peer])
    try:
        link = fs.gcs.stations[0].link
        assert link.address[0] == source
        fs.gcs.send_heartbeat()
        assert link.stats.sent == 1
    finally:
        fs.close()
        plant.close()


def test_gcs_bind_puts_the_endpoint_on_the_address_given(tmp_path):
    """``--gcs-bind 127.0.0.3`` with a ground station on 127.0.0.2 (two hosts on one loopback):
    a command from 127.0.0.2 is answered from 127.0.0.3."""
    gs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gs.bind(("127.0.0.2", 0))
    plant = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    plant.bind(("127.0.0.1", 0))
    fs = FlightStack("flight_gcs", None, None, plant.getsockname(), tmp_path, gcs=[gs.getsockname()],
                     gcs_bind="127.0.0.3")
    try:
        station = fs.gcs.stations[0]
        assert station.link.address[0] == "127.0.0.3"
        me = C.MAVLink(None, srcSystem=255, srcComponent=190)
        gs.sendto(pack(me, C.MAVLink_command_long_message(1, 1, C.MAV_CMD_REQUEST_MESSAGE, 0,
                                                          C.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)),
                  station.link.address)
        assert station.link.wait(TIMEOUT_S)
        fs.gcs.tick(0.0)
        gs.settimeout(TIMEOUT_S)
        parser = C.MAVLink(None)
        got, sender = [], None
        while not of_type(got, "COMMAND_ACK"):
            data, sender = gs.recvfrom(65536)
            got.extend(parser.parse_buffer(data) or [])
        assert sender[0] == "127.0.0.3" and acks(got) == [(C.MAV_CMD_REQUEST_MESSAGE, ACCEPTED)]
    finally:
        fs.close()
        plant.close()
        gs.close()


def test_gcs_bind_to_an_address_of_no_interface_is_a_clear_error(tmp_path):
    plant = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    plant.bind(("127.0.0.1", 0))
    try:
        with pytest.raises(ValueError, match="--gcs-bind 203.0.113.99: "):
            FlightStack("flight_gcs", None, None, plant.getsockname(), tmp_path, gcs=[("127.0.0.1", 14550)],
                        gcs_bind="203.0.113.99")
    finally:
        plant.close()


def test_the_vehicle_starts_with_the_gates_closed(vehicle):
    """As loaded: fault injection off, the fence and the tilt limit at their defaults."""
    assert [_param(vehicle, n) for n in ("SYS_FAILURE_EN", "GF_MAX_HOR_DIST", "GF_MAX_VER_DIST", "OFB_MAX_TILT")] \
        == [0.0, 10.0, 5.0, 35.0]
    assert vehicle.fs.modes.mode == POSITION and np.isfinite(vehicle.gcs.streams.interval_s[HEARTBEAT])
