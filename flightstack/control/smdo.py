"""The sliding mode disturbance observer (SMDO), Eqs. (5), (8) for NDI and (14), (18) for INDI.

The observer is the same for both laws; only ``Psi_bar`` and the input term differ (NDI: Eq. (4)
and ``u``; INDI: Eq. (13) and ``du``; ``flightstack.control.inner``). Its equivalent control
``nu_eq`` estimates the perturbation the inner law then cancels. Channels p, q, r, T/m.

What follows from the observer, for the code outside the tick: ``|nu_eq,i| <= K_s,i`` always
(:func:`nu_eq_bound`, :func:`clip_to_bound`: a preset ``nu_eq`` is kept within it), and the
discrete-time sliding band :func:`sliding_band` (per tick ``s_i`` moves by at most
``(K_s,i + |eps_i|) dt <= 2 K_s,i dt`` while Eq. (8)/(18) holds: ``tools.metrics``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["smdo_switching", "smdo_integrate", "nu_eq_bound", "clip_to_bound", "sliding_band"]


@njit(cache=True, inline="always")
def smdo_switching(sigma, z, k_s, tau_s, dt, s, nu0, nu_eq):
    """Auxiliary variable, switching term and equivalent control of the SMDO.

    ``s = sigma + z`` (Eq. 5 / 14); ``nu0 = K_s sign(s)`` (Eq. 8 / 18); ``nu_eq`` is the
    first-order low-pass of ``nu0`` with time constants ``tau_s`` (exact discretisation over
    ``dt``), so ``|nu_eq_i| <= K_s,i`` always. All (4,), updated in place.
    """
    for i in range(4):
        s[i] = sigma[i] + z[i]
        sg = 1.0 if s[i] > 0.0 else (-1.0 if s[i] < 0.0 else 0.0)
        nu0[i] = k_s[i] * sg
        a = 1.0 - math.exp(-dt / tau_s[i])
        nu_eq[i] += a * (nu0[i] - nu_eq[i])


@njit(cache=True, inline="always")
def smdo_integrate(z, psi_bar, g_bar_times_input, nu0, dt):
    """``z += dt (-Psi_bar + G_bar u_in - nu0)`` (Eq. 5 / 14), forward Euler over one tick.

    ``u_in`` is the input actually applied after saturation (``u`` for NDI, ``u - u0`` for
    INDI), so a saturated rotor is not mistaken for a model perturbation.
    """
    for i in range(4):
        z[i] += dt * (-psi_bar[i] + g_bar_times_input[i] - nu0[i])


def nu_eq_bound(k_s) -> np.ndarray:
    """The bound of ``|nu_eq|`` per channel: ``K_s`` (``nu_eq`` low-passes ``K_s sign(s)``)."""
    return np.abs(np.asarray(k_s, dtype=float))


def clip_to_bound(nu_eq, k_s) -> np.ndarray:
    """``nu_eq`` clipped to ``[-K_s, K_s]`` per channel (a value the observer can hold)."""
    return np.clip(nu_eq, -k_s, k_s)


def sliding_band(ks, factor: float, dt: float) -> np.ndarray:
    """The discrete-time sliding band ``F K_s,i dt`` (module docstring; ``F`` the factor);
    ``ks`` may be (4,) or per tick (n, 4)."""
    return factor * np.asarray(ks, dtype=float) * dt
