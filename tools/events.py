"""The events of a tlog's flight (``fsa``'s ``metrics.json`` ``events``): STATUSTEXT (time,
text, sender), failsafes (FAILSAFE/LAND/LANDED modes, texts mentioning a failsafe, IMU silence,
ESC fallback), mode changes, faults (``FAULT:`` texts), mocap (poses received, lost from the
120 Hz capture grid, largest gap, largest ``mocap_age_s``; SYS_STATUS health in a ground-station
log), ticks (count, rate, gaps longer than 1.5 periods, lockstep or wall-clock stamps and late
ticks by stamp), the flight stack's own counters from ``flightstack_stats.json`` when next to
the tlog (labelled as such).

:func:`fault_marks` is the one answer to "when did a fault happen, and what was it" for the
figures, the HTML report and ``metrics.json``: each fault at its own time (an injected fault's
STATUSTEXT, ``at t = X s`` when it names a later time; a scenario's fault at its ``time_s``), or
"from the start" for a rotor damaged before the first tick, never the start of the analysis
window (``post_fault_from_s``, which may differ).
"""
from __future__ import annotations

import re

import numpy as np

from tools.flightdata import FlightData
from tools.metrics import FROM_S
from tools.tlog_messages import fcs_records

__all__ = ["flight_events", "fault_marks", "scenario_fault_marks", "text_fault_marks"]

_FAILSAFE_WORDS = ("failsafe", "imu silent", "no esc telemetry", "mocap")
_SYSID_NAMES = {1: "vehicle", 100: "plant"}


_AT_TIME = re.compile(r" at t = ([0-9.eE+-]+) s")


def _mark(t_s: float, text: str, source: str, t0_s: float = 0.0) -> dict:
    start = t_s <= t0_s + 1e-9
    return {"t_s": float(t_s), "text": text + (" from the start" if start else f" at {t_s:.3f} s"),
            "from_start": bool(start), "source": source}


def scenario_fault_marks(faults, scenario: str | None, t0_s: float = 0.0) -> list:
    """The marks of a scenario's ``faults`` (``rotor``, ``effectiveness``, ``time_s``), in time order;
    a fault at or before ``t0_s`` (the first tick) is "from the start"."""
    out = []
    for i, f in sorted(enumerate(faults or []), key=lambda kv: kv[1]["time_s"]):
        which = "all rotors" if int(f["rotor"]) == 0 else f"rotor {int(f['rotor'])}"
        out.append(_mark(float(f["time_s"]), f"fault: {which} at {float(f['effectiveness']) * 100:.0f} % effectiveness",
                         f"scenario {scenario}: faults[{i}]" if scenario else f"faults[{i}]", t0_s))
    return out


def text_fault_marks(events: list, t0_s: float = 0.0) -> list:
    """The marks of ``FAULT:`` STATUSTEXT events: at the time the text names (``at t = X s``), else
    at the text's own time."""
    out = []
    for e in events:
        if e["text"].startswith("FAULT:"):
            at = _AT_TIME.search(e["text"])
            t = float(at.group(1)) if at else float(e["t_s"])
            out.append(_mark(t, _AT_TIME.sub("", e["text"]).replace("FAULT:", "fault:", 1),
                             f"STATUSTEXT \"{e['text']}\"", t0_s))
    return out


def fault_marks(fd: FlightData) -> list:
    """Every fault of the flight as ``{t_s, text, from_start, source}`` (see the module docstring):
    ``meta["fault_marks"]`` (a tlog's, set by ``tools.flight_settings``), else the runner's
    ``meta["faults"]`` (the scenario's list), else none."""
    meta = fd.meta
    if "fault_marks" in meta:
        return list(meta["fault_marks"])
    t0 = float(fd.t[0]) if fd.t is not None and fd.t.size else 0.0
    return scenario_fault_marks(meta.get("faults"), meta.get("scenario"), t0)


def _mocap(fd: FlightData) -> dict | None:
    mo = {}
    if fd.has("mocap_capture"):
        cap = np.unique(fd["mocap_capture"])
        mo["received"] = int(fd["mocap_capture"].size)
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
        mo["source"] = fd.signals["mocap_capture"].source
    if fd.has("mocap_age_s"):
        a = fd.signals["mocap_age_s"]
        m = a.t_s >= FROM_S
        mo["max_age_s_from_1s"] = float(a.values[m].max()) if m.any() else None
    if fd.has("mocap_healthy"):
        h = fd.signals["mocap_healthy"]
        bad = h.values < 0.5
        mo["unhealthy_s"] = float(np.count_nonzero(bad) / h.rate_hz) if h.t_s.size > 1 else 0.0
        mo["unhealthy_first_t_s"] = float(h.t_s[bad][0]) if bad.any() else None
        mo["source"] = h.source + " at " + f"{h.rate_hz:.3g} Hz"
    return mo or None


def _ticks(fd: FlightData, timing: dict) -> dict | None:
    rate = timing["rate_hz"]
    if not (fd.has("sigma") and timing["per_tick"]):
        return None
    t = fd.signals["sigma"].t_s
    per = 1.0 / rate
    d = np.diff(t)
    gaps = d > 1.5 * per
    tk = {"count": int(t.size), "rate_hz": rate, "gaps": int(np.count_nonzero(gaps)),
          "missing_ticks": int(np.sum(np.round(d[gaps] / per) - 1)) if gaps.any() else 0,
          "max_interval_s": float(d.max()) if d.size else None}
    fcs = fcs_records(fd.tlog)
    stamps = fcs.stamp_us
    lag = stamps - fcs.data["time_usec"].astype(np.int64)
    if np.ptp(lag) == 0:
        tk["timing"] = "lockstep: the log stamps are the simulated clock (no wall-clock timing in the log)"
    else:
        ds = np.diff(stamps) * 1e-6
        tk["timing"] = "real time: log stamps from the wall clock"
        tk["late_ticks_by_stamp"] = int(np.count_nonzero(ds > 1.5 * per))
        tk["stamp_interval_p99_s"] = float(np.percentile(ds, 99)) if ds.size else None
    return tk


def flight_events(fd: FlightData, timing: dict) -> dict:
    """The ``events`` of ``metrics.json`` (see the module docstring)."""
    meta = fd.meta
    texts = [{"t_s": round(e["t_s"], 6), "text": e["text"], "severity": e["severity"],
              "from": _SYSID_NAMES.get(e["sysid"], f"system {e['sysid']}")} for e in fd.events]
    modes = meta.get("mode_changes", [])
    return {"statustext": texts,
            "failsafe_texts": [e for e in texts if any(w in e["text"].lower() for w in _FAILSAFE_WORDS)],
            "mode_start": meta.get("mode_start"), "mode_changes": modes,
            "failsafe_modes": [m for m in modes if m["mode"] in ("FAILSAFE", "LAND", "LANDED")],
            "faults": [dict(m, t_s=round(m["t_s"], 6)) for m in fault_marks(fd)],
            "mocap": _mocap(fd), "ticks": _ticks(fd, timing), "stack_stats_file": meta.get("stack_stats")}
