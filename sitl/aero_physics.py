"""The physics-based aerodynamic model of any quadrotor (scenario ``plant.aerodynamics: physics``).

The model family of RotorPy 3 (Folk, Paulos, Kumar 2023; ``rotorpy/vehicles/multirotor.py``,
``Multirotor.compute_body_wrench``), after the map of RotorPy's body FLU to this project's body
FRD (``C = diag(1, -1, -1)``, a proper rotation, so every term keeps its form). Per rotor ``i``
with hub ``r_i`` and speed ``w_i`` in the local air velocity ``V_i = v + Omega x r_i`` (body FRD,
``v`` the velocity relative to the air), all vectors body FRD:

- thrust ``T_i = mu_i (k w_i^2 + k_h (u_i^2 + v_i^2))`` along ``-e_z``: the hover thrust
  coefficient ``k`` (``simple_model.thrust_coeff_k``) plus the translational lift ``k_h``;
- rotor drag (the H-force) and induced inflow ``H_i = -w_i (k_d u_i, k_d v_i, k_z w_i)``, acting at
  the hub;
- blade flapping moment ``M_flap,i = k_flap w_i (V_i x e_z)`` (RotorPy's ``-k_flap w_i (V_i x e_z)``
  in FLU, where ``e_z`` points up);
- reaction torque ``N_i = -SN_i mu_i lambda w_i^2`` about ``e_z`` (``simple_model.torque_coeff_lambda``);
- parasitic frame drag at the centre of mass ``D = -|v| diag(c_D) v``.

Force ``F = sum(T_i (-e_z) + H_i) + D``, moment ``M = sum(r_i x (T_i (-e_z) + H_i) + M_flap,i + N_i
e_z)``. The fault scale ``mu_i`` scales thrust (with its translational lift) and reaction torque,
as in the identified model (``sitl.aero.aero_loads``); the H-force and the flapping moment are not
scaled. Every coefficient 0 turns its term off; all of them 0 is the controllers' hover model
(Eq. 34). Not in this model (RotorPy lacks them too): the rotors' gyroscopic moment and spin-up
torque are the plant's (``sitl.vehicle``), switched by ``plant.gyroscopic_moment`` and
``plant.spin_up_torque``.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = ["PhysicsParams", "build_physics_params", "physics_loads"]


class PhysicsParams(NamedTuple):
    """Coefficients of the physics-based model (SI units, body FRD)."""

    rotor_pos: np.ndarray      # (4, 3) hub positions, m
    sn: np.ndarray             # (4,) SN_i
    k_thrust: float            # k, N/(rad/s)^2
    lambda_torque: float       # lambda, N m/(rad/s)^2
    k_d: float                 # rotor drag, N/((rad/s)(m/s))
    k_z: float                 # induced inflow, N/((rad/s)(m/s))
    k_h: float                 # translational lift, N/(m/s)^2
    k_flap: float              # flapping moment, N m/((rad/s)(m/s))
    c_d: np.ndarray            # (3,) frame drag per body axis, N/(m/s)^2


def build_physics_params(airframe: dict) -> PhysicsParams:
    """:class:`PhysicsParams` from a validated airframe file (its ``aero_physics`` section, its
    ``simple_model`` thrust and torque coefficients and its hub positions)."""
    af, sm, ph = airframe["airframe"], airframe["simple_model"], airframe["aero_physics"]
    return PhysicsParams(
        rotor_pos=np.ascontiguousarray(af["rotor_positions_m"], dtype=float),
        sn=np.ascontiguousarray(af["spin_sign"], dtype=float),
        k_thrust=float(sm["thrust_coeff_k"]), lambda_torque=float(sm["torque_coeff_lambda"]),
        k_d=float(ph["rotor_drag_k_d"]), k_z=float(ph["induced_inflow_k_z"]),
        k_h=float(ph["translational_lift_k_h"]), k_flap=float(ph["flapping_k_flap"]),
        c_d=np.ascontiguousarray(ph["frame_drag_c_d"], dtype=float))


@njit(cache=True, error_model="numpy")
def physics_loads(v_air, omega, w_rot, effectiveness, p, force, moment, thrusts):
    """Aerodynamic force and moment of rotors plus frame (the module docstring's equations).

    Parameters
    ----------
    v_air : (3,) velocity of the body relative to the air, body FRD, m/s
    omega : (3,) body rates p, q, r, rad/s
    w_rot : (4,) rotor speeds, rad/s
    effectiveness : (4,) fault scale mu_i of T_i and N_i
    p : PhysicsParams
    force, moment : (3,) outputs, N and N m, body FRD
    thrusts : (4,) output, T_i in N (after the fault scale)
    """
    fx = 0.0
    fy = 0.0
    fz = 0.0
    mx = 0.0
    my = 0.0
    mz = 0.0
    for i in range(4):
        rx, ry, rz = p.rotor_pos[i, 0], p.rotor_pos[i, 1], p.rotor_pos[i, 2]
        # local air velocity V_i = v + Omega x r_i
        ui = v_air[0] + omega[1] * rz - omega[2] * ry
        vi = v_air[1] + omega[2] * rx - omega[0] * rz
        wi = v_air[2] + omega[0] * ry - omega[1] * rx
        w = w_rot[i]
        ti = effectiveness[i] * (p.k_thrust * w * w + p.k_h * (ui * ui + vi * vi))
        hx = -w * p.k_d * ui
        hy = -w * p.k_d * vi
        hz = -w * p.k_z * wi
        # force on the hub (hx, hy, hz - T_i), its moment r_i x F_i
        gx, gy, gz = hx, hy, hz - ti
        mx += ry * gz - rz * gy
        my += rz * gx - rx * gz
        mz += rx * gy - ry * gx
        # flapping moment k_flap w_i (V_i x e_z) = k_flap w_i (v_i, -u_i, 0), reaction torque
        mx += p.k_flap * w * vi
        my -= p.k_flap * w * ui
        mz -= p.sn[i] * effectiveness[i] * p.lambda_torque * w * w
        thrusts[i] = ti
        fx += gx
        fy += gy
        fz += gz
    speed = math.sqrt(v_air[0] * v_air[0] + v_air[1] * v_air[1] + v_air[2] * v_air[2])
    force[0] = fx - speed * p.c_d[0] * v_air[0]
    force[1] = fy - speed * p.c_d[1] * v_air[1]
    force[2] = fz - speed * p.c_d[2] * v_air[2]
    moment[0] = mx
    moment[1] = my
    moment[2] = mz
