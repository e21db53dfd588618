"""The limits a ground station cannot pass, and the ground test, as the modes apply them: pure
functions of the settings in force (``flightstack.modes.Modes`` keeps the state and calls them).

PX4's parameters are the model: GF_MAX_HOR_DIST and GF_MAX_VER_DIST (``fence``),
MPC_MAN_TILT_MAX (``offboard.max_tilt_deg``), the velocity-setpoint clamp (``position_control``);
"on the ground" is height and speed within the ``arming`` limits.
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.estimation.measurement import MEAS_HEIGHT

__all__ = ["within_ground_limits", "takeoff_refusal", "position_target_refusal", "speed_limited",
           "attitude_target_refusal", "climbed_height"]


def within_ground_limits(meas, v, arming: dict) -> bool:
    """Height (of the measurement ``meas``) and speed (NED velocity ``v``, m/s) within the
    ``arming`` limits ``max_ground_height_m`` and ``max_ground_speed_m_s``."""
    return float(meas[MEAS_HEIGHT]) <= arming["max_ground_height_m"] and \
        math.sqrt(float(v[0]) ** 2 + float(v[1]) ** 2 + float(v[2]) ** 2) <= arming["max_ground_speed_m_s"]


def takeoff_refusal(height_m: float, home_height_m: float, fence: dict) -> str:
    """Why a take-off to ``height_m`` is refused ('' if it is not): higher than
    ``fence.max_height_m`` above home (at ``home_height_m``)."""
    ceiling = fence["max_height_m"]
    if height_m - home_height_m > ceiling:
        return f"takeoff refused: {height_m:.2f} m above the fence (GF_MAX_VER_DIST {ceiling:g} m)"
    return ""


def position_target_refusal(p_c, home, fence: dict) -> str:
    """Why the position target ``p_c`` (NED, m) is refused ('' if it is not): farther from home
    (NED, m) than ``fence.max_horizontal_m`` horizontally, or higher than ``fence.max_height_m``."""
    away_m = math.hypot(float(p_c[0]) - float(home[0]), float(p_c[1]) - float(home[1]))
    if away_m > fence["max_horizontal_m"]:
        return f"position target refused: {away_m:.1f} m from home (GF_MAX_HOR_DIST " \
               f"{fence['max_horizontal_m']:g} m)"
    if float(home[2]) - float(p_c[2]) > fence["max_height_m"]:
        return f"position target refused: {float(home[2]) - float(p_c[2]):.1f} m above home " \
               f"(GF_MAX_VER_DIST {fence['max_height_m']:g} m)"
    return ""


def speed_limited(v_c, position_control: dict) -> np.ndarray:
    """``v_c`` (NED, m/s) clamped as PX4 clamps velocity setpoints: the horizontal part to
    ``max_speed_m_s`` in magnitude (direction kept), the vertical part to ``max_climb_m_s``
    either way."""
    pc = position_control
    v = np.array(v_c, dtype=float)
    horizontal = math.hypot(float(v[0]), float(v[1]))
    if horizontal > pc["max_speed_m_s"]:
        v[:2] *= pc["max_speed_m_s"] / horizontal
    v[2] = min(max(float(v[2]), -pc["max_climb_m_s"]), pc["max_climb_m_s"])
    return v


def attitude_target_refusal(euler_c, offboard: dict) -> str:
    """Why the attitude target ``euler_c`` (ZYX Euler, rad) is refused ('' if it is not): tilted
    more than ``offboard.max_tilt_deg`` (the angle between the body z axis and the vertical)."""
    tilt_deg = math.degrees(math.acos(max(-1.0, min(1.0, math.cos(float(euler_c[0])) * math.cos(float(euler_c[1]))))))
    limit = offboard["max_tilt_deg"]
    if tilt_deg > limit:
        return f"attitude target refused: tilt {tilt_deg:.1f} deg (OFB_MAX_TILT {limit:g} deg)"
    return ""


def climbed_height(height_m: float, climb_m_s: float, dt_s: float, home_height_m: float, fence: dict) -> float:
    """The height target after ``dt_s`` of the climb-rate stick ``climb_m_s``: moved up to the
    fence (home + ``fence.max_height_m``) and down to the ground (h = 0), never past them (a
    target already outside is not moved)."""
    if climb_m_s > 0.0:
        return min(height_m + climb_m_s * dt_s, max(home_height_m + fence["max_height_m"], height_m))
    if climb_m_s < 0.0:
        return max(height_m + climb_m_s * dt_s, min(0.0, height_m))
    return height_m
