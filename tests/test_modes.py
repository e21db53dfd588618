"""The mode state machine and the position loop, in process (no MAVLink): pre-arm checks, the
offboard timeout -> hold -> land -> landed -> disarm chain, take-off ramp, tilt conventions."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from flightstack.config import load_stack
from flightstack.control.outer import position_tilt_command
from flightstack.control.setpoints import setpoints_on_grid
from flightstack.mavlink.protocol import mavlink
from flightstack.modes import ATTITUDE, FAILSAFE, LAND, LANDED, MISSION, OFFBOARD, POSITION, Modes

G, DT = 9.81, 1.0 / 512
OK = {"fix": True, "mocap": True, "esc": True}


def _modes(**start):
    cfg = copy.deepcopy(load_stack("gcs"))
    cfg["start"].update(start)
    commands = {"height_m": 1.0, "doublets": []}
    return Modes(cfg, commands, setpoints_on_grid(np.arange(10) * DT, commands), DT, G)


def _meas(h=0.0, psi=0.0):
    m = np.zeros(16)
    m[5], m[6] = psi, h
    return m


@pytest.mark.parametrize("health, h, v, why", [
    ({"fix": False, "mocap": True, "esc": True}, 0.0, 0.0, "no position fix"),
    ({"fix": True, "mocap": False, "esc": True}, 0.0, 0.0, "mocap not fresh"),
    ({"fix": True, "mocap": True, "esc": False}, 0.0, 0.0, "no ESC telemetry"),
    (OK, 1.0, 0.0, "not on the ground"),
    (OK, 0.0, 1.0, "not on the ground"),
])
def test_pre_arm_checks_refuse_and_change_nothing(health, h, v, why):
    m = _modes()
    m.step(0.0, _meas(h), np.array([0, 0, -h]), np.array([v, 0, 0]), 0.0, 0.0)
    ok, reason = m.arm(True, False, health, _meas(h), np.array([0, 0, -h]), np.array([v, 0, 0]))
    assert not ok and why in reason and not m.armed and m.mode == POSITION


def test_offboard_timeout_holds_then_lands_then_disarms():
    m = _modes()
    p, v = np.zeros(3), np.zeros(3)
    m.step(0.0, _meas(), p, v, 0.0, G)
    assert m.arm(True, False, OK, _meas(), p, v)[0]
    assert not m.set_mode(OFFBOARD, _meas(), p)[0]                 # no setpoints yet
    t = 0.0
    p = np.array([0.0, 0.0, -1.0])
    for _ in range(50):                                            # setpoints streaming
        t += DT
        m.position_target((2.0, 0.0, -1.0), (0, 0, 0), math.nan)
        m.step(t, _meas(1.0), p, v, 0.0, G)
    assert m.set_mode(OFFBOARD, _meas(1.0), p)[0] and m.mode == OFFBOARD
    sp = m.step(t + DT, _meas(1.0), p, v, 0.0, G)
    assert sp[1] < 0.0 and sp[6] == pytest.approx(1.0)            # north of us: nose down, hold 1 m
    cfg = m.cfg["offboard"]
    t_last = m.offboard.last_t_s
    seen = []
    while t < t_last + cfg["timeout_s"] + cfg["hold_s"] + 0.5:     # the setpoints stop
        t += DT
        m.step(t, _meas(1.0), p, v, 0.0, G)
        seen.append((t, m.mode))
    t_hold = next(t for t, md in seen if md == POSITION)
    t_land = next(t for t, md in seen if md == LAND)
    assert t_hold - t_last == pytest.approx(cfg["timeout_s"], abs=2 * DT)
    assert t_land - t_hold == pytest.approx(cfg["hold_s"], abs=2 * DT)
    sp = m.step(t + 1.0, _meas(1.0), p, v, 0.0, G)
    assert sp[7] == -m.cfg["position_control"]["land_descent_m_s"] and sp[6] < 1.0
    # touchdown: the thrust command stays low -> LANDED, motors idle, then disarmed
    t += 1.0
    while m.mode != LANDED:
        t += DT
        m.step(t, _meas(0.0), np.zeros(3), v, 0.0, 0.1 * G)
    t_landed = t
    while m.armed:
        t += DT
        m.step(t, _meas(0.0), np.zeros(3), v, 0.0, 0.1 * G)
    assert t - t_landed == pytest.approx(m.cfg["arming"]["auto_disarm_s"], abs=2 * DT)
    texts = [e[1] for e in m.events]
    assert "mode POSITION: offboard setpoints stopped, holding" in texts and "disarmed (landed)" in texts


def test_takeoff_climbs_at_the_climb_rate_and_holds():
    m = _modes()
    p, v = np.zeros(3), np.zeros(3)
    m.step(0.0, _meas(), p, v, 0.0, G)
    m.arm(True, False, OK, _meas(), p, v)
    assert m.takeoff(1.0, _meas(), p)[0]
    rate = m.cfg["position_control"]["max_climb_m_s"]
    hs = [m.step(k * DT, _meas(), p, v, 0.0, G)[6] for k in range(1, 3 * 512)]
    assert hs[255] == pytest.approx(rate * 256 * DT, rel=1e-6)     # ramp at max_climb
    assert hs[-1] == 1.0                                           # then hold the target


def test_mocap_loss_in_any_flying_mode_starts_the_failsafe():
    for mode in (POSITION, ATTITUDE):
        m = _modes(mode="POSITION")
        p, v = np.zeros(3), np.zeros(3)
        m.step(0.0, _meas(), p, v, 0.0, G)
        m.arm(True, False, OK, _meas(), p, v)
        m.set_mode(mode, _meas(1.0), p)
        m.step(2.0, _meas(1.0), p, v, 0.6, G)
        assert m.mode == FAILSAFE
        assert not m.set_mode(POSITION, _meas(1.0), p)[0]        # no way out but landing


def test_mission_restarts_its_clock_when_selected():
    m = _modes(mode="MISSION", armed=True)
    assert m.mode == MISSION
    m.step(3.0, _meas(1.0), np.zeros(3), np.zeros(3), 0.0, G)
    m.set_mode(POSITION, _meas(1.0), np.zeros(3))
    m.set_mode(MISSION, _meas(1.0), np.zeros(3))
    assert m.mission.t0_s == 3.0


@pytest.mark.parametrize("psi_deg, target, expect", [
    (0.0, (1.0, 0.0), (0.0, -1.0)),       # target ahead (north), heading north: nose down
    (0.0, (0.0, 1.0), (1.0, 0.0)),        # target east, heading north: roll right
    (90.0, (1.0, 0.0), (-1.0, 0.0)),      # target north, heading east: it is on the left
    (90.0, (0.0, 1.0), (0.0, -1.0)),      # target east, heading east: ahead
])
def test_position_loop_tilts_towards_the_target(psi_deg, target, expect):
    phi, theta = position_tilt_command(np.zeros(3), np.zeros(3), np.array([*target, -1.0]), np.zeros(3),
                                       np.zeros(3), math.radians(psi_deg), 1.0, 1.8, 1.0, math.radians(20), G)
    assert np.sign(round(phi, 9)) == expect[0] and np.sign(round(theta, 9)) == expect[1]


def test_position_loop_respects_the_tilt_and_speed_limits():
    lim = math.radians(20)
    phi, theta = position_tilt_command(np.zeros(3), np.zeros(3), np.array([100.0, 100.0, -1.0]), np.zeros(3),
                                       np.zeros(3), 0.0, 50.0, 1.0, 10.0, lim, G)
    assert abs(theta) == pytest.approx(lim) and abs(phi) <= lim
    # already at the speed limit towards the target: no further acceleration asked
    phi, theta = position_tilt_command(np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([100.0, 0.0, -1.0]),
                                       np.zeros(3), np.zeros(3), 0.0, 1.0, 1.8, 1.0, lim, G)
    assert theta == pytest.approx(0.0, abs=1e-12)


def test_offboard_attitude_setpoint_with_a_climb_rate():
    m = _modes()
    p, v = np.array([0.0, 0.0, -1.0]), np.zeros(3)
    m.step(0.0, _meas(), np.zeros(3), v, 0.0, G)
    m.arm(True, False, OK, _meas(), np.zeros(3), v)
    m.attitude_target((0.1, -0.05, 0.3), 0.2)
    assert m.set_mode(OFFBOARD, _meas(1.0), p)[0]
    sps = []
    for k in range(1, 11):
        m.attitude_target((0.1, -0.05, 0.3), 0.2)
        sps.append(m.step(k * DT, _meas(1.0), p, v, 0.0, G).copy())
    np.testing.assert_allclose(sps[-1][0:3], (0.1, -0.05, 0.3))
    assert sps[-1][7] == 0.2
    assert sps[0][6] == pytest.approx(1.0 + 0.2 * DT)                 # from the height at entry
    assert sps[-1][6] - sps[0][6] == pytest.approx(9 * 0.2 * DT)      # the height target climbs


def test_no_stale_hold_or_take_off_survives_landing_and_rearming():
    """An offboard hold that ended in a landing, or a take-off cut short by a disarm, does not
    act on the next flight."""
    m = _modes()
    p, v = np.zeros(3), np.zeros(3)
    m.step(0.0, _meas(), p, v, 0.0, G)
    m.arm(True, False, OK, _meas(), p, v)
    m.takeoff(2.0, _meas(), p)
    m.step(0.1, _meas(), p, v, 0.0, G)
    assert not m.arm(False, False, OK, _meas(), p, v)[0]       # a take-off climbs: in the air (latched)
    assert m.arm(False, True, OK, _meas(), p, v)[0]            # the kill switch cuts it short
    m.offboard.last_t_s, m.offboard.lost_t_s = 0.0, 0.05                  # as if an offboard hold were pending
    m.arm(False, False, OK, _meas(), p, v)
    for k in range(1, 200):
        m.step(0.1 + k * DT, _meas(), p, v, 0.0, G)
    m.arm(True, False, OK, _meas(), p, v)
    sps = [m.step(1.0 + k * DT, _meas(), p, v, 0.0, G)[6] for k in range(512 * 6)]
    assert max(sps) == 0.0 and m.mode == POSITION                 # no climb, no automatic landing


def test_a_descent_is_not_taken_for_a_touchdown():
    """FAILSAFE: the thrust command dips when the descent starts; while the vehicle still
    descends that is not a landing."""
    m = _modes()
    p, v = np.array([0.0, 0.0, -2.0]), np.zeros(3)
    m.step(0.0, _meas(), np.zeros(3), v, 0.0, G)
    m.arm(True, False, OK, _meas(), np.zeros(3), v)
    m.step(1.0, _meas(2.0), p, v, 0.6, G)                        # mocap lost
    assert m.mode == FAILSAFE
    descending = np.array([0.0, 0.0, m.cfg["failsafe"]["descent_rate_m_s"]])
    for k in range(1, 512):                                      # 1 s of low thrust while descending
        m.step(1.0 + k * DT, _meas(2.0), p, descending, 0.6, 0.3 * G)
    assert m.mode == FAILSAFE
    for k in range(512, 700):                                    # stopped on the ground
        m.step(1.0 + k * DT, _meas(0.0), np.zeros(3), np.zeros(3), 0.6, 0.3 * G)
    assert m.mode == LANDED


def _in_failsafe(h0=2.0, t_loss=1.0):
    """Armed, flying at ``h0`` m, mocap lost at ``t_loss`` s: FAILSAFE from there."""
    m = _modes()
    v = np.zeros(3)
    m.step(0.0, _meas(), np.zeros(3), v, 0.0, G)
    assert m.arm(True, False, OK, _meas(), np.zeros(3), v)[0]
    m.step(t_loss, _meas(h0), np.array([0.0, 0.0, -h0]), v, 0.6, G)
    assert m.mode == FAILSAFE and m.armed
    return m


def test_the_failsafe_lands_when_the_descent_should_be_over():
    """FAILSAFE from 2 m at 1.5 m/s: even if the touchdown is never seen (the thrust command
    stays at hover, the height estimate stuck), LANDED (motors idle) once the descent should be
    over, h0 / rate + landing_margin_s after it began; the setpoint descends all the while."""
    h0, t_loss = 2.0, 1.0
    m = _in_failsafe(h0, t_loss)
    fs = m.cfg["failsafe"]
    t_over = t_loss + h0 / fs["descent_rate_m_s"] + fs["landing_margin_s"]
    k, sp = 0, None
    while m.mode == FAILSAFE and k < 10 * 512:
        k += 1
        sp = m.step(t_loss + k * DT, _meas(h0), np.array([0.0, 0.0, -h0]), np.zeros(3), 0.6, G)
        if m.mode == FAILSAFE:
            assert sp[7] == -fs["descent_rate_m_s"]
    t_landed = t_loss + k * DT
    assert m.mode == LANDED and t_over < t_landed <= t_over + DT
    assert m.events[-1] == (2, "FAILSAFE: landed, motors idle (descent time over)")


def test_a_disarm_in_flight_is_refused_unless_forced():
    """Disarming at 1 m: refused (still armed, POSITION), unless forced, which disarms at once."""
    m = _modes()
    p, v = np.array([0.0, 0.0, -1.0]), np.zeros(3)
    m.step(0.0, _meas(), np.zeros(3), v, 0.0, G)
    m.arm(True, False, OK, _meas(), np.zeros(3), v)
    m.step(DT, _meas(1.0), p, v, 0.0, G)
    ok, why = m.arm(False, False, OK, _meas(1.0), p, v)
    assert not ok and why == "disarm refused: in flight (force: param2 21196)" and m.armed and m.mode == POSITION
    ok, _ = m.arm(False, True, OK, _meas(1.0), p, v)
    assert ok and not m.armed and m.events[-1] == (4, "disarmed (forced)")


def test_no_arming_in_failsafe():
    """Disarmed (forced) during a FAILSAFE descent and then on the ground with every health check
    good: arming is still refused "in FAILSAFE" until the failsafe has landed."""
    m = _in_failsafe()
    assert m.arm(False, True, OK, _meas(1.0), np.array([0.0, 0.0, -1.0]), np.zeros(3))[0]
    m.step(1.1, _meas(0.0), np.zeros(3), np.zeros(3), 0.0, G)         # mocap back, on the ground
    assert m.mode == FAILSAFE and not m.armed
    ok, why = m.arm(True, False, OK, _meas(0.0), np.zeros(3), np.zeros(3))
    assert not ok and why == "arming refused: in FAILSAFE" and not m.armed and m.mode == FAILSAFE
    t = 1.1
    while m.mode == FAILSAFE:                                            # touchdown seen: LANDED
        t += DT
        m.step(t, _meas(0.0), np.zeros(3), np.zeros(3), 0.0, 0.1 * G)
    assert m.mode == LANDED and m.arm(True, False, OK, _meas(0.0), np.zeros(3), np.zeros(3))[0]


def test_the_position_target_is_what_the_position_loop_flies():
    """``Modes.position_setpoint`` (streamed as POSITION_TARGET_LOCAL_NED, drawn on the report's
    x-y track): none disarmed; the take-off hold in POSITION, the offboard position target in OFFBOARD (its
    height held), the hold's x-y in LAND (height not held: it descends), none for an offboard
    attitude target."""
    from flightstack.gcs.telemetry import telemetry_message
    m = _modes()
    p, v = np.zeros(3), np.zeros(3)
    m.step(0.0, _meas(), p, v, 0.0, G)
    assert m.position_setpoint is None                             # disarmed: no position flown
    assert m.arm(True, False, OK, _meas(), p, v)[0] and m.takeoff(1.0, _meas(), p)[0]
    target, psi, held = m.position_setpoint
    assert m.mode == POSITION and np.array_equal(target, [0.0, 0.0, -1.0]) and held
    t, p = 0.0, np.array([0.0, 0.0, -1.0])
    for _ in range(20):
        t += DT
        m.position_target((2.0, -1.0, -1.5), (0, 0, 0), math.nan)
        m.step(t, _meas(1.0), p, v, 0.0, G)
    assert m.set_mode(OFFBOARD, _meas(1.0), p)[0]
    target, _, held = m.position_setpoint
    assert np.array_equal(target, [2.0, -1.0, -1.5]) and held

    class View:                                 # what the ground-station link reads
        position_setpoint = m.position_setpoint
    msg = telemetry_message(View(), mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, t, 1.0, 0)
    assert (msg.x, msg.y, msg.z) == (2.0, -1.0, -1.5) and msg.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED
    assert not msg.type_mask & mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
    assert msg.type_mask & mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    assert m.attitude_target((0.0, 0.0, 0.0), 0.0)[0]
    assert m.position_setpoint is None                               # an attitude is flown, no position
    View.position_setpoint = None
    assert telemetry_message(View(), mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, t, 1.0, 0) is None
    assert m.set_mode(LAND, _meas(1.0), p)[0]
    target, _, held = m.position_setpoint
    assert m.mode == LAND and not held
