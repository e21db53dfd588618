"""Switching-gain advice (``fsa gains``) from a tlog's flight with the FCS record.

Per channel, ``|eps|`` is estimated as the largest ``|nu_eq|`` while ``|s|`` was inside its band
(sliding holds, so the SMDO's ``nu_eq`` follows the perturbation ``eps``); while ``s`` is off the
band, ``s[k+1] - s[k] = dt (eps_k - K_s sign(s_k))`` gives the mean ``eps`` from the last tick
inside the band to the peak of each excursion (``Delta s / T + mean(K_s sign(s))``), a lower
bound of ``max |eps|`` there (per-tick records only). ``K_s,needed = eta + max|eps|`` (Eqs. 8,
18: ``K_s >= eta + |eps|``) with ``eta = margin x max|eps|`` (or a given absolute ``eta``); the
verdict is "too low" if sliding was lost for longer than ``max_lost_s`` (the study's
``sliding_held_max_lost_s``) or the flown ``K_s`` is below ``K_s,needed``, else "enough".
The band and the time off it are those of ``tools.metrics``.
"""
from __future__ import annotations

import numpy as np

from tools.schemas import SLIDING_HELD_MAX_LOST_S

from tools.flightdata import CHANNELS, FlightData
from tools.metrics import after_first_entry, band_of, control_timing, off_band_intervals, sliding_lost_time
from tools.text import format_values

__all__ = ["gain_advice", "gains_text", "DEFAULT_MARGIN", "DEFAULT_MAX_LOST_S"]

DEFAULT_MARGIN = 0.1
DEFAULT_MAX_LOST_S = float(SLIDING_HELD_MAX_LOST_S.default)     # 0.1 s


def _excursion_eps(s: np.ndarray, ks: np.ndarray, off: np.ndarray, t: np.ndarray, dt: float):
    """Largest ``|mean eps|`` over the excursions of ``s`` off its band, and where.

    With ``s[k+1] - s[k] = dt (eps_k - K_s,k sign(s_k))`` (the SMDO update, Eqs. 5/14 with 8/18),
    the mean of ``eps`` over ticks ``a-1 .. p-1`` (from the last tick inside the band to the
    peak ``p`` of ``|s|``) is ``(s_p - s_(a-1)) / ((p - a + 1) dt) + mean(K_s sign(s))``; its
    magnitude is a lower bound of ``max |eps|`` in that excursion.
    """
    x = np.concatenate([[False], off, [False]]).astype(np.int8)
    best, where = None, None
    sg = np.sign(s)
    for a, b in zip(np.flatnonzero(np.diff(x) == 1), np.flatnonzero(np.diff(x) == -1)):
        if a == 0:
            continue                                   # no tick inside the band before it
        p = a + int(np.argmax(np.abs(s[a:b])))
        n = p - a + 1
        e = abs((s[p] - s[a - 1]) / (n * dt) + float(np.mean(ks[a - 1:p] * sg[a - 1:p])))
        if best is None or e > best:
            best, where = e, [round(float(t[a - 1]), 6), round(float(t[p]), 6)]
    return best, where


def gain_advice(fd: FlightData, margin: float = DEFAULT_MARGIN, eta=None,
                max_lost_s: float = DEFAULT_MAX_LOST_S) -> dict:
    """The smallest switching gains the flight shows were needed (see the module docstring).

    Parameters
    ----------
    fd : a flight with the FCS record (``s``, ``nu_eq``) and known ``K_s``
    margin : eta as a fraction of the estimated max|eps| (used when ``eta`` is None)
    eta : absolute eta, a number or one per channel (rad/s^2, m/s^2 for T/m), or None
    max_lost_s : sliding counts as held if the channel is off its band no longer than this, s

    Returns
    -------
    dict with ``channels`` (one entry per channel p, q, r, T) and the settings used; raises
    ValueError naming what is missing when the log cannot support the advice.
    """
    missing = [n for n in ("s", "nu_eq") if not fd.has(n)]
    if missing:
        raise ValueError(f"the log lacks {' and '.join(missing)} (only in the flight stack's own tlog, "
                         f"DEBUG_FLOAT_ARRAY FCS)")
    if not fd.has_smdo:
        raise ValueError("plain INDI flight: no SMDO, no switching gain to advise on")
    if not fd.has("ks"):
        raise ValueError("K_s flown unknown: no PARAM_VALUE KS_P..KS_T in the log, no --ks, no flightstack_stats.json")
    s, nu, ks = fd.signals["s"], fd.signals["nu_eq"], fd.signals["ks"]
    timing = control_timing(fd)
    if timing["sample_dt"] is None or timing["band_dt"] is None:
        raise ValueError("fewer than two FCS records in the log")
    rate, dt = timing["rate_hz"], timing["sample_dt"]
    band = band_of(ks.values, fd.meta["sliding_band_factor"], timing["band_dt"])
    eta_v = None if eta is None else np.broadcast_to(np.asarray(eta, dtype=float), (4,))
    chans = []
    t = s.t_s
    for i, name in enumerate(CHANNELS):
        si, ni = s.values[:, i].astype(np.float64), nu.values[:, i].astype(np.float64)
        bi, ki = band[:, i], ks.values[:, i]
        started = after_first_entry(si, bi)
        held = started & (np.abs(si) <= bi)
        off = started & ~held
        eps_held = float(np.abs(ni[held]).max()) if held.any() else None
        # excursions off the band: the mean eps from the tick before leaving to the peak of |s|
        drift, drift_at = _excursion_eps(si, ki, off, t, dt) if timing["per_tick"] else (None, None)
        cands = [v for v in (eps_held, drift) if v is not None]
        eps = max(cands) if cands else None
        e_i = (float(eta_v[i]) if eta_v is not None else (margin * eps if eps is not None else None))
        need = eps + e_i if eps is not None else None
        lost = sliding_lost_time(si, bi, dt)
        flown = float(ki[-1])
        too_low = lost > max_lost_s or (need is not None and flown < need)
        why = []
        if lost > max_lost_s:
            why.append(f"off its band {lost:.3g} s (> {max_lost_s:g} s)")
        if need is not None and flown < need:
            why.append(f"K_s flown {flown:g} < needed {need:.3g}")
        chans.append({
            "channel": name, "ks_flown": flown, "ks_changed_in_flight": bool(np.ptp(ki) > 0),
            "eps_held_max": eps_held, "eps_off_band_lower_bound": drift, "eps_off_band_at_s": drift_at,
            "eps_estimate": eps, "eta": e_i, "ks_needed": need,
            "verdict": "too low" if too_low else "enough", "why": "; ".join(why),
            "held_fraction": float(np.count_nonzero(held) / max(np.count_nonzero(started), 1)),
            "sliding_lost_s": lost, "lost_intervals_s": off_band_intervals(off, t, dt),
        })
    return {"file": str(fd.path), "label": fd.label, "controller": fd.meta["controller"],
            "ks_source": fd.meta["ks_source"], "margin": None if eta is not None else margin,
            "eta": None if eta is None else [float(v) for v in eta_v], "max_lost_s": max_lost_s,
            "sliding_band_factor": fd.meta["sliding_band_factor"], "control_rate_hz": rate,
            "per_tick": timing["per_tick"], "fcs_record_rate_hz": timing["record_rate_hz"], "channels": chans}


def gains_text(adv: dict, max_intervals: int = 8) -> str:
    """Plain-text report of :func:`gain_advice`."""
    eta = (f"eta = {adv['margin'] * 100:g} % of max|eps|" if adv["margin"] is not None
           else f"eta = {adv['eta']}")
    lines = [f"{adv['label']}: {adv['controller']}, K_s from {adv['ks_source']}; K_s,needed = eta + max|eps| "
             f"({eta}); sliding held if off the band <= {adv['max_lost_s']:g} s "
             f"(band {adv['sliding_band_factor']:g} K_s dt, dt = 1/{adv['control_rate_hz']:g} s)",
             f"{'ch':<3} {'K_s flown':>10} {'|eps| held':>11} {'|eps| off':>10} {'K_s needed':>11} "
             f"{'lost [s]':>9}  verdict"]

    g = format_values
    for c in adv["channels"]:
        lines.append(f"{c['channel']:<3} {c['ks_flown']:>10.4g} {g(c['eps_held_max']):>11} "
                     f"{g(c['eps_off_band_lower_bound']):>10} {g(c['ks_needed']):>11} {c['sliding_lost_s']:>9.3g}  "
                     f"{c['verdict']}" + (f" ({c['why']})" if c["why"] else ""))
    for c in adv["channels"]:
        iv = c["lost_intervals_s"]
        if iv:
            longest = sorted(iv, key=lambda ab: ab[0] - ab[1])[:max_intervals]
            txt = ", ".join(f"{a:.3f}-{b:.3f}" for a, b in sorted(longest))
            lines.append(f"  {c['channel']}: sliding lost in {len(iv)} interval(s)"
                         + (f", the {len(longest)} longest" if len(iv) > len(longest) else "") + f" [s]: {txt}")
        else:
            lines.append(f"  {c['channel']}: s stayed inside its band")
    return "\n".join(lines)
