"""The plant process's compiled tick and its history, ``plant_history.npz``: one row of truth
per tick, laid out by name.

:data:`HISTORY_ORDER` is the one list of the row's fields; every column (:data:`HISTORY_LAYOUT`)
follows from it, for :func:`plant_tick`, which writes a row, and for the file's arrays, read back
by name (``sitl.plant_process``).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from flightstack.frames import quat_to_euler
from sitl.vehicle import OUT_TOUCHDOWN_SPEED, X_POSITION, X_QUATERNION, X_RATES, X_ROTOR_SPEEDS, X_VELOCITY, advance
from sitl.world import crash_code

__all__ = ["HISTORY_ORDER", "HISTORY_LAYOUT", "HISTORY_WIDTH", "plant_tick"]

#: the row, one a tick, in its order: (name, size); a size-1 field is a
#: column, the others slices; every offset follows from this order
HISTORY_ORDER = (("t_s", 1), ("position_ned_m", 3), ("velocity_ned_m_s", 3), ("euler_rad", 3), ("rates_rad_s", 3),
                 ("rotor_speed_rad_s", 4), ("w_cmd", 4), ("effectiveness_rotor3", 1), ("wind_x_m_s", 1))


def _history_layout() -> dict:
    out, at = {}, 0
    for name, size in HISTORY_ORDER:
        out[name] = at if size == 1 else slice(at, at + size)
        at += size
    return out


#: name -> column (int) or columns (slice) of the history row
HISTORY_LAYOUT = _history_layout()
HISTORY_WIDTH = sum(size for _, size in HISTORY_ORDER)
H_T, H_POS, H_VEL, H_EULER, H_RATES, H_ROTORS, H_W_CMD, H_MU3, H_WIND_X = (
    HISTORY_LAYOUT[name] for name, _ in HISTORY_ORDER)
_ROTOR3 = 2          # the effectiveness logged: rotor 3's (the faulted rotor of the flight tests)


@njit(cache=True)
def plant_tick(hist, k, dt, x, w_cmd, wind, mu_grid, n_sub, dt_plant, plant, out, h_c, limits, airborne, stats):
    """Tick ``k`` of the plant, compiled: its row of ``plant_history.npz`` (:data:`HISTORY_LAYOUT`), the plant over one control period with the command in force
    (``sitl.vehicle.advance``), the crash check (``sitl.world.crash_code``; ``limits``: cos of
    the tilt limit, touchdown speed limit). ``stats[0]``: the largest touchdown speed so far.
    Returns the crash code (0: flying on)."""
    row = hist[k]
    row[H_T] = k * dt
    row[H_POS] = x[X_POSITION]
    row[H_VEL] = x[X_VELOCITY]
    e = np.empty(3)
    quat_to_euler(x[X_QUATERNION], e)
    row[H_EULER] = e
    row[H_RATES] = x[X_RATES]
    row[H_ROTORS] = x[X_ROTOR_SPEEDS]
    row[H_W_CMD] = w_cmd
    mu = mu_grid[k]
    row[H_MU3] = mu[_ROTOR3]
    row[H_WIND_X] = wind[k * n_sub, 0]
    advance(x, w_cmd, wind[k * n_sub:(k + 1) * n_sub + 1], mu, n_sub, dt_plant, plant, out)
    stats[0] = max(stats[0], out[OUT_TOUCHDOWN_SPEED])
    return crash_code(x, out, h_c, limits[0], 1e9, limits[1], airborne)
