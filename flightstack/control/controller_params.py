"""The typed parameters of one controller (:class:`ControllerParams`, what a step reads) and how
they are built from a validated controller file and the airframe: gains, the controllers' model
(``I_bar`` with its uncertainty, ``G_m`` and ``G_bar`` of ``flightstack.control.model``), the
rotor limits and the wash-out filter.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flightstack.control.model import effectiveness_matrix
from flightstack.estimation.angular_acceleration import SOURCES
from flightstack.estimation.washout import butterworth2_coefficients
from flightstack.frames import RPM_TO_RAD_S
from flightstack.params import ParamError

__all__ = ["LAW_NDI_SMC", "LAW_INDI_SMC", "LAW_INDI", "LAW_CODES", "ControllerParams", "build_controller_params"]

LAW_NDI_SMC, LAW_INDI_SMC, LAW_INDI = 0, 1, 2
LAW_CODES = {"ndi-smc": LAW_NDI_SMC, "indi-smc": LAW_INDI_SMC, "indi": LAW_INDI}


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
    controller, airframe : dict, validated (``flightstack.params``)
    control_rate_hz : float
    inertia_scale : float, I_bar = inertia_scale * plant inertia (model uncertainty)
    ks_override : (4,) array, optional, replaces the file's K_s
    """
    law = LAW_CODES[controller["controller"]["type"]]
    il, ol, est = controller["inner_loop"], controller["outer_loop"], controller["estimation"]
    if law != LAW_INDI:
        for key in ("k_sigma", "k_s", "tau_s"):
            if il[key] is None:
                raise ParamError("<controller>", f"inner_loop.{key}",
                                 f"a list of 4 numbers for a {controller['controller']['type']} controller",
                                 "missing value")
    zeros = np.zeros(4)
    k_s = np.array(ks_override, dtype=float) if ks_override is not None else il["k_s"]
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
        law=law, dt=dt, k_c=np.array(il["k_c"], dtype=float),
        k_sigma=np.array(il["k_sigma"] if il["k_sigma"] is not None else zeros, dtype=float),
        k_s=np.array(k_s if k_s is not None else zeros, dtype=float),
        tau_s=np.array(il["tau_s"] if il["tau_s"] is not None else np.ones(4), dtype=float),
        rate_cmd_derivative=1 if il["rate_command_derivative"] == "backward_difference" else 0,
        k_att=np.array(ol["k_att"], dtype=float), k_height=np.array([ol["k_p"], ol["k_d"]]),
        min_tilt_cos=ol["min_tilt_cos"], inertia=np.ascontiguousarray(inertia),
        inertia_inv=np.ascontiguousarray(np.linalg.inv(inertia)), mass=mass,
        gravity=airframe["environment"]["gravity_m_s2"], g_m=gm, g_bar=np.ascontiguousarray(g_bar),
        g_bar_inv=np.ascontiguousarray(np.linalg.inv(g_bar)),
        u_min=(act["min_speed_rpm"] * RPM_TO_RAD_S) ** 2, u_max=(act["max_speed_rpm"] * RPM_TO_RAD_S) ** 2,
        washout=SOURCES[est["angular_acceleration"]],
        filter_coef=butterworth2_coefficients(est["washout_cutoff_hz"], control_rate_hz))
