"""``sitl airframe check FILE``: what an airframe file gives before it flies.

The hover speeds, the thrust-to-weight ratio, the controllers' ``G_m`` (Eq. 34) and its condition
number, and for 25 % and 50 % loss of effectiveness on each rotor whether a hover trim exists
inside the rotor speed limits (``G_m diag(mu) u = [0, 0, 0, m g]``: no moment about any axis, yaw
included) with its speed margins. The trims use the plant's hover coefficients (the identified
model's ``Ct(0)``, ``Cq(0)`` with ``plant.aerodynamics: identified``, else ``simple_model``'s),
and the report says when they differ from the controllers' ``simple_model`` by more than
:data:`COEFFICIENT_MISMATCH`. A file the plant or the controllers cannot use (singular ``G_m``,
no nominal trim, negative mass, inertia not positive definite, two geometries that disagree)
is refused by the loader (``flightstack.config.check_airframe``) with one line naming the key.
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.config import load_airframe
from flightstack.control.model import effectiveness_matrix, hover_trim
from flightstack.frames import RPM_TO_RAD_S
from flightstack.schema import ParamError, resolve
from sitl.aero import build_aero_params, hover_coefficients

__all__ = ["airframe_report", "format_report", "plant_linearisation", "LOSSES", "COEFFICIENT_MISMATCH"]

LOSSES = (0.25, 0.5)               #: the loss of effectiveness checked on each rotor
COEFFICIENT_MISMATCH = 0.10        #: relative difference of plant and controller k or lambda worth a word
TIGHT_MARGIN = 0.05                #: a trim with less than this fraction of the maximum speed left is worth a word


def plant_linearisation(plant, effectiveness=np.ones(4), relative_step: float = 1e-4) -> np.ndarray:
    """The plant's G1 at hover (4, 4): d[p_dot, q_dot, r_dot, T/m] / d(w_i^2) at the hover trim in
    still air (``sitl.vehicle.hover_trim_speeds``), by central differences of the plant's own
    right-hand side (``sitl.vehicle.derivative``), rotor commands moved with the speeds (no
    spin-up torque). The reference of ``fsa identify``; ``T/m`` is the specific thrust ``-f_z``."""
    from sitl.vehicle import (DERIVATIVE_SIZE, SCRATCH_SIZE, X_RATES, X_ROTOR_SPEEDS, X_VELOCITY, derivative,
                              hover_trim_speeds, initial_state)
    mu = np.asarray(effectiveness, dtype=float)
    w0 = hover_trim_speeds(plant, mu)
    x0 = initial_state(plant, on_ground=False, position_ned_m=(0.0, 0.0, -10.0))
    dx, thr, scratch = np.zeros(DERIVATIVE_SIZE), np.zeros(4), np.zeros(SCRATCH_SIZE)

    def outputs(w):
        x = x0.copy()
        x[X_ROTOR_SPEEDS] = w
        derivative(x, w, np.zeros(3), mu, plant, dx, thr, scratch)
        omega_dot, a_down = dx[X_RATES], dx[X_VELOCITY][2]
        return np.array([omega_dot[0], omega_dot[1], omega_dot[2], -(a_down - plant.gravity)])  # level: f_z = a_z - g

    g1 = np.empty((4, 4))
    for i in range(4):
        du = relative_step * w0[i] ** 2
        wp, wm = w0.copy(), w0.copy()
        wp[i] = math.sqrt(w0[i] ** 2 + du)
        wm[i] = math.sqrt(w0[i] ** 2 - du)
        g1[:, i] = (outputs(wp) - outputs(wm)) / (2.0 * du)
    return g1


def airframe_report(name_or_path, aerodynamics: str | None = None) -> dict:
    """The check of one airframe file (a path or a name in ``params/airframes``) as a dict.

    ``aerodynamics``: the plant model whose hover coefficients the trims use; default
    ``identified`` for a file with an ``aero_model`` section, else ``physics``.
    """
    path = resolve(name_or_path, "airframes")
    af = load_airframe(path)
    a, sm, act = af["airframe"], af["simple_model"], af["actuator"]
    if aerodynamics is None:
        aerodynamics = "identified" if af["aero_model"] is not None else "physics"
    if aerodynamics == "identified" and af["aero_model"] is None:
        raise ParamError(str(path), "aero_model", "an aero_model section for --aerodynamics identified", "missing section")
    k_plant, lam_plant = hover_coefficients(build_aero_params(af, aerodynamics))
    if not (k_plant > 0.0 and lam_plant > 0.0):
        raise ParamError(str(path), "aero_model.k_Ct0" if k_plant <= 0.0 else "aero_model.k_Cq0",
                         "an identified model with positive hover thrust and torque coefficients (no trim)",
                         f"k {k_plant:.3g}, lambda {lam_plant:.3g}")
    k_ctrl, lam_ctrl = sm["thrust_coeff_k"], sm["torque_coeff_lambda"]
    weight = a["mass_kg"] * af["environment"]["gravity_m_s2"]
    w_min, w_max = act["min_speed_rpm"] * RPM_TO_RAD_S, act["max_speed_rpm"] * RPM_TO_RAD_S
    gm_ctrl = effectiveness_matrix(a["rotor_positions_m"], a["spin_sign"], k_ctrl, lam_ctrl)
    gm_plant = effectiveness_matrix(a["rotor_positions_m"], a["spin_sign"], k_plant, lam_plant)

    def trim(mu):
        u = hover_trim(gm_plant, weight, mu)
        w = np.sqrt(np.maximum(u, 0.0))
        ok = bool(np.all(u >= 0.0) and np.all(w <= w_max) and np.all(w >= w_min))
        return {"effectiveness": [float(v) for v in mu], "speeds_rad_s": [float(v) for v in w],
                "exists": ok, "margin_to_max_rad_s": float(w_max - w.max()),
                "margin_to_min_rad_s": float(w.min() - w_min)}

    nominal = trim(np.ones(4))
    faults = []
    for loss in LOSSES:
        for i in range(4):
            mu = np.ones(4)
            mu[i] = 1.0 - loss
            faults.append(dict(trim(mu), rotor=i + 1, loss=loss))
    notes = []
    for what, plant_v, ctrl_v in (("thrust coefficient k", k_plant, k_ctrl), ("torque coefficient lambda", lam_plant, lam_ctrl)):
        if abs(plant_v / ctrl_v - 1.0) > COEFFICIENT_MISMATCH:
            notes.append(f"the plant's hover {what} ({aerodynamics}: {plant_v:.4g}) is {plant_v / ctrl_v:.3g} times "
                         f"simple_model's ({ctrl_v:.4g}) that the controllers assume")
    for f in faults:
        if f["exists"] and f["margin_to_max_rad_s"] < TIGHT_MARGIN * w_max:
            notes.append(f"rotor {f['rotor']} at {100 * (1 - f['loss']):.0f} %: the trim needs "
                         f"{max(f['speeds_rad_s']):.0f} of {w_max:.0f} rad/s, {f['margin_to_max_rad_s']:.0f} rad/s "
                         "left to control with")
        if not f["exists"]:
            notes.append(f"no hover trim within the speed limits with rotor {f['rotor']} at {100 * (1 - f['loss']):.0f} %"
                         f" (it would need {max(f['speeds_rad_s']):.0f} of {w_max:.0f} rad/s)")
    return {
        "file": str(path), "aerodynamics": aerodynamics, "mass_kg": a["mass_kg"], "weight_n": weight,
        "speed_limits_rad_s": [w_min, w_max], "k_plant": k_plant, "lambda_plant": lam_plant,
        "k_controllers": k_ctrl, "lambda_controllers": lam_ctrl,
        "hover_speeds_rad_s": nominal["speeds_rad_s"], "hover_margin_to_max_rad_s": nominal["margin_to_max_rad_s"],
        "thrust_to_weight": float(k_plant * w_max ** 2 * 4 / weight),
        "g_m": gm_ctrl.tolist(), "g_m_condition": float(np.linalg.cond(gm_ctrl)),
        "fault_trims": faults, "notes": notes,
    }


def format_report(r: dict) -> str:
    """The text ``sitl airframe check`` prints of :func:`airframe_report`."""
    w_min, w_max = r["speed_limits_rad_s"]
    hover = r["hover_speeds_rad_s"]
    rpm = [w / RPM_TO_RAD_S for w in hover]
    lines = [
        f"airframe {r['file']}  (plant aerodynamics: {r['aerodynamics']})",
        f"mass {r['mass_kg']:g} kg, weight {r['weight_n']:.4g} N; rotor speed limits {w_min:.0f} .. {w_max:.0f} rad/s",
        "hover speeds [rad/s]: " + ", ".join(f"{w:.1f}" for w in hover)
        + "  (" + ", ".join(f"{v:.0f}" for v in rpm) + " rpm); "
        + f"{100 * max(hover) / w_max:.0f} % of the maximum, margin {r['hover_margin_to_max_rad_s']:.0f} rad/s",
        f"thrust-to-weight {r['thrust_to_weight']:.3g}",
        f"k {r['k_plant']:.4g} N/(rad/s)^2, lambda {r['lambda_plant']:.4g} N m/(rad/s)^2 (plant); "
        f"{r['k_controllers']:.4g}, {r['lambda_controllers']:.4g} (controllers, simple_model)",
        "G_m (Eq. 34; rows Mx, My, Mz [N m], T [N] per (rad/s)^2, columns rotors 1-4):",
    ]
    lines += ["  [" + "  ".join(f"{v:+.4e}" for v in row) + "]" for row in r["g_m"]]
    lines.append(f"condition number of G_m: {r['g_m_condition']:.4g}")
    lines.append("hover trim with one rotor damaged (G_m diag(mu) u = [0, 0, 0, m g]):")
    for f in r["fault_trims"]:
        speeds = ", ".join(f"{w:.0f}" for w in f["speeds_rad_s"])
        verdict = (f"trim, margin {f['margin_to_max_rad_s']:.0f} rad/s to the maximum" if f["exists"]
                   else "NO TRIM within the speed limits")
        lines.append(f"  rotor {f['rotor']} at {100 * (1 - f['loss']):3.0f} %: speeds {speeds} rad/s: {verdict}")
    lines += [f"note: {n}" for n in r["notes"]]
    return "\n".join(lines)


def _cmd_check(args) -> int:
    r = airframe_report(args.file, args.aerodynamics)
    if args.json:
        import json
        print(json.dumps(r, indent=2))
    else:
        print(format_report(r))
    return 0


def add_parsers(sub) -> None:
    """``sitl airframe check FILE [--aerodynamics A] [--json]``."""
    a = sub.add_parser("airframe", help="airframe files: 'airframe check FILE' (hover, thrust-to-weight, G_m, "
                                         "fault trims)")
    asub = a.add_subparsers(dest="airframe_command", required=True)
    c = asub.add_parser("check", help="hover speeds, thrust-to-weight, G_m and its condition number, trims "
                                      "with 25 %% and 50 %% loss on each rotor, speed margins")
    c.add_argument("file", help="airframe name in params/airframes or a YAML path")
    c.add_argument("--aerodynamics", choices=("identified", "hover", "physics"),
                   help="the plant model of the trims (default: identified with an aero_model section, else physics)")
    c.add_argument("--json", action="store_true", help="the report as JSON")
    c.set_defaults(func=_cmd_check)

