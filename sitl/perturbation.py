"""The perturbation each SMDO must cover, from the plant's truth, and its structural bound.

**The true perturbation** (:func:`true_perturbation`). The SMDO's auxiliary variable obeys
``s_dot = -eps - nu_0`` (Eqs. 6 and 14), with, for the inner-loop outputs ``y = [Omega; int T/m]``,

    eps_ndi  = y_dot - f_bar(Omega) - G_bar u            (Eq. 7, as it enters Eqs. 6 and 9)
    eps_indi = y_dot - y_dot_0 - G_bar (u - u0)          (Eq. 17, as it enters Eq. 14)

(``f_bar``, ``G_bar``: the controllers' model, ``flightstack.control.model``; ``y_dot_0``, ``u0``:
the controller's own Omega_dot_0, T_0/m and u0, ``flightstack.estimation.angular_acceleration``).
The runner computes both for every tick ``k`` from the plant's truth, whichever law flies, with
``y_dot`` the mean over the tick in which ``u_k`` is held (what the discrete observer integrates):
``(Omega_{k+1} - Omega_k) / dt`` for the rates and the mean of ``T/m`` at the tick's two ends
(trapezoid) for the thrust channel. Channels p, q, r (rad/s^2), T/m (m/s^2).

**The structural bound** (:func:`structural_bound`), Eqs. 8 and 18 with the plant's own terms:

- *at trim* (:func:`trim_perturbation`): in steady hover with the rotors' effectiveness ``mu``
  (before and after the fault) the plant needs the input ``u_trim`` that its own hover model
  (``sitl.aero.hover_coefficients``, faults, no wind) turns into ``[0, 0, 0, m g]``; NDI's
  perturbation there is ``[0, 0, 0, g] - G_bar u_trim``, which no flight can avoid: Eq. 8 needs
  ``K_s,i > |eps_ndi,i|`` at least this. INDI's is 0 at trim (``y_dot = y_dot_0``, ``u = u0``);
  Theorem 2's condition is ``||E|| < 1`` with ``E = I - G G_bar^-1`` and ``G`` the plant's static
  effectiveness ``blockdiag(I^-1, 1/m) G_m(mu)``. ``E`` mixes the units of the rate and thrust
  channels, so its induced norms depend on them; reported: the sum of ``|E_ij|`` per row (the
  infinity norm's rows) and the spectral radius (unit-free: the recursion of Eq. 27 with a
  constant ``E`` converges iff it is below 1).
- *over the manoeuvre* (:func:`perturbation_terms`): the terms of Eqs. 7 and 17 evaluated with the
  plant's own model on the flown states. NDI, at each tick start (the plant's right-hand side,
  ``sitl.vehicle.derivative``, with one effect removed at a time): the rotor in-plane moments,
  the rest of the identified aerodynamics beyond the hover model, the rotors' gyroscopic moment,
  their spin-up torque, the rotor lag (``w^2`` against the commanded ``u``) and the effectiveness
  error ``(G_f - G_bar) u`` (inertia error, fault); they add up to NDI's perturbation at that
  instant. INDI: ``(G - G_bar)(u - u0)`` (Eq. 17's ``Delta G Delta u``, with ``G`` as above) and
  the rest, ``y_dot - y_dot_0 - G (u - u0)`` (``delta + Delta d`` and what ``u0`` and
  ``y_dot_0``'s filter, the rotor lag and the spin-up torque add within a tick). The largest
  ``|term|`` summed over the terms bounds the largest ``|eps|``.

**Theorem 2's bound** (:func:`theorem2_bound`), Eqs. 26-31 evaluated on a flight: with the lumped
virtual control as applied, ``v = y_dot - eps_indi`` (Eq. 25; ``y_dot = eps_ndi + f_bar + G_bar
u``), the recursion ``eps(k) = E eps(k-1) - E Delta v(k) + w(k)`` (Eq. 27) leaves ``w = delta +
Delta d`` as its residual (with the measured ``y_dot_0``: also what its filter adds). With ``E``
at the window's trim, ``rho(|E|) < 1`` gives the component-wise ultimate bound ``|eps| <= (I -
|E|)^-1 (|E| max|Delta v| + max|w|)`` (Eq. 31 per channel; with ``||E||_inf = b < 1`` Eq. 31
itself, ``(b max||Delta v|| + max||w||) / (1 - b)`` in the infinity norm, is reported beside).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from flightstack.control.controller_params import ControllerParams
from flightstack.control.laws import Law
from flightstack.control.model import effectiveness_matrix
from flightstack.estimation.angular_acceleration import indi_references
from flightstack.estimation.measurement import (MEAS_OMEGA_DOT, MEAS_RATES, MEAS_ROTOR_SPEEDS, MEAS_SIZE,
                                                MEAS_THRUST_PER_MASS)
from flightstack.frames import euler_to_quat

from sitl.aero import as_hover_model, hover_coefficients, without_rotor_inplane_moments
from sitl.vehicle import (DERIVATIVE_SIZE, SCRATCH_FORCE, SCRATCH_SIZE, STATE_SIZE, X_POSITION, X_QUATERNION, X_RATES,
                          X_ROTOR_SPEEDS, X_VELOCITY, PlantParams, derivative)

__all__ = ["controller_references", "model_prediction", "true_perturbation", "trim_perturbation",
           "plant_effectiveness", "perturbation_terms", "structural_bound", "theorem2_residual",
           "theorem2_bound", "flight_theorem2", "NDI_TERMS", "INDI_TERMS"]

#: the terms of NDI's perturbation over the manoeuvre (:func:`perturbation_terms`)
NDI_TERMS = ("rotor in-plane moments", "other aerodynamics", "rotor gyroscopic moment", "spin-up torque",
             "rotor lag", "effectiveness (inertia, fault)")
#: the terms of INDI's perturbation over the manoeuvre
INDI_TERMS = ("(G - G_bar)(u - u0)", "y_dot - y_dot_0 - G (u - u0)")
_W = X_RATES.start                    # the body rates' first element in the state and its derivative


@njit(cache=True)
def _references(meas, washout, coef, dt, omega_dot0, u0, tm0):
    """``indi_references`` run over the measurements ``meas`` (n, MEAS_SIZE) from a fresh
    filter, as the controller runs it tick by tick."""
    filt = np.zeros((8, 4))
    rate_prev = np.zeros(3)
    od = np.empty(3)
    uu = np.empty(4)
    for k in range(meas.shape[0]):
        tm0[k] = indi_references(meas[k], washout, coef, filt, rate_prev, k == 0, dt, od, uu)
        omega_dot0[k] = od
        u0[k] = uu


def controller_references(rates, thrust_per_mass, rotor_speeds, omega_dot, params: ControllerParams) -> tuple:
    """``(Omega_dot_0 (n, 3), u0 (n, 4), T_0/m (n,))`` as the controller computed them from the
    measurements of an ideal-sensor flight (tick-start truth: ``rates`` (n, 3) rad/s,
    ``thrust_per_mass`` (n,) m/s^2, ``rotor_speeds`` (n, 4) rad/s, ``omega_dot`` (n, 3) rad/s^2),
    with its wash-out filter from rest at the first tick."""
    n = len(rates)
    meas = np.zeros((n, MEAS_SIZE))
    meas[:, MEAS_RATES] = rates
    meas[:, MEAS_THRUST_PER_MASS] = thrust_per_mass
    meas[:, MEAS_ROTOR_SPEEDS] = rotor_speeds
    meas[:, MEAS_OMEGA_DOT] = omega_dot
    od, u0, tm0 = np.empty((n, 3)), np.empty((n, 4)), np.empty(n)
    _references(meas, params.washout, params.filter_coef, params.dt, od, u0, tm0)
    return od, u0, tm0


def model_prediction(rates, u, params: ControllerParams) -> np.ndarray:
    """``f_bar(Omega) + G_bar u`` (n, 4), NDI's model of ``y_dot`` (Eq. 35 without the
    perturbation; ``rates`` (n, 3) rad/s, ``u`` (n, 4) (rad/s)^2)."""
    Iw = rates @ params.inertia.T
    pred = u @ params.g_bar.T
    pred[:, :3] -= np.cross(rates, Iw) @ params.inertia_inv.T
    return pred


def true_perturbation(rates, rates_end, thrust_per_mass, thrust_per_mass_end, u, omega_dot0, u0, tm0,
                      params: ControllerParams) -> tuple:
    """``(eps_ndi, eps_indi)``, (n, 4) each, per tick (module docstring).

    Parameters
    ----------
    rates, rates_end : (n, 3) true body rates at the start and the end of each tick, rad/s
    thrust_per_mass, thrust_per_mass_end : (n,) true T/m at the start and the end of each tick, m/s^2
    u : (n, 4) the input applied over the tick, (rad/s)^2
    omega_dot0, u0, tm0 : the controller's Omega_dot_0 (n, 3), u0 (n, 4) and T_0/m (n,)
    params : ControllerParams (``G_bar``, ``I_bar``, the control period)
    """
    ydot = np.empty((len(rates), 4))
    ydot[:, :3] = (rates_end - rates) / params.dt
    ydot[:, 3] = 0.5 * (thrust_per_mass + thrust_per_mass_end)
    eps_ndi = ydot - model_prediction(rates, u, params)
    ydot0 = np.column_stack([omega_dot0, tm0])
    eps_indi = ydot - ydot0 - (u - u0) @ params.g_bar.T
    return eps_ndi, eps_indi


def plant_effectiveness(plant: PlantParams, effectiveness) -> np.ndarray:
    """``G = blockdiag(I^-1, 1/m) G_m(mu)`` (4, 4): the plant's static effectiveness at hover with
    the rotor effectiveness ``mu`` (4,): its own hover coefficients and inertia."""
    k, lam = hover_coefficients(plant.aero)
    gm = effectiveness_matrix(plant.aero.rotor_pos, plant.aero.sn, k, lam) * np.asarray(effectiveness, float)
    scale = np.zeros((4, 4))
    scale[:3, :3] = plant.inertia_inv
    scale[3, 3] = 1.0 / plant.mass
    return scale @ gm


def trim_perturbation(plant: PlantParams, params: ControllerParams, effectiveness) -> dict:
    """The perturbations at the steady hover trim with the rotor effectiveness ``mu`` (4,)
    (module docstring): ``u_trim`` (4,), ``eps_ndi`` (4,), ``E`` (4, 4), ``E_row_norm`` (4,),
    the sum of ``|E_ij|`` over each row (its largest: Theorem 2's ``||E||_inf``), and
    ``E_spectral_radius``."""
    G = plant_effectiveness(plant, effectiveness)
    g = plant.gravity
    u_trim = np.linalg.solve(G, np.array([0.0, 0.0, 0.0, g]))
    eps_ndi = np.array([0.0, 0.0, 0.0, g]) - params.g_bar @ u_trim
    E = np.eye(4) - G @ params.g_bar_inv
    return {"effectiveness": [float(v) for v in effectiveness], "u_trim": u_trim, "eps_ndi": eps_ndi,
            "eps_indi": np.zeros(4), "E": E, "E_row_norm": np.abs(E).sum(axis=1),
            "E_spectral_radius": float(np.max(np.abs(np.linalg.eigvals(E))))}


@njit(cache=True)
def _right_hand_sides(X, W_cmd, wind, mu, P, ydot):
    """``[Omega_dot; T/m]`` (n, 4) of the plant ``P`` at the states ``X`` (n, 18) with the
    commands ``W_cmd`` (n, 4), winds ``wind`` (n, 3) and effectiveness ``mu`` (n, 4)."""
    dx = np.empty(DERIVATIVE_SIZE)
    thr = np.empty(4)
    scratch = np.empty(SCRATCH_SIZE)
    force = scratch[SCRATCH_FORCE]                 # the body force of the last call
    for k in range(X.shape[0]):
        derivative(X[k], W_cmd[k], wind[k], mu[k], P, dx, thr, scratch)
        ydot[k, 0] = dx[_W]
        ydot[k, 1] = dx[_W + 1]
        ydot[k, 2] = dx[_W + 2]
        ydot[k, 3] = -force[2] / P.mass
    return ydot


def _states(fd) -> np.ndarray:
    """The plant states (n, 18) at the tick starts of an in-process flight, rebuilt from its truth."""
    n = len(fd.t)
    X = np.zeros((n, STATE_SIZE))
    X[:, X_POSITION] = fd["position_ned_m"]
    X[:, X_VELOCITY] = fd["velocity_ned_m_s"]
    X[:, X_QUATERNION] = [euler_to_quat(*e) for e in fd["euler_rad"]]
    X[:, X_RATES] = fd["rates_rad_s"]
    X[:, X_ROTOR_SPEEDS] = fd["rotor_speed_rad_s"]
    return X


def perturbation_terms(fd, plant: PlantParams, params: ControllerParams) -> dict:
    """The terms of NDI's and INDI's perturbations along an in-process flight ``fd`` (module
    docstring): ``{"ndi": {term: (n, 4)}, "indi": {term: (n, 4)}}``, the terms of
    :data:`NDI_TERMS` and :data:`INDI_TERMS`. The NDI terms add up to NDI's perturbation at each
    tick start (the plant's right-hand side there), the INDI terms to ``eps_indi``."""
    X = _states(fd)
    w_cmd, wind, mu = fd["w_cmd"], fd["wind_ned_m_s"], fd["effectiveness"]
    no_inplane = without_rotor_inplane_moments(plant.aero)
    steps = [plant, plant._replace(aero=no_inplane), plant._replace(aero=as_hover_model(no_inplane))]
    steps.append(steps[-1]._replace(izz_gyroscopic=0.0))
    steps.append(steps[-1]._replace(izz_spin_up=0.0))
    n = len(fd.t)
    ydots = [_right_hand_sides(X, w_cmd, wind, mu, P, np.empty((n, 4))) for P in steps]
    X_cmd = X.copy()
    X_cmd[:, X_ROTOR_SPEEDS] = np.sqrt(fd["u"])                 # the rotors at the commanded (applied) input
    ydot_cmd = _right_hand_sides(X_cmd, w_cmd, wind, mu, steps[-1], np.empty((n, 4)))
    ndi = {name: ydots[i] - ydots[i + 1] for i, name in enumerate(NDI_TERMS[:4])}
    ndi[NDI_TERMS[4]] = ydots[-1] - ydot_cmd
    ndi[NDI_TERMS[5]] = ydot_cmd - model_prediction(fd["rates_rad_s"], fd["u"], params)
    du = fd["u"] - fd["u0"]
    cases, which = np.unique(mu, axis=0, return_inverse=True)
    dG = np.array([plant_effectiveness(plant, m) - params.g_bar for m in cases])[np.ravel(which)]   # (n, 4, 4)
    eff = np.einsum("kij,kj->ki", dG, du)
    indi = {INDI_TERMS[0]: eff, INDI_TERMS[1]: fd["eps_indi"] - eff}
    return {Law.NDI_SMC.core: ndi, Law.INDI_SMC.core: indi}


def _max_abs(x, mask):
    return [float(v) for v in np.nanmax(np.abs(x[mask]), axis=0)] if mask.any() else None


def structural_bound(fd, plant: PlantParams, params: ControllerParams, from_s: float, fault_s: float | None) -> dict:
    """The structural bound of one in-process flight ``fd`` beside what it measured: per window
    (``pre``: [from_s, t_f), ``post``: from t_f; the whole flight from ``from_s`` without a
    fault), the trim perturbation (effectiveness at the window's start), the largest ``|term|``
    of each term of the flown law (:func:`perturbation_terms`), their sum (the bound over the
    manoeuvre), the largest measured ``|eps|`` and ``|nu_eq|``. Channels p, q, r, T."""
    flown = Law(params.law)
    law = flown.core
    terms = perturbation_terms(fd, plant, params)[law]
    t = fd.t
    eps = fd[flown.perturbation]
    windows = {"pre": (t >= from_s) & (t < fault_s), "post": t >= fault_s} if fault_s is not None else \
        {"flight": t >= from_s}
    out = {"law": law, "ks": [float(v) for v in params.k_s], "windows": {}}
    for name, m in windows.items():
        if not m.any():
            continue
        k0 = int(np.flatnonzero(m)[0])
        trim = trim_perturbation(plant, params, fd["effectiveness"][k0])
        per_term = {term: _max_abs(v, m) for term, v in terms.items()}
        out["windows"][name] = {
            "from_s": float(t[k0]), "trim_eps": [float(v) for v in trim[flown.perturbation]],
            "E_row_norm": [float(v) for v in trim["E_row_norm"]], "E_spectral_radius": trim["E_spectral_radius"],
            "terms": per_term,
            "bound": [float(v) for v in np.sum([per_term[k] for k in per_term], axis=0)],
            "max_abs_eps": _max_abs(eps, m), "max_abs_nu_eq": _max_abs(fd["nu_eq"], m)}
    return out


def theorem2_residual(eps_indi, v, E) -> tuple:
    """``(Delta v, w)`` (n - 1, 4) of Eq. 27 along ``eps_indi`` (n, 4) and the lumped virtual
    control ``v`` (n, 4) with a constant ``E`` (4, 4): ``Delta v(k) = v(k) - v(k-1)`` and
    ``w(k) = eps(k) - E eps(k-1) + E Delta v(k)`` (``delta + Delta d``), k = 1 .. n-1."""
    eps, v = np.asarray(eps_indi, float), np.asarray(v, float)
    dv = np.diff(v, axis=0)
    w = eps[1:] - eps[:-1] @ E.T + dv @ E.T
    return dv, w


def theorem2_bound(dv_max, w_max, E) -> dict:
    """Theorem 2's ultimate bound of ``|eps_indi|`` from the largest ``|Delta v|`` and ``|w|``
    per channel (4,) and ``E`` (module docstring): ``component`` (4,) ``(I - |E|)^-1 (|E| dv_max +
    w_max)`` if ``rho(|E|) < 1`` else None; ``norm``, Eq. 31 in the infinity norm, if ``||E||_inf <
    1`` else None; and ``rho_abs_E``, ``E_inf_norm``, ``E_spectral_radius``."""
    A = np.abs(np.asarray(E, float))
    dv_max, w_max = np.asarray(dv_max, float), np.asarray(w_max, float)
    rho_abs = float(np.max(np.abs(np.linalg.eigvals(A))))
    b = float(A.sum(axis=1).max())
    comp = np.linalg.solve(np.eye(len(A)) - A, A @ dv_max + w_max) if rho_abs < 1.0 else None
    norm = (b * float(dv_max.max()) + float(w_max.max())) / (1.0 - b) if b < 1.0 else None
    return {"component": None if comp is None else [float(x) for x in comp], "norm": norm, "rho_abs_E": rho_abs,
            "E_inf_norm": b, "E_spectral_radius": float(np.max(np.abs(np.linalg.eigvals(E))))}


def flight_theorem2(fd, plant: PlantParams, params: ControllerParams, from_s: float, fault_s: float | None) -> dict:
    """Theorem 2's bound (:func:`theorem2_bound`) of an in-process flight ``fd`` per window
    (``pre``: [from_s, t_f), ``post``: from t_f; ``flight`` without a fault), ``E`` at the trim of
    the window's start, beside the measured ``max |eps_indi|``, ``max |Delta v|`` and ``max |w|``."""
    t = fd.t
    eps = fd["eps_indi"]
    v = fd["eps_ndi"] + model_prediction(fd["rates_rad_s"], fd["u"], params) - eps
    windows = {"pre": (t >= from_s) & (t < fault_s), "post": t >= fault_s} if fault_s is not None else \
        {"flight": t >= from_s}
    out = {}
    for name, m in windows.items():
        idx = np.flatnonzero(m)
        if len(idx) < 2:
            continue
        k0 = int(idx[0])
        E = trim_perturbation(plant, params, fd["effectiveness"][k0])["E"]
        sl = slice(k0, int(idx[-1]) + 1)
        dv, w = theorem2_residual(eps[sl], v[sl], E)
        ok = np.all(np.isfinite(dv), axis=1) & np.all(np.isfinite(w), axis=1)
        dv_max, w_max = np.max(np.abs(dv[ok]), axis=0), np.max(np.abs(w[ok]), axis=0)
        out[name] = {"from_s": float(t[k0]), **theorem2_bound(dv_max, w_max, E),
                     "max_abs_dv": [float(x) for x in dv_max], "max_abs_w": [float(x) for x in w_max],
                     "max_abs_eps": _max_abs(eps, m)}
    return out
