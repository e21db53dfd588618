"""Sliding mode control: the tracking error of the inner loop and its sliding variable, Eq. (3).

Outputs ``y = [Omega; integral of T/m]``, commands ``y_c = [Omega_c; integral of T_c/m]``
(Sec. 3.3): ``e = y_c - y``, so ``e_4 = integral of (T_c/m - T/m) dt``. The SMC term
``K_sigma sigma`` of the inner law is added in ``flightstack.control.inner``.
"""
from __future__ import annotations

from numba import njit

__all__ = ["tracking_error", "sliding_variable"]


@njit(cache=True, inline="always")
def tracking_error(omega_c, rates, tc_m, t_m, dt, e_thrust, int_e, e):
    """The tick's tracking error ``e`` (4,) (rad/s, m/s) of the body-rate command ``omega_c``
    (3,) and the specific-thrust command ``tc_m`` (m/s^2) against the measured ``rates`` (3,)
    and ``t_m``; ``e_thrust`` (1,) and ``int_e`` (4,), the integrals over ``dt``, advance."""
    for i in range(3):
        e[i] = omega_c[i] - rates[i]
    e_thrust[0] += dt * (tc_m - t_m)
    e[3] = e_thrust[0]
    for i in range(4):
        int_e[i] += dt * e[i]


@njit(cache=True, inline="always")
def sliding_variable(e, int_e, k_c, sigma):
    """Eq. (3): ``sigma = e + K_c int(e) dt`` (all (4,), in place into ``sigma``)."""
    for i in range(4):
        sigma[i] = e[i] + k_c[i] * int_e[i]
