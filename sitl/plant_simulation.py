"""The plant process's simulation: the world of the scenario stepped one tick at a time by the
compiled :func:`sitl.plant_history.plant_tick`, with the crash limits and the truth history it
writes (``plant_history.npz``). The plant process (``sitl.plant_process``) owns one; the stack's
answers reach it only through the rotor command ``w_cmd`` and the effectiveness grid ``mu_grid``,
both written in place (``sitl.plant_input``).
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.jit import bound_kernel
from sitl.plant_history import HISTORY_WIDTH, H_T, plant_tick
from sitl.vehicle import X_ON_GROUND, X_ROTOR_SPEEDS
from sitl.world import World, crash_reason

__all__ = ["PlantSimulation"]


class PlantSimulation:
    """The plant of one flight, a tick at a time (``sitl.world.World`` and the compiled tick).

    Parameters
    ----------
    scenario : a validated whole scenario (``sitl.config.load_scenario``): its world, its
        ``commands.height_m`` and the crash criteria of its ``metrics``

    Attributes
    ----------
    rate_hz, dt_s : the control rate, Hz, and period, s; n_ticks : ticks of the flight
    n_sub, dt_plant_s : RK4 steps per tick and their step, s
    plant : ``sitl.vehicle.PlantParams``; wind : (n_ticks * n_sub + 1, 3) wind, NED, m/s
    mu_grid : (n_ticks, 4) rotor effectiveness per tick (faults injected in flight write it)
    x : the plant's state (``sitl.vehicle`` layout); out : the ``advance`` output, both in place
    w_cmd : (4,) the rotor command in force, rad/s: the initial one (idle on the ground, the
        trim in the air) until the stack's answers or the ESC watch write it, in place
    history : (n_ticks, HISTORY_WIDTH) the truth rows (``sitl.plant_history.HISTORY_LAYOUT``),
        NaN for the ticks not flown
    limits : (cos of the crash tilt, the crash touchdown speed, m/s)
    airborne : the vehicle has been off the ground (the crash check's touchdown rule)
    """

    def __init__(self, scenario):
        world = World(scenario)
        self.rate_hz, self.dt_s, self.n_ticks = world.rate_hz, world.dt_s, world.n_ticks
        self.n_sub, self.dt_plant_s = world.n_sub, world.dt_plant_s
        self.plant, self.wind, self.mu_grid = world.plant, world.wind, world.mu_grid
        self.x, self.out = world.x, world.out
        self.w_cmd = self.x[X_ROTOR_SPEEDS].copy()      # the initial command: idle on the ground, trim in the air
        self.history = np.full((self.n_ticks, HISTORY_WIDTH), np.nan)
        crit = scenario.data["metrics"]
        self.limits = np.array([math.cos(math.radians(crit["crash_tilt_deg"])), crit["crash_touchdown_speed_m_s"]])
        self.airborne = False
        self._h_c = float(scenario.data["commands"]["height_m"])
        self._stats = np.zeros(1)              # the largest touchdown speed, m/s
        # compiled (or loaded) now and called without per-call type resolution
        self._tick = bound_kernel(plant_tick, np.zeros((1, HISTORY_WIDTH)), 0, self.dt_s, self.x, self.w_cmd, self.wind,
                                  self.mu_grid, self.n_sub, self.dt_plant_s, self.plant, self.out, 0.0, np.zeros(2),
                                  False, self._stats)

    def integrate(self, k: int) -> str:
        """Tick ``k``: its truth row, then the plant over one control period with the command in
        force. Returns the crash's reason (``sitl.world.crash_reason``), or '' (flying on)."""
        code = self._tick(self.history, k, self.dt_s, self.x, self.w_cmd, self.wind, self.mu_grid, self.n_sub,
                          self.dt_plant_s, self.plant, self.out, self._h_c, self.limits, self.airborne, self._stats)
        self.airborne = self.airborne or self.x[X_ON_GROUND] < 0.5
        return crash_reason(code) if code else ""

    def flown(self):
        """The history's rows of the ticks flown, (n, HISTORY_WIDTH) (a view)."""
        return self.history[:int(np.count_nonzero(np.isfinite(self.history[:, H_T])))]

    @property
    def max_touchdown_speed_m_s(self) -> float:
        """The largest touchdown speed so far, m/s."""
        return float(self._stats[0])

    @property
    def landed(self) -> bool:
        """The vehicle is on the ground now."""
        return bool(self.x[X_ON_GROUND] > 0.5)
