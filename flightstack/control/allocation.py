"""Allocation of the control variable ``u = w^2`` to rotor-speed commands ``sqrt(u)``.

Saturation: each rotor's ``u_i`` is clipped independently to ``[w_min^2, w_max^2]`` (no
re-distribution between rotors or axes). The clipped value is what the rotors are commanded
and what the SMDO integrates (``flightstack.control.smdo.smdo_integrate``); the number of
clipped rotors is reported per tick so that saturation time can be measured.
"""
from __future__ import annotations

import math

from numba import njit

__all__ = ["allocate"]


@njit(cache=True, inline="always")
def allocate(u_cmd, u_min, u_max, u_applied, w_cmd, saturated):
    """Clip ``u_cmd`` (4,) to the rotor limits; fill ``u_applied``, ``w_cmd`` (rad/s) and
    ``saturated`` (+1 at the upper limit, -1 at the lower, 0 inside)."""
    for i in range(4):
        u = u_cmd[i]
        if u >= u_max:
            u = u_max
            saturated[i] = 1.0
        elif u <= u_min:
            u = u_min
            saturated[i] = -1.0
        else:
            saturated[i] = 0.0
        u_applied[i] = u
        w_cmd[i] = math.sqrt(u)
