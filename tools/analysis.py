"""``fsa``'s ``metrics.json`` of one tlog's flight: the facts of the log, the settings and where
they came from, the metrics of ``tools.metrics``, and the events.

- t_f: ``post_fault_from_s`` is the start of the post-fault window (``post_fault_source`` says
  where from: see ``tools.flight_settings``); ``fault_time_s`` and ``fault_source`` are the time
  and source of the flight's first fault as it happened (:func:`tools.events.fault_marks`: 0 for
  a rotor damaged from the start, whatever the window) and ``null`` for a flight without one
  (whose "post-fault" metrics, peak transient and recovery are then those of its scenario's
  ``metrics.post_fault_from_s`` window).
- ``events``: those of ``tools.events``.
- ``missing_signals``: every signal the log lacks and why; ``sources``: where each signal came from.
"""
from __future__ import annotations

import math

from tools.events import fault_marks, flight_events
from tools.flightdata import CHANNELS, FlightData
from tools.metrics import control_timing, rotor_metrics, sliding_metrics, tracking_metrics

__all__ = ["analysis_metrics"]


def _f(v):
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else float(v)


def analysis_metrics(fd: FlightData) -> dict:
    """The ``metrics.json`` content of one tlog's flight (see the module docstring)."""
    meta, tl = fd.meta, fd.tlog
    tf, fault = meta["post_fault_from_s"], meta["fault"]
    marks = fault_marks(fd) if fault else []
    out = {
        "file": str(fd.path), "label": fd.label, "log_kind": fd.kind, "clock": tl.clock_source,
        "records": tl.records, "bytes": tl.size_bytes, "message_counts": dict(tl.counts),
        "damage": [{"kind": d.kind, "offset": d.offset, "length": d.length, "after_t_s": _f(d.t_s)}
                   for d in tl.damage],
        "controller": meta["controller"], "controller_source": meta["controller_source"],
        "scenario": meta["scenario"], "ks": meta["ks"], "ks_source": meta["ks_source"],
        "ks_changes": [{"t_s": t, "channel": CHANNELS[i], "ks": v} for t, i, v in meta["ks_timeline"]]
        if meta["ks_source"] and meta["ks_source"].startswith("PARAM_VALUE") else [],
        "crashed": meta["crashed"], "crash_reason": meta["stop_reason"] or "", "stop_source": meta["stop_source"],
        "fault_time_s": (marks[0]["t_s"] if marks else tf) if fault else None,
        "fault_source": (marks[0]["source"] if marks else meta["post_fault_source"]) if fault else None,
        "fault_text": marks[0]["text"] if marks else None,
        "post_fault_from_s": tf, "post_fault_source": meta["post_fault_source"],
    }
    out["flight_s"] = float(max((s.t_s[-1] for s in fd.signals.values() if s.t_s.size), default=0.0))
    timing = control_timing(fd)
    out["control_rate_hz"] = timing["rate_hz"]
    out["fcs_record_rate_hz"] = timing["record_rate_hz"]
    out["per_tick"] = timing["per_tick"]
    out.update(tracking_metrics(fd, tf))
    out.update(sliding_metrics(fd, tf, timing))
    out.update(rotor_metrics(fd, timing))
    out["events"] = flight_events(fd, timing)
    out["missing_signals"] = dict(fd.missing)
    out["sources"] = {k: v.source for k, v in fd.signals.items()}
    return out
