"""Flight modes, arming and offboard setpoints: what the vehicle is asked to do, tick by tick.

A pure state machine (no I/O, no clock): the flight stack calls :meth:`Modes.step` every tick
with the tick's time and estimate and gets the setpoint vector for the controller (layout of
``flightstack.control.setpoints``); ground-station commands call the other methods, which
answer (accepted, reason). Events a pilot must know are queued in :attr:`Modes.events` (taken
with :meth:`Modes.pop_events`) for the stack to send as STATUSTEXT; :attr:`Modes.arm_count`
counts the armings (each flight from the ground starts a fresh controller).

Modes (HEARTBEAT ``custom_mode``):

======== ==== ==============================================================================
MISSION   0   the scenario's scripted commands: the paper's height step and pitch doublet
              (from the start, or from the moment a ground station selects it)
FAILSAFE  1   mocap older than ``failsafe.mocap_timeout_s``: level at the heading of that
              moment, descend at ``failsafe.descent_rate_m_s`` until LANDED
LANDED    2   on the ground after a landing: motors idle; disarmed after ``arming.auto_disarm_s``
ATTITUDE  3   hold an attitude (level at the entry heading, or SET_ATTITUDE_TARGET) and a height
POSITION  4   hold a mocap position x, y, z and heading; MAV_CMD_NAV_TAKEOFF climbs in it
OFFBOARD  5   follow SET_POSITION_TARGET_LOCAL_NED / SET_ATTITUDE_TARGET; none for
              ``offboard.timeout_s``: POSITION hold, and LAND after ``offboard.hold_s`` more
LAND      6   hold x, y, descend at ``position_control.land_descent_m_s`` until LANDED
======== ==== ==============================================================================

Landed (FAILSAFE, LAND -> LANDED): the thrust command below ``failsafe.landed_thrust_ratio`` g and the
vertical speed below half the descent rate for ``failsafe.landed_time_s``, or the descent overdue.

Pre-arm checks (MAV_CMD_COMPONENT_ARM_DISARM, :meth:`Modes.prearm_failure`): position fix (INS
initialised), mocap fresh, ESC telemetry fresh, on the ground, not in FAILSAFE. Disarming in
flight is refused unless forced (param2 = 21196, as PX4 and ArduPilot). "In the air" is latched
(:attr:`GroundTest.airborne`): set once height or speed exceed the ``arming.*`` limits (at most 0.5 m
and 1 m/s) or a take-off climbs, it holds until the landing is detected (LANDED), or, after a
forced disarm, until the vehicle is back within the limits.

Limits (the ``fence`` and ``offboard`` settings, PX4's GF_MAX_HOR_DIST, GF_MAX_VER_DIST and
MPC_MAN_TILT_MAX as the model): a take-off higher than ``fence.max_height_m`` above home is
refused; an offboard position target farther from home than ``fence.max_horizontal_m``
horizontally or higher than ``fence.max_height_m``, and an attitude target tilted more than
``offboard.max_tilt_deg``, are refused (:meth:`Modes.position_target` and
:meth:`Modes.attitude_target` answer why) and not followed: they do not keep OFFBOARD alive
either, so a stream of them ends, like no stream, in the POSITION hold after
``offboard.timeout_s`` (PX4's geofence action "hold"). A position target's velocity feed-forward
is clamped to ``position_control.max_speed_m_s`` horizontally and ``max_climb_m_s`` vertically
(as PX4 clamps velocity setpoints: the target stays followed, at speeds the position loop
allows). The climb-rate stick of an attitude target (ATTITUDE, OFFBOARD) moves the height
target no higher than home + ``fence.max_height_m`` and no lower than the ground. The MISSION's
scripted commands are the scenario's and not limited.

Home (:attr:`Modes.home`, a :class:`Home`): the estimated position of the first position fix, then of every
arming (as PX4 sets it). The landed state (:attr:`Modes.landed_state`, MAV_LANDED_STATE as
EXTENDED_SYS_STATE carries it): TAKEOFF while a take-off climbs, LANDING in LAND and FAILSAFE,
ON_GROUND in LANDED or on the ground by the pre-arm test, IN_AIR otherwise.

The limits themselves and the ground test are pure functions of the settings, in
``flightstack.mode_limits``; this module is the state machine that applies them. :class:`Modes`
keeps the mode, arming and the position hold, and one part for each other thing it tracks:
:class:`Mission` (the scripted setpoints and their clock), :class:`OffboardStream` (the offboard
target, its timeout and the hold after it), :class:`Climb` (a take-off's climb), :class:`Landing`
(the descent of LAND and FAILSAFE, the touchdown test, the time landed), :class:`AttitudeHold`
(the attitude modes' attitude, climb rate and height target), :class:`Home` and
:class:`GroundTest` (the "in the air" latch). The tick (:meth:`Modes.step`) reads the parts'
attributes in place and calls at most two of their methods per tick (the ground latch, and the
MISSION's or the attitude modes' setpoint).

Why this file is long: it is one state machine (the modes, arming, the commands share its
state), whose transitions are easiest checked side by side, with the small parts it keeps.
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.estimation.measurement import MEAS_HEIGHT, MEAS_YAW
from flightstack.control.outer import position_tilt_command
from flightstack.control.setpoints import (SETPOINT_SIZE, SP_EULER, SP_HEIGHT, SP_HEIGHT_RATE, SP_YAW,
                                             setpoints_on_grid)
from flightstack.mavlink.protocol import mavlink
from flightstack.mode_limits import (attitude_target_refusal, climbed_height, position_target_refusal,
                                     speed_limited, takeoff_refusal, within_ground_limits)

__all__ = ["MISSION", "FAILSAFE", "LANDED", "ATTITUDE", "POSITION", "OFFBOARD", "LAND", "MODE_NAMES",
           "SELECTABLE", "POSITION_MODES", "Modes", "FORCE_DISARM", "Mission", "OffboardStream", "Climb",
           "Landing", "AttitudeHold", "Home", "GroundTest"]

MISSION, FAILSAFE, LANDED, ATTITUDE, POSITION, OFFBOARD, LAND = range(7)
MODE_NAMES = {MISSION: "MISSION", FAILSAFE: "FAILSAFE", LANDED: "LANDED", ATTITUDE: "ATTITUDE",
              POSITION: "POSITION", OFFBOARD: "OFFBOARD", LAND: "LAND"}
SELECTABLE = (MISSION, ATTITUDE, POSITION, OFFBOARD, LAND)     # by a ground station
POSITION_MODES = (POSITION, OFFBOARD, LAND)    # the modes that may fly a position (Modes.position_setpoint)
FORCE_DISARM = 21196
_FLYING = (MISSION, ATTITUDE, POSITION, OFFBOARD, LAND)        # mocap lost in these: FAILSAFE
_DESCENDING = (FAILSAFE, LAND)


# ---------------------------------------------------------------------- the parts Modes keeps
class Mission:
    """The MISSION's scripted setpoints: the scenario's commands, on the tick grid, and the
    MISSION clock (restarted when a ground station selects MISSION).

    Parameters
    ----------
    commands : the scenario's ``commands`` section
    grid : (n, SETPOINT_SIZE) the setpoints on the tick grid from MISSION time 0
    dt_s : the grid's period (the tick's), s

    Attributes
    ----------
    t0_s : flight time at which MISSION time is 0, s
    """

    __slots__ = ("commands", "grid", "dt_s", "t0_s")

    def __init__(self, commands: dict, grid: np.ndarray, dt_s: float):
        self.commands, self.grid, self.dt_s = commands, grid, dt_s
        self.t0_s = 0.0

    def setpoint(self, t_s: float) -> np.ndarray:
        """The setpoint (SETPOINT_SIZE,) at flight time ``t_s``: the grid's row (not a copy) on
        the grid, else the commands evaluated at that MISSION time."""
        tm = t_s - self.t0_s
        dt = self.dt_s
        k = int(round(tm / dt))
        if 0 <= k < len(self.grid) and abs(k * dt - tm) < 1e-6:          # time_usec is rounded to 1 us
            return self.grid[k]
        return setpoints_on_grid(np.array([tm]), self.commands)[0]


class OffboardStream:
    """The offboard setpoint stream: the last target accepted and when, and the POSITION hold
    that a timeout of the stream starts (LAND after ``offboard.hold_s`` of it).

    Attributes
    ----------
    target : None (none yet), ``('position', p_c, v_c, psi_c)`` (NED m, NED m/s, rad or NaN: keep
        the heading) or ``('attitude', euler_c, climb)`` (ZYX Euler rad, climb rate m/s)
    last_t_s : flight time of the last target accepted, s (-inf: none yet)
    lost_t_s : flight time at which the hold after a timeout began, s; None: no hold pending
    """

    __slots__ = ("target", "last_t_s", "lost_t_s")

    def __init__(self):
        self.target = None
        self.last_t_s = -math.inf
        self.lost_t_s = None

    def receive(self, target: tuple, t_s: float) -> None:
        """Take ``target`` (the layout of :attr:`target`) at flight time ``t_s``."""
        self.target, self.last_t_s = target, t_s

    def timed_out(self, t_s: float, timeout_s: float) -> bool:
        """No target for more than ``timeout_s`` at flight time ``t_s`` (:meth:`Modes.step` tests
        this in place, per tick)."""
        return t_s - self.last_t_s > timeout_s


class Climb:
    """A take-off's climb: from height ``h0_m`` at flight time ``t0_s`` up to ``target_m``, at
    ``position_control.max_climb_m_s`` (heights above the local frame's floor, m)."""

    __slots__ = ("target_m", "h0_m", "t0_s")

    def __init__(self, target_m: float, h0_m: float, t0_s: float):
        self.target_m, self.h0_m, self.t0_s = target_m, h0_m, t0_s


class Landing:
    """The landing of LAND and FAILSAFE: the descent's start, the touchdown test's timer, and the
    time of the touchdown (LANDED; ``arming.auto_disarm_s`` counts from it).

    Attributes
    ----------
    t0_s, h0_m : flight time (s) and height (m) at which the descent began
    touchdown_s : how long the touchdown signs (thrust command low, vertical speed small) have held, s
    landed_t_s : flight time of the last touchdown, s (None: none yet)
    """

    __slots__ = ("t0_s", "h0_m", "touchdown_s", "landed_t_s")

    def __init__(self):
        self.t0_s = self.h0_m = self.touchdown_s = 0.0
        self.landed_t_s = None

    def start(self, t_s: float, h_m: float) -> None:
        """A descent begins at flight time ``t_s`` from height ``h_m``."""
        self.t0_s, self.h0_m = t_s, h_m
        self.touchdown_s = 0.0


class AttitudeHold:
    """What the attitude modes fly: ATTITUDE's attitude and climb rate (level at the entry
    heading, or the last SET_ATTITUDE_TARGET), and the height target of ATTITUDE and of offboard
    attitude targets, which the climb rate moves (within the fence and above the ground).

    Attributes
    ----------
    euler_rad : (3,) ATTITUDE's attitude, ZYX Euler, rad
    climb_m_s : ATTITUDE's climb rate, m/s (up positive)
    height_m : the height target, m (None: take the height of the next tick)
    """

    __slots__ = ("euler_rad", "climb_m_s", "height_m")

    def __init__(self):
        self.euler_rad = np.zeros(3)
        self.climb_m_s = 0.0
        self.height_m = None

    def level(self, yaw_rad: float) -> None:
        """Level at heading ``yaw_rad``, no climb."""
        self.euler_rad[:] = (0.0, 0.0, yaw_rad)
        self.climb_m_s = 0.0

    def setpoint(self, sp: np.ndarray, euler_c, climb_m_s: float, meas, dt_s: float, home_height_m: float,
                 fence: dict) -> np.ndarray:
        """Fill ``sp`` (zeros, SETPOINT_SIZE) for attitude ``euler_c`` (rad) and climb rate
        ``climb_m_s``, the height target moved by one tick ``dt_s`` of the climb (no higher than
        ``home_height_m`` + ``fence.max_height_m``, no lower than the ground); ``meas``: the
        measurement vector (the height taken when there is no target). Returns ``sp``."""
        if self.height_m is None:
            self.height_m = float(meas[MEAS_HEIGHT])
        # the climb-rate stick moves the height target up to the fence and down to the ground
        self.height_m = climbed_height(self.height_m, climb_m_s, dt_s, home_height_m, fence)
        sp[SP_EULER] = euler_c
        sp[SP_HEIGHT] = self.height_m
        sp[SP_HEIGHT_RATE] = climb_m_s
        return sp


class Home:
    """Home, as PX4 sets it: the estimated position of the first position fix, then of every
    arming.

    Attributes
    ----------
    ned_m : (3,) home, NED m
    count : times home was set (a ground station is told each time)
    """

    __slots__ = ("ned_m", "count")

    def __init__(self, p_ned_m):
        self.ned_m = np.array(p_ned_m, dtype=float)
        self.count = 1

    def set(self, p_ned_m) -> None:
        """Home is now ``p_ned_m`` (NED m)."""
        self.ned_m = np.array(p_ned_m, dtype=float)
        self.count += 1

    @property
    def height_m(self) -> float:
        """Height of home above the local frame's floor, m."""
        return -float(self.ned_m[2])


class GroundTest:
    """Whether the vehicle is on the ground: the "in the air" latch, and the last tick's
    measurement and velocity (the landed state answers between ticks from them).

    Attributes
    ----------
    airborne : latched: left the ground, not yet landed (:meth:`track`)
    meas : the last tick's measurement vector (None before the first tick)
    v_ned_m_s : the last tick's velocity estimate, NED m/s (None before the first tick)
    """

    __slots__ = ("airborne", "meas", "v_ned_m_s")

    def __init__(self):
        self.airborne = False
        self.meas = self.v_ned_m_s = None

    def track(self, meas, v, landed: bool, armed: bool, climbing: bool, arming: dict) -> None:
        """Latch :attr:`airborne`: set when height (of ``meas``) or speed (``v``, NED m/s) exceed
        the ``arming`` limits or a take-off climbs (``climbing``, armed); cleared only when the
        landing is detected (``landed``: LANDED) or, disarmed (after a forced disarm in flight),
        when the vehicle is back within the limits."""
        if landed:
            self.airborne = False
        elif not within_ground_limits(meas, v, arming) or (armed and climbing):
            self.airborne = True
        elif not armed:
            self.airborne = False

    def on_ground(self, meas, v, arming: dict) -> bool:
        """Not latched in the air and within the ``arming`` limits (height of ``meas``, speed of
        ``v``, NED m/s)."""
        return not self.airborne and within_ground_limits(meas, v, arming)


# ---------------------------------------------------------------------- the state machine
class Modes:
    """The mode state machine of one flight.

    Parameters
    ----------
    cfg : validated flight-stack settings (read live: parameter changes apply next tick)
    commands : the scenario's ``commands`` section (MISSION)
    mission_grid : (n, SETPOINT_SIZE) MISSION setpoints on the tick grid from t = 0
    dt_s : tick period, s; gravity : m/s^2

    Attributes
    ----------
    mode : the mode now (MISSION .. LAND); armed : armed now; t : flight time of the last tick, s
    events : the queued (MAV_SEVERITY_*, text) events (:meth:`pop_events`)
    arm_count : armings so far (the flight loop starts a fresh controller on each)
    hold_p : (3,) the position hold of POSITION, LAND and OFFBOARD's hold, NED m (None before the first tick)
    hold_psi : the heading held, rad
    mission : :class:`Mission`; offboard : :class:`OffboardStream`; landing : :class:`Landing`;
    attitude_hold : :class:`AttitudeHold`; ground : :class:`GroundTest`
    climb : the take-off climbing now, :class:`Climb` (None: none)
    home : :class:`Home` (None before the first position fix)
    """

    def __init__(self, cfg: dict, commands: dict, mission_grid: np.ndarray, dt_s: float, gravity: float):
        self.cfg, self.dt, self.g = cfg, dt_s, gravity
        start = cfg["start"]
        self.mode = {"MISSION": MISSION, "POSITION": POSITION, "ATTITUDE": ATTITUDE}[start["mode"]]
        self.armed = bool(start["armed"])
        self.events: list = []
        self.t = 0.0
        self.arm_count = 0                 # armings so far (the loop starts a fresh controller on each)
        self.hold_p = None                 # POSITION / LAND / OFFBOARD-hold target, NED m
        self.hold_psi = 0.0
        self.mission = Mission(commands, mission_grid, dt_s)
        self.offboard = OffboardStream()
        self.climb: Climb | None = None
        self.landing = Landing()
        self.attitude_hold = AttitudeHold()
        self.home: Home | None = None
        self.ground = GroundTest()

    def pop_events(self) -> list:
        """The queued events, (MAV_SEVERITY_*, text) oldest first; the queue is empty after."""
        out, self.events = self.events, []
        return out

    # ------------------------------------------------------------------ helpers
    def _event(self, text: str, severity: int = 6) -> None:
        self.events.append((severity, text))

    def _enter(self, mode: int, meas, p, why: str = "") -> None:
        """Switch to ``mode``, capturing what it holds from this tick's estimate."""
        if mode == self.mode:
            return
        self.mode = mode
        self.offboard.lost_t_s = None      # a pending "hold, then land" ends with any mode change
        if mode in POSITION_MODES:
            self.hold_p = np.array(p, dtype=float)
            self.hold_psi = float(meas[MEAS_YAW])
        if mode in (ATTITUDE, OFFBOARD):           # an attitude setpoint holds the height of now
            self.attitude_hold.height_m = float(meas[MEAS_HEIGHT])
        if mode == ATTITUDE:
            self.attitude_hold.level(float(meas[MEAS_YAW]))
        if mode in _DESCENDING:
            self.landing.start(self.t, float(meas[MEAS_HEIGHT]))
            self.hold_psi = float(meas[MEAS_YAW])
        if mode == MISSION:
            self.mission.t0_s = self.t
        if mode == LANDED:
            self.landing.landed_t_s = self.t
        if mode != POSITION:
            self.climb = None
        self._event(f"mode {MODE_NAMES[mode]}" + (f": {why}" if why else ""), 5 if mode != FAILSAFE else 2)

    def _track_airborne(self, meas, v) -> None:
        """The ground test's latch (:meth:`GroundTest.track`) in the state of now."""
        self.ground.track(meas, v, self.mode == LANDED, self.armed, self.climb is not None, self.cfg["arming"])

    def _on_ground(self, meas, v) -> bool:
        """On the ground: not latched in the air and within the ``arming`` limits."""
        return self.ground.on_ground(meas, v, self.cfg["arming"])

    def _set_home(self, p) -> None:
        if self.home is None:
            self.home = Home(p)
        else:
            self.home.set(p)

    def _home_height(self) -> float:
        """Height of home above the local frame's floor, m (0 before the first fix)."""
        return 0.0 if self.home is None else self.home.height_m

    def _position_target(self):
        """The position the position loop flies to in the mode now, armed or not: ``(p_c, v_c,
        height_held)``, NED m and m/s (the velocity feed-forward), ``height_held`` False in LAND;
        None where no position is flown. Both the setpoint (:meth:`step`) and
        :attr:`position_setpoint` take it from here."""
        mode = self.mode
        if mode == OFFBOARD:
            target = self.offboard.target
            if target is not None:
                return (target[1], target[2], True) if target[0] == "position" else None
        elif mode not in POSITION_MODES:
            return None
        hold = self.hold_p
        return None if hold is None else (hold, np.zeros(3), mode != LAND)

    # ------------------------------------------------------------------ state
    @property
    def position_setpoint(self):
        """The position the position controller flies to now: ``(p_c, psi_c, height_held)``, NED m
        and rad, ``height_held`` False in LAND (its height descends, not held at ``p_c``); None
        where no position is controlled (disarmed, MISSION, ATTITUDE, offboard attitude, FAILSAFE,
        LANDED)."""
        if not self.armed:
            return None
        target = self._position_target()
        return None if target is None else (target[0], self.hold_psi, target[2])

    @property
    def climb_to(self):
        """The height the take-off climbs to, m; None when no take-off climbs."""
        return None if self.climb is None else self.climb.target_m

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE now: TAKEOFF while a take-off climbs, LANDING in LAND and FAILSAFE
        (armed), ON_GROUND in LANDED or on the ground (height and speed below ``arming.*``),
        IN_AIR otherwise (a vehicle disarmed in the air too)."""
        if self.armed and self.mode in _DESCENDING:
            return mavlink.MAV_LANDED_STATE_LANDING
        if self.armed and self.climb is not None:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        ground = self.ground
        if self.mode == LANDED or ground.meas is None or self._on_ground(ground.meas, ground.v_ned_m_s):
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        return mavlink.MAV_LANDED_STATE_IN_AIR

    @property
    def flight_lock(self) -> str:
        """Why the parameters locked in flight are locked now: 'while armed', 'in the air' (disarmed
        but not on the ground: after a forced disarm in flight, until the vehicle is down by the
        limits in force), or '' (they may be set)."""
        if self.armed:
            return "while armed"
        return "" if self.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND else "in the air"

    def prearm_failure(self, health: dict, meas, v) -> str:
        """Why arming would be refused now, '' if every pre-arm check passes. ``health``:
        {'fix', 'mocap', 'esc'} booleans; ``meas``: the measurement vector; ``v``: NED velocity, m/s."""
        for ok, why in ((health["fix"], "no position fix"), (health["mocap"], "mocap not fresh"),
                        (health["esc"], "no ESC telemetry"), (self.mode != FAILSAFE, "in FAILSAFE"),
                        (self._on_ground(meas, v), f"not on the ground (h {float(meas[MEAS_HEIGHT]):.2f} m)")):
            if not ok:
                return why
        return ""

    # ------------------------------------------------------------------ commands
    def arm(self, arm: bool, force: bool, health: dict, meas, p, v) -> tuple[bool, str]:
        """MAV_CMD_COMPONENT_ARM_DISARM. ``health``: {'fix', 'mocap', 'esc'} booleans.
        Returns (accepted, reason). Arming sets home here (``p``, NED m)."""
        self._track_airborne(meas, v)
        on_ground = self._on_ground(meas, v)
        if not arm:
            if not self.armed:
                return True, "already disarmed"
            if not (on_ground or self.mode == LANDED or force):
                return False, "disarm refused: in flight (force: param2 21196)"
            self.armed = False
            self.climb = None
            self.offboard.lost_t_s = None
            self._event("disarmed" + (" (forced)" if force and not on_ground else ""), 4)
            return True, ""
        if self.armed:
            return True, "already armed"
        why = self.prearm_failure(health, meas, v)
        if why:
            return False, f"arming refused: {why}"           # the caller says so (STATUSTEXT)
        self.armed = True
        self._set_home(p)
        self.arm_count += 1
        self.climb = None
        self.offboard.lost_t_s = None
        self._event("armed", 5)
        self._enter(POSITION, meas, p, "armed")
        self.hold_p = np.array(p, dtype=float)
        self.hold_psi = float(meas[MEAS_YAW])
        return True, ""

    def set_mode(self, mode: int, meas, p) -> tuple[bool, str]:
        """A ground station selects ``mode`` (MAV_CMD_DO_SET_MODE / SET_MODE)."""
        if mode not in MODE_NAMES:
            return False, f"mode {mode}: unknown (MISSION 0 .. LAND 6)"
        if mode not in SELECTABLE:
            return False, f"mode {MODE_NAMES[mode]} is not selectable"
        if self.mode == FAILSAFE:
            return False, "mode change refused: in FAILSAFE"
        if not self.armed and mode != POSITION:
            return False, f"mode {MODE_NAMES[mode]} refused: disarmed"
        if mode == OFFBOARD and self.offboard.timed_out(self.t, self.cfg["offboard"]["timeout_s"]):
            return False, "OFFBOARD refused: no setpoints streaming"
        self._enter(mode, meas, p, "ground station")
        self.offboard.lost_t_s = None
        return True, ""

    def takeoff(self, height_m: float, meas, p, yaw_rad: float = math.nan) -> tuple[bool, str]:
        """MAV_CMD_NAV_TAKEOFF: POSITION at this x, y, climbing to ``height_m`` (NaN/0: default),
        heading ``yaw_rad`` (NaN: the heading held)."""
        if not self.armed:
            return False, "takeoff refused: disarmed"
        if self.mode == FAILSAFE:
            return False, "takeoff refused: in FAILSAFE"
        h = height_m if math.isfinite(height_m) and height_m > 0.0 else self.cfg["position_control"]["takeoff_height_m"]
        why = takeoff_refusal(h, self._home_height(), self.cfg["fence"])
        if why:
            return False, why
        self._enter(POSITION, meas, p, "take-off")
        self.offboard.lost_t_s = None
        self.hold_p = np.array([p[0], p[1], -h], dtype=float)
        if math.isfinite(yaw_rad):
            self.hold_psi = float(yaw_rad)
        self.climb = Climb(h, float(meas[MEAS_HEIGHT]), self.t)      # the ramp starts here
        self._event(f"take-off to {h:.2f} m", 5)
        return True, ""

    def land(self, meas, p, yaw_rad: float = math.nan) -> tuple[bool, str]:
        """MAV_CMD_NAV_LAND: LAND here, heading ``yaw_rad`` (NaN: the heading of now)."""
        if not self.armed or self.mode in (LANDED, FAILSAFE):
            return False, f"land refused: {'disarmed' if not self.armed else MODE_NAMES[self.mode]}"
        self._enter(LAND, meas, p, "ground station")
        if math.isfinite(yaw_rad):
            self.hold_psi = float(yaw_rad)
        return True, ""

    def position_target(self, p_c, v_c, psi_c) -> tuple[bool, str]:
        """SET_POSITION_TARGET_LOCAL_NED: position (NED m), velocity feed-forward (m/s), heading
        (rad, NaN: keep); followed in OFFBOARD. Refused outside the fence (module docstring); the
        velocity feed-forward is clamped to the position controller's speeds
        (``flightstack.mode_limits.speed_limited``)."""
        why = position_target_refusal(p_c, np.zeros(3) if self.home is None else self.home.ned_m,
                                      self.cfg["fence"])
        if why:
            return False, why
        self.offboard.receive(("position", np.array(p_c, dtype=float),
                               speed_limited(v_c, self.cfg["position_control"]), psi_c), self.t)
        return True, ""

    def attitude_target(self, euler_c, climb_m_s) -> tuple[bool, str]:
        """SET_ATTITUDE_TARGET: attitude (ZYX Euler, rad) and a climb rate (m/s, from the thrust
        field); followed in OFFBOARD and in ATTITUDE. Refused tilted more than
        ``offboard.max_tilt_deg`` (the angle between the body z axis and the vertical)."""
        why = attitude_target_refusal(euler_c, self.cfg["offboard"])
        if why:
            return False, why
        stream, hold = self.offboard, self.attitude_hold
        if stream.target is None or stream.target[0] != "attitude":
            hold.height_m = None           # from a position target: hold the height of the next tick
        stream.receive(("attitude", np.array(euler_c, dtype=float), float(climb_m_s)), self.t)
        if self.mode == ATTITUDE:
            hold.euler_rad[:] = euler_c
            hold.climb_m_s = float(climb_m_s)
        return True, ""

    # ------------------------------------------------------------------ the tick
    def step(self, t_s: float, meas, p, v, mocap_age_s: float, thrust_c: float) -> np.ndarray:
        """This tick's setpoint (SETPOINT_SIZE,). ``meas``: the controller's measurement vector;
        ``p``, ``v``: NED position and velocity estimate; ``thrust_c``: last T_c/m, m/s^2.
        (The parts are read in place here: no call per tick but the ground latch's and the
        setpoint's.)"""
        self.t = t_s
        cfg, armed = self.cfg, self.armed          # (armed changes only at the end, auto-disarm)
        ground = self.ground
        ground.meas, ground.v_ned_m_s = meas, v
        ground.track(meas, v, self.mode == LANDED, armed, self.climb is not None, cfg["arming"])
        if self.home is None and mocap_age_s < math.inf:          # the first position fix
            self.home = Home(p)
        if not armed or self.hold_p is None:        # disarmed: the holds follow the vehicle
            self.hold_p = np.array(p, dtype=float)
            self.hold_psi = float(meas[MEAS_YAW])
            self.attitude_hold.height_m = float(meas[MEAS_HEIGHT])
        fs = cfg["failsafe"]
        if armed and self.mode in _FLYING and mocap_age_s > fs["mocap_timeout_s"] and t_s > fs["mocap_timeout_s"]:
            self._enter(FAILSAFE, meas, p, f"mocap lost {mocap_age_s:.2f} s, descending")
            self.events[-1] = (2, f"FAILSAFE: mocap lost {mocap_age_s:.2f} s, descending")
        # the offboard stream's timeout (OffboardStream.timed_out) and the hold after it
        if self.mode == OFFBOARD and t_s - self.offboard.last_t_s > cfg["offboard"]["timeout_s"]:
            self._enter(POSITION, meas, p, "offboard setpoints stopped, holding")
            self.offboard.lost_t_s = t_s   # (after _enter, which clears it)
        if self.mode == POSITION:
            stream = self.offboard
            if stream.lost_t_s is not None:
                if t_s - stream.last_t_s <= cfg["offboard"]["timeout_s"]:
                    stream.lost_t_s = None           # setpoints are back: the pilot may select OFFBOARD
                elif t_s - stream.lost_t_s > cfg["offboard"]["hold_s"]:
                    stream.lost_t_s = None
                    self._enter(LAND, meas, p, "no offboard setpoints, landing")
        if self.mode in _DESCENDING:
            landing = self.landing
            rate = fs["descent_rate_m_s"] if self.mode == FAILSAFE else cfg["position_control"]["land_descent_m_s"]
            # on the ground: the thrust command stays low AND the vehicle has stopped descending
            # (the command dips too when the descent starts, in the air)
            ratio_ok = thrust_c < fs["landed_thrust_ratio"] * self.g and abs(float(v[2])) < 0.5 * rate
            landing.touchdown_s = landing.touchdown_s + self.dt if ratio_ok else 0.0
            overdue = t_s - landing.t0_s > max(landing.h0_m, 0.0) / rate + fs["landing_margin_s"]
            if landing.touchdown_s >= fs["landed_time_s"] or overdue:
                was = self.mode
                self._enter(LANDED, meas, p, "motors idle" + (" (descent time over)" if overdue else ""))
                if was == FAILSAFE:
                    self.events[-1] = (2, "FAILSAFE: landed, motors idle" + (" (descent time over)" if overdue else ""))
        if self.mode == LANDED and armed and cfg["arming"]["auto_disarm_s"] > 0.0 \
                and t_s - self.landing.landed_t_s >= cfg["arming"]["auto_disarm_s"]:
            self.armed = False
            self._event("disarmed (landed)", 5)
        if self.mode == MISSION:
            return self.mission.setpoint(t_s)
        return self._setpoint(t_s, meas, p, v)

    def _setpoint(self, t_s, meas, p, v) -> np.ndarray:
        """The setpoint of every mode but MISSION (:meth:`Mission.setpoint`)."""
        mode = self.mode
        sp = np.zeros(SETPOINT_SIZE)
        if mode in _DESCENDING:
            cfg = self.cfg
            rate = cfg["failsafe"]["descent_rate_m_s"] if mode == FAILSAFE else cfg["position_control"]["land_descent_m_s"]
            landing = self.landing
            # keep descending past the (estimated) ground until LANDED: a command that stops at
            # h = 0 can hold the vehicle up on a drifting height estimate
            sp[SP_HEIGHT] = landing.h0_m - rate * (t_s - landing.t0_s)
            sp[SP_HEIGHT_RATE] = -rate
            sp[SP_YAW] = self.hold_psi
            if mode == LAND:
                target = self._position_target()
                if target is not None:
                    self._tilt(sp, p, v, target[0], target[1], meas)
            return sp
        if mode == LANDED:
            sp[SP_YAW] = float(meas[MEAS_YAW])
            return sp
        if mode == OFFBOARD:
            target = self.offboard.target
            if target is not None:
                if target[0] == "attitude":
                    return self.attitude_hold.setpoint(sp, target[1], target[2], meas, self.dt, self._home_height(),
                                                       self.cfg["fence"])
                if math.isfinite(target[3]):          # a position target's heading (NaN: keep)
                    self.hold_psi = target[3]
        elif mode == ATTITUDE:
            hold = self.attitude_hold
            return hold.setpoint(sp, hold.euler_rad, hold.climb_m_s, meas, self.dt, self._home_height(),
                                 self.cfg["fence"])
        # POSITION, or OFFBOARD with a position target (none yet: the hold)
        p_c, v_c, _ = self._position_target()
        pc = self.cfg["position_control"]
        sp[SP_YAW] = self.hold_psi
        sp[SP_HEIGHT] = -p_c[2]
        sp[SP_HEIGHT_RATE] = -v_c[2]
        climb = self.climb
        if climb is not None:                          # take-off: climb at max_climb to the target
            h = min(climb.target_m, climb.h0_m + pc["max_climb_m_s"] * (t_s - climb.t0_s))
            sp[SP_HEIGHT], sp[SP_HEIGHT_RATE] = h, (pc["max_climb_m_s"] if h < climb.target_m else 0.0)
            if h >= climb.target_m:
                self.climb = None
        self._tilt(sp, p, v, p_c, v_c, meas)
        return sp

    def _tilt(self, sp, p, v, p_c, v_c, meas) -> None:
        pc = self.cfg["position_control"]
        sp[SP_EULER.start], sp[SP_EULER.start + 1] = position_tilt_command(np.asarray(p, dtype=float), np.asarray(v, dtype=float), p_c, v_c,
                                             np.zeros(3), float(meas[MEAS_YAW]), pc["k_p_xy"], pc["k_d_xy"],
                                             pc["max_speed_m_s"], math.radians(pc["max_tilt_deg"]), self.g)
