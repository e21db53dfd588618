"""Post-flight metrics, switching-gain advice and reports from a :class:`tools.flightlog.FlightLog`.

Metrics (``metrics.json``; channels p, q, r, T/m for 4-vectors, rotors 1-4; definitions of
``tools.metrics`` where they exist, with its windows ``FROM_S`` = 1 s and ``HEIGHT_FROM_S`` = 3 s):

- ``rms_error_deg`` (from 1 s), ``rms_error_pre_fault_deg`` ([1 s, t_f)), ``rms_error_post_fault_deg``
  (from t_f): RMS of ``theta_c - theta`` per Euler angle (yaw wrapped); ``height_rms_error_m``
  (from 3 s), ``height_rms_error_pre_fault_m`` ([3 s, t_f)), ``height_rms_error_post_fault_m``
  (from max(t_f, 3 s)). ``t_f`` is the fault time (see ``tools.flightlog``). The command is held
  from its last sample when it comes at another rate than the attitude (ground-station logs).
- ``peak_transient``: largest ``|error|`` per angle (deg) and of the height (m) in
  ``[t_f, t_f + TRANSIENT_WINDOW_S]``; ``recovery_time_s``: time from ``t_f`` until the error stays
  within its threshold for ``RECOVERY_HOLD_S``: ``max(RECOVERY_FACTOR x pre-fault RMS, floor)``,
  floor 1 deg or 0.05 m (the floor alone without a pre-fault window); 0 if it never leaves it,
  ``null`` if it never settles.
- ``max_abs_nu_eq``, ``max_abs_sigma`` (from 1 s); ``sliding_band`` = ``F K_s dt``;
  ``sliding_lost_s`` (whole flight) and ``sliding_lost_post_fault_s``: time off the band after
  first entering it (``tools.metrics.sliding_lost_time``; with K_s changed in flight the band
  follows it); ``sliding_lost_intervals_s``: the intervals off the band (merged across gaps
  shorter than ``MERGE_GAP_S``).
- ``rotor_saturated_s`` (from 1 s): time a rotor command is at a limit (the FCS ``saturated``
  flag, or SERVO_OUTPUT_RAW at PWM 1000/2000 times its sample period in a ground-station log).
- ``chattering``: **the RMS of the first difference per control tick**,
  ``sqrt(mean((x[k+1] - x[k])^2))`` from 1 s, of ``nu_eq`` (rad/s^2 or m/s^2 per tick, per
  channel) and of the rotor-speed commands ``w_cmd`` (rad/s per tick, per rotor). Computed only
  on the per-tick FCS record (a 10 Hz ground-station stream does not resolve chattering).
- ``events``: STATUSTEXT (time, text, sender), failsafes (FAILSAFE/LAND/LANDED modes, texts
  mentioning a failsafe, IMU silence, ESC fallback), mode changes, mocap (poses received, lost
  from the 120 Hz capture grid, largest gap, largest ``mocap_age_s``; SYS_STATUS health in a
  ground-station log), ticks (count, rate, gaps longer than 1.5 periods, lockstep or wall-clock
  stamps and late ticks by stamp), the flight stack's own counters from
  ``flightstack_stats.json`` when next to the tlog (labelled as such).
- ``missing_signals``: every signal the log lacks and why.

Gain advice (:func:`gain_advice`): per channel, ``|eps|`` is estimated as the largest
``|nu_eq|`` while ``|s|`` was inside its band (sliding holds, so the SMDO's ``nu_eq`` follows the
perturbation ``eps``); while ``s`` is off the band, ``s[k+1] - s[k] = dt (eps_k - K_s sign(s_k))``
gives the mean ``eps`` from the last tick inside the band to the peak of each excursion
(``Delta s / T + mean(K_s sign(s))``), a lower bound of ``max |eps|`` there (per-tick records
only). ``K_s,needed = eta + max|eps|`` (Eqs. 8, 18: ``K_s >= eta + |eps|``) with
``eta = margin x max|eps|`` (or a given absolute ``eta``); the verdict is "too low" if sliding
was lost for longer than ``max_lost_s`` (the study's ``sliding_held_max_lost_s``) or the flown
``K_s`` is below ``K_s,needed``, else "enough".
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.control.outer import wrap_pi

from tools.flightlog import CHANNELS, FlightLog, Signal, fcs_records
from tools.metrics import FROM_S, HEIGHT_FROM_S, euler_rms, rms, sliding_band, sliding_lost_time
from tools.schemas import SLIDING_HELD_MAX_LOST_S

__all__ = ["analysis_metrics", "gain_advice", "summary_markdown", "gains_text", "compare_markdown",
           "chattering", "TRANSIENT_WINDOW_S", "RECOVERY_HOLD_S", "RECOVERY_FACTOR", "RECOVERY_FLOOR", "MERGE_GAP_S",
           "CHATTERING_DEFINITION", "DEFAULT_MARGIN", "DEFAULT_MAX_LOST_S"]

TRANSIENT_WINDOW_S = 2.0
RECOVERY_HOLD_S = 1.0
RECOVERY_FACTOR = 3.0
RECOVERY_FLOOR = {"phi": 1.0, "theta": 1.0, "psi": 1.0, "height": 0.05}     # deg, m
MERGE_GAP_S = 0.05
DEFAULT_MARGIN = 0.1
DEFAULT_MAX_LOST_S = float(SLIDING_HELD_MAX_LOST_S.default)     # 0.1 s
CHATTERING_DEFINITION = ("RMS of the first difference per control tick, sqrt(mean((x[k+1]-x[k])^2)), from 1 s, "
                         "on the per-tick FCS record: nu_eq in rad/s^2 (m/s^2 for T/m) per tick, rotor-speed "
                         "commands w_cmd in rad/s per tick")
_ANGLES = ("phi", "theta", "psi")
_FAILSAFE_WORDS = ("failsafe", "imu silent", "no esc telemetry", "mocap")


# --------------------------------------------------------------------------- helpers
def _tick_rate_hz(t: np.ndarray) -> float | None:
    """Control rate from tick times: ticks counted on the median period across gaps, rounded
    to 0.01 Hz (integer-microsecond stamps make single periods uneven)."""
    if t.size < 2:
        return None
    d = np.diff(t)
    p0 = float(np.median(d[d > 0])) if np.any(d > 0) else 0.0
    if p0 <= 0:
        return None
    n = float(np.sum(np.maximum(np.round(d / p0), 0)))
    span = float(t[-1] - t[0])
    return round(n / span, 2) if span > 0 else None


def _fcs_timing(log: FlightLog) -> dict:
    """Rates of the FCS records: ``rate_hz`` the control rate (the record rate when every tick
    is recorded, else the nominal loop rate), ``band_dt`` the control period (the sliding band),
    ``sample_dt`` the time one record stands for, ``per_tick``."""
    if not log.has("sigma"):
        return {"rate_hz": None, "record_rate_hz": None, "band_dt": None, "sample_dt": None, "per_tick": False}
    rec = _tick_rate_hz(log["sigma"].t_s)
    per_tick = bool(log.meta.get("per_tick")) and rec is not None
    rate = rec if per_tick else log.meta.get("nominal_control_rate_hz")
    return {"rate_hz": rate, "record_rate_hz": rec, "band_dt": 1.0 / rate if rate else None,
            "sample_dt": 1.0 / rec if rec else None, "per_tick": per_tick}


def _hold(sig: Signal, t: np.ndarray) -> np.ndarray:
    """``sig`` sampled at ``t`` holding its last sample (NaN before its first)."""
    if sig.t_s.size == t.size and np.array_equal(sig.t_s, t):
        return sig.values
    k = np.searchsorted(sig.t_s, t, side="right") - 1
    out = sig.values[np.clip(k, 0, None)].astype(np.float64, copy=True)
    out[k < 0] = np.nan
    return out


def _intervals(off: np.ndarray, t: np.ndarray, dt: float, merge_s: float = MERGE_GAP_S) -> list:
    """[t_start, t_end] of the runs where ``off`` is true, merged across gaps < ``merge_s``."""
    if not off.any():
        return []
    x = np.concatenate([[False], off, [False]]).astype(np.int8)
    starts = np.flatnonzero(np.diff(x) == 1)
    ends = np.flatnonzero(np.diff(x) == -1)          # exclusive
    runs = []
    for a, b in zip(starts, ends):
        t0, t1 = float(t[a]), float(t[b - 1] + dt)
        if runs and t0 - runs[-1][1] < merge_s:
            runs[-1][1] = t1
        else:
            runs.append([t0, t1])
    return [[round(a, 6), round(b, 6)] for a, b in runs]


def _after_first_entry(s: np.ndarray, band: np.ndarray) -> np.ndarray:
    """Mask of the samples from the first one inside the band or at a sign change (the start of
    ``tools.metrics.sliding_lost_time``); all of them if ``s`` never gets there (that metric then
    counts the whole record as off the band)."""
    inside = np.abs(s) <= band
    crossed = np.zeros_like(inside)
    crossed[1:] = np.signbit(s[1:]) != np.signbit(s[:-1])
    hit = np.flatnonzero(inside | crossed)
    m = np.zeros(s.shape, dtype=bool)
    m[hit[0] if hit.size else 0:] = True
    return m


def chattering(x: np.ndarray) -> list | None:
    """RMS of the first difference of ``x`` (n, k) per sample, per column (``None`` if n < 2)."""
    x = np.asarray(x, dtype=float)
    if x.shape[0] < 2:
        return None
    d = np.diff(x, axis=0)
    return [float(v) for v in np.sqrt(np.nanmean(d ** 2, axis=0))]


def _f(v):
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else float(v)


# --------------------------------------------------------------------------- metrics
def analysis_metrics(log: FlightLog) -> dict:
    """The ``metrics.json`` content of one flight (definitions in the module docstring)."""
    meta = log.meta
    tf = meta["fault_time_s"]
    out = {
        "file": str(log.path), "label": log.label, "log_kind": log.kind, "clock": log.tlog.clock_source,
        "records": log.tlog.records, "bytes": log.tlog.size_bytes, "message_counts": dict(log.tlog.counts),
        "damage": [{"kind": d.kind, "offset": d.offset, "length": d.length, "after_t_s": _f(d.t_s)}
                   for d in log.tlog.damage],
        "controller": meta["controller"], "controller_source": meta["controller_source"],
        "scenario": meta["scenario"], "ks": meta["ks"], "ks_source": meta["ks_source"],
        "ks_changes": [{"t_s": t, "channel": CHANNELS[i], "ks": v} for t, i, v in meta["ks_timeline"]]
        if meta["ks_source"] and meta["ks_source"].startswith("PARAM_VALUE") else [],
        "crashed": meta["crashed"], "crash_reason": meta["stop_reason"] or "", "stop_source": meta["stop_source"],
        "fault_time_s": tf, "fault_source": meta["fault_source"],
    }
    t_end = max((s.t_s[-1] for s in log.signals.values() if s.t_s.size), default=0.0)
    out["flight_s"] = float(t_end)
    timing = _fcs_timing(log)
    out["control_rate_hz"] = timing["rate_hz"]
    out["fcs_record_rate_hz"] = timing["record_rate_hz"]
    out["per_tick"] = timing["per_tick"]
    out.update(_tracking(log, tf))
    out.update(_sliding(log, tf, timing))
    out.update(_rotors(log, timing))
    out["events"] = _events(log, timing)
    out["missing_signals"] = dict(log.missing)
    out["sources"] = {k: v.source for k, v in log.signals.items()}
    return out


def _tracking(log: FlightLog, tf) -> dict:
    res = {"rms_error_deg": None, "rms_error_pre_fault_deg": None, "rms_error_post_fault_deg": None,
           "height_rms_error_m": None, "height_rms_error_pre_fault_m": None, "height_rms_error_post_fault_m": None,
           "peak_transient": None, "recovery_time_s": None, "recovery_threshold": None,
           "tracking_sources": {}}
    err = {}
    if log.has("euler_rad") and log.has("euler_c_rad"):
        att = log["euler_rad"]
        t = att.t_s
        e = wrap_pi.py_func(_hold(log["euler_c_rad"], t) - att.values)
        res["tracking_sources"]["attitude"] = f"{log['euler_c_rad'].source} - {att.source}"
        from1 = t >= FROM_S
        res["rms_error_deg"] = euler_rms(e, from1)
        if tf is not None:
            res["rms_error_pre_fault_deg"] = euler_rms(e, from1 & (t < tf))
            res["rms_error_post_fault_deg"] = euler_rms(e, t >= tf)
        for i, a in enumerate(_ANGLES):
            err[a] = (t, np.rad2deg(e[:, i]), FROM_S)
    if log.has("height_m") and log.has("height_c_m"):
        h = log["height_m"]
        t = h.t_s
        eh = _hold(log["height_c_m"], t) - h.values
        res["tracking_sources"]["height"] = f"{log['height_c_m'].source} - {h.source}"
        from3 = t >= HEIGHT_FROM_S
        res["height_rms_error_m"] = rms(eh[from3]) if from3.any() else None
        if tf is not None:
            pre = from3 & (t < tf)
            post = from3 & (t >= tf)
            res["height_rms_error_pre_fault_m"] = rms(eh[pre]) if pre.any() else None
            res["height_rms_error_post_fault_m"] = rms(eh[post]) if post.any() else None
        err["height"] = (t, eh, HEIGHT_FROM_S)
    if tf is not None and err:
        peak, rec, thr = {}, {}, {}
        for name, (t, e, t0) in err.items():
            pre = (t >= t0) & (t < tf)
            pre_rms = rms(e[pre]) if pre.any() else None
            th = max(RECOVERY_FLOOR[name], RECOVERY_FACTOR * pre_rms) if pre_rms is not None and math.isfinite(pre_rms) \
                else RECOVERY_FLOOR[name]
            thr[name] = th
            win = (t >= tf) & (t <= tf + TRANSIENT_WINDOW_S)
            a = np.abs(e[win])
            peak[name] = float(np.nanmax(a)) if a.size and np.isfinite(a).any() else None
            rec[name] = _recovery(t, np.abs(e), tf, th)
        res["peak_transient"] = {("height_m" if k == "height" else f"{k}_deg"): v for k, v in peak.items()}
        res["recovery_time_s"] = {("height" if k == "height" else k): v for k, v in rec.items()}
        res["recovery_threshold"] = {("height_m" if k == "height" else f"{k}_deg"): v for k, v in thr.items()}
    return res


def _recovery(t: np.ndarray, a: np.ndarray, tf: float, th: float) -> float | None:
    """Time after ``tf`` from which ``a`` stays <= ``th`` for ``RECOVERY_HOLD_S`` (about 0 if it
    never leaves; None if it never settles before the log ends)."""
    post = t >= tf
    tt, aa = t[post], a[post]
    if tt.size == 0:
        return None
    idx_bad = np.flatnonzero(~(aa <= th))                  # NaN counts as outside
    cand = np.concatenate([[0], idx_bad + 1])
    cand = cand[cand < tt.size]
    nb = np.searchsorted(idx_bad, cand)                    # first bad sample at or after each candidate
    next_bad_t = np.full(cand.shape, np.inf)
    has = nb < idx_bad.size
    next_bad_t[has] = tt[idx_bad[nb[has]]]
    ok = (next_bad_t - tt[cand] >= RECOVERY_HOLD_S) & (tt[-1] - tt[cand] >= RECOVERY_HOLD_S)
    if not ok.any():
        return None
    return float(max(tt[cand[np.argmax(ok)]] - tf, 0.0))


def _sliding(log: FlightLog, tf, timing) -> dict:
    res = {"max_abs_nu_eq": None, "max_abs_sigma": None, "sliding_band": None, "sliding_lost_s": None,
           "sliding_lost_post_fault_s": None, "sliding_lost_intervals_s": None}
    if log.has("sigma"):
        sg = log["sigma"]
        m = sg.t_s >= FROM_S
        res["max_abs_sigma"] = [float(v) for v in np.abs(sg.values[m]).max(axis=0)] if m.any() else None
    smdo = log.meta["controller"] != "indi"
    if not (log.has("s") and log.has("nu_eq") and smdo):
        return res
    nu = log["nu_eq"]
    m = nu.t_s >= FROM_S
    res["max_abs_nu_eq"] = [float(v) for v in np.abs(nu.values[m]).max(axis=0)] if m.any() else None
    if not log.has("ks") or timing["band_dt"] is None or timing["sample_dt"] is None:
        return res
    dt = timing["sample_dt"] if not timing["per_tick"] else timing["band_dt"]
    s = log["s"]
    band = sliding_band(log["ks"].values, log.meta["sliding_band_factor"], timing["band_dt"])
    res["sliding_band"] = [float(b) for b in band[-1]]
    res["sliding_lost_s"] = [sliding_lost_time(s.values[:, i], band[:, i], dt) for i in range(4)]
    if tf is not None:
        post = s.t_s >= tf
        if post.any():
            res["sliding_lost_post_fault_s"] = [sliding_lost_time(s.values[post, i], band[post, i], dt)
                                                for i in range(4)]
    ivs = []
    for i in range(4):
        started = _after_first_entry(s.values[:, i], band[:, i])
        off = started & (np.abs(s.values[:, i]) > band[:, i])
        ivs.append(_intervals(off, s.t_s, dt))
    res["sliding_lost_intervals_s"] = ivs
    return res


def _rotors(log: FlightLog, timing) -> dict:
    res = {"rotor_saturated_s": None, "rotor_saturation_source": None,
           "chattering": {"definition": CHATTERING_DEFINITION, "nu_eq": None, "w_cmd_rad_s": None, "rate_hz": None,
                          "note": ""}}
    if log.has("saturated"):
        sat = log["saturated"]
        m = sat.t_s >= FROM_S
        r = _tick_rate_hz(sat.t_s)
        if r:
            res["rotor_saturated_s"] = [float(v) for v in np.count_nonzero(sat.values[m], axis=0) / r]
            exact = timing["per_tick"] and sat.source.startswith("DEBUG_FLOAT_ARRAY")
            res["rotor_saturation_source"] = sat.source + ("" if exact else f" (sampled at {r:.4g} Hz: an estimate)")
    ch = res["chattering"]
    if timing["per_tick"]:
        ch["rate_hz"] = timing["rate_hz"]
        if log.has("nu_eq") and log.meta["controller"] != "indi":
            nu = log["nu_eq"]
            ch["nu_eq"] = chattering(nu.values[nu.t_s >= FROM_S])
        w = log["w_cmd"]
        ch["w_cmd_rad_s"] = chattering(w.values[w.t_s >= FROM_S])
    else:
        ch["note"] = ("not computed: the log has no per-tick record of nu_eq and w_cmd (ground-station streams "
                      "below the loop rate do not resolve chattering)")
    return res


def _events(log: FlightLog, timing) -> dict:
    meta = log.meta
    tl = log.tlog
    sysid_names = {1: "vehicle", 100: "plant"}
    texts = [{"t_s": round(e["t_s"], 6), "text": e["text"], "severity": e["severity"],
              "from": sysid_names.get(e["sysid"], f"system {e['sysid']}")} for e in log.events]
    fs = [e for e in texts if any(w in e["text"].lower() for w in _FAILSAFE_WORDS)]
    modes = meta.get("mode_changes", [])
    fs_modes = [m for m in modes if m["mode"] in ("FAILSAFE", "LAND", "LANDED")]
    ev = {"statustext": texts, "failsafe_texts": fs, "mode_start": meta.get("mode_start"), "mode_changes": modes,
          "failsafe_modes": fs_modes, "faults": [{"t_s": round(e["t_s"], 6), "text": e["text"]} for e in
                                                  meta["faults_seen"]]}
    # mocap
    mo = {}
    if log.has("mocap_capture"):
        cap = np.unique(log["mocap_capture"].values)
        mo["received"] = int(log["mocap_capture"].values.size)
        if cap.size > 1:
            d = np.diff(cap)
            # captures fall on control ticks, so single frame intervals alternate around the
            # camera period; the mean of those below 1.5 x the median is the period
            period = float(np.mean(d[d < 1.5 * np.median(d)]))
            expected = int(round((cap[-1] - cap[0]) / period)) + 1
            mo["capture_rate_hz"] = round(1.0 / period, 2)
            mo["expected"] = expected
            mo["lost"] = max(expected - int(cap.size), 0)
            mo["lost_fraction"] = round(mo["lost"] / expected, 4)
            mo["max_gap_s"] = float(d.max())
        mo["source"] = log["mocap_capture"].source
    if log.has("mocap_age_s"):
        a = log["mocap_age_s"]
        m = a.t_s >= FROM_S
        mo["max_age_s_from_1s"] = float(a.values[m].max()) if m.any() else None
    if log.has("mocap_healthy"):
        h = log["mocap_healthy"]
        bad = h.values < 0.5
        mo["unhealthy_s"] = float(np.count_nonzero(bad) / h.rate_hz) if h.t_s.size > 1 else 0.0
        mo["unhealthy_first_t_s"] = float(h.t_s[bad][0]) if bad.any() else None
        mo["source"] = h.source + " at " + f"{h.rate_hz:.3g} Hz"
    ev["mocap"] = mo or None
    # ticks
    rate = timing["rate_hz"]
    if log.has("sigma") and timing["per_tick"]:
        t = log["sigma"].t_s
        per = 1.0 / rate
        d = np.diff(t)
        gaps = d > 1.5 * per
        tk = {"count": int(t.size), "rate_hz": rate, "gaps": int(np.count_nonzero(gaps)),
              "missing_ticks": int(np.sum(np.round(d[gaps] / per) - 1)) if gaps.any() else 0,
              "max_interval_s": float(d.max()) if d.size else None}
        fcs = fcs_records(tl)
        stamps = fcs.stamp_us
        lag = stamps - fcs.data["time_usec"].astype(np.int64)
        if np.ptp(lag) == 0:
            tk["timing"] = "lockstep: the log stamps are the simulated clock (no wall-clock timing in the log)"
        else:
            ds = np.diff(stamps) * 1e-6
            tk["timing"] = "real time: log stamps from the wall clock"
            tk["late_ticks_by_stamp"] = int(np.count_nonzero(ds > 1.5 * per))
            tk["stamp_interval_p99_s"] = float(np.percentile(ds, 99)) if ds.size else None
        ev["ticks"] = tk
    else:
        ev["ticks"] = None
    ev["stack_stats_file"] = meta.get("stack_stats")
    return ev


# --------------------------------------------------------------------------- gains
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


def gain_advice(log: FlightLog, margin: float = DEFAULT_MARGIN, eta=None,
                max_lost_s: float = DEFAULT_MAX_LOST_S) -> dict:
    """The smallest switching gains the flight shows were needed (see the module docstring).

    Parameters
    ----------
    log : FlightLog with the FCS record (``s``, ``nu_eq``) and known ``K_s``
    margin : eta as a fraction of the estimated max|eps| (used when ``eta`` is None)
    eta : absolute eta, a number or one per channel (rad/s^2, m/s^2 for T/m), or None
    max_lost_s : sliding counts as held if the channel is off its band no longer than this, s

    Returns
    -------
    dict with ``channels`` (one entry per channel p, q, r, T) and the settings used; raises
    ValueError naming what is missing when the log cannot support the advice.
    """
    missing = [n for n in ("s", "nu_eq") if not log.has(n)]
    if missing:
        raise ValueError(f"the log lacks {' and '.join(missing)} (only in the flight stack's own tlog, "
                         f"DEBUG_FLOAT_ARRAY FCS)")
    if log.meta["controller"] == "indi":
        raise ValueError("plain INDI flight: no SMDO, no switching gain to advise on")
    if not log.has("ks"):
        raise ValueError("K_s flown unknown: no PARAM_VALUE KS_P..KS_T in the log, no --ks, no flightstack_stats.json")
    s, nu, ks = log["s"], log["nu_eq"], log["ks"]
    timing = _fcs_timing(log)
    if timing["sample_dt"] is None or timing["band_dt"] is None:
        raise ValueError("fewer than two FCS records in the log")
    rate, dt = timing["rate_hz"], timing["sample_dt"]
    band = sliding_band(ks.values, log.meta["sliding_band_factor"], timing["band_dt"])
    eta_v = None if eta is None else np.broadcast_to(np.asarray(eta, dtype=float), (4,))
    chans = []
    t = s.t_s
    for i, name in enumerate(CHANNELS):
        si, ni = s.values[:, i].astype(np.float64), nu.values[:, i].astype(np.float64)
        bi, ki = band[:, i], ks.values[:, i]
        started = _after_first_entry(si, bi)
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
            "sliding_lost_s": lost, "lost_intervals_s": _intervals(off, t, dt),
        })
    return {"file": str(log.path), "label": log.label, "controller": log.meta["controller"],
            "ks_source": log.meta["ks_source"], "margin": None if eta is not None else margin,
            "eta": None if eta is None else [float(v) for v in eta_v], "max_lost_s": max_lost_s,
            "sliding_band_factor": log.meta["sliding_band_factor"], "control_rate_hz": rate,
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

    def g(v):
        return "-" if v is None else f"{v:.3g}"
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


# --------------------------------------------------------------------------- reports
def _vec(v, fmt="{:.3g}"):
    if v is None:
        return "-"
    if isinstance(v, dict):
        return "(" + ", ".join("-" if x is None else fmt.format(x) for x in v.values()) + ")"
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join("-" if x is None else fmt.format(x) for x in v) + ")"
    return fmt.format(v)


def summary_markdown(m: dict, figures: list, skipped: dict, adv: dict | None = None) -> str:
    """``summary.md`` of one flight: settings and their sources, metrics, events, gaps."""
    L = [f"# Flight analysis: {m['label']}", "",
         f"- file: `{m['file']}` ({m['bytes']} bytes, {m['records']} records), a **{m['log_kind']}** log; "
         f"flight clock: {m['clock']}; {m['flight_s']:.2f} s",
         f"- controller: {m['controller']} ({m['controller_source'] or 'unknown source'}); scenario: "
         f"{m['scenario'] or '-'}",
         f"- K_s: {_vec(m['ks'])} (from {m['ks_source'] or 'nowhere: unknown'})"
         + ("; changed in flight: " + ", ".join(f"{c['channel']} = {c['ks']:g} at {c['t_s']:.3f} s"
                                                for c in m["ks_changes"]) if m["ks_changes"] else ""),
         f"- fault time: {_vec(m['fault_time_s'], '{:.3f}')} s"
         f" ({m['fault_source'] or 'no fault in the log, none given'})",
         f"- stop: {m['crash_reason'] or 'not in the log'}" + (f" ({m['stop_source']})" if m["stop_source"] else "")
         + (f"; crashed: {m['crashed']}" if m["crashed"] is not None else ""),
         "- control rate: " + (f"{m['control_rate_hz']:g} Hz" + ("" if m["per_tick"] else
                                   f" (nominal; FCS records at {m['fcs_record_rate_hz']:.4g} Hz)")
                                   if m["control_rate_hz"] else "- (no FCS record in the log)"), ""]
    if m["damage"]:
        L += ["## Damage in the log", ""]
        for d in m["damage"]:
            L.append(f"- {d['kind']} at byte {d['offset']} ({d['length']} bytes), after t = "
                     f"{_vec(d['after_t_s'], '{:.3f}')} s; the readable rest was analysed")
        L.append("")
    L += ["## Tracking", "",
          "| | phi | theta | psi | height [m] |", "|---|---|---|---|---|"]

    def row(name, att, h, fmt="{:.3g}"):
        a = att or {}
        return f"| {name} | " + " | ".join(_vec(a.get(k), fmt) for k in _ANGLES) + f" | {_vec(h, fmt)} |"
    L.append(row("RMS error from 1 s (height 3 s) [deg]", m["rms_error_deg"], m["height_rms_error_m"]))
    L.append(row("RMS error before the fault [deg]", m["rms_error_pre_fault_deg"], m["height_rms_error_pre_fault_m"]))
    L.append(row("RMS error after the fault [deg]", m["rms_error_post_fault_deg"], m["height_rms_error_post_fault_m"]))
    pk, rc = m["peak_transient"] or {}, m["recovery_time_s"] or {}
    L.append(f"| peak transient in {TRANSIENT_WINDOW_S:g} s after the fault [deg] | "
             + " | ".join(_vec(pk.get(f"{k}_deg")) for k in _ANGLES) + f" | {_vec(pk.get('height_m'))} |")
    L.append("| recovery time [s] | " + " | ".join(_vec(rc.get(k)) for k in _ANGLES) + f" | {_vec(rc.get('height'))} |")
    L += ["", f"Recovery: the time after the fault from which the error stays within max({RECOVERY_FACTOR:g} x "
              f"its pre-fault RMS, 1 deg | 0.05 m) for {RECOVERY_HOLD_S:g} s ('-': never, or no fault time). "
              f"Sources: " + "; ".join(f"{k}: {v}" for k, v in m["tracking_sources"].items()), ""]
    L += ["## Sliding", "", "| channel | p | q | r | T/m |", "|---|---|---|---|---|"]
    for key, name in (("max_abs_sigma", "max abs sigma from 1 s"), ("max_abs_nu_eq", "max abs nu_eq from 1 s"),
                      ("sliding_band", "band F K_s dt"), ("sliding_lost_s", "time off the band [s]"),
                      ("sliding_lost_post_fault_s", "time off the band after the fault [s]")):
        v = m[key]
        L.append(f"| {name} | " + " | ".join("-" if v is None else f"{x:.3g}" for x in (v or [None] * 4)) + " |")
    ivs = m["sliding_lost_intervals_s"]
    if ivs:
        for ch, iv in zip(CHANNELS, ivs):
            if iv:
                long5 = sorted(sorted(iv, key=lambda ab: ab[0] - ab[1])[:5])
                L.append(f"\n- {ch}: off the band in {len(iv)} interval(s); longest: "
                         + ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in long5))
    L.append("")
    ch = m["chattering"]
    L += ["## Rotors and chattering", "",
          f"- rotor saturated from 1 s [s] (rotors 1-4): {_vec(m['rotor_saturated_s'])}"
          + (f" ({m['rotor_saturation_source']})" if m["rotor_saturation_source"] else ""),
          f"- chattering of nu_eq (p, q, r, T/m): {_vec(ch['nu_eq'])}; of the rotor commands w_cmd [rad/s per tick] "
          f"(rotors 1-4): {_vec(ch['w_cmd_rad_s'])}" + (f" at {ch['rate_hz']:g} Hz" if ch["rate_hz"] else ""),
          f"- chattering measure: {ch['definition']}." + (f" {ch['note']}." if ch["note"] else ""), ""]
    ev = m["events"]
    L += ["## Events", ""]
    L.append(f"- mode at start: {ev['mode_start'] or '-'}; changes: "
             + (", ".join(f"{c['mode']} at {c['t_s']:.3f} s" for c in ev["mode_changes"]) or "none"))
    L.append("- failsafes: " + (", ".join(f"{c['mode']} at {c['t_s']:.3f} s" for c in ev["failsafe_modes"])
                                or "no FAILSAFE/LAND/LANDED mode")
             + ("; texts: " + "; ".join(f"\"{e['text']}\" at {e['t_s']:.3f} s" for e in ev["failsafe_texts"])
                if ev["failsafe_texts"] else ""))
    mo = ev["mocap"]
    if mo and "received" in mo:
        L.append(f"- mocap: {mo['received']} poses received" + (
            f" of {mo['expected']} captured at {mo['capture_rate_hz']:g} Hz ({mo['lost']} lost, "
            f"{mo['lost_fraction'] * 100:.1f} %), longest gap {mo['max_gap_s'] * 1e3:.1f} ms" if "expected" in mo else "")
                 + (f"; largest mocap age from 1 s {mo['max_age_s_from_1s'] * 1e3:.1f} ms"
                    if mo.get("max_age_s_from_1s") is not None else "") + f" ({mo['source']})")
    elif mo and "unhealthy_s" in mo:
        L.append(f"- mocap: reported unhealthy for {mo['unhealthy_s']:.2f} s"
                 + (f", first at {mo['unhealthy_first_t_s']:.3f} s" if mo["unhealthy_first_t_s"] is not None else "")
                 + f" ({mo['source']})")
    else:
        L.append("- mocap: nothing in the log tells")
    tk = ev["ticks"]
    if tk:
        L.append(f"- control ticks: {tk['count']} at {tk['rate_hz']:g} Hz, {tk['gaps']} gap(s) "
                 f"({tk['missing_ticks']} missing ticks, longest interval {tk['max_interval_s'] * 1e3:.2f} ms); "
                 f"{tk['timing']}" + (f"; late ticks by stamp: {tk['late_ticks_by_stamp']}"
                                      if "late_ticks_by_stamp" in tk else ""))
    else:
        L.append("- control ticks: not in the log (loop overruns cannot be seen)")
    if ev["stack_stats_file"]:
        L.append(f"- from flightstack_stats.json next to the tlog (not the tlog): {ev['stack_stats_file']}")
    L += ["", "STATUSTEXT:", ""]
    L += [f"- {e['t_s']:.3f} s ({e['from']}): {e['text']}" for e in ev["statustext"]] or ["- none"]
    L += ["", "## Signals the log lacks", ""]
    by_reason: dict = {}
    for k, v in m["missing_signals"].items():
        by_reason.setdefault(v, []).append(k)
    L += [f"- {', '.join(f'`{k}`' for k in keys)}: {why}" for why, keys in by_reason.items()] or ["- none"]
    L += ["", "## Figures", ""]
    L += [f"- `{p.name}`" for p in figures] or ["- none"]
    L += [f"- `{k}` not written: {v}" for k, v in skipped.items()]
    if adv is not None:
        L += ["", "## Switching gains (fsa gains)", "", "```", gains_text(adv), "```"]
    return "\n".join(L) + "\n"


_COMPARE_ROWS = (
    ("controller", "controller", None), ("K_s", "ks", None), ("crashed", "crashed", None),
    ("fault time [s]", "fault_time_s", None),
    ("RMS att. error from 1 s [deg] (phi, theta, psi)", "rms_error_deg", None),
    ("RMS att. error before fault [deg]", "rms_error_pre_fault_deg", None),
    ("RMS att. error after fault [deg]", "rms_error_post_fault_deg", None),
    ("height RMS error from 3 s [m]", "height_rms_error_m", None),
    ("height RMS error after fault [m]", "height_rms_error_post_fault_m", None),
    ("peak transient [deg, m] (phi, theta, psi, h)", "peak_transient", None),
    ("recovery time [s] (phi, theta, psi, h)", "recovery_time_s", None),
    ("max abs sigma (p, q, r, T)", "max_abs_sigma", None), ("max abs nu_eq (p, q, r, T)", "max_abs_nu_eq", None),
    ("time off the band [s] (p, q, r, T)", "sliding_lost_s", None),
    ("time off the band after fault [s]", "sliding_lost_post_fault_s", None),
    ("rotor saturated [s] (1-4)", "rotor_saturated_s", None),
    ("chattering nu_eq per tick (p, q, r, T)", "chattering", "nu_eq"),
    ("chattering w_cmd [rad/s per tick] (1-4)", "chattering", "w_cmd_rad_s"),
    ("mocap lost", "events", "mocap"), ("failsafes", "events", "failsafe_modes"),
    ("log kind", "log_kind", None), ("damage", "damage", None),
)


def compare_markdown(ms: list, labels: list) -> str:
    """One Markdown table of the metrics of several flights side by side."""
    L = ["| metric | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for name, key, sub in _COMPARE_ROWS:
        cells = []
        for m in ms:
            v = m.get(key)
            if sub is not None and v is not None:
                v = v.get(sub)
            if key == "events" and sub == "mocap":
                v = (f"{v['lost_fraction'] * 100:.1f} %" if v and "lost_fraction" in v else
                     (f"unhealthy {v['unhealthy_s']:.2f} s" if v and "unhealthy_s" in v else "-"))
            elif key == "events" and sub == "failsafe_modes":
                v = ", ".join(f"{c['mode']} {c['t_s']:.2f} s" for c in v) if v else "none"
            elif key == "damage":
                v = ", ".join(f"{d['kind']} @ {d['offset']}" for d in v) if v else "none"
            elif isinstance(v, (list, dict)):
                v = _vec(v)
            elif isinstance(v, float):
                v = f"{v:.3g}"
            elif v is None:
                v = "-"
            cells.append(str(v))
        L.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(L) + "\n"
