"""The measured state an INDI increment starts from: ``Omega_dot_0``, ``T_0/m`` and ``u0``.

Eq. (13) subtracts ``y_dot_0 = [Omega_dot_0; T_0/m]`` and Eq. (19) adds the increment to ``u0``,
the rotor input of the same instant. With the wash-out source (Sec. 5; ``indi_practice.md``)
``Omega_dot_0`` is the backward difference of the filtered gyro rate, and the same filter runs
on ``T/m`` and on ``u = w^2`` (:mod:`flightstack.estimation.washout`), so the three carry the same
delay (synchronisation). ``washout_unsynchronised`` filters ``Omega_dot_0`` and ``T_0/m`` alike
but takes the unfiltered input for ``u0`` (no synchronisation). The ideal source takes the true
angular acceleration and the unfiltered input (noise-free simulation only).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from flightstack.estimation.measurement import MEAS_OMEGA_DOT, MEAS_RATES, MEAS_ROTOR_SPEEDS, MEAS_THRUST_PER_MASS
from flightstack.estimation.washout import filter_reset, filter_step

__all__ = ["indi_references", "SOURCES", "SOURCE_IDEAL", "SOURCE_WASHOUT", "SOURCE_WASHOUT_UNSYNCHRONISED"]

SOURCE_IDEAL, SOURCE_WASHOUT, SOURCE_WASHOUT_UNSYNCHRONISED = 0, 1, 2
#: the controller file's ``estimation.angular_acceleration`` -> its code
SOURCES = {"ideal": SOURCE_IDEAL, "washout": SOURCE_WASHOUT, "washout_unsynchronised": SOURCE_WASHOUT_UNSYNCHRONISED}


@njit(cache=True, inline="always")
def indi_references(meas, washout, coef, filt, rate_prev, first, dt, omega_dot0, u0):
    """``Omega_dot_0`` (3,, rad/s^2) and ``u0`` (4,, (rad/s)^2) into the given arrays; returns
    ``T_0/m`` (m/s^2).

    Parameters
    ----------
    meas : (MEAS_SIZE,) the measurement vector (``flightstack.estimation.measurement``: the
        rates, T/m and rotor speeds are filtered; the ideal angular acceleration is read when
        ``washout`` is 0)
    washout : SOURCE_WASHOUT (1) wash-out filter with synchronised input, SOURCE_WASHOUT_UNSYNCHRONISED
        (2) the filter on the rates and T/m and the unfiltered input as ``u0``, SOURCE_IDEAL (0)
        ideal sources
    coef : (5,) filter coefficients; filt : (8, 4) filter bank state (p, q, r, T/m, u_1..u_4)
    rate_prev : (3,) the previous filtered rate; first : the first tick (the filter starts at rest)
    dt : tick period, s
    """
    raw = np.empty(8)
    for i in range(3):
        raw[i] = meas[MEAS_RATES.start + i]
    raw[3] = meas[MEAS_THRUST_PER_MASS]
    for i in range(4):
        w = meas[MEAS_ROTOR_SPEEDS.start + i]
        raw[4 + i] = w * w
    if washout != SOURCE_IDEAL:
        if first:
            filter_reset(filt, raw)
            rate_prev[:] = raw[0:3]
        y = np.empty(8)
        filter_step(coef, filt, raw, y)
        for i in range(3):
            omega_dot0[i] = (y[i] - rate_prev[i]) / dt
            rate_prev[i] = y[i]
        u0[:] = y[4:8] if washout == SOURCE_WASHOUT else raw[4:8]
        return y[3]
    for i in range(3):
        omega_dot0[i] = meas[MEAS_OMEGA_DOT.start + i]
    u0[:] = raw[4:8]
    return raw[3]
