"""Flight metrics computed from a :class:`tools.history.History`.

Definitions (channels p, q, r, T/m for 4-vectors):

- ``rms_error_deg``: RMS of ``theta_c - theta`` per Euler angle (yaw wrapped) from t = 1 s;
  ``rms_error_post_fault_deg`` the same from the fault time (``null`` without one).
- ``height_rms_error_m``: RMS of ``h_c - h`` from t = 3 s.
- ``max_abs_nu_eq``, ``max_abs_sigma``: largest ``|nu_eq,i|``, ``|sigma_i|`` from t = 1 s.
- ``sliding_lost_s``: the band ``b_i = F K_s,i dt`` (``F`` the scenario's
  ``metrics.sliding_band_factor``, ``dt`` the control period) is the discrete-time sliding band:
  on the surface, one tick moves ``s_i`` by at most ``(K_s,i + |eps_i|) dt <= 2 K_s,i dt``, so
  ``|s_i|`` stays within it while Eq. (8)/(18) holds, and leaves it when ``|eps_i| > K_s,i``.
  The metric is the time, after ``s_i`` first enters the band (or changes sign), during which
  ``|s_i| > b_i``. ``null`` for a controller without SMDO.
- ``rotor_saturated_s``: time from t = 1 s during which rotor i's speed command is clipped at a
  limit.
"""
from __future__ import annotations

import numpy as np

from flightstack.control.outer import wrap_pi

from tools.history import History

__all__ = ["flight_metrics", "summary_text", "rms", "sliding_lost_time", "euler_rms", "sliding_band", "FROM_S", "HEIGHT_FROM_S",
           "CHANNELS"]

CHANNELS = ("p", "q", "r", "T/m")
FROM_S = 1.0            #: start of the attitude, nu_eq, sigma and saturation windows, s
HEIGHT_FROM_S = 3.0     #: start of the height window, s


def rms(x: np.ndarray) -> float | None:
    """Root mean square over the first axis, ``None`` for an empty window."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x ** 2, axis=0))) if x.size else None


def euler_rms(err_rad: np.ndarray, mask: np.ndarray) -> dict | None:
    """RMS per Euler angle, deg, of ``err_rad`` (n, 3) over the rows in ``mask``; ``None`` if
    the window is empty."""
    if not mask.any():
        return None
    e = np.rad2deg(err_rad[mask])
    return {name: rms(e[:, i]) for i, name in enumerate(("phi", "theta", "psi"))}


def sliding_band(ks, factor: float, dt: float) -> np.ndarray:
    """The discrete-time sliding band ``F K_s,i dt`` (see the module docstring); ``ks`` may be
    (4,) or per tick (n, 4)."""
    return factor * np.asarray(ks, dtype=float) * dt


def sliding_lost_time(s: np.ndarray, band, dt: float) -> float:
    """Time during which ``|s| > band`` after ``s`` first enters the band or changes sign
    (``band`` a number or one per sample)."""
    s = np.asarray(s, dtype=float)
    inside = np.abs(s) <= band
    crossed = np.zeros_like(inside)
    crossed[1:] = np.signbit(s[1:]) != np.signbit(s[:-1])
    hit = np.flatnonzero(inside | crossed)
    if hit.size == 0:
        return float(s.size * dt)
    return float(np.count_nonzero(~inside[hit[0]:]) * dt)


def flight_metrics(h: History) -> dict:
    """The ``metrics.json`` content of one flight (see the module docstring)."""
    t = h.t
    meta = h.meta
    dt = 1.0 / meta["control_rate_hz"]
    err = wrap_pi.py_func(h["euler_c_rad"] - h["euler_rad"])  # the same wrap as the controller
    from1 = t >= FROM_S
    tf = meta.get("fault_time_s")
    post = (t >= tf) if tf is not None else np.zeros_like(from1)
    height = -h["position_ned_m"][:, 2]
    from3 = t >= HEIGHT_FROM_S
    ks = np.asarray(meta["ks"], dtype=float)
    has_smdo = meta["controller"] != "indi"

    def maxabs(name):
        x = np.abs(h[name][from1])
        return [float(v) for v in x.max(axis=0)] if x.size else None

    band = sliding_band(ks, meta["sliding_band_factor"], dt)
    lost = [sliding_lost_time(h["s"][:, i], band[i], dt) for i in range(4)] if has_smdo else None
    lost_post = ([sliding_lost_time(h["s"][post, i], band[i], dt) for i in range(4)]
                 if has_smdo and post.any() else None)
    sat = h["saturated"][from1]
    return {
        "controller": meta["controller"],
        "scenario": meta["scenario"],
        "ks": [float(v) for v in ks],
        "crashed": bool(meta["crashed"]),
        "crash_reason": meta.get("crash_reason", ""),
        "simulated_s": float(meta.get("simulated_s", t[-1] + dt if t.size else 0.0)),
        "fault_time_s": tf,
        "rms_error_deg": euler_rms(err, from1),
        "rms_error_post_fault_deg": euler_rms(err, post) if tf is not None else None,
        "height_rms_error_m": rms(h["height_c_m"][from3] - height[from3]) if from3.any() else None,
        "max_abs_nu_eq": maxabs("nu_eq") if has_smdo else None,
        "max_abs_sigma": maxabs("sigma"),
        "sliding_band": [float(b) for b in band] if has_smdo else None,
        "sliding_lost_s": lost,
        "sliding_lost_post_fault_s": lost_post,
        "rotor_saturated_s": [float(v) for v in (np.count_nonzero(sat, axis=0) * dt)],
        "real_time_factor": float(meta.get("real_time_factor", float("nan"))),
    }


def summary_text(m: dict) -> str:
    """The lines ``sitl fly`` prints of a flight's metrics (:func:`flight_metrics`)."""
    def f(v):
        return "-" if v is None else ("(" + ", ".join(f"{x:.3g}" for x in v) + ")" if isinstance(v, list) else f"{v:.3g}")
    e = m["rms_error_deg"] or {}
    pf = m["rms_error_post_fault_deg"] or {}
    lines = [
        f"scenario {m['scenario']}  controller {m['controller']}  K_s {f(m['ks'])}",
        f"crashed: {m['crashed']}" + (f" ({m['crash_reason']})" if m["crashed"] else "")
        + f"   simulated {m['simulated_s']:.2f} s at {m['real_time_factor']:.0f}x real time",
        "RMS attitude error from 1 s [deg]: phi {0} theta {1} psi {2}".format(
            f(e.get("phi")), f(e.get("theta")), f(e.get("psi"))),
        "RMS attitude error after t_f [deg]: phi {0} theta {1} psi {2}".format(
            f(pf.get("phi")), f(pf.get("theta")), f(pf.get("psi"))),
        f"height RMS error from 3 s: {f(m['height_rms_error_m'])} m",
        f"max |nu_eq| (p, q, r, T/m): {f(m['max_abs_nu_eq'])}",
        f"max |sigma| (p, q, r, T/m): {f(m['max_abs_sigma'])}",
        f"time off the sliding band [s]: {f(m['sliding_lost_s'])}",
        f"rotor saturated [s]: {f(m['rotor_saturated_s'])}",
    ]
    return "\n".join(lines)

