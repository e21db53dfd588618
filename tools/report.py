"""``fsa``'s Markdown reports: ``summary.md`` of one flight (settings and their sources,
metrics, events, what the log lacks, figures) and ``compare.md`` (several flights side by side),
from the ``metrics.json`` content of ``tools.analysis``.
"""
from __future__ import annotations

from tools.flightdata import CHANNELS
from tools.gains import gains_text
from tools.text import MISSING, format_values
from tools.metrics import RECOVERY_FACTOR, RECOVERY_HOLD_S, TRANSIENT_WINDOW_S

__all__ = ["summary_markdown", "compare_markdown", "fault_text"]

_ANGLES = ("phi", "theta", "psi")


def _vec(v, spec=".3g"):
    return format_values(v, spec=spec)


def fault_text(m: dict) -> str:
    """The fault, or its absence and the post-fault window used instead, in words."""
    if m["fault_time_s"] is not None:
        what = m.get("fault_text") or f"fault time {m['fault_time_s']:.3f} s"
        if _window_is_fault(m):
            return f"{what} ({m['fault_source']})"
        return (f"{what} ({m['fault_source']}); post-fault window from {m['post_fault_from_s']:.3f} s "
                f"({m['post_fault_source']})")
    if m["post_fault_from_s"] is not None:
        return (f"no fault in the flight; post-fault window from {m['post_fault_from_s']:.3f} s "
                f"({m['post_fault_source']})")
    return "no fault in the log, none given; no post-fault window"


def _window_is_fault(m: dict) -> bool:
    """The post-fault window starts at the fault itself (not, say, 1 s into a flight damaged from the start)."""
    return (m["fault_time_s"] is not None and m["post_fault_from_s"] is not None
            and abs(m["fault_time_s"] - m["post_fault_from_s"]) < 1e-9)


def _after(m: dict) -> str:
    """How the rows measured from t_f name it: "the fault", or the window start when that is not the fault."""
    if _window_is_fault(m):
        return "the fault"
    return f"t_f = {_vec(m['post_fault_from_s'], '.3f')} s (post-fault window" + (
        ", the fault " + ("from the start" if m["fault_time_s"] == 0 else f"at {m['fault_time_s']:.3f} s")
        if m["fault_time_s"] is not None else ", no fault") + ")"


def summary_markdown(m: dict, figures: list, skipped: dict, adv: dict | None = None) -> str:
    """``summary.md`` of one flight: settings and their sources, metrics, events, gaps."""
    L = [f"# Flight analysis: {m['label']}", "",
         f"- file: `{m['file']}` ({m['bytes']} bytes, {m['records']} records), a **{m['log_kind']}** log; "
         f"flight clock: {m['clock']}; {m['flight_s']:.2f} s",
         f"- controller: {m['controller']} ({m['controller_source'] or 'unknown source'}); scenario: "
         f"{m['scenario'] or MISSING}",
         f"- K_s: {_vec(m['ks'])} (from {m['ks_source'] or 'nowhere: unknown'})"
         + ("; changed in flight: " + ", ".join(f"{c['channel']} = {c['ks']:g} at {c['t_s']:.3f} s"
                                                for c in m["ks_changes"]) if m["ks_changes"] else ""),
         f"- {fault_text(m)}",
         f"- stop: {m['crash_reason'] or 'not in the log'}" + (f" ({m['stop_source']})" if m["stop_source"] else "")
         + (f"; crashed: {m['crashed']}" if m["crashed"] is not None else ""),
         "- control rate: " + (f"{m['control_rate_hz']:g} Hz" + ("" if m["per_tick"] else
                                   f" (nominal; FCS records at {m['fcs_record_rate_hz']:.4g} Hz)")
                                   if m["control_rate_hz"] else "- (no FCS record in the log)"), ""]
    if m["damage"]:
        L += ["## Damage in the log", ""]
        for d in m["damage"]:
            L.append(f"- {d['kind']} at byte {d['offset']} ({d['length']} bytes), after t = "
                     f"{_vec(d['after_t_s'], '.3f')} s; the readable rest was analysed")
        L.append("")
    L += ["## Tracking", "",
          "| | phi | theta | psi | height [m] |", "|---|---|---|---|---|"]

    def row(name, att, h, fmt=".3g"):
        a = att or {}
        return f"| {name} | " + " | ".join(_vec(a.get(k), fmt) for k in _ANGLES) + f" | {_vec(h, fmt)} |"
    L.append(row("RMS error from 1 s (height 3 s) [deg]", m["rms_error_deg"], m["height_rms_error_m"]))
    after = _after(m)
    before = after
    L.append(row(f"RMS error before {before} [deg]", m["rms_error_pre_fault_deg"], m["height_rms_error_pre_fault_m"]))
    L.append(row(f"RMS error after {after} [deg]", m["rms_error_post_fault_deg"], m["height_rms_error_post_fault_m"]))
    pk, rc = m["peak_transient"] or {}, m["recovery_time_s"] or {}
    L.append(f"| peak transient in {TRANSIENT_WINDOW_S:g} s after {after} [deg] | "
             + " | ".join(_vec(pk.get(f"{k}_deg")) for k in _ANGLES) + f" | {_vec(pk.get('height_m'))} |")
    L.append("| recovery time [s] | " + " | ".join(_vec(rc.get(k)) for k in _ANGLES) + f" | {_vec(rc.get('height'))} |")
    L += ["", f"Recovery: the time after {after} from which the error stays within max({RECOVERY_FACTOR:g} x "
              f"its RMS before, 1 deg | 0.05 m) for {RECOVERY_HOLD_S:g} s ('-': never, or no post-fault window). "
              f"Sources: " + "; ".join(f"{k}: {v}" for k, v in m["tracking_sources"].items()), ""]
    L += ["## Sliding", "", "| channel | p | q | r | T/m |", "|---|---|---|---|---|"]
    for key, name in (("max_abs_sigma", "max abs sigma from 1 s"), ("max_abs_nu_eq", "max abs nu_eq from 1 s"),
                      ("sliding_band", "band F K_s dt"), ("sliding_lost_s", "time off the band [s]"),
                      ("sliding_lost_post_fault_s", f"time off the band after {after} [s]")):
        v = m[key]
        L.append(f"| {name} | " + " | ".join(format_values(x) for x in (v or [None] * 4)) + " |")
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
    L.append(f"- mode at start: {ev['mode_start'] or MISSING}; changes: "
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
    ("fault time [s]", "fault_time_s", None), ("post-fault window t_f from [s]", "post_fault_from_s", None),
    ("RMS att. error from 1 s [deg] (phi, theta, psi)", "rms_error_deg", None),
    ("RMS att. error before t_f [deg]", "rms_error_pre_fault_deg", None),
    ("RMS att. error after t_f [deg]", "rms_error_post_fault_deg", None),
    ("height RMS error from 3 s [m]", "height_rms_error_m", None),
    ("height RMS error after t_f [m]", "height_rms_error_post_fault_m", None),
    ("peak transient [deg, m] (phi, theta, psi, h)", "peak_transient", None),
    ("recovery time [s] (phi, theta, psi, h)", "recovery_time_s", None),
    ("max abs sigma (p, q, r, T)", "max_abs_sigma", None), ("max abs nu_eq (p, q, r, T)", "max_abs_nu_eq", None),
    ("time off the band [s] (p, q, r, T)", "sliding_lost_s", None),
    ("time off the band after t_f [s]", "sliding_lost_post_fault_s", None),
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
                     (f"unhealthy {v['unhealthy_s']:.2f} s" if v and "unhealthy_s" in v else MISSING))
            elif key == "events" and sub == "failsafe_modes":
                v = ", ".join(f"{c['mode']} {c['t_s']:.2f} s" for c in v) if v else "none"
            elif key == "damage":
                v = ", ".join(f"{d['kind']} @ {d['offset']}" for d in v) if v else "none"
            elif isinstance(v, (list, dict)):
                v = _vec(v)
            elif isinstance(v, float) or v is None:
                v = format_values(v)
            cells.append(str(v))
        L.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(L) + "\n"
