"""The identified Bebop 2 aerodynamic model (Sun & de Visser, RA-L 2019).

Implements ``../shared/reference/bebop2_model.md`` term by term. All vectors in body FRD axes.
The kernels are compiled with numba; they take an :class:`AeroParams` named tuple.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = ["AeroParams", "build_aero_params", "thrust_coefficient_regressor", "rotor_coefficients",
           "aero_loads", "hover_coefficients", "without_rotor_inplane_moments", "as_hover_model", "AERODYNAMICS"]

#: the plant's aerodynamic models (scenario ``plant.aerodynamics``) and their codes in :class:`AeroParams`
#: (``physics``: :mod:`sitl.aero_physics` computes the loads; its AeroParams are the hover model's)
AERODYNAMICS = {"identified": 0, "hover": 1, "physics": 2}


#: the identified model's coefficients of an airframe without one (``aero_model`` left out): the
#: hover model replaces every coefficient but the air density, which only converts k to Ct
_NO_IDENTIFIED_MODEL = {"air_density_kg_m3": 1.225, "advance_ratio_clip": 0.6, "k_Ct0": np.zeros(16),
                        "k_Cq0": np.zeros(16), "k_T0": np.zeros(2), "k_X0": np.zeros(2), "k_Y0": np.zeros(2),
                        "k4": 0.0, "k5": 0.0, "k6": 0.0, "k7": 0.0, "k_L0": np.zeros(6), "k_M0": np.zeros(6),
                        "k_N0": np.zeros(6)}


class AeroParams(NamedTuple):
    """Coefficients of the identified model (arrays float64)."""

    rho: float                 # air density, kg/m^3
    radius: float              # rotor radius R, m
    mu_clip: float             # advance ratio clip
    area_s: float              # reference area S = 4 b l, m^2
    arm_b: float               # |y| of the hubs, m (derived from rotor_pos: flightstack.config.check_airframe)
    arm_l: float               # |x| of the hubs, m (the same)
    rotor_pos: np.ndarray      # (4, 3) hub positions, m
    sn: np.ndarray             # (4,) SN_i
    sl: np.ndarray             # (4,) SL_i = [1, -1, -1, 1] (Bebop 2), -sign(y_i)
    sm: np.ndarray             # (4,) SM_i = [1, 1, -1, -1] (Bebop 2), sign(x_i)
    k_ct: np.ndarray           # (16,)
    k_cq: np.ndarray           # (16,)
    k_t0: np.ndarray           # (2,)
    k_x0: np.ndarray           # (2,)
    k_y0: np.ndarray           # (2,)
    k_inplane: np.ndarray      # (4,) k4, k5, k6, k7
    k_l0: np.ndarray           # (6,)
    k_m0: np.ndarray           # (6,)
    k_n0: np.ndarray           # (6,)
    hover_model: int           # 1: the coefficients are the hover model's (:func:`as_hover_model`), 0: identified
    k_hover: float             # the controllers' thrust coefficient k (``simple_model``), N/(rad/s)^2
    lambda_hover: float        # the controllers' torque coefficient lambda (``simple_model``), N m/(rad/s)^2


def build_aero_params(airframe: dict, aerodynamics: str = "identified", rotor_inplane_moments: bool = True) -> AeroParams:
    """:class:`AeroParams` from a validated airframe file (see ``flightstack.schema``).

    ``aerodynamics``: ``"identified"`` (the Sun & de Visser model) or ``"hover"`` (the
    controllers' simplified model, :func:`as_hover_model`); ``rotor_inplane_moments``: the
    identified model's rotor moments ``L_i``, ``M_i`` (k6, k7 terms) on or off
    (:func:`without_rotor_inplane_moments`). Both switches are coefficients, so
    :func:`aero_loads` evaluates one set of equations whichever model flies.
    """
    af, am, sm = airframe["airframe"], airframe["aero_model"], airframe["simple_model"]
    if am is None:                  # no identified model: only the hover model can be built
        if AERODYNAMICS[aerodynamics] == AERODYNAMICS["identified"]:
            raise ValueError("the identified aerodynamics need the airframe's aero_model section")
        am = _NO_IDENTIFIED_MODEL
    b, l = af["arm_b_m"], af["arm_l_m"]
    pos = np.ascontiguousarray(af["rotor_positions_m"], dtype=float)
    # SL_i, SM_i follow from the hub positions: roll arm -y_i, pitch arm +x_i (r x F with F = -T e_z).
    p = AeroParams(
        rho=am["air_density_kg_m3"], radius=af["rotor_radius_m"], mu_clip=am["advance_ratio_clip"],
        area_s=4.0 * b * l, arm_b=b, arm_l=l, rotor_pos=pos,
        sn=np.ascontiguousarray(af["spin_sign"], dtype=float),
        sl=np.ascontiguousarray(-np.sign(pos[:, 1])), sm=np.ascontiguousarray(np.sign(pos[:, 0])),
        k_ct=np.ascontiguousarray(am["k_Ct0"], dtype=float), k_cq=np.ascontiguousarray(am["k_Cq0"], dtype=float),
        k_t0=np.ascontiguousarray(am["k_T0"], dtype=float), k_x0=np.ascontiguousarray(am["k_X0"], dtype=float),
        k_y0=np.ascontiguousarray(am["k_Y0"], dtype=float),
        k_inplane=np.array([am["k4"], am["k5"], am["k6"], am["k7"]]),
        k_l0=np.ascontiguousarray(am["k_L0"], dtype=float), k_m0=np.ascontiguousarray(am["k_M0"], dtype=float),
        k_n0=np.ascontiguousarray(am["k_N0"], dtype=float),
        hover_model=0, k_hover=float(sm["thrust_coeff_k"]), lambda_hover=float(sm["torque_coeff_lambda"]),
    )
    if not rotor_inplane_moments:
        p = without_rotor_inplane_moments(p)
    return p if AERODYNAMICS[aerodynamics] == AERODYNAMICS["identified"] else as_hover_model(p)


def without_rotor_inplane_moments(p: AeroParams) -> AeroParams:
    """``p`` without the rotor in-plane moments ``L_i``, ``M_i`` (k6 = k7 = 0); the in-plane
    forces (k4, k5) stay."""
    return p._replace(k_inplane=np.array([p.k_inplane[0], p.k_inplane[1], 0.0, 0.0]))


def as_hover_model(p: AeroParams) -> AeroParams:
    """The controllers' hover model (Eq. 34) as coefficients of the identified model's
    equations: ``Ct`` and ``Cq`` constant (``T_i = mu_i k w_i^2``, ``N_i = -SN_i mu_i lambda
    w_i^2``, the sign of the identified reactive torque at hover, with ``p.k_hover``,
    ``p.lambda_hover``), no rotor in-plane force or moment, no airframe force or moment."""
    disk = p.rho * math.pi * p.radius ** 4          # T_i = Ct rho (pi R^2) R^2 w_i^2
    k_ct, k_cq = np.zeros(16), np.zeros(16)
    k_ct[0] = p.k_hover / disk
    k_cq[0] = -p.lambda_hover / (disk * p.radius)
    return p._replace(k_ct=k_ct, k_cq=k_cq, k_t0=np.zeros(2), k_x0=np.zeros(2), k_y0=np.zeros(2),
                      k_inplane=np.zeros(4), k_l0=np.zeros(6), k_m0=np.zeros(6), k_n0=np.zeros(6), hover_model=1)


def hover_coefficients(p: AeroParams) -> tuple:
    """``(k, lambda)``: the plant's thrust and reactive-torque coefficients at hover (advance
    ratio 0), ``T_i = k w_i^2`` (N/(rad/s)^2), ``|N_i| = lambda w_i^2`` (N m/(rad/s)^2), before any
    fault scale: ``Ct(0) rho pi R^4`` and ``|Cq(0)| rho pi R^5`` of the identified model, the
    ``simple_model`` values of the hover model."""
    if p.hover_model:
        return p.k_hover, p.lambda_hover
    return (float(p.k_ct[0]) * p.rho * math.pi * p.radius ** 4,
            abs(float(p.k_cq[0])) * p.rho * math.pi * p.radius ** 5)


@njit(cache=True, error_model="numpy")
def thrust_coefficient_regressor(alpha, mu, out):
    """Fill ``out`` (16,) with P(alpha, mu) in the order of bebop2_model.md."""
    a = alpha
    out[0] = 1.0
    out[1] = mu
    out[2] = mu * mu
    out[3] = mu ** 3
    out[4] = mu ** 4
    out[5] = mu ** 5
    out[6] = mu * a
    out[7] = mu * mu * a
    out[8] = mu ** 3 * a
    out[9] = mu ** 4 * a
    out[10] = mu * a * a
    out[11] = mu * mu * a * a
    out[12] = mu ** 3 * a * a
    out[13] = mu * a ** 3
    out[14] = mu * mu * a ** 3
    out[15] = mu * a ** 4


@njit(cache=True, error_model="numpy")
def rotor_coefficients(alpha, mu, p):
    """(Ct, Cq) of one rotor at disk angle of attack ``alpha`` (rad) and advance ratio ``mu``.

    ``P(alpha, mu) . k`` evaluated without allocating (same order as
    :func:`thrust_coefficient_regressor`).
    """
    a = alpha
    m2 = mu * mu
    m3 = m2 * mu
    m4 = m3 * mu
    a2 = a * a
    a3 = a2 * a
    kt, kq = p.k_ct, p.k_cq
    ct = (kt[0] + kt[1] * mu + kt[2] * m2 + kt[3] * m3 + kt[4] * m4 + kt[5] * m4 * mu
          + kt[6] * mu * a + kt[7] * m2 * a + kt[8] * m3 * a + kt[9] * m4 * a
          + kt[10] * mu * a2 + kt[11] * m2 * a2 + kt[12] * m3 * a2
          + kt[13] * mu * a3 + kt[14] * m2 * a3 + kt[15] * mu * a2 * a2)
    cq = (kq[0] + kq[1] * mu + kq[2] * m2 + kq[3] * m3 + kq[4] * m4 + kq[5] * m4 * mu
          + kq[6] * mu * a + kq[7] * m2 * a + kq[8] * m3 * a + kq[9] * m4 * a
          + kq[10] * mu * a2 + kq[11] * m2 * a2 + kq[12] * m3 * a2
          + kq[13] * mu * a3 + kq[14] * m2 * a3 + kq[15] * mu * a2 * a2)
    return ct, cq


@njit(cache=True, error_model="numpy")
def _sgn(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, error_model="numpy")
def _q6(x1, x2, k):
    """Q(x1, x2) . k with Q = [x1, x1^2, x1 x2, x1^3, x1 x2^2, x1^2 x2]."""
    return (k[0] * x1 + k[1] * x1 * x1 + k[2] * x1 * x2 + k[3] * x1 ** 3
            + k[4] * x1 * x2 * x2 + k[5] * x1 * x1 * x2)


@njit(cache=True, error_model="numpy")
def aero_loads(v_air, omega, w_rot, effectiveness, p, force, moment, thrusts):
    """Aerodynamic force and moment of rotors plus airframe.

    Parameters
    ----------
    v_air : (3,) velocity of the body relative to the air, body FRD, m/s
    omega : (3,) body rates p, q, r, rad/s
    w_rot : (4,) rotor speeds, rad/s (a rotor at <= 1 rad/s counts as stopped)
    effectiveness : (4,) fault scale mu_i applied to T_i and N_i only (the in-plane terms
        X_i..M_i, the airframe terms and the rotor inertia are not scaled)
    p : AeroParams (the identified model's, or the hover model's: :func:`build_aero_params`)
    force, moment : (3,) outputs, N and N m, body FRD
    thrusts : (4,) output, T_i in N (after the fault scale)
    """
    rho, R = p.rho, p.radius
    disk = rho * R * R * math.pi * R * R
    k4, k5, k6, k7 = p.k_inplane[0], p.k_inplane[1], p.k_inplane[2], p.k_inplane[3]
    fx = 0.0
    fy = 0.0
    tsum = 0.0
    mx = 0.0
    my = 0.0
    mz = 0.0
    for i in range(4):
        dx, dy, dz = p.rotor_pos[i, 0], p.rotor_pos[i, 1], p.rotor_pos[i, 2]
        # local air velocity V_i = v + Omega x d_i
        ui = v_air[0] + omega[1] * dz - omega[2] * dy
        vi = v_air[1] + omega[2] * dx - omega[0] * dz
        wi = v_air[2] + omega[0] * dy - omega[1] * dx
        w = w_rot[i]
        if w > 1.0:
            vmag = math.sqrt(ui * ui + vi * vi + wi * wi)
            mu = min(vmag / (w * R), p.mu_clip)
            horiz = math.sqrt(ui * ui + vi * vi)
            alpha = math.atan(wi / horiz) if horiz > 0.0 else 0.0
        else:
            mu = 0.0
            alpha = 0.0
        ct, cq = rotor_coefficients(alpha, mu, p)
        sn = p.sn[i]
        ti = effectiveness[i] * ct * disk * w * w
        ni = effectiveness[i] * sn * cq * disk * R * w * w
        xi = k4 * ui * w + sn * k5 * vi * w
        yi = -sn * k5 * ui * w + k4 * vi * w
        li = sn * k7 * ui * w - k6 * vi * w
        mi = k6 * ui * w + sn * k7 * vi * w
        thrusts[i] = ti
        fx += xi
        fy += yi
        tsum += ti
        # r_i x (X_i, Y_i, -T_i) from the hub position, the one source of the geometry (for the
        # Bebop 2's hubs -y_i = SL_i b, x_i = SM_i l of bebop2_model.md, the same numbers)
        mx += -dy * ti + li - dz * yi
        my += dx * ti + mi + dz * xi
        mz += -dy * xi + dx * yi + ni
    # airframe
    V = math.sqrt(v_air[0] ** 2 + v_air[1] ** 2 + v_air[2] ** 2)
    if V >= 0.01:
        qs = 0.5 * rho * V * V * p.area_s
        ub, vb, wb = v_air[0] / V, v_air[1] / V, v_air[2] / V
        t0 = -qs * _sgn(wb) * (p.k_t0[0] * abs(wb) + p.k_t0[1] * wb * wb)
        x0 = qs * _sgn(ub) * (p.k_x0[0] * abs(ub) + p.k_x0[1] * ub * ub)
        y0 = qs * _sgn(vb) * (p.k_y0[0] * abs(vb) + p.k_y0[1] * vb * vb)
        l0 = qs * _sgn(vb) * _q6(abs(vb), wb, p.k_l0)
        m0 = qs * _sgn(ub) * _q6(abs(ub), wb, p.k_m0)
        n0 = qs * _sgn(vb) * _sgn(ub) * _q6(abs(vb), abs(ub), p.k_n0)
        fx += x0
        fy += y0
        tsum += t0
        mx += l0
        my += m0
        mz += n0
    force[0] = fx
    force[1] = fy
    force[2] = -tsum
    moment[0] = mx
    moment[1] = my
    moment[2] = mz
