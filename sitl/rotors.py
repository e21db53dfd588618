"""Rotor (ESC + motor) dynamics and rotor faults.

Each rotor follows a first-order lag towards its speed command with an acceleration limit
(bebop2_model.md, "Rigid body"); the command is held inside ``[w_min, w_max]`` so the speed
stays there too. Faults scale a rotor's thrust and yaw torque (see :func:`sitl.aero.aero_loads`).
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["rotor_acceleration", "effectiveness_at"]


@njit(cache=True, error_model="numpy")
def rotor_acceleration(w, w_cmd, tau_s, rate_limit, w_min, w_max, out):
    """d w_i / dt of the four rotors, rad/s^2.

    Parameters
    ----------
    w, w_cmd : (4,) rotor speed and speed command, rad/s
    tau_s : float, lag time constant, s (0: no lag, the speeds are set to the command by
        ``sitl.vehicle.advance``, and their derivative here is 0)
    rate_limit : float, |dw/dt| bound, rad/s^2
    w_min, w_max : float, speed limits, rad/s (the command is clipped to them)
    out : (4,) output
    """
    if tau_s <= 0.0:
        out[:] = 0.0
        return
    for i in range(4):
        c = min(max(w_cmd[i], w_min), w_max)
        a = (c - w[i]) / tau_s
        out[i] = min(max(a, -rate_limit), rate_limit)


def effectiveness_at(t_s: float, faults: list[dict]) -> np.ndarray:
    """mu_i (4,) in force at time ``t_s`` for a list of validated fault entries.

    Several faults on one rotor multiply; ``effectiveness = 0`` is the complete loss of a rotor.
    """
    mu = np.ones(4)
    for f in faults:
        if t_s >= f["time_s"]:
            mu[f["rotor"] - 1] *= f["effectiveness"]
    return mu
