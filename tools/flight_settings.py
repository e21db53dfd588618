"""The settings a flight was flown with, and where each was taken from (first found wins):

- switching gains ``K_s``: PARAM_VALUE ``KS_P..KS_T`` in the log (a change in flight applies from
  the record's time on), else ``--ks``, else ``flightstack_stats.json`` next to the tlog;
- controller: PARAM_VALUE ``CTRL_TYPE``, else ``flightstack_stats.json``, else plain INDI if ``s``
  and ``nu_eq`` are zero throughout;
- post-fault window (t_f, ``post_fault_from_s``) and whether the flight had a fault (``fault``):
  ``--fault-time`` (a fault), else the first STATUSTEXT starting ``"FAULT:"`` (an injected
  fault), else the scenario (:func:`scenario_fault_window`: ``metrics.post_fault_from_s``, else
  its first fault; a fault only if the scenario has one);
- the faults themselves (``fault_marks``, :func:`tools.events.fault_marks`), from what happened:
  ``--fault-time``, else the ``FAULT:`` texts, else the scenario's faults at their own times
  ("from the start" for a rotor damaged from t = 0), whatever the post-fault window;
- rotor limits: ``--rotor-limits-rpm``, else the scenario's airframe, else ``bebop2``;
- sliding band factor: the scenario's ``metrics.sliding_band_factor``, else the schema default;
- stop reason and crash: the plant's end-of-flight STATUSTEXT, else ``sitl_stats.json``.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from flightstack.control.laws import LAW_NAMES, Law
from flightstack.frames import RPM_TO_RAD_S
from flightstack.mavlink.messages import END_OF_FLIGHT, is_crash_reason
from flightstack.schema import AIRFRAME_SCHEMA, ParamError, load, resolve

from tools.events import scenario_fault_marks, text_fault_marks
from tools.flightdata import FlightData
from tools.schemas import METRICS_SCHEMA, JudgedScenario, load_scenario
from tools.tlog_messages import param_values

__all__ = ["scenario_fault_window", "find_scenario", "stats_next_to", "apply_settings", "KS_PARAMS"]

KS_PARAMS = ("KS_P", "KS_Q", "KS_R", "KS_T")            #: the parameters of K_s, channels p, q, r, T
_CTRL_TYPES = {int(law): name for law, name in LAW_NAMES.items()}      # the CTRL_TYPE parameter's values


def scenario_fault_window(sc: JudgedScenario) -> dict:
    """The post-fault window of scenario ``sc``: ``post_fault_from_s`` (``metrics.post_fault_from_s``,
    else its first fault, else None), ``post_fault_source`` (which), ``fault`` (it has a fault)."""
    from_s = sc.fault_time_s
    src = None if from_s is None else f"scenario {sc.name}: " + (
        "metrics.post_fault_from_s" if sc.data["metrics"]["post_fault_from_s"] is not None else "first fault")
    return {"post_fault_from_s": None if from_s is None else float(from_s), "post_fault_source": src,
            "fault": bool(sc.data["faults"])}


def find_scenario(name_or_path) -> JudgedScenario | None:
    """The validated scenario (a Scenario, a name or a YAML path), None when it cannot be found or read."""
    if isinstance(name_or_path, JudgedScenario):
        return name_or_path
    try:
        return load_scenario(name_or_path)
    except (ParamError, OSError, ValueError):
        return None


def stats_next_to(path: Path, name: str) -> dict | None:
    """The JSON file ``name`` in the folder of ``path``, None if absent or unreadable."""
    f = path.parent / name
    try:
        return json.loads(f.read_text()) if f.exists() else None
    except (OSError, ValueError):
        return None


def _gains(fd: FlightData, params: dict, ks, stats) -> None:
    meta = fd.meta
    if all(n in params for n in KS_PARAMS):
        # before a channel's first PARAM_VALUE: --ks, the stats file, else that first value (a
        # ground station's parameter list reports the values in force); then only changes count
        first = [params[n][0][1] for n in KS_PARAMS]
        base = list(ks) if ks is not None else (list(stats["ks"]) if stats and stats.get("ks") else first)
        changes = []
        for i, n in enumerate(KS_PARAMS):
            cur = float(base[i])
            for t, v in params[n]:
                if v != cur:
                    changes.append((t, i, float(v)))
                    cur = v
        meta["ks"] = [float(params[n][-1][1]) for n in KS_PARAMS]
        meta["ks_timeline"] = sorted(changes)
        meta["ks_initial"] = [float(v) for v in base]
        meta["ks_source"] = "PARAM_VALUE KS_P..KS_T in the log"
    elif ks is not None:
        meta["ks"] = meta["ks_initial"] = [float(v) for v in ks]
        meta["ks_source"] = "--ks"
    elif stats and stats.get("ks") is not None:
        meta["ks"] = meta["ks_initial"] = [float(v) for v in stats["ks"]]
        meta["ks_source"] = "flightstack_stats.json"
    else:
        meta["ks"] = meta["ks_initial"] = None
        meta["ks_source"] = None
    meta.setdefault("ks_timeline", [])
    if "CTRL_TYPE" in params:
        meta["controller"] = _CTRL_TYPES.get(int(params["CTRL_TYPE"][-1][1]), "?")
        meta["controller_source"] = "PARAM_VALUE CTRL_TYPE in the log"
    elif stats and stats.get("controller"):
        meta["controller"] = stats["controller"]
        meta["controller_source"] = "flightstack_stats.json"
    elif (fd.has("s") and np.ptp(fd.signals["s"].t_s) >= 1.0 and not np.any(fd["s"])
          and not np.any(fd["nu_eq"])):
        meta["controller"] = LAW_NAMES[Law.INDI]
        meta["controller_source"] = "inferred: s and nu_eq are zero throughout (no SMDO)"
    else:
        meta["controller"] = "?"
        meta["controller_source"] = None


def _fault_window(fd: FlightData, fault_time_s, sc) -> dict:
    fault_ev = next((e for e in fd.events if e["text"].startswith("FAULT:")), None)
    fd.meta["faults_seen"] = [e for e in fd.events if e["text"].startswith("FAULT:")]
    t0 = float(fd.t[0]) if fd.t is not None and fd.t.size else 0.0
    if fault_time_s is not None:
        fd.meta["fault_marks"] = [{"t_s": float(fault_time_s), "text": f"fault at {float(fault_time_s):.3f} s",
                                   "from_start": False, "source": "--fault-time"}]
        return {"post_fault_from_s": float(fault_time_s), "post_fault_source": "--fault-time", "fault": True}
    if fault_ev is not None:
        fd.meta["fault_marks"] = text_fault_marks(fd.events, t0)
        return {"post_fault_from_s": fault_ev["t_s"], "post_fault_source": f"STATUSTEXT \"{fault_ev['text']}\"",
                "fault": True}
    if sc is not None:
        fd.meta["fault_marks"] = scenario_fault_marks(sc.data["faults"], sc.name, t0)
        return scenario_fault_window(sc)
    fd.meta["fault_marks"] = []
    return {"post_fault_from_s": None, "post_fault_source": None, "fault": False}


def apply_settings(fd: FlightData, ks, fault_time_s, sc, rotor_limits_rpm, stats, plant_stats) -> None:
    """Fill ``fd.meta`` with the settings and their sources (see the module docstring).

    Parameters
    ----------
    fd : a tlog's flight (``fd.tlog``, ``fd.events`` and the FCS signals read)
    ks, fault_time_s, rotor_limits_rpm : the command line's values (or None)
    sc : the flight's Scenario, or None
    stats, plant_stats : ``flightstack_stats.json`` and ``sitl_stats.json`` next to the tlog (or None)
    """
    meta = fd.meta
    _gains(fd, param_values(fd.tlog), ks, stats)
    meta.update(_fault_window(fd, fault_time_s, sc))
    if rotor_limits_rpm is not None:
        lo, hi = rotor_limits_rpm
        meta["rotor_limits_source"] = "--rotor-limits-rpm"
    else:
        af = sc.airframe if sc is not None else load(resolve("bebop2", "airframes"), AIRFRAME_SCHEMA)
        lo, hi = af["actuator"]["min_speed_rpm"], af["actuator"]["max_speed_rpm"]
        meta["rotor_limits_source"] = f"airframe of scenario {sc.name}" if sc is not None else "airframe bebop2 (default)"
    meta["rotor_limits_rad_s"] = [float(lo) * RPM_TO_RAD_S, float(hi) * RPM_TO_RAD_S]
    meta["sliding_band_factor"] = float(sc.data["metrics"]["sliding_band_factor"] if sc is not None
                                        else METRICS_SCHEMA["sliding_band_factor"].default)
    meta["sliding_band_factor_source"] = f"scenario {sc.name}" if sc is not None else "schema default"
    end = next((e for e in fd.events if e["text"].startswith(END_OF_FLIGHT)), None)
    if end is not None:
        reason = end["text"][len(END_OF_FLIGHT):].strip(" ()")
        meta["stop_reason"], meta["stop_source"] = reason, "plant STATUSTEXT"
    elif plant_stats and plant_stats.get("stop_reason"):
        meta["stop_reason"], meta["stop_source"] = plant_stats["stop_reason"], "sitl_stats.json"
    else:
        meta["stop_reason"], meta["stop_source"] = None, None
    r = meta["stop_reason"]
    meta["crashed"] = None if r is None else is_crash_reason(r)
    meta["stack_stats"] = {k: stats[k] for k in ("overruns", "late_ticks", "missed_deadlines", "jitter_us",
                                                  "duplicate_samples", "rejected_values", "stop_reason")
                           if stats and k in stats} if stats else None
