"""Flight metrics of a :class:`tools.flightdata.FlightData`: the runner's ``metrics.json``
(:func:`flight_metrics`, ``sitl fly`` and ``sitl study``) and the metric parts of ``fsa``'s
(``tools.analysis``), computed by the same functions.

Definitions (4-vectors in the channels p, q, r, T of ``tools.flightdata.CHANNELS``, rotors 1-4;
t_f the start of the post-fault window, ``meta["post_fault_from_s"]``):

- ``rms_error_deg``: RMS of ``theta_c - theta`` per Euler angle (yaw wrapped) from ``FROM_S``;
  ``rms_error_pre_fault_deg`` over [1 s, t_f), ``rms_error_post_fault_deg`` from t_f (``null``
  without a window). ``height_rms_error_m``: RMS of ``h_c - h`` from ``HEIGHT_FROM_S``;
  ``..._pre_fault_m`` over [3 s, t_f), ``..._post_fault_m`` from max(t_f, 3 s). A command at
  another rate than the response (ground-station logs) is held from its last sample.
- ``peak_transient``: largest ``|error|`` per angle (deg) and of the height (m) in
  ``[t_f, t_f + TRANSIENT_WINDOW_S]``; ``recovery_time_s``: time from t_f until the error stays
  within its threshold for ``RECOVERY_HOLD_S``: ``max(RECOVERY_FACTOR x pre-fault RMS, floor)``,
  floor ``RECOVERY_FLOOR`` (the floor alone without a pre-fault window); 0 if it never leaves
  it, ``null`` if it never settles.
- ``max_abs_nu_eq``, ``max_abs_sigma``: largest ``|nu_eq,i|``, ``|sigma_i|`` from 1 s (``nu_eq``
  ``null`` for plain INDI, which has no SMDO).
- ``sliding_band``: ``b_i = F K_s,i dt`` (``F`` the scenario's ``metrics.sliding_band_factor``,
  ``dt`` the control period) is the discrete-time sliding band: on the surface, one tick moves
  ``s_i`` by at most ``(K_s,i + |eps_i|) dt <= 2 K_s,i dt``, so ``|s_i|`` stays within it while
  Eq. (8)/(18) holds, and leaves it when ``|eps_i| > K_s,i``. With K_s changed in flight the band
  follows it (the last one is reported).
- ``sliding_lost_s``: the time, after ``s_i`` first enters the band (or changes sign), during
  which ``|s_i| > b_i`` (the whole record if it never gets there); ``sliding_lost_post_fault_s``
  the same on the samples from t_f; ``sliding_lost_intervals_s`` the intervals off the band
  (merged across gaps shorter than ``MERGE_GAP_S``). ``null`` for a controller without SMDO.
- ``sliding_lost_s_by_band``, ``sliding_lost_post_fault_s_by_band``: ``sliding_lost_s`` and
  ``sliding_lost_post_fault_s`` with the band factor ``F`` of each of
  ``meta["sliding_band_sensitivity"]`` (a mapping ``"F" -> [4]``; ``null`` without them), so that
  a verdict's dependence on the band can be judged without flying again.
- ``max_abs_eps``, ``max_abs_eps_pre_fault``, ``max_abs_eps_post_fault``: the largest true
  perturbation ``|eps_i|`` of the law flown (``eps_law``: ``eps_ndi`` for NDI-SMC/SMDO, else
  ``eps_indi``; ``sitl.perturbation``, in-process flights only) from 1 s, over [1 s, t_f) and
  from t_f; ``nu_eq_tracking_rms``: the RMS of ``nu_eq,i + eps_i`` from 1 s (how closely the
  SMDO's estimate follows the perturbation it cancels, Eqs. 10, 19: ``nu_eq -> -eps``).
- ``rotor_saturated_s``: time from 1 s during which rotor i's speed command is at a limit (the
  ``saturated`` flag per tick, or per SERVO_OUTPUT_RAW sample in a ground-station log).
- ``chattering``: ``CHATTERING_DEFINITION``; only on a per-tick record.

The control period: ``1 / meta["control_rate_hz"]`` where the source declares its rate (the
runner's flights), else measured from the tick stamps of the FCS record (:func:`control_timing`).

Why this file is long: it is the one set of metrics ``sitl`` and ``fsa`` share, each definition
above beside its computation; splitting it would put a metric's definition and its code apart.
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.control.outer import wrap_pi
from flightstack.control.smdo import sliding_band

from tools.blocks import count_nonzero, max_abs, row_blocks, sum_rows
from tools.flightdata import FlightData, Signal
from tools.text import format_values

__all__ = ["flight_metrics", "flight_warnings", "summary_text", "tracking_metrics", "sliding_metrics", "rotor_metrics",
           "perturbation_metrics", "sliding_lost_by_band",
           "control_timing", "tick_rate_hz", "hold", "rms", "sliding_band", "band_of", "sliding_lost_time",
           "after_first_entry", "off_band_intervals", "chattering", "recovery_time", "FROM_S", "HEIGHT_FROM_S",
           "TRANSIENT_WINDOW_S", "RECOVERY_HOLD_S", "RECOVERY_FACTOR", "RECOVERY_FLOOR", "MERGE_GAP_S",
           "CHATTERING_DEFINITION"]

FROM_S = 1.0            #: start of the attitude, nu_eq, sigma, saturation and chattering windows, s
HEIGHT_FROM_S = 3.0     #: start of the height window, s
TRANSIENT_WINDOW_S = 2.0
RECOVERY_HOLD_S = 1.0
RECOVERY_FACTOR = 3.0
RECOVERY_FLOOR = {"phi": 1.0, "theta": 1.0, "psi": 1.0, "height": 0.05}     # deg, m
MERGE_GAP_S = 0.05
CHATTERING_DEFINITION = ("RMS of the first difference per control tick, sqrt(mean((x[k+1]-x[k])^2)), from 1 s, "
                         "on the per-tick FCS record: nu_eq in rad/s^2 (m/s^2 for T/m) per tick, rotor-speed "
                         "commands w_cmd in rad/s per tick")
_ANGLES = ("phi", "theta", "psi")


# --------------------------------------------------------------------------- definitions
def rms(x: np.ndarray) -> float | None:
    """Root mean square over the first axis, ``None`` for an empty window."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x ** 2, axis=0))) if x.size else None


def _first_entry(s: np.ndarray, band) -> tuple:
    """(``|s| <= band`` per sample, index of the first sample inside the band or at a sign change,
    or None if ``s`` never gets there)."""
    s = np.asarray(s, dtype=float)
    inside = np.abs(s) <= band
    hit = inside.copy()
    hit[1:] |= np.signbit(s[1:]) != np.signbit(s[:-1])
    if not hit.size:
        return inside, None
    k0 = int(np.argmax(hit))                        # the first true (no index array of the samples)
    return inside, (k0 if hit[k0] else None)


def sliding_lost_time(s: np.ndarray, band, dt: float) -> float:
    """Time during which ``|s| > band`` after ``s`` first enters the band or changes sign
    (``band`` a number or one per sample; ``dt`` the time one sample stands for, s)."""
    inside, k0 = _first_entry(s, band)
    if k0 is None:
        return float(np.size(s) * dt)
    return float(np.count_nonzero(~inside[k0:]) * dt)


def after_first_entry(s: np.ndarray, band) -> np.ndarray:
    """Mask of the samples from the first one inside the band or at a sign change (where
    :func:`sliding_lost_time` starts counting); all of them if ``s`` never gets there."""
    _, k0 = _first_entry(s, band)
    m = np.zeros(np.shape(s), dtype=bool)
    m[k0 or 0:] = True
    return m


def off_band_intervals(off: np.ndarray, t: np.ndarray, dt: float, merge_s: float = MERGE_GAP_S) -> list:
    """[t_start, t_end] (s, rounded to 1 µs) of the runs where ``off`` is true, merged across gaps
    shorter than ``merge_s``."""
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


def chattering(x: np.ndarray, rows: np.ndarray | None = None) -> list | None:
    """RMS of the first difference of ``x`` (n, k) per sample, per column, over the rows of the
    mask ``rows`` (default all) in order: ``sqrt(nanmean(diff(x[rows], axis=0) ** 2, axis=0))``
    in float64 (``None`` with fewer than 2 rows). Computed a block of rows at a time with the
    same numbers (:func:`tools.blocks.sum_rows`), a single column in one pass."""
    x = np.asarray(x)
    if x.shape[1] < 2:                     # numpy sums one column pairwise: one pass
        x = np.asarray(x if rows is None else x[rows], dtype=float)
        if x.shape[0] < 2:
            return None
        return [float(v) for v in np.sqrt(np.nanmean(np.diff(x, axis=0) ** 2, axis=0))]
    count = np.zeros(x.shape[1], np.int64)

    def squares():                         # (x[k+1] - x[k])^2, NaN as 0 (as nanmean sums them), counted
        prev = None
        for part in row_blocks(x, rows):
            part = np.asarray(part, dtype=float)
            d2 = np.diff(part, axis=0, prepend=prev) ** 2 if prev is not None else np.diff(part, axis=0) ** 2
            prev = part[-1:]
            nan = np.isnan(d2)
            count[:] += np.count_nonzero(~nan, axis=0)
            d2[nan] = 0.0
            yield d2
    total = sum_rows(squares())
    if total is None:
        return None
    with np.errstate(invalid="ignore", divide="ignore"):
        return [float(v) for v in np.sqrt(total / count)]


def recovery_time(t: np.ndarray, a: np.ndarray, tf: float, th: float) -> float | None:
    """Time after ``tf`` from which ``a`` stays <= ``th`` for ``RECOVERY_HOLD_S`` (about 0 if it
    never leaves; None if it never settles before the record ends)."""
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


# --------------------------------------------------------------------------- sampling
def tick_rate_hz(t: np.ndarray) -> float | None:
    """Rate of tick times ``t``, Hz: ticks counted on the median period across gaps, rounded to
    0.01 Hz (integer-microsecond stamps make single periods uneven)."""
    if t.size < 2:
        return None
    d = np.diff(t)
    p0 = float(np.median(d[d > 0])) if np.any(d > 0) else 0.0
    if p0 <= 0:
        return None
    n = float(np.sum(np.maximum(np.round(d / p0), 0)))
    span = float(t[-1] - t[0])
    return round(n / span, 2) if span > 0 else None


def control_timing(fd: FlightData) -> dict:
    """Rates of the per-tick record (``sigma``'s samples): ``rate_hz`` the control rate (declared,
    else the record rate when every tick is recorded, else the nominal loop rate), ``band_dt`` the
    control period (the sliding band), ``sample_dt`` the time one record stands for, s,
    ``record_rate_hz``, ``per_tick``, ``declared``."""
    if not fd.has("sigma"):
        return {"rate_hz": None, "record_rate_hz": None, "band_dt": None, "sample_dt": None, "per_tick": False,
                "declared": False}
    rec = tick_rate_hz(fd.signals["sigma"].t_s)
    declared = fd.meta.get("control_rate_hz")
    if declared:
        return {"rate_hz": float(declared), "record_rate_hz": rec, "band_dt": 1.0 / declared,
                "sample_dt": 1.0 / declared, "per_tick": True, "declared": True}
    per_tick = bool(fd.meta.get("per_tick")) and rec is not None
    rate = rec if per_tick else fd.meta.get("nominal_control_rate_hz")
    return {"rate_hz": rate, "record_rate_hz": rec, "band_dt": 1.0 / rate if rate else None,
            "sample_dt": 1.0 / rec if rec else None, "per_tick": per_tick, "declared": False}


def hold(sig: Signal, t: np.ndarray) -> np.ndarray:
    """``sig`` sampled at ``t`` holding its last sample (NaN before its first)."""
    if sig.t_s.size == t.size and np.array_equal(sig.t_s, t):
        return sig.values
    k = np.searchsorted(sig.t_s, t, side="right") - 1
    out = sig.values[np.clip(k, 0, None)].astype(np.float64, copy=True)
    out[k < 0] = np.nan
    return out


def band_of(ks: np.ndarray, factor: float, dt: float) -> np.ndarray:
    """:func:`sliding_band` of the K_s in force per tick ``ks`` (n, 4); a constant one (one row
    broadcast over the ticks, as a tlog's) gives one row broadcast (no n x 4 copy), the same
    numbers."""
    ks = np.asarray(ks, dtype=float)
    if ks.ndim == 2 and ks.shape[0] > 1 and ks.strides[0] == 0:
        return np.broadcast_to(sliding_band(ks[0], factor, dt), ks.shape)
    return sliding_band(ks, factor, dt)


# --------------------------------------------------------------------------- metrics
def tracking_metrics(fd: FlightData, tf: float | None) -> dict:
    """The tracking metrics (RMS windows, peak transient, recovery) and their sources."""
    res = {"rms_error_deg": None, "rms_error_pre_fault_deg": None, "rms_error_post_fault_deg": None,
           "height_rms_error_m": None, "height_rms_error_pre_fault_m": None, "height_rms_error_post_fault_m": None,
           "peak_transient": None, "recovery_time_s": None, "recovery_threshold": None,
           "tracking_sources": {}}
    peak, rec, thr = {}, {}, {}

    def transient(name, t, e, t0):          # peak transient, recovery and its threshold of error e from tf
        pre = (t >= t0) & (t < tf)
        pre_rms = rms(e[pre]) if pre.any() else None
        th = max(RECOVERY_FLOOR[name], RECOVERY_FACTOR * pre_rms) if pre_rms is not None and math.isfinite(pre_rms) \
            else RECOVERY_FLOOR[name]
        thr[name] = th
        win = (t >= tf) & (t <= tf + TRANSIENT_WINDOW_S)
        a = np.abs(e[win])
        peak[name] = float(np.nanmax(a)) if a.size and np.isfinite(a).any() else None
        rec[name] = recovery_time(t, np.abs(e), tf, th)

    # one angle's whole-flight error at a time (n floats, not n x 3)
    if fd.has("euler_rad") and fd.has("euler_c_rad"):
        att, cmd = fd.signals["euler_rad"], fd.signals["euler_c_rad"]
        t = att.t_s
        c = hold(cmd, t)
        res["tracking_sources"]["attitude"] = f"{cmd.source} - {att.source}"
        from1 = t >= FROM_S
        windows = {"rms_error_deg": from1}
        if tf is not None:
            windows.update(rms_error_pre_fault_deg=from1 & (t < tf), rms_error_post_fault_deg=t >= tf)
        for key, mask in windows.items():
            res[key] = {} if mask.any() else None
        for i, a in enumerate(_ANGLES):
            e = np.rad2deg(wrap_pi.py_func(c[:, i] - att.values[:, i]))     # the same wrap as the controller
            for key, mask in windows.items():
                if res[key] is not None:
                    res[key][a] = rms(e[mask])
            if tf is not None:
                transient(a, t, e, FROM_S)
            del e
        del c
    if fd.has("height_m") and fd.has("height_c_m"):
        h, cmd = fd.signals["height_m"], fd.signals["height_c_m"]
        t = h.t_s
        eh = hold(cmd, t) - h.values
        res["tracking_sources"]["height"] = f"{cmd.source} - {h.source}"
        from3 = t >= HEIGHT_FROM_S
        res["height_rms_error_m"] = rms(eh[from3]) if from3.any() else None
        if tf is not None:
            pre, post = from3 & (t < tf), from3 & (t >= tf)
            res["height_rms_error_pre_fault_m"] = rms(eh[pre]) if pre.any() else None
            res["height_rms_error_post_fault_m"] = rms(eh[post]) if post.any() else None
            transient("height", t, eh, HEIGHT_FROM_S)
    if peak:
        res["peak_transient"] = {("height_m" if k == "height" else f"{k}_deg"): v for k, v in peak.items()}
        res["recovery_time_s"] = rec
        res["recovery_threshold"] = {("height_m" if k == "height" else f"{k}_deg"): v for k, v in thr.items()}
    return res


def sliding_metrics(fd: FlightData, tf: float | None, timing: dict) -> dict:
    """max |sigma|, max |nu_eq|, the band, the time off it and its intervals."""
    res = {"max_abs_nu_eq": None, "max_abs_sigma": None, "sliding_band": None, "sliding_lost_s": None,
           "sliding_lost_post_fault_s": None, "sliding_lost_intervals_s": None}
    if fd.has("sigma"):
        sg = fd.signals["sigma"]
        mx = max_abs(sg.values, sg.t_s >= FROM_S)
        res["max_abs_sigma"] = None if mx is None else [float(v) for v in mx]
    if not (fd.has("s") and fd.has("nu_eq") and fd.has_smdo):
        return res
    nu = fd.signals["nu_eq"]
    mx = max_abs(nu.values, nu.t_s >= FROM_S)
    res["max_abs_nu_eq"] = None if mx is None else [float(v) for v in mx]
    if not fd.has("ks") or timing["band_dt"] is None or timing["sample_dt"] is None:
        return res
    dt = timing["band_dt"] if timing["per_tick"] else timing["sample_dt"]
    s = fd.signals["s"]
    band = band_of(fd["ks"], fd.meta["sliding_band_factor"], timing["band_dt"])
    last = band[-1] if band.shape[0] else sliding_band(fd.meta["ks"], fd.meta["sliding_band_factor"], timing["band_dt"])
    res["sliding_band"] = [float(b) for b in last]
    res["sliding_lost_s"] = [sliding_lost_time(s.values[:, i], band[:, i], dt) for i in range(4)]
    if tf is not None:
        post = s.t_s >= tf
        if post.any():
            res["sliding_lost_post_fault_s"] = [sliding_lost_time(s.values[post, i], band[post, i], dt)
                                                for i in range(4)]
    ivs = []
    for i in range(4):
        off = after_first_entry(s.values[:, i], band[:, i]) & (np.abs(s.values[:, i]) > band[:, i])
        ivs.append(off_band_intervals(off, s.t_s, dt))
    res["sliding_lost_intervals_s"] = ivs
    return res


def sliding_lost_by_band(fd: FlightData, tf: float | None, timing: dict) -> dict:
    """``sliding_lost_s`` and ``sliding_lost_post_fault_s`` for each band factor of
    ``meta["sliding_band_sensitivity"]`` (module docstring)."""
    res = {"sliding_lost_s_by_band": None, "sliding_lost_post_fault_s_by_band": None}
    factors = fd.meta.get("sliding_band_sensitivity")
    if (not factors or not (fd.has("s") and fd.has("ks")) or not fd.has_smdo
            or timing["band_dt"] is None or timing["sample_dt"] is None):
        return res
    dt = timing["band_dt"] if timing["per_tick"] else timing["sample_dt"]
    s = fd.signals["s"]
    post = s.t_s >= tf if tf is not None else None
    lost, lost_post = {}, {}
    for f in factors:
        band = band_of(fd["ks"], f, timing["band_dt"])
        lost[f"{f:g}"] = [sliding_lost_time(s.values[:, i], band[:, i], dt) for i in range(4)]
        if post is not None and post.any():
            lost_post[f"{f:g}"] = [sliding_lost_time(s.values[post, i], band[post, i], dt) for i in range(4)]
    res["sliding_lost_s_by_band"] = lost
    res["sliding_lost_post_fault_s_by_band"] = lost_post or None
    return res


def perturbation_metrics(fd: FlightData, tf: float | None) -> dict:
    """The largest true perturbation of the law flown, before and after t_f, and how closely
    ``nu_eq`` follows it (module docstring); ``null`` where the flight has no ``eps``."""
    res = {"eps_law": None, "max_abs_eps": None, "max_abs_eps_pre_fault": None, "max_abs_eps_post_fault": None,
           "nu_eq_tracking_rms": None}
    name = fd.perturbation_name
    if not fd.has(name):
        return res
    eps = fd.signals[name]
    t = eps.t_s

    def peak(mask):
        v = np.abs(eps.values[mask])
        return [float(x) for x in np.nanmax(v, axis=0)] if mask.any() and np.isfinite(v).any() else None
    from1 = t >= FROM_S
    res["eps_law"] = name
    res["max_abs_eps"] = peak(from1)
    if tf is not None:
        res["max_abs_eps_pre_fault"] = peak(from1 & (t < tf))
        res["max_abs_eps_post_fault"] = peak(t >= tf)
    if fd.has("nu_eq") and fd.has_smdo and from1.any():
        d = hold(fd.signals["nu_eq"], t)[from1] + eps.values[from1]
        res["nu_eq_tracking_rms"] = [float(v) for v in np.sqrt(np.nanmean(d ** 2, axis=0))]
    return res


def rotor_metrics(fd: FlightData, timing: dict) -> dict:
    """Rotor saturation time and chattering."""
    res = {"rotor_saturated_s": None, "rotor_saturation_source": None,
           "chattering": {"definition": CHATTERING_DEFINITION, "nu_eq": None, "w_cmd_rad_s": None, "rate_hz": None,
                          "note": ""}}
    if fd.has("saturated"):
        sat = fd.signals["saturated"]
        m = sat.t_s >= FROM_S
        r = tick_rate_hz(sat.t_s)
        period = timing["sample_dt"] if timing["declared"] else (1.0 / r if r else None)
        if period:
            res["rotor_saturated_s"] = [float(v) for v in count_nonzero(sat.values, m) * period]
            exact = timing["per_tick"] and (timing["declared"] or sat.source.startswith("DEBUG_FLOAT_ARRAY"))
            res["rotor_saturation_source"] = sat.source + ("" if exact else f" (sampled at {r:.4g} Hz: an estimate)")
    ch = res["chattering"]
    if timing["per_tick"]:
        ch["rate_hz"] = timing["rate_hz"]
        if fd.has("nu_eq") and fd.has_smdo:
            nu = fd.signals["nu_eq"]
            ch["nu_eq"] = chattering(nu.values, nu.t_s >= FROM_S)
        w = fd.signals["w_cmd"]
        ch["w_cmd_rad_s"] = chattering(w.values, w.t_s >= FROM_S)
    else:
        ch["note"] = ("not computed: the log has no per-tick record of nu_eq and w_cmd (ground-station streams "
                      "below the loop rate do not resolve chattering)")
    return res


def flight_metrics(fd: FlightData) -> dict:
    """The runner's ``metrics.json`` of one flight (``sitl fly``, ``sitl study``; definitions in the
    module docstring). Its ``fault_time_s`` is t_f, the start of the post-fault window
    (``scenario.fault_time_s``: for a scenario without a fault its ``metrics.post_fault_from_s``)."""
    meta = fd.meta
    t = fd.t
    dt = 1.0 / meta["control_rate_hz"]
    tf = meta["post_fault_from_s"]
    timing = control_timing(fd)
    tr = tracking_metrics(fd, tf)
    sl = sliding_metrics(fd, tf, timing)
    ks = np.asarray(meta["ks"], dtype=float)
    return {
        "controller": meta["controller"],
        "scenario": meta["scenario"],
        "ks": [float(v) for v in ks],
        "crashed": bool(meta["crashed"]),
        "crash_reason": meta.get("crash_reason", ""),
        "simulated_s": float(meta.get("simulated_s", t[-1] + dt if t.size else 0.0)),
        "fault_time_s": tf,
        "rms_error_deg": tr["rms_error_deg"],
        "rms_error_post_fault_deg": tr["rms_error_post_fault_deg"],
        "height_rms_error_m": tr["height_rms_error_m"],
        "max_abs_nu_eq": sl["max_abs_nu_eq"],
        "max_abs_sigma": sl["max_abs_sigma"],
        "sliding_band": sl["sliding_band"],
        "sliding_lost_s": sl["sliding_lost_s"],
        "sliding_lost_post_fault_s": sl["sliding_lost_post_fault_s"],
        "rotor_saturated_s": rotor_metrics(fd, timing)["rotor_saturated_s"],
        "real_time_factor": float(meta.get("real_time_factor", float("nan"))),
        **sliding_lost_by_band(fd, tf, timing),
        **perturbation_metrics(fd, tf),
    }


#: below this largest height above the start (m) a flight never left the ground
LEFT_GROUND_M = 0.05
#: rotor saturation (s, the longest of the four) worth a warning
SATURATION_WARNING_S = 0.5


def flight_warnings(fd: FlightData, m: dict) -> list:
    """What went wrong without a crash, one sentence each: a flight that started on the ground
    (below :data:`LEFT_GROUND_M`; a flight started in hover is airborne) whose vehicle never left
    it (highest point below :data:`LEFT_GROUND_M` above the start), rotors saturated for longer
    than :data:`SATURATION_WARNING_S`. ``sitl fly`` adds them to its summary and to
    ``metrics.json`` (key ``warnings``, present only when there is one)."""
    out = []
    if fd.has("position_ned_m"):
        height_ground_m = -fd.signals["position_ned_m"].values[:, 2]       # NED: the ground at z = 0
    elif fd.has("height_m"):
        height_ground_m = fd.signals["height_m"].values
    else:
        height_ground_m = None
    if height_ground_m is not None and height_ground_m.size and height_ground_m[0] < LEFT_GROUND_M:
        climb_m = np.nanmax(height_ground_m - height_ground_m[0])
        if climb_m < LEFT_GROUND_M:
            out.append(f"never left the ground (highest {climb_m:.3f} m above the start)")
    sat = m.get("rotor_saturated_s")
    if sat and max(sat) > SATURATION_WARNING_S:
        out.append("rotors saturated: " + ", ".join(f"rotor {i + 1} {v:.2f} s" for i, v in enumerate(sat) if v > 0.0))
    return out


def summary_text(m: dict) -> str:
    """The lines ``sitl fly`` prints of a flight's metrics (:func:`flight_metrics`)."""
    f = format_values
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
    lines += [f"WARNING: {w}" for w in m.get("warnings", [])]
    return "\n".join(lines)
