"""The gains search (``sitl tune``): the smallest SMDO switching gains ``K_s`` per channel that
keep sliding held on a scenario (each searched channel off its band at most ``max_lost_s``,
``tools.metrics.sliding_lost_time``, and no crash).

1. **Start.** Fly the controller's gains (or the given ones) once; the start estimate per channel
   is ``fsa gains``' ``K_s,needed = eta + max|eps|`` (Eqs. 8, 18; ``tools.gains.gain_advice``
   on this flight): ``|eps|`` is the largest ``|nu_eq|`` while ``s`` was inside its band, and,
   where sliding was lost, at least the drift of ``s`` off the band
   (``s[k+1] - s[k] = dt (eps_k - K_s sign(s_k))``); ``eta = margin x max|eps|``. A channel that
   failed in that flight starts at no less than twice its gain.
2. **Until it holds.** Fly the estimate; while it does not hold, raise every channel that was off
   its band too long to the larger of twice its gain and the new flight's estimate (all searched
   channels if the flight crashed with none off its band too long), up to ``K_s = 1e4``.
3. **Down, channel by channel** (in the order given, the others at their current gains): halve the
   channel's gain while the flight still holds (down to ``floor_fraction`` of its first holding
   gain), then bisect geometrically between the largest failing and the smallest holding gain
   until they are within ``tolerance`` (5 %): the answer is that smallest holding gain.

   A failing gain known from step 2 (flown while other channels were lower) is flown again
   first, the others at their current gains.

Every flight is a probe, recorded with its gains, time off the band per channel, crash and
verdict. The answer for each channel ``i`` is bracketed: ``ks[i]`` holds and ``fails_below[i]``
(``>= ks[i] / (1 + tolerance)``) does not, in flights with the channels searched before ``i`` at
their answers and those after it at their gains from step 2; the answer as a whole was flown
and holds.
"""
from __future__ import annotations

import json
import math

import numpy as np

from flightstack.frames import RPM_TO_RAD_S
from flightstack.control.laws import law_of

from tools.gains import gain_advice
from tools.flightdata import FlightData
from tools.metrics import flight_metrics
from tools.text import MISSING, format_values

from sitl.campaign.schema import CHANNEL_NAMES, TUNE_SCHEMA
from sitl.inprocess import fly

__all__ = ["tune_gains", "tune_row", "tune_markdown", "start_estimate", "no_answer_reason", "MAX_GAIN"]

MAX_GAIN = 1e4          #: the controller schema's bound on K_s


def start_estimate(h: FlightData, margin: float, max_lost_s: float) -> list:
    """``K_s,needed`` per channel from one flight (``fsa gains``); None where it cannot say."""
    if len(h.t) < 2:
        return [None] * 4
    adv = gain_advice(h, margin=margin, max_lost_s=max_lost_s)
    return [c["ks_needed"] for c in adv["channels"]]


def tune_gains(scenario, controller: dict, ks=None, channels=(0, 1, 2, 3), max_lost_s: float | None = None,
               tolerance: float | None = None, margin: float | None = None, max_flights: int | None = None,
               floor_fraction: float | None = None, echo=None, fly_fn=None) -> dict:
    """Search the smallest holding ``K_s`` (module docstring) on ``scenario`` with ``controller``.

    Parameters
    ----------
    scenario : flightstack.config.Scenario
    controller : dict, a validated SMC/SMDO controller file
    ks : (4,) starting gains, default the controller's
    channels : indices of the channels searched (0 p, 1 q, 2 r, 3 T/m); the others keep their gains
    max_lost_s, tolerance, margin, max_flights, floor_fraction : as ``sitl.campaign.schema.TUNE_SCHEMA``
    echo : callable(str) or None, told of every probe
    fly_fn : callable(scenario, controller, ks) -> FlightData, how a probe is flown (default the
        in-process runner, ``sitl.inprocess.fly``; a MAVLink campaign passes its two-process flight)

    Returns
    -------
    dict with ``ks`` (the answer), ``fails_below``, ``held``, ``flights``, ``start_estimate``,
    ``probes`` (every flight), ``note`` and the settings.
    """
    d = {k: s.default for k, s in TUNE_SCHEMA.items()}
    max_lost_s = d["max_lost_s"] if max_lost_s is None else max_lost_s
    tolerance = d["tolerance"] if tolerance is None else tolerance
    margin = d["margin"] if margin is None else margin
    max_flights = d["max_flights"] if max_flights is None else max_flights
    floor_fraction = d["floor_fraction"] if floor_fraction is None else floor_fraction
    if not law_of(controller).smc:
        raise ValueError("plain INDI has no SMDO: no switching gain to search")
    channels = list(channels)
    settings = {"max_lost_s": max_lost_s, "tolerance": tolerance, "margin": margin, "max_flights": max_flights,
                "floor_fraction": floor_fraction}
    probes = []

    class _OutOfFlights(Exception):
        pass

    def probe(k, stage, channel=None):
        if len(probes) >= max_flights:
            raise _OutOfFlights
        h = (fly_fn or fly)(scenario, controller, list(k))
        m = flight_metrics(h)
        lost = m["sliding_lost_s"]
        failing = [i for i in channels if lost[i] > max_lost_s]
        rec = {"n": len(probes) + 1, "stage": stage, "channel": None if channel is None else CHANNEL_NAMES[channel],
               "ks": [float(v) for v in k], "lost_s": lost, "crashed": m["crashed"],
               "crash_reason": m["crash_reason"], "failing": [CHANNEL_NAMES[i] for i in failing],
               "held": not m["crashed"] and not failing, "rotor_saturated_s": m["rotor_saturated_s"]}
        probes.append(rec)
        if echo:
            echo(_probe_line(rec))
        return rec, h

    ks0 = [float(v) for v in (controller["inner_loop"]["k_s"] if ks is None else ks)]
    lo = [None] * 4                          # the largest gain known to fail, per channel
    note = ""
    k = list(ks0)
    estimate = [None] * 4
    try:
        rec, h = probe(ks0, "start")
        estimate = start_estimate(h, margin, max_lost_s)
        held_at = list(ks0) if rec["held"] else None
        for i in channels:
            e = estimate[i] if estimate[i] is not None and estimate[i] > 0 else None
            if CHANNEL_NAMES[i] in rec["failing"] or (rec["crashed"] and not rec["failing"]):
                if CHANNEL_NAMES[i] in rec["failing"]:
                    lo[i] = ks0[i]
                k[i] = max(e or 0.0, 2.0 * ks0[i] if ks0[i] > 0 else 1.0)
            elif e is None:
                k[i] = ks0[i] or 1.0
            else:                            # held at ks0: the estimate only lowers it
                k[i] = min(e, ks0[i]) if ks0[i] > 0 else e
        # 2. raise until it holds
        stage = "estimate"
        while True:
            if held_at is not None and k == held_at:
                break
            rec, h = probe(k, stage)
            stage = "raise"
            if rec["held"]:
                held_at = list(k)
                break
            failing = [CHANNEL_NAMES.index(c) for c in rec["failing"]]
            for i in failing:
                lo[i] = max(lo[i] or 0.0, k[i])
            if held_at is not None:          # the start held and the estimate did not: go back
                k = list(held_at)
                break
            est = start_estimate(h, margin, max_lost_s)
            for i in failing or channels:
                k[i] = max(2.0 * k[i] if k[i] > 0 else 1.0, est[i] or 0.0)
            if any(k[i] > MAX_GAIN for i in channels):
                note = f"no holding gains up to K_s = {MAX_GAIN:g}: {no_answer_reason(scenario, probes)}"
                return _result(None, lo, False, probes, estimate, channels, note, settings)
        # 3. each channel down
        for i in channels:
            hi = k[i]
            floor = floor_fraction * hi
            if lo[i] is not None and lo[i] < hi:       # failed while others were lower: check it now
                rec, _ = probe(k[:i] + [lo[i]] + k[i + 1:], "check", i)
                if rec["held"]:
                    hi = k[i] = lo[i]
                    lo[i] = None
            else:
                lo[i] = None
            if lo[i] is None:
                cand = hi / 2.0
                while cand >= floor:
                    rec, _ = probe(k[:i] + [cand] + k[i + 1:], "down", i)
                    if not rec["held"]:
                        lo[i] = cand
                        break
                    hi = k[i] = cand
                    cand = hi / 2.0
            while lo[i] is not None and hi / lo[i] > 1.0 + tolerance:
                mid = math.sqrt(lo[i] * hi)
                rec, _ = probe(k[:i] + [mid] + k[i + 1:], "bisect", i)
                if rec["held"]:
                    hi = k[i] = mid
                else:
                    lo[i] = mid
            if lo[i] is None:
                note += f"{CHANNEL_NAMES[i]} holds down to {hi:.3g} ({floor_fraction:g} of its first holding gain); "
    except _OutOfFlights:
        note += f"stopped after {max_flights} flights (the answer may not be the smallest); "
        held_probes = [p for p in probes if p["held"]]
        if not held_probes:
            note += f"none held: {no_answer_reason(scenario, probes)}"
            return _result(None, lo, False, probes, estimate, channels, note, settings)
        k = held_probes[-1]["ks"]
    return _result(k, lo, True, probes, estimate, channels, note.strip("; "), settings)


def no_answer_reason(scenario, probes: list) -> str:
    """Why no flight of a search held: the case has no trim (the rotors at full speed, with the
    scenario's faults, lift less than the weight), the rotors saturate, the flights crash, or the
    channels lose their band; from the scenario and the last probes."""
    af = scenario.airframe
    eff = np.ones(4)
    for f in scenario.data.get("faults", []):
        eff[f["rotor"] - 1] = min(eff[f["rotor"] - 1], f["effectiveness"])
    w_max = af["actuator"]["max_speed_rpm"] * RPM_TO_RAD_S
    lift_n = af["simple_model"]["thrust_coeff_k"] * w_max ** 2 * float(eff.sum())
    weight_n = af["airframe"]["mass_kg"] * af["environment"]["gravity_m_s2"]
    reasons = []
    if lift_n < weight_n:
        reasons.append(f"the case has no trim: the rotors at full speed lift {lift_n:.3g} N, the vehicle weighs "
                       f"{weight_n:.3g} N")
    last = probes[-1] if probes else None
    sat = (last or {}).get("rotor_saturated_s") or []
    if any(v and v > 0 for v in sat):
        reasons.append("the rotors saturate (at a limit " + ", ".join(f"{v:.3g}" for v in sat)
                       + " s of the last flight, rotors 1-4)")
    if last is not None and last["crashed"]:
        reasons.append(f"the last flight crashed ({last['crash_reason']})")
    if last is not None and last["failing"] and not reasons:
        reasons.append(f"sliding is lost on {', '.join(last['failing'])} whatever the gain")
    return "; ".join(reasons) or "no flight held"


def _result(k, lo, held, probes, estimate, channels, note, settings) -> dict:
    return {"ks": None if k is None else [float(v) for v in k], "settings": settings,
            "fails_below": [None if (v is None or i not in channels) else float(v) for i, v in enumerate(lo)],
            "held": held, "flights": len(probes), "start_estimate": estimate,
            "channels": [CHANNEL_NAMES[i] for i in channels], "note": note, "probes": probes}


def _g(v, digits=4):
    return format_values(v, digits)


def _probe_line(p: dict) -> str:
    return (f"  flight {p['n']:3d} {p['stage']:8s} {p['channel'] or MISSING:2s} K_s {_g(p['ks'])}"
            f" lost {format_values(p['lost_s'])} s" + (f" CRASHED ({p['crash_reason']})" if p["crashed"] else "")
            + ("  holds" if p["held"] else "  fails"))


def tune_row(res: dict) -> dict:
    """The results columns of one search (a campaign in ``mode: tune``)."""
    row = {"tune.held": res["held"], "tune.flights": res["flights"], "tune.note": res["note"],
           "tune.channels": ",".join(res["channels"]), "tune.probes_json": json.dumps(res["probes"])}
    for key, vals in (("ks", res["ks"]), ("fails_below", res["fails_below"]), ("start", res["start_estimate"])):
        for name, v in zip(CHANNEL_NAMES, vals or [None] * 4):
            row[f"tune.{key}.{name}"] = v
    return row


def tune_markdown(res: dict, title: str) -> str:
    """The answer and every probe as Markdown."""
    lines = [f"# Gains search: {title}", "",
             f"channels searched: {', '.join(res['channels'])}; "
             + (f"found in {res['flights']} flights" if res["held"] else f"not found ({res['flights']} flights)")
             + (f"; {res['note']}" if res["note"] else ""), "",
             "| | " + " | ".join(CHANNEL_NAMES) + " |", "|---|" + "---|" * 4,
             "| start estimate (eta + max abs eps) | " + " | ".join(_g(v) for v in res["start_estimate"]) + " |",
             "| K_s found (holds) | " + " | ".join(_g(v) for v in (res["ks"] or [None] * 4)) + " |",
             "| largest failing | " + " | ".join(_g(v) for v in res["fails_below"]) + " |", "",
             "| flight | stage | channel | K_s (p, q, r, T) | off band [s] (p, q, r, T) | crashed | holds |",
             "|---|---|---|---|---|---|---|"]
    for p in res["probes"]:
        lines.append(f"| {p['n']} | {p['stage']} | {p['channel'] or MISSING} | {_g(p['ks'])} | "
                     f"{format_values(p['lost_s'])} | " + (f"yes ({p['crash_reason']})" if p["crashed"] else "no") + " | "
                     + ("yes" if p["held"] else "no") + " |")
    return "\n".join(lines) + "\n"
