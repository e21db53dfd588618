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
(:attr:`Modes.airborne`): set once height or speed exceed the ``arming.*`` limits (at most 0.5 m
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

Home (:attr:`Modes.home_ned_m`): the estimated position of the first position fix, then of every
arming (as PX4 sets it). The landed state (:attr:`Modes.landed_state`, MAV_LANDED_STATE as
EXTENDED_SYS_STATE carries it): TAKEOFF while a take-off climbs, LANDING in LAND and FAILSAFE,
ON_GROUND in LANDED or on the ground by the pre-arm test, IN_AIR otherwise.

The limits themselves and the ground test are pure functions of the settings, in
``flightstack.mode_limits``; this module is the state machine that applies them.

Why this file is long: it is one state machine (the modes, arming, the commands share its
state), whose transitions are easiest checked side by side.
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
           "SELECTABLE", "Modes", "FORCE_DISARM"]

MISSION, FAILSAFE, LANDED, ATTITUDE, POSITION, OFFBOARD, LAND = range(7)
MODE_NAMES = {MISSION: "MISSION", FAILSAFE: "FAILSAFE", LANDED: "LANDED", ATTITUDE: "ATTITUDE",
              POSITION: "POSITION", OFFBOARD: "OFFBOARD", LAND: "LAND"}
SELECTABLE = (MISSION, ATTITUDE, POSITION, OFFBOARD, LAND)     # by a ground station
FORCE_DISARM = 21196


class Modes:
    """The mode state machine of one flight.

    Parameters
    ----------
    cfg : validated flight-stack settings (read live: parameter changes apply next tick)
    commands : the scenario's ``commands`` section (MISSION)
    mission_grid : (n, SETPOINT_SIZE) MISSION setpoints on the tick grid from t = 0
    dt_s : tick period, s; gravity : m/s^2
    """

    def __init__(self, cfg: dict, commands: dict, mission_grid: np.ndarray, dt_s: float, gravity: float):
        self.cfg, self.commands, self.grid, self.dt, self.g = cfg, commands, mission_grid, dt_s, gravity
        start = cfg["start"]
        self.mode = {"MISSION": MISSION, "POSITION": POSITION, "ATTITUDE": ATTITUDE}[start["mode"]]
        self.armed = bool(start["armed"])
        self.events: list = []
        self.t = 0.0
        self.mission_t0 = 0.0              # MISSION time origin (a ground station may restart it)
        self.hold_p = None                 # POSITION / LAND / OFFBOARD-hold target, NED m
        self.hold_psi = 0.0
        self.hold_h = None                 # ATTITUDE height, m
        self.att_c = np.zeros(3)           # ATTITUDE attitude, rad
        self.climb_to = None               # take-off: target height, m (ramped at max_climb)
        self.climb_rate = 0.0              # ATTITUDE/OFFBOARD thrust setpoint as climb rate, m/s
        self.offboard = None               # ('position', p, v, psi) or ('attitude', euler, climb)
        self.offboard_t = -math.inf        # time of the last offboard setpoint
        self.offboard_lost_t = None        # OFFBOARD hold after a timeout started here
        self.descent_t0 = 0.0
        self.descent_h0 = 0.0
        self.landed_timer = 0.0
        self.landed_t = None
        self.arm_count = 0                 # armings so far (the loop starts a fresh controller on each)
        self.home_ned_m = None             # home, NED m: the first fix's position, then every arming's
        self.home_count = 0                # times home was set (a ground station is told each time)
        self._meas = None                  # the last tick's measurement and NED velocity (landed state)
        self._v = None
        self.airborne = False              # latched: left the ground, not yet landed (:meth:`_track_airborne`)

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
        self.offboard_lost_t = None        # a pending "hold, then land" ends with any mode change
        if mode in (POSITION, LAND, OFFBOARD):
            self.hold_p = np.array(p, dtype=float)
            self.hold_psi = float(meas[MEAS_YAW])
        if mode in (ATTITUDE, OFFBOARD):           # an attitude setpoint holds the height of now
            self.hold_h = float(meas[MEAS_HEIGHT])
        if mode == ATTITUDE:
            self.att_c[:] = (0.0, 0.0, float(meas[MEAS_YAW]))
            self.climb_rate = 0.0
        if mode in (LAND, FAILSAFE):
            self.descent_t0, self.descent_h0 = self.t, float(meas[MEAS_HEIGHT])
            self.landed_timer = 0.0
            self.hold_psi = float(meas[MEAS_YAW])
        if mode == MISSION:
            self.mission_t0 = self.t
        if mode == LANDED:
            self.landed_t = self.t
        if mode != POSITION:
            self.climb_to = None
        self._event(f"mode {MODE_NAMES[mode]}" + (f": {why}" if why else ""), 5 if mode != FAILSAFE else 2)

    def _track_airborne(self, meas, v) -> None:
        """Latch :attr:`airborne`: set when height or speed exceed the ``arming`` limits or a
        take-off climbs (armed); cleared only when the landing is detected (LANDED) or, disarmed
        (after a forced disarm in flight), when the vehicle is back within the limits."""
        if self.mode == LANDED:
            self.airborne = False
        elif not within_ground_limits(meas, v, self.cfg["arming"]) or (self.armed and self.climb_to is not None):
            self.airborne = True
        elif not self.armed:
            self.airborne = False

    def _on_ground(self, meas, v) -> bool:
        """On the ground: not latched in the air (:attr:`airborne`) and within the ``arming`` limits."""
        return not self.airborne and within_ground_limits(meas, v, self.cfg["arming"])

    def _set_home(self, p) -> None:
        self.home_ned_m = np.array(p, dtype=float)
        self.home_count += 1

    # ------------------------------------------------------------------ state
    @property
    def position_setpoint(self):
        """The position the position controller flies to now: ``(p_c, psi_c, height_held)``, NED m
        and rad, ``height_held`` False in LAND (its height descends, not held at ``p_c``); None
        where no position is controlled (disarmed, MISSION, ATTITUDE, offboard attitude, FAILSAFE,
        LANDED)."""
        if not self.armed:
            return None
        if self.mode == OFFBOARD and self.offboard is not None:
            if self.offboard[0] != "position":
                return None
            return self.offboard[1], self.hold_psi, True
        if self.mode in (POSITION, LAND, OFFBOARD) and self.hold_p is not None:
            return self.hold_p, self.hold_psi, self.mode != LAND
        return None

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE now: TAKEOFF while a take-off climbs, LANDING in LAND and FAILSAFE
        (armed), ON_GROUND in LANDED or on the ground (height and speed below ``arming.*``),
        IN_AIR otherwise (a vehicle disarmed in the air too)."""
        if self.armed and self.mode in (LAND, FAILSAFE):
            return mavlink.MAV_LANDED_STATE_LANDING
        if self.armed and self.climb_to is not None:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        if self.mode == LANDED or self._meas is None or self._on_ground(self._meas, self._v):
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
            self.climb_to = None
            self.offboard_lost_t = None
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
        self.climb_to = None
        self.offboard_lost_t = None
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
        if mode == OFFBOARD and self.t - self.offboard_t > self.cfg["offboard"]["timeout_s"]:
            return False, "OFFBOARD refused: no setpoints streaming"
        self._enter(mode, meas, p, "ground station")
        self.offboard_lost_t = None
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
        self.offboard_lost_t = None
        self.hold_p = np.array([p[0], p[1], -h], dtype=float)
        if math.isfinite(yaw_rad):
            self.hold_psi = float(yaw_rad)
        self.climb_to = h
        self.descent_h0, self.descent_t0 = float(meas[MEAS_HEIGHT]), self.t     # ramp start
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

    def _home_height(self) -> float:
        """Height of home above the local frame's floor, m (0 before the first fix)."""
        return 0.0 if self.home_ned_m is None else -float(self.home_ned_m[2])

    def position_target(self, p_c, v_c, psi_c) -> tuple[bool, str]:
        """SET_POSITION_TARGET_LOCAL_NED: position (NED m), velocity feed-forward (m/s), heading
        (rad, NaN: keep); followed in OFFBOARD. Refused outside the fence (module docstring); the
        velocity feed-forward is clamped to the position controller's speeds
        (``flightstack.mode_limits.speed_limited``)."""
        why = position_target_refusal(p_c, np.zeros(3) if self.home_ned_m is None else self.home_ned_m,
                                      self.cfg["fence"])
        if why:
            return False, why
        self.offboard = ("position", np.array(p_c, dtype=float), speed_limited(v_c, self.cfg["position_control"]),
                         psi_c)
        self.offboard_t = self.t
        return True, ""

    def attitude_target(self, euler_c, climb_m_s) -> tuple[bool, str]:
        """SET_ATTITUDE_TARGET: attitude (ZYX Euler, rad) and a climb rate (m/s, from the thrust
        field); followed in OFFBOARD and in ATTITUDE. Refused tilted more than
        ``offboard.max_tilt_deg`` (the angle between the body z axis and the vertical)."""
        why = attitude_target_refusal(euler_c, self.cfg["offboard"])
        if why:
            return False, why
        if self.offboard is None or self.offboard[0] != "attitude":
            self.hold_h = None             # from a position target: hold the height of the next tick
        self.offboard = ("attitude", np.array(euler_c, dtype=float), float(climb_m_s))
        self.offboard_t = self.t
        if self.mode == ATTITUDE:
            self.att_c[:] = euler_c
            self.climb_rate = float(climb_m_s)
        return True, ""

    # ------------------------------------------------------------------ the tick
    def step(self, t_s: float, meas, p, v, mocap_age_s: float, thrust_c: float) -> np.ndarray:
        """This tick's setpoint (SETPOINT_SIZE,). ``meas``: the controller's measurement vector;
        ``p``, ``v``: NED position and velocity estimate; ``thrust_c``: last T_c/m, m/s^2."""
        self.t = t_s
        self._meas, self._v = meas, v
        self._track_airborne(meas, v)
        if self.home_ned_m is None and mocap_age_s < math.inf:      # the first position fix
            self._set_home(p)
        fs, pc = self.cfg["failsafe"], self.cfg["position_control"]
        if not self.armed or self.hold_p is None:    # disarmed: the holds follow the vehicle
            self.hold_p = np.array(p, dtype=float)
            self.hold_psi = float(meas[MEAS_YAW])
            self.hold_h = float(meas[MEAS_HEIGHT])
        flying_modes = (MISSION, ATTITUDE, POSITION, OFFBOARD, LAND)
        if self.armed and self.mode in flying_modes and mocap_age_s > fs["mocap_timeout_s"] \
                and t_s > fs["mocap_timeout_s"]:
            self._enter(FAILSAFE, meas, p, f"mocap lost {mocap_age_s:.2f} s, descending")
            self.events[-1] = (2, f"FAILSAFE: mocap lost {mocap_age_s:.2f} s, descending")
        if self.mode == OFFBOARD and t_s - self.offboard_t > self.cfg["offboard"]["timeout_s"]:
            self._enter(POSITION, meas, p, "offboard setpoints stopped, holding")
            self.offboard_lost_t = t_s     # (after _enter, which clears it)
        if self.mode == POSITION and self.offboard_lost_t is not None:
            if t_s - self.offboard_t <= self.cfg["offboard"]["timeout_s"]:
                self.offboard_lost_t = None          # setpoints are back: the pilot may select OFFBOARD
            elif t_s - self.offboard_lost_t > self.cfg["offboard"]["hold_s"]:
                self.offboard_lost_t = None
                self._enter(LAND, meas, p, "no offboard setpoints, landing")
        if self.mode in (FAILSAFE, LAND):
            rate = fs["descent_rate_m_s"] if self.mode == FAILSAFE else pc["land_descent_m_s"]
            # on the ground: the thrust command stays low AND the vehicle has stopped descending
            # (the command dips too when the descent starts, in the air)
            ratio_ok = thrust_c < fs["landed_thrust_ratio"] * self.g and abs(float(v[2])) < 0.5 * rate
            self.landed_timer = self.landed_timer + self.dt if ratio_ok else 0.0
            overdue = t_s - self.descent_t0 > max(self.descent_h0, 0.0) / rate + fs["landing_margin_s"]
            if self.landed_timer >= fs["landed_time_s"] or overdue:
                was = self.mode
                self._enter(LANDED, meas, p, "motors idle" + (" (descent time over)" if overdue else ""))
                if was == FAILSAFE:
                    self.events[-1] = (2, "FAILSAFE: landed, motors idle" + (" (descent time over)" if overdue else ""))
        if self.mode == LANDED and self.armed and self.cfg["arming"]["auto_disarm_s"] > 0.0 \
                and t_s - self.landed_t >= self.cfg["arming"]["auto_disarm_s"]:
            self.armed = False
            self._event("disarmed (landed)", 5)
        return self._setpoint(t_s, meas, p, v)

    def _setpoint(self, t_s, meas, p, v) -> np.ndarray:
        mode, pc = self.mode, self.cfg["position_control"]
        if mode == MISSION:
            tm = t_s - self.mission_t0
            k = int(round(tm / self.dt))
            if 0 <= k < len(self.grid) and abs(k * self.dt - tm) < 1e-6:     # time_usec is rounded to 1 us
                return self.grid[k]
            return setpoints_on_grid(np.array([tm]), self.commands)[0]
        sp = np.zeros(SETPOINT_SIZE)
        if mode in (FAILSAFE, LAND):
            rate = self.cfg["failsafe"]["descent_rate_m_s"] if mode == FAILSAFE else pc["land_descent_m_s"]
            # keep descending past the (estimated) ground until LANDED: a command that stops at
            # h = 0 can hold the vehicle up on a drifting height estimate
            sp[SP_HEIGHT] = self.descent_h0 - rate * (t_s - self.descent_t0)
            sp[SP_HEIGHT_RATE] = -rate
            sp[SP_YAW] = self.hold_psi
            if mode == LAND and self.hold_p is not None:
                self._tilt(sp, p, v, self.hold_p, np.zeros(3), meas)
            return sp
        if mode == LANDED:
            sp[SP_YAW] = float(meas[MEAS_YAW])
            return sp
        if mode == OFFBOARD and self.offboard is not None and self.offboard[0] == "attitude":
            _, euler_c, climb = self.offboard
            return self._attitude_sp(sp, euler_c, climb, meas)
        if mode == ATTITUDE:
            return self._attitude_sp(sp, self.att_c, self.climb_rate, meas)
        # POSITION, or OFFBOARD with a position target
        if mode == OFFBOARD and self.offboard is not None:
            _, p_c, v_c, psi_c = self.offboard
            if math.isfinite(psi_c):
                self.hold_psi = psi_c
        else:
            p_c, v_c = self.hold_p, np.zeros(3)
        sp[SP_YAW] = self.hold_psi
        sp[SP_HEIGHT] = -p_c[2]
        sp[SP_HEIGHT_RATE] = -v_c[2]
        if self.climb_to is not None:                  # take-off: climb at max_climb to the target
            h = min(self.climb_to, self.descent_h0 + pc["max_climb_m_s"] * (t_s - self.descent_t0))
            sp[SP_HEIGHT], sp[SP_HEIGHT_RATE] = h, (pc["max_climb_m_s"] if h < self.climb_to else 0.0)
            if h >= self.climb_to:
                self.climb_to = None
        self._tilt(sp, p, v, p_c, v_c, meas)
        return sp

    def _tilt(self, sp, p, v, p_c, v_c, meas) -> None:
        pc = self.cfg["position_control"]
        sp[SP_EULER.start], sp[SP_EULER.start + 1] = position_tilt_command(np.asarray(p, dtype=float), np.asarray(v, dtype=float), p_c, v_c,
                                             np.zeros(3), float(meas[MEAS_YAW]), pc["k_p_xy"], pc["k_d_xy"],
                                             pc["max_speed_m_s"], math.radians(pc["max_tilt_deg"]), self.g)

    def _attitude_sp(self, sp, euler_c, climb, meas) -> np.ndarray:
        if self.hold_h is None:
            self.hold_h = float(meas[MEAS_HEIGHT])
        # the climb-rate stick moves the height target up to the fence and down to the ground
        self.hold_h = climbed_height(self.hold_h, climb, self.dt, self._home_height(), self.cfg["fence"])
        sp[SP_EULER] = euler_c
        sp[SP_HEIGHT] = self.hold_h
        sp[SP_HEIGHT_RATE] = climb
        return sp
