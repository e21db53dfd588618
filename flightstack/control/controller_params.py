"""The typed parameters of one controller (:class:`ControllerParams`, what a step reads) and how
they are built from a validated controller file and the airframe: the file's values as
``flightstack.control.tunables`` declares them (gains, the law, the wash-out filter), the
controllers' model (``I_bar`` with its uncertainty, ``G_m`` and ``G_bar`` of
``flightstack.control.model``) and the rotor limits.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flightstack.control.model import effectiveness_matrix
from flightstack.control.laws import LAW_CODES, LAW_INDI, LAW_INDI_SMC, LAW_NDI_SMC, Law
from flightstack.control.tunables import CONTROLLER_VALUES
from flightstack.estimation.washout import butterworth2_coefficients
from flightstack.frames import RPM_TO_RAD_S

__all__ = ["LAW_NDI_SMC", "LAW_INDI_SMC", "LAW_INDI", "LAW_CODES", "ControllerParams", "build_controller_params",
           "file_values"]


class ControllerParams(NamedTuple):
    """Everything a controller step reads. Gains are arrays and may be changed in place.

    Channels of 4-vectors: p, q, r (rad/s), T/m (m/s^2).
    """

    law: int                 # LAW_NDI_SMC | LAW_INDI_SMC | LAW_INDI
    dt: float                # control period, s
    k_c: np.ndarray          # (4,) K_c, Eq. (3), 1/s
    k_sigma: np.ndarray      # (4,) K_sigma, Eqs. (10), (19), 1/s
    k_s: np.ndarray          # (4,) SMDO switching gains K_s, Eqs. (8), (18)
    tau_s: np.ndarray        # (4,) SMDO low-pass time constants, s
    rate_cmd_derivative: int  # 1: backward difference of Omega_c, 0: zero
    k_att: np.ndarray        # (3,) K_att, 1/s
    k_height: np.ndarray     # (2,) K_p (1/s^2), K_d (1/s)
    min_tilt_cos: float      # lower bound on cos(theta) cos(phi) in T_c/m
    inertia: np.ndarray      # (3, 3) I_bar, kg m^2
    inertia_inv: np.ndarray  # (3, 3)
    mass: float              # kg
    gravity: float           # m/s^2
    g_m: np.ndarray          # (4, 4) G_m of Eq. (34): [Mx; My; Mz; T] = G_m w^2
    g_bar: np.ndarray        # (4, 4) blockdiag(I_bar^-1, 1/m) G_m
    g_bar_inv: np.ndarray    # (4, 4)
    u_min: float             # w_min^2, (rad/s)^2
    u_max: float             # w_max^2, (rad/s)^2
    washout: int             # Omega_dot_0 / u0 source (estimation.angular_acceleration.SOURCES): 1 wash-out
                             # filter with synchronised input, 2 wash-out without (u0 unfiltered), 0 ideal
    filter_coef: np.ndarray  # (5,) Butterworth coefficients (see estimation.washout)


def build_controller_params(controller: dict, airframe: dict, control_rate_hz: float,
                            inertia_scale: float = 1.0, ks_override=None) -> ControllerParams:
    """:class:`ControllerParams` from validated controller and airframe files.

    Parameters
    ----------
    controller, airframe : dict, validated (``flightstack.schema``)
    control_rate_hz : float
    inertia_scale : float, I_bar = inertia_scale * plant inertia (model uncertainty)
    ks_override : (4,) array, optional, replaces the file's K_s
    """
    values = file_values(controller)
    if Law(values["law"]).smc:
        for t in CONTROLLER_VALUES:
            if t.if_missing is not None and controller[t.section][t.leaf] is None:
                raise ValueError(f"controller: {t.key} missing for a {controller['controller']['type']} controller "
                                 "(a file checked by flightstack.config has it)")
    if ks_override is not None:
        values["k_s"] = np.array(ks_override, dtype=float)
    af, sm, act = airframe["airframe"], airframe["simple_model"], airframe["actuator"]
    inertia = inertia_scale * np.asarray(af["inertia_kgm2"], dtype=float)
    mass = af["mass_kg"]
    gm = effectiveness_matrix(af["rotor_positions_m"], af["spin_sign"], sm["thrust_coeff_k"],
                              sm["torque_coeff_lambda"])
    scale = np.zeros((4, 4))
    scale[:3, :3] = np.linalg.inv(inertia)
    scale[3, 3] = 1.0 / mass
    g_bar = scale @ gm
    dt = 1.0 / control_rate_hz
    return ControllerParams(
        **values, dt=dt, inertia=np.ascontiguousarray(inertia),
        inertia_inv=np.ascontiguousarray(np.linalg.inv(inertia)), mass=mass,
        gravity=airframe["environment"]["gravity_m_s2"], g_m=gm, g_bar=np.ascontiguousarray(g_bar),
        g_bar_inv=np.ascontiguousarray(np.linalg.inv(g_bar)),
        u_min=(act["min_speed_rpm"] * RPM_TO_RAD_S) ** 2, u_max=(act["max_speed_rpm"] * RPM_TO_RAD_S) ** 2,
        filter_coef=butterworth2_coefficients(controller["estimation"]["washout_cutoff_hz"], control_rate_hz))


def file_values(controller: dict) -> dict:
    """The ControllerParams fields that a controller file's values fill (the wash-out filter
    aside, it needs the control rate), by the stores of ``flightstack.control.tunables``."""
    out = {}
    for t in CONTROLLER_VALUES:
        v = controller[t.section][t.leaf]
        if t.store == "array":
            out[t.field] = np.array(v if v is not None else t.if_missing, dtype=float)
        elif t.store == "element":
            out.setdefault(t.field, {})[t.element] = v
        elif t.store == "scalar":
            out[t.field] = v
        elif t.store == "code":
            out[t.field] = t.codes[v]
    for name, parts in list(out.items()):
        if isinstance(parts, dict):
            out[name] = np.array([parts[i] for i in range(len(parts))])
    return out
