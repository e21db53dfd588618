"""``fsa identify LOG``: the INDI control effectiveness estimated from a flight stack's tlog.

The increment relation of INDI (paper Eq. 13; Smeur, Chu, de Croon, "Adaptive incremental
nonlinear dynamic inversion for attitude control of micro air vehicles", JGCD 39(3), 2016;
Paparazzi ``stabilization_indi``'s adaptive estimation) between two ticks k-1, k:

    d Omega_dot_f = G1[0:3] d u_f  (+ G2 d w_dot_f in the yaw row),   d (T/m)_f = G1[3] d u_f

with ``u = w^2`` the squared rotor speeds, ``w_dot`` their rate of change (the spin-up torque of
the yaw row, Smeur's G2) and ``_f`` the stack's wash-out filter
(``flightstack.estimation.washout``: 2nd-order Butterworth, the same coefficients and the same
backward difference for the angular acceleration). The signals are the stack's: the gyro and the
accelerometer of each HIL_SENSOR sample (``T/m = -f_z``, as ``flightstack.estimation.ins``), the
rotor speeds of the newest ESC_TELEMETRY_1_TO_4 at or before it (the tick's speeds, as the stack
takes them), all through the same filter so that they carry the same delay (synchronisation).
Each row is fitted by ordinary least squares over the chosen window; the 95 % intervals are
``1.96`` standard errors (``sigma^2 (X^T X)^-1``), the residual the RMS of the fit's error.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from flightstack.control.model import effectiveness_matrix
from flightstack.estimation.washout import butterworth2_coefficients, filter_reset, filter_step
from flightstack.frames import RPM_TO_RAD_S
from flightstack.mavlink.tlog import read_tlog

__all__ = ["log_signals", "identify", "format_identification", "identified_airframe", "nominal_effectiveness"]

Z95 = 1.959963984540054      #: the two-sided 95 % quantile of the normal distribution
ROWS = ("p", "q", "r", "T/m")


def log_signals(tlog_path) -> dict:
    """The stack's inputs per HIL_SENSOR sample: ``t_s`` (n,), ``gyro_rad_s`` (n, 3),
    ``specific_thrust_m_s2`` (n,), ``rotor_speed_rad_s`` (n, 4) (the newest ESC sample at or before
    each IMU sample; NaN before the first)."""
    tl = read_tlog(tlog_path, types=("HIL_SENSOR", "ESC_TELEMETRY_1_TO_4"))
    imu, esc = tl.get("HIL_SENSOR"), tl.get("ESC_TELEMETRY_1_TO_4")
    if imu is None or esc is None:
        missing = "HIL_SENSOR" if imu is None else "ESC_TELEMETRY_1_TO_4"
        raise ValueError(f"{tlog_path}: no {missing} records (a flight stack's tlog has both)")
    order = np.argsort(imu.index, kind="stable")
    imu = imu.select(order)
    j = np.searchsorted(esc.index, imu.index, side="right") - 1
    w = np.full((len(imu), 4), np.nan)
    ok = j >= 0
    w[ok] = esc["rpm"][j[ok], :4].astype(float) * RPM_TO_RAD_S
    return {"t_s": imu["time_usec"].astype(float) * 1e-6,
            "gyro_rad_s": np.column_stack([imu["xgyro"], imu["ygyro"], imu["zgyro"]]).astype(float),
            "specific_thrust_m_s2": -imu["zacc"].astype(float), "rotor_speed_rad_s": w}


def _filtered(x: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """Each column of ``x`` (n, c) through the stack's wash-out filter, started at rest on x[0]."""
    state = np.zeros((x.shape[1], 4))
    filter_reset(state, np.ascontiguousarray(x[0]))
    out = np.empty_like(x)
    y = np.empty(x.shape[1])
    for k in range(len(x)):
        filter_step(coef, state, np.ascontiguousarray(x[k]), y)
        out[k] = y
    return out


def _ols(X: np.ndarray, y: np.ndarray) -> tuple:
    """(theta, 95 % half-widths, RMS residual, R^2) of y = X theta."""
    theta, *_ = np.linalg.lstsq(X, y, rcond=None)
    e = y - X @ theta
    dof = max(len(y) - X.shape[1], 1)
    s2 = float(e @ e) / dof
    cov = s2 * np.linalg.pinv(X.T @ X)
    var_y = float(np.var(y))
    return theta, Z95 * np.sqrt(np.maximum(np.diag(cov), 0.0)), float(np.sqrt(np.mean(e ** 2))), \
        (1.0 - float(np.mean(e ** 2)) / var_y if var_y > 0 else float("nan"))


def identify(signals: dict, cutoff_hz: float, from_s: float = 0.0, to_s: float | None = None,
             drift_regressors: bool = True) -> dict:
    """G1 (4, 4) and G2 (4,) (the yaw row's spin-up term) with 95 % intervals, fitted on the
    increments of :func:`log_signals` between ``from_s`` and ``to_s`` (the filter runs over the
    whole log, so its start-up is outside the window); ``drift_regressors``: the yaw row also
    fits the rate increments (its damping), not reported."""
    t = signals["t_s"]
    good = np.all(np.isfinite(signals["rotor_speed_rad_s"]), axis=1)
    t = t[good]
    if len(t) < 50:
        raise ValueError(f"only {len(t)} IMU samples with rotor speeds: too few to fit 4 x 4 effectiveness")
    dt = float(np.median(np.diff(t)))
    coef = butterworth2_coefficients(cutoff_hz, 1.0 / dt)
    w = signals["rotor_speed_rad_s"][good]
    raw = np.column_stack([signals["gyro_rad_s"][good], signals["specific_thrust_m_s2"][good], w ** 2, w])
    f = _filtered(raw, coef)
    rate_f, thrust_f, u_f, w_f = f[:, 0:3], f[:, 3], f[:, 4:8], f[:, 8:12]
    omega_dot = np.diff(rate_f, axis=0) / dt              # the stack's backward difference
    w_dot = np.diff(w_f, axis=0) / dt
    # increments between the mid-points of ticks: the backward difference omega_dot[j] is the
    # angular acceleration at j + 1/2, so its increment d_omega_dot[j] runs from j + 1/2 to
    # j + 3/2; u and T/m are taken at the same mid-points (the mean of two ticks), so that
    # (u_f[j + 2] - u_f[j]) / 2 is their increment over the same half-tick-shifted interval
    d_omega_dot = np.diff(omega_dot, axis=0)
    d_thrust = 0.5 * (thrust_f[2:] - thrust_f[:-2])
    d_u = 0.5 * (u_f[2:] - u_f[:-2])
    d_w_dot = np.diff(w_dot, axis=0)
    tk = t[2:]
    win = (tk >= from_s) & (tk <= (np.inf if to_s is None else to_s))
    if win.sum() < 50:
        raise ValueError(f"only {int(win.sum())} samples between {from_s:g} s and {to_s} s: too few to fit")
    g1, g1_ci, g2, g2_ci, resid, r2 = np.zeros((4, 4)), np.zeros((4, 4)), np.zeros(4), np.zeros(4), [], []
    scale_u = np.abs(d_u[win]).max() or 1.0               # conditioning: fit on scaled regressors
    scale_w = np.abs(d_w_dot[win]).max() or 1.0
    # the yaw row's drift changes with the rates (the rotors' drag damps yaw, Omega x I Omega):
    # there the rate increments over the same interval (mid-points, as u) are regressors too,
    # so that the damping the excitation excites is not read as effectiveness (in the roll and
    # pitch rows they are nearly collinear with d u and cost more than they remove)
    d_rate = 0.5 * (rate_f[2:] - rate_f[:-2])
    extra = [d_rate[win] / (np.abs(d_rate[win]).max() or 1.0)] if drift_regressors else []
    for row in range(4):
        y = d_thrust[win] if row == 3 else d_omega_dot[win, row]
        cols = [d_u[win] / scale_u] + ([d_w_dot[win] / scale_w] + extra if row == 2 else [])
        th, ci, e, r = _ols(np.column_stack(cols), y)
        g1[row], g1_ci[row] = th[:4] / scale_u, ci[:4] / scale_u
        if row == 2:
            g2, g2_ci = th[4:8] / scale_w, ci[4:8] / scale_w
        resid.append(e)
        r2.append(r)
    return {"g1": g1, "g1_ci95": g1_ci, "g2": g2, "g2_ci95": g2_ci, "residual_rms": resid, "r2": r2,
            "samples": int(win.sum()), "dt_s": dt, "cutoff_hz": cutoff_hz, "from_s": from_s,
            "to_s": float(tk[win][-1])}


def nominal_effectiveness(airframe: dict) -> np.ndarray:
    """The airframe file's ``G_bar = blockdiag(I^-1, 1/m) G_m`` (Eq. 35, the controllers' model
    with the file's own inertia), the reference a fit is compared with."""
    a, sm = airframe["airframe"], airframe["simple_model"]
    gm = effectiveness_matrix(a["rotor_positions_m"], a["spin_sign"], sm["thrust_coeff_k"], sm["torque_coeff_lambda"])
    g = np.empty((4, 4))
    g[0:3] = np.linalg.inv(a["inertia_kgm2"]) @ gm[0:3]
    g[3] = gm[3] / a["mass_kg"]
    return g


def format_identification(r: dict, reference: np.ndarray | None = None) -> str:
    """The text ``fsa identify`` prints; ``reference`` (4, 4): a G1 to compare each row with."""
    lines = [f"fit on {r['samples']} increments from {r['from_s']:g} to {r['to_s']:.3g} s "
             f"(tick {1e3 * r['dt_s']:.4g} ms, wash-out cut-off {r['cutoff_hz']:g} Hz)",
             "G1 (rows p, q, r [rad/s^2], T/m [m/s^2] per (rad/s)^2; columns rotors 1-4; +- 95 %):"]
    for i, name in enumerate(ROWS):
        cells = "  ".join(f"{v:+.4e} +- {c:.1e}" for v, c in zip(r["g1"][i], r["g1_ci95"][i]))
        extra = ""
        if reference is not None:
            extra = f"   row error {100 * row_error(r['g1'][i], reference[i]):.1f} % of the reference"
        lines.append(f"  {name:>3}: {cells}   R^2 {r['r2'][i]:.3f}  residual {r['residual_rms'][i]:.3g}{extra}")
    lines.append("G2 (yaw row, rad/s^2 per rad/s^2 of rotor acceleration): "
                 + "  ".join(f"{v:+.3e} +- {c:.1e}" for v, c in zip(r["g2"], r["g2_ci95"])))
    return "\n".join(lines)


def row_error(row: np.ndarray, reference: np.ndarray) -> float:
    """|row - reference| / |reference| (Euclidean norms)."""
    return float(np.linalg.norm(np.asarray(row) - reference) / np.linalg.norm(reference))


def identified_airframe(airframe: dict, r: dict) -> dict:
    """``airframe`` with what the fit says about it: ``simple_model.thrust_coeff_k`` from the T/m
    row (``k = m mean(G1[3])``), the torque coefficient from the yaw row (``lambda = Izz
    mean(-SN_i G1[2, i])`` with the file's Izz), the roll and pitch inertias from their rows
    (``Ixx = k sum(y_i^2) / sum(-y_i G1[0, i])``, ``Iyy = k sum(x_i^2) / sum(x_i G1[1, i])``)."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in airframe.items()}
    a = dict(airframe["airframe"])
    pos, sn, g1 = np.asarray(a["rotor_positions_m"]), np.asarray(a["spin_sign"]), r["g1"]
    k = float(a["mass_kg"] * np.mean(g1[3]))
    inertia = np.array(a["inertia_kgm2"], dtype=float)
    lam = float(inertia[2, 2] * np.mean(-sn * g1[2]))
    inertia[0, 0] = k * float(np.sum(pos[:, 1] ** 2) / np.sum(-pos[:, 1] * g1[0]))
    inertia[1, 1] = k * float(np.sum(pos[:, 0] ** 2) / np.sum(pos[:, 0] * g1[1]))
    a["inertia_kgm2"] = inertia
    out["airframe"] = a
    out["simple_model"] = dict(airframe["simple_model"], thrust_coeff_k=k, torque_coeff_lambda=lam)
    return out


def write_identified(path, airframe: dict, r: dict, source: str) -> Path:
    """Write :func:`identified_airframe` as an airframe file, the fit in its header comment."""
    from flightstack.schema import dump_yaml
    head = [f"# Identified by fsa identify from {source}",
            f"# fit: {r['samples']} increments, {r['from_s']:g}-{r['to_s']:.3g} s, wash-out {r['cutoff_hz']:g} Hz",
            "# G1 (rows p, q, r, T/m; columns rotors 1-4) and its 95 % half-widths:"]
    head += ["#   " + " ".join(f"{v:+.5e}" for v in row) for row in r["g1"]]
    head += ["#   +- " + " ".join(f"{v:.1e}" for v in row) for row in r["g1_ci95"]]
    head.append("# G2 (yaw spin-up): " + " ".join(f"{v:+.4e}" for v in r["g2"]))
    head.append("# simple_model.thrust_coeff_k, torque_coeff_lambda and the inertia's diagonal xx, yy from G1")
    p = Path(path)
    p.write_text("\n".join(head) + "\n" + dump_yaml(identified_airframe(airframe, r)))
    return p
