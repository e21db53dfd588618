"""The simulated world of one scenario, as both runners (``sitl.inprocess``, ``sitl.plant_process``)
set it up: the plant on the control-tick grid, its wind, its faults, its initial state, and the
crash check.

Per control tick ``k`` (period ``dt_s = 1 / control_rate_hz``) the plant integrates
``n_sub = plant_rate_hz / control_rate_hz`` RK4 steps of ``dt_plant_s`` with the rotor command
held (``sitl.vehicle.advance``); the wind of the whole flight is sampled once on the plant grid
(``wind[k * n_sub : (k + 1) * n_sub + 1]`` over tick ``k``), and the rotor effectiveness in force at
the start of a tick (``mu_grid[k]``, from the scenario's faults) holds over it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from flightstack.mavlink.messages import CRASHED, NOT_FINITE
from sitl.rotors import effectiveness_at
from sitl.vehicle import (OUT_SIZE, OUT_TOUCHDOWN_SPEED, X_POSITION, X_QUATERNION, X_ROTOR_SPEEDS, advance,
                          build_plant_params, hover_trim_speeds, initial_state)
from sitl.wind import wind_on_grid

__all__ = ["World", "scenario_initial_state", "crash_code", "crash_reason", "CRASH_NONE", "CRASH_NOT_FINITE", "CRASH_TILT",
           "CRASH_HEIGHT_ERROR", "CRASH_HARD_CONTACT"]

CRASH_NONE, CRASH_NOT_FINITE, CRASH_TILT, CRASH_HEIGHT_ERROR, CRASH_HARD_CONTACT = 0, 1, 2, 3, 4
_QX, _QY = X_QUATERNION.start + 1, X_QUATERNION.start + 2     # the quaternion's x, y (w, x, y, z)
_DOWN = X_POSITION.start + 2                                  # NED down, m


def scenario_initial_state(scenario, plant, effectiveness) -> np.ndarray:
    """The scenario's initial state (``sitl.vehicle`` layout): resting on the ground, or, with
    ``scenario.initial_height_m`` > 0, in trimmed hover (rotor speeds for the effectiveness
    ``effectiveness`` (4,)) at that height."""
    h0 = scenario.data["scenario"]["initial_height_m"]
    if h0 <= 0.0:
        return initial_state(plant)
    return initial_state(plant, on_ground=False, position_ned_m=(0.0, 0.0, -h0),
                         rotor_speed_rad_s=hover_trim_speeds(plant, effectiveness))


@njit(cache=True)
def crash_code(x, plant_out, h_c, cos_tilt_max, max_height_error, max_touchdown_speed, airborne):
    """Whether the flight ends here, from the state ``x`` and the last ``advance`` output:
    CRASH_NONE (0, flying on), CRASH_NOT_FINITE (1), CRASH_TILT (2: cos(tilt) = R_33 below
    ``cos_tilt_max``), CRASH_HEIGHT_ERROR (3: once ``airborne``, |h - h_c| above
    ``max_height_error``, m), CRASH_HARD_CONTACT (4: ground contact faster than
    ``max_touchdown_speed``, m/s)."""
    for v in x:
        if not math.isfinite(v):
            return CRASH_NOT_FINITE
    if 1.0 - 2.0 * (x[_QX] ** 2 + x[_QY] ** 2) < cos_tilt_max:   # cos(tilt) = R_33
        return CRASH_TILT
    if airborne and abs(-x[_DOWN] - h_c) > max_height_error:
        return CRASH_HEIGHT_ERROR
    if plant_out[OUT_TOUCHDOWN_SPEED] > max_touchdown_speed:
        return CRASH_HARD_CONTACT
    return CRASH_NONE


def crash_reason(code: int, crit: dict | None = None) -> str:
    """The text of a :func:`crash_code`, in one place: with the scenario's ``metrics`` section
    ``crit``, the limit crossed (the in-process runner's flight record); without it, the plant
    process's stop reason. '' for CRASH_NONE."""
    if code == CRASH_NONE:
        return ""
    if code == CRASH_NOT_FINITE:
        return NOT_FINITE
    if crit is None:                    # the wire's texts (flightstack.mavlink.messages.is_crash_reason)
        return {CRASH_TILT: f"{CRASHED}: tilt", CRASH_HARD_CONTACT: f"{CRASHED}: hard ground contact"}.get(code, CRASHED)
    return {CRASH_TILT: f"tilt beyond {crit['crash_tilt_deg']:g} deg",
            CRASH_HEIGHT_ERROR: f"height error beyond {crit['crash_height_error_m']:g} m",
            CRASH_HARD_CONTACT: f"ground contact faster than {crit['crash_touchdown_speed_m_s']:g} m/s"}[code]


class World:
    """The plant of one scenario (a validated whole scenario, ``sitl.config.load_scenario``),
    ready to fly.

    Attributes
    ----------
    rate_hz, dt_s : control rate, Hz, and period, s; n_ticks : ticks of the flight
    n_sub, dt_plant_s : RK4 steps per tick and their step, s
    plant : sitl.vehicle.PlantParams (the airframe, with what the scenario's ``plant`` section models)
    wind : (n_ticks * n_sub + 1, 3) wind on the plant grid, NED, m/s (seeded by ``scenario.seed``)
    faults : the scenario's fault list; mu_grid : (n_ticks, 4) rotor effectiveness per tick
    x : the initial state (``sitl.vehicle`` layout); out : the ``advance`` output of it (no step)
    """

    def __init__(self, scenario):
        sc = scenario.data["scenario"]
        self.rate_hz = sc["control_rate_hz"]
        self.n_sub = scenario.plant_steps_per_tick
        self.dt_s = 1.0 / self.rate_hz
        self.dt_plant_s = self.dt_s / self.n_sub
        self.n_ticks = int(round(sc["duration_s"] * self.rate_hz))
        self.plant = build_plant_params(scenario.airframe, scenario.data["plant"])
        self.wind = wind_on_grid(np.arange(self.n_ticks * self.n_sub + 1) * self.dt_plant_s, scenario.data["wind"],
                                 np.random.default_rng(sc["seed"]))
        self.faults = scenario.data["faults"]
        self.mu_grid = np.array([effectiveness_at(k * self.dt_s, self.faults) for k in range(self.n_ticks)]) \
            if self.faults else np.ones((self.n_ticks, 4))
        self.x = scenario_initial_state(scenario, self.plant, self.mu_grid[0] if self.n_ticks else np.ones(4))
        self.out = np.zeros(OUT_SIZE)
        advance(self.x, self.x[X_ROTOR_SPEEDS].copy(), self.wind[0:1], np.ones(4), 0, self.dt_plant_s, self.plant, self.out)
