"""The controllers' simplified model (Eqs. 34, 35).

The paper's controllers (Sec. 4) know no aerodynamics, no gyroscopic or spin-up terms, an
inertia ``I_bar`` (70 % of the plant's in the Sec. 4 scenarios) and a constant effectiveness
``G_m`` at hover (Eq. 34), unchanged by faults. The inner-loop dynamics of Eq. (35) are then

    d/dt [Omega; x4] = f_bar(Omega) + G_bar u,   u = w^2,  x4 = integral of T/m,
    f_bar = [-I_bar^-1 (Omega x I_bar Omega); 0],   G_bar = blockdiag(I_bar^-1, 1/m) G_m.

``G_m`` is built from the same rotor geometry the plant uses (paper_errata.md: the printed roll
row of Eq. (34) has the opposite sign): roll arm ``-y_i``, pitch arm ``+x_i``, yaw ``-SN_i``
(the identified Cq is negative at hover, so rotor i's reactive torque has sign ``-SN_i``).
"""
from __future__ import annotations

import numpy as np
from numba import njit


__all__ = ["effectiveness_matrix", "hover_trim", "f_bar"]

def effectiveness_matrix(rotor_positions_m: np.ndarray, spin_sign: np.ndarray,
                         k_thrust: float, lambda_torque: float) -> np.ndarray:
    """``G_m`` (4, 4) of Eq. (34) from the rotor geometry: rows Mx, My, Mz (N m), T (N).

    Parameters
    ----------
    rotor_positions_m : (4, 3) hub positions, body FRD, m
    spin_sign : (4,) SN_i of the identified model
    k_thrust : float, N/(rad/s)^2;  lambda_torque : float, N m/(rad/s)^2
    """
    pos = np.asarray(rotor_positions_m, dtype=float)
    gm = np.empty((4, 4))
    gm[0] = -pos[:, 1] * k_thrust           # roll: r x (-T e_z) -> -y T
    gm[1] = pos[:, 0] * k_thrust            # pitch: +x T
    gm[2] = -np.asarray(spin_sign) * lambda_torque   # yaw reaction, sign -SN_i
    gm[3] = k_thrust
    return gm


def hover_trim(gm: np.ndarray, weight_n: float, effectiveness=np.ones(4)) -> np.ndarray:
    """Squared rotor speeds ``u`` (4,), (rad/s)^2, of the hover trim ``G_m diag(mu) u = [0, 0, 0, m g]``:
    no moment about any axis (yaw included), thrust the weight. A component below 0 means no
    trim exists with the rotors turning one way; LinAlgError for a singular ``G_m diag(mu)``."""
    return np.linalg.solve(np.asarray(gm, float) * np.asarray(effectiveness, float), [0.0, 0.0, 0.0, weight_n])


@njit(cache=True)
def f_bar(omega, inertia, inertia_inv, out):
    """Nominal drift of Eq. (35) without aerodynamics: out (4,) = [-I_bar^-1 (Omega x I_bar Omega); 0]
    (``omega`` (3,) rad/s; ``inertia`` I_bar and its inverse, (3, 3))."""
    Iw = inertia @ omega
    c = np.array([omega[1] * Iw[2] - omega[2] * Iw[1],
                  omega[2] * Iw[0] - omega[0] * Iw[2],
                  omega[0] * Iw[1] - omega[1] * Iw[0]])
    d = inertia_inv @ c
    out[0] = -d[0]
    out[1] = -d[1]
    out[2] = -d[2]
    out[3] = 0.0
