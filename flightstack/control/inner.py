"""The inner law, the paper's contribution: the NDI and INDI cores and the SMC/SMDO input.

With the outputs ``y = [Omega; integral of T/m]`` (Sec. 3.3) both laws compute a virtual input

    v = Psi_bar + K_sigma sigma + nu_eq                         (Eqs. 10, 19)

and invert the controllers' model ``G_bar`` (``flightstack.control.model``):

- NDI (Eqs. 4, 10): ``Psi_bar = y_dot_c + K_c e - f_bar(Omega)`` and ``u = G_bar^-1 v``;
- INDI (Eqs. 13, 19): ``Psi_bar' = y_dot_c + K_c e - y_dot_0`` (``y_dot_0`` measured:
  ``flightstack.estimation.angular_acceleration``) and ``u = u0 + G_bar^-1 v``;
- plain INDI: the INDI core without SMC and SMDO (``K_sigma sigma + nu_eq`` = 0).

Channels p, q, r (rad/s^2), T/m (m/s^2); inputs ``u = w^2``, (rad/s)^2.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from flightstack.control.laws import LAW_NDI_SMC
from flightstack.control.model import f_bar

__all__ = ["command_derivative", "psi_bar", "virtual_input", "input_command"]


@njit(cache=True, inline="always")
def command_derivative(omega_c, tc_m, rate_cmd_derivative, omega_c_prev, first, dt, ydot_c):
    """``y_dot_c`` (4,) into ``ydot_c``: the backward difference of ``Omega_c`` (3,, rad/s) when
    ``rate_cmd_derivative`` is 1 (0 on the first tick or when it is 0), and ``T_c/m`` (the
    derivative of its integral); ``omega_c_prev`` (3,) keeps this tick's command."""
    for i in range(3):
        if rate_cmd_derivative == 1 and not first:
            ydot_c[i] = (omega_c[i] - omega_c_prev[i]) / dt
        else:
            ydot_c[i] = 0.0
        omega_c_prev[i] = omega_c[i]
    ydot_c[3] = tc_m


@njit(cache=True, inline="always")
def psi_bar(law, k_c, inertia, inertia_inv, ydot_c, e, rates, omega_dot0, tm0, psi):
    """``Psi_bar`` (4,) into ``psi``: Eq. (4) for NDI (``law`` LAW_NDI_SMC; the model's drift
    ``f_bar`` at the measured ``rates`` with the inertia ``I_bar`` (3, 3)), Eq. (13) for INDI
    (the measured ``Omega_dot_0`` (3,) and ``T_0/m``). ``k_c`` (4,): K_c of Eq. (3)."""
    if law == LAW_NDI_SMC:
        fb = np.empty(4)
        f_bar(rates, inertia, inertia_inv, fb)
        for i in range(4):
            psi[i] = ydot_c[i] + k_c[i] * e[i] - fb[i]
    else:
        for i in range(3):
            psi[i] = ydot_c[i] + k_c[i] * e[i] - omega_dot0[i]
        psi[3] = ydot_c[3] + k_c[3] * e[3] - tm0


@njit(cache=True, inline="always")
def virtual_input(sigma, nu_eq, k_sigma, v_smc):
    """The SMC/SMDO part of ``v`` (4,) into ``v_smc``: ``K_sigma sigma + nu_eq``."""
    for i in range(4):
        v_smc[i] = k_sigma[i] * sigma[i] + nu_eq[i]


@njit(cache=True, inline="always")
def input_command(law, g_bar_inv, psi, v_smc, u0):
    """The rotor input ``u`` (4,) before saturation: ``v = Psi_bar + v_smc``, ``G_bar^-1 v`` for
    NDI (Eq. 10), ``u0 + G_bar^-1 v`` for INDI (Eq. 19); ``g_bar_inv`` (4, 4)."""
    v = psi + v_smc
    u_cmd = g_bar_inv @ v
    if law != LAW_NDI_SMC:
        u_cmd += u0
    return u_cmd
