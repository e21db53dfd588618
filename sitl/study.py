"""The Sec. 4 study: fly every run of a study file, tabulate, and check the paper's claims.

A claim's verdict is computed from the metrics, never tuned: "sliding held" (:func:`sliding_held`,
the one definition ``sitl campaign`` uses too) means that the run did not crash and that after
``s_i`` first reached its band, ``|s_i|`` stayed in it except for at most
``study.sliding_held_max_lost_s`` seconds in every channel (see ``tools.metrics``); a run without
the time off its band (no SMDO) has no verdict (None), which no claim counts as held.

The runs a claim reads are found by :func:`matches` (scenario, law, K_s); :data:`SEC4_RUNS` are
those of the Sec. 4 claims, which :func:`evaluate_claims` always returns all of
(:data:`N_SEC4_CLAIMS`), "n/a" where a run is missing.

The paper's gains are the study files' (``paper_gains`` of ``params/studies/sec4.yaml`` and
``sec5.yaml``, which fly them): :func:`paper_gains` reads them, :data:`INDI_KS`,
:data:`PAPER_NDI_KS` and the ``FLIGHT_*`` gains are what it read.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from flightstack.control.laws import LAW_NAMES, Law
from flightstack.schema import dump_yaml, load, resolve
from tools.figures import write_figures
from tools.flightdata import CHANNELS, save_flight_data
from tools.metrics import flight_metrics
from tools.text import MISSING, format_values

from sitl.config import load_sensors
from sitl.inprocess import fly, load_controller, load_scenario
from sitl.launcher import fly_mavlink, mavlink_history
from sitl.schemas import STUDY_SCHEMA

__all__ = ["run_study", "evaluate_claims", "format_table", "sliding_held", "matches", "SEC4_RUNS", "N_SEC5_CLAIMS",
           "N_SEC4_CLAIMS", "paper_gains", "INDI_KS", "PAPER_NDI_KS", "FLIGHT_INDI_KS", "FLIGHT_NDI_HG",
           "FLIGHT_NDI_VHG", "paper_ks"]


def paper_gains(study: str) -> dict:
    """The paper's gains a study file (a name in ``params/studies`` or a path) writes down, its
    ``paper_gains``: ``{(name, scenario or None): K_s}``, each K_s a tuple of 4 floats."""
    spec = load(resolve(study, "studies"), STUDY_SCHEMA)
    return {(g["name"], g["scenario"]): tuple(float(v) for v in g["ks"]) for g in spec["paper_gains"]}


_SEC4_GAINS, _SEC5_GAINS = paper_gains("sec4"), paper_gains("sec5")
#: Sec. 4.2: INDI-SMC/SMDO's K_s, the same in every case
INDI_KS = _SEC4_GAINS["indi_smc", None]
#: Sec. 4.1, 4.2: NDI-SMC/SMDO's K_s per case (scenario -> K_s), in the study file's order
PAPER_NDI_KS = {scenario: ks for (name, scenario), ks in _SEC4_GAINS.items() if name == "ndi_smc"}


_INDI_SMC, _NDI_SMC = LAW_NAMES[Law.INDI_SMC], LAW_NAMES[Law.NDI_SMC]
#: the runs the Sec. 4 claims read: (scenario, law, K_s)
SEC4_RUNS = (tuple((s, _INDI_SMC, INDI_KS) for s in PAPER_NDI_KS)
             + tuple((s, _NDI_SMC, ks) for s, ks in PAPER_NDI_KS.items())
             + tuple((s, _NDI_SMC, INDI_KS) for s in PAPER_NDI_KS))


def sliding_held(m: dict, max_lost_s: float, key: str = "sliding_lost_s"):
    """Sliding held in the metrics ``m``: no crash and no channel off its band longer than
    ``max_lost_s`` (``key``: the time off the band over the flight, or
    ``sliding_lost_post_fault_s``); None where ``m`` has no such time (a law without SMDO)."""
    lost = m.get(key)
    if lost is None:
        return None
    return (not m["crashed"]) and max(lost) <= max_lost_s


def matches(m: dict, scenario: str, controller: str, ks, own_link: bool = False) -> bool:
    """Whether the metrics ``m`` are of a run of ``controller`` with ``ks`` on ``scenario``;
    ``own_link``: over the scenario's own link only (no mocap loss or burst override)."""
    return (m["scenario"] == scenario and m["controller"] == controller and m.get("ks") is not None
            and np.allclose(m["ks"], ks)
            and not (own_link and (m.get("mocap_loss") is not None or m.get("mocap_burst_s") is not None)))


def _find(results, scenario, controller, ks, own_link=False):
    """The metrics of the first run of :func:`matches`, or None."""
    return next((r["metrics"] for r in results if matches(r["metrics"], scenario, controller, ks, own_link)), None)


def _held(m, key, thr) -> bool:
    return sliding_held(m, thr, key) is True


def _yes(ok: bool) -> str:
    return "yes" if ok else "no"


def evaluate_claims(results: list[dict], thr: float) -> list[dict]:
    """The paper's Sec. 4 statements next to what was measured.

    Returns a list of ``{"paper", "measured", "reproduced"}`` with ``reproduced`` one of
    ``"yes"``, ``"no"``, ``"n/a"`` (the measurement cannot speak to the claim, or a run it needs
    is not in the study).
    """
    claims = []
    indi = [_find(results, s, _INDI_SMC, INDI_KS) for s in PAPER_NDI_KS]
    measured = "; ".join(f"{s}: lost {format_values(m['sliding_lost_s'], 2)} s" + (" CRASHED" if m["crashed"] else "")
                         for s, m in zip(PAPER_NDI_KS, indi) if m)
    claims.append({
        "paper": "INDI-SMC/SMDO with fixed K_s = diag(2, 2, 0.5, 1) keeps all sliding variables on their "
                 "surfaces in all three cases",
        "measured": measured or "not run",
        "reproduced": "n/a" if None in indi else _yes(all(_held(m, "sliding_lost_s", thr) for m in indi))})
    m = _find(results, "sim_fault50", _NDI_SMC, INDI_KS)
    claims.append({
        "paper": "NDI-SMC/SMDO with the same K_s does not keep sliding after the 50 % fault",
        "measured": (f"post-fault lost {format_values(m['sliding_lost_post_fault_s'], 2)} s"
                     + (f", crashed ({m['crash_reason']})" if m["crashed"] else "")) if m else "not run",
        "reproduced": "n/a" if m is None else _yes(not _held(m, "sliding_lost_post_fault_s", thr))})
    for s, ks in PAPER_NDI_KS.items():
        m = _find(results, s, _NDI_SMC, ks)
        claims.append({
            "paper": f"NDI-SMC/SMDO keeps sliding in {s} with K_s = diag{ks}",
            "measured": (f"lost {format_values(m['sliding_lost_s'], 2)} s, max|nu_eq| {format_values(m['max_abs_nu_eq'])}"
                         + (f", crashed ({m['crash_reason']})" if m["crashed"] else "")) if m else "not run",
            "reproduced": "n/a" if m is None else _yes(_held(m, "sliding_lost_s", thr))})
    ndi = _find(results, "sim_fault50", _NDI_SMC, PAPER_NDI_KS["sim_fault50"])
    ind = indi[2]
    if ndi and ind:
        nu = np.array(ndi["max_abs_nu_eq"]) / np.array(ind["max_abs_nu_eq"])
        sg = np.array(ndi["max_abs_sigma"]) / np.array(ind["max_abs_sigma"])
        bound = np.array(PAPER_NDI_KS["sim_fault50"]) / np.array(INDI_KS)
        # |nu_eq,i| <= K_s,i: a ratio of saturated observers only restates the gain ratio, and a
        # crashed run's maxima describe the crash, so such comparisons are "n/a".
        sat = [i for i in range(4) if ndi["max_abs_nu_eq"][i] >= 0.98 * ndi["ks"][i]
               or ind["max_abs_nu_eq"][i] >= 0.98 * ind["ks"][i]]
        crash = [r for r, m in (("NDI", ndi), ("INDI", ind)) if m["crashed"]]

        def verdict(chans, ok):
            if crash:
                return "n/a"
            if any(c in sat for c in chans):
                return "n/a"
            return "yes" if ok else "no"

        note = ((f"; {' and '.join(crash)} run crashed" if crash else "")
                + (f"; observer saturated at K_s in channels {[CHANNELS[i] for i in sat]}"
                   if sat else ""))
        claims.append({
            "paper": _RATIO_CLAIMS[0],
            "measured": f"max|nu_eq| ratio NDI/INDI p {nu[0]:.1f}, q {nu[1]:.1f} (bounded by the gain ratio "
                        f"{bound[0]:.0f}, {bound[1]:.0f}, paper_errata.md){note}",
            "reproduced": verdict((0, 1), min(nu[0], nu[1]) >= 30.0)})
        claims.append({
            "paper": _RATIO_CLAIMS[1],
            "measured": f"ratio r {nu[2]:.1f}, T/m {nu[3]:.1f} (gain ratio {bound[2]:.0f}, {bound[3]:.0f}){note}",
            "reproduced": verdict((2, 3), min(nu[2], nu[3]) >= 3.0)})
        claims.append({
            "paper": _RATIO_CLAIMS[2],
            "measured": f"max|sigma| ratio NDI/INDI p {sg[0]:.1f}, q {sg[1]:.1f}"
                        + (f"; {' and '.join(crash)} run crashed" if crash else ""),
            "reproduced": "n/a" if crash else ("yes" if min(sg[0], sg[1]) >= 3.0 else "no")})
    else:                     # a run the ratios need is missing: the claims stand, not judged
        for text in _RATIO_CLAIMS:
            claims.append({"paper": text, "measured": "not run", "reproduced": "n/a"})
    return claims


_RATIO_CLAIMS = ("50 % fault: |nu_eq,p|, |nu_eq,q| about two orders of magnitude smaller under INDI",
                 "50 % fault: |nu_eq,r|, |nu_eq,T/m| about one order of magnitude smaller under INDI",
                 "50 % fault: |sigma_p|, |sigma_q| about one order of magnitude smaller under INDI")


N_SEC4_CLAIMS = 8            #: the Sec. 4 claims, as many as evaluate_claims returns whatever was run

N_SEC5_CLAIMS = 7            #: the Sec. 5 claims, as many as evaluate_flight_claims returns whatever was run

#: Sec. 5.2: the flight tests' K_s of INDI-SMC/SMDO, of NDI-SMC/SMDO's high and very high gains
FLIGHT_INDI_KS = _SEC5_GAINS["indi_smc", None]
FLIGHT_NDI_HG = _SEC5_GAINS["ndi_smc_high", None]
FLIGHT_NDI_VHG = _SEC5_GAINS["ndi_smc_very_high", None]
#: the NDI-SMC/SMDO gains the paper found holding in each flight test (Sec. 5.2: the high gains
#: without fault; Sec. 5.3: the very high gains with the damaged rotor)
_FLIGHT_NDI_KS = {"flight_nofault": FLIGHT_NDI_HG, "flight_fault55": FLIGHT_NDI_VHG}


def paper_ks(scenario: str, law: str):
    """The paper's K_s (p, q, r, T) of ``law`` (``'indi-smc'`` or ``'ndi-smc'``) in ``scenario``:
    the Sec. 5 gains in the two flight tests (INDI's, and NDI's that held there), the Sec. 4 gains
    elsewhere (INDI's in every case, NDI's per Sec. 4 case); None where the paper gives none."""
    if scenario in _FLIGHT_NDI_KS:
        return FLIGHT_INDI_KS if law == _INDI_SMC else _FLIGHT_NDI_KS[scenario] if law == _NDI_SMC else None
    return INDI_KS if law == _INDI_SMC else PAPER_NDI_KS.get(scenario) if law == _NDI_SMC else None


def evaluate_flight_claims(results: list[dict], thr: float) -> list[dict]:
    """The paper's Sec. 5 statements next to what the MAVLink flights measured."""
    def held(m):
        return m is not None and _held(m, "sliding_lost_s", thr)

    def meas(m):
        if m is None:
            return "not run"
        return (f"lost {format_values(m['sliding_lost_s'], 2)} s, rotor sat. {format_values(m['rotor_saturated_s'], 2)} s"
                + (f", crashed ({m['crash_reason']})" if m["crashed"] else ""))

    claims = []
    a = _find(results, "flight_nofault", _INDI_SMC, FLIGHT_INDI_KS, own_link=True)
    b = _find(results, "flight_fault55", _INDI_SMC, FLIGHT_INDI_KS, own_link=True)
    claims.append({"paper": "INDI-SMC/SMDO with K_s = diag(20, 20, 1, 1) holds its sliding surfaces with and "
                            "without the damaged rotor",
                   "measured": f"no fault: {meas(a)}; damaged: {meas(b)}",
                   "reproduced": "n/a" if a is None or b is None else _yes(held(a) and held(b))})
    for s, txt in (("flight_nofault", "without fault (Sec. 5.2: s_r diverges, s_q, s_T off for ~2 s)"),
                   ("flight_fault55", "with the damaged rotor (Sec. 5.3)")):
        m = _find(results, s, _NDI_SMC, FLIGHT_INDI_KS, own_link=True)
        claims.append({"paper": f"NDI-SMC/SMDO with INDI's K_s does not hold sliding {txt}", "measured": meas(m),
                       "reproduced": "n/a" if m is None else _yes(not held(m))})
    m = _find(results, "flight_nofault", _NDI_SMC, FLIGHT_NDI_HG, own_link=True)
    claims.append({"paper": "NDI-SMC/SMDO needs the high gain diag(20, 50, 20, 10) to hold sliding without fault",
                   "measured": meas(m), "reproduced": "n/a" if m is None else _yes(held(m))})
    m = _find(results, "flight_fault55", _NDI_SMC, FLIGHT_NDI_HG, own_link=True)
    claims.append({"paper": "with the damaged rotor the high gain is not enough for NDI-SMC/SMDO",
                   "measured": meas(m), "reproduced": "n/a" if m is None else _yes(not held(m))})
    m = _find(results, "flight_fault55", _NDI_SMC, FLIGHT_NDI_VHG, own_link=True)
    claims.append({"paper": "with the damaged rotor NDI-SMC/SMDO holds sliding with the very high gain "
                            "diag(80, 100, 20, 10)",
                   "measured": meas(m), "reproduced": "n/a" if m is None else _yes(held(m))})
    v = m
    i = _find(results, "flight_fault55", _INDI_SMC, FLIGHT_INDI_KS, own_link=True)
    both = v is not None and i is not None
    claims.append({"paper": "damaged rotor: rotor 1 saturates at 3000 rpm for 0.3 s under NDI very high gain; "
                            "INDI-SMC/SMDO stays within the limits",
                   "measured": (f"NDI-VHG rotor sat. {format_values(v['rotor_saturated_s'], 2)} s; "
                                f"INDI {format_values(i['rotor_saturated_s'], 2)} s") if both else "not run",
                   "reproduced": _yes(sum(i["rotor_saturated_s"]) == 0.0 and v["rotor_saturated_s"][0] > 0.0)
                   if both else "n/a"})
    return claims


def format_table(results: list[dict]) -> str:
    """A Markdown table of the runs."""
    head = ("| scenario | controller | K_s | crashed | RMS err after t_f [deg] (phi, theta, psi) | "
            "sliding lost [s] (p, q, r, T) | max abs nu_eq (p, q, r, T) | max abs sigma (p, q, r, T) | "
            "rotor sat. [s] | height RMS [m] | mocap lost | failsafe at [s] | RTF |")
    lines = [head, "|" + "---|" * 13]
    for r in results:
        m = r["metrics"]
        pf = m["rms_error_post_fault_deg"] or {}
        lines.append("| " + " | ".join([
            m["scenario"], r["label"] or m["controller"], format_values(m["ks"]), "yes" if m["crashed"] else "no",
            format_values([pf.get("phi"), pf.get("theta"), pf.get("psi")], 2), format_values(m["sliding_lost_s"], 2),
            format_values(m["max_abs_nu_eq"]), format_values(m["max_abs_sigma"]), format_values(sum(m["rotor_saturated_s"]), 2),
            format_values(m["height_rms_error_m"], 2),
            MISSING if m.get("mocap_lost_fraction") is None else f"{100 * m['mocap_lost_fraction']:.0f} %",
            format_values(m.get("failsafe_s"), 3), f"{m['real_time_factor']:.0f}"]) + " |")
    return "\n".join(lines)


def _fly_mavlink_run(run, sc, ctrl, d):
    """One study run as two MAVLink processes; sensor overrides go to a sensors file in ``d``."""
    sensors = load_sensors(run["sensors"] or sc.data["sensors"])
    if run["mocap_loss"] is not None:
        sensors["wifi"]["loss"] = run["mocap_loss"]
    if run["mocap_burst_s"] is not None:
        sensors["wifi"]["burst_mean_s"] = run["mocap_burst_s"]
    if run["mocap_burst_gap_s"] is not None:
        sensors["wifi"]["burst_gap_mean_s"] = run["mocap_burst_gap_s"]
    (d / "sensors.yaml").write_text(dump_yaml(sensors))
    ctrl_file = d / "controller.yaml"
    ctrl_file.write_text(dump_yaml(ctrl))
    res = fly_mavlink(str(sc.path), d, str(ctrl_file), run["ks"], str(d / "sensors.yaml"), timeout_s=600)
    return mavlink_history(res, sc)


def run_study(study: str, out_dir: str | Path, figures: bool = True, echo=print) -> dict:
    """Fly every run of ``study`` (name in ``params/studies`` or a path); write results to ``out_dir``.

    Writes per run ``<scenario>/<label>/{history.npz, metrics.json}`` (and figures), per scenario
    overlaid comparison figures, and ``study.json`` / ``study.md`` with the table and the claims.
    """
    path = resolve(study, "studies")
    spec = load(path, STUDY_SCHEMA)
    thr = spec["study"]["sliding_held_max_lost_s"]
    out = Path(out_dir)
    results, by_scenario = [], {}
    for i, run in enumerate(spec["runs"]):
        sc = load_scenario(run["scenario"])
        ctrl = load_controller(run["controller"])
        for key in ("angular_acceleration", "washout_cutoff_hz"):
            if run[key] is not None:
                ctrl["estimation"][key] = run[key]
        label = run["label"] or f"{ctrl['controller']['type']} {run['ks']}"
        slug = "".join(c if c.isalnum() else "_" for c in label).strip("_").lower()
        d = out / sc.name / f"{i:02d}_{slug}"
        d.mkdir(parents=True, exist_ok=True)
        if run["transport"] == "mavlink":
            h = _fly_mavlink_run(run, sc, ctrl, d)
        else:
            h = fly(sc, ctrl, run["ks"])
        m = flight_metrics(h)
        m["estimation"] = dict(ctrl["estimation"])
        m["transport"] = run["transport"]
        if run["transport"] == "mavlink":
            m["failsafe_s"] = next((e["t_s"] for e in h.meta["stack_events"] if e["text"].startswith("FAILSAFE")), None)
            m["mocap_loss"] = run["mocap_loss"]
            sent, lost = h.meta.get("mocap_sent"), h.meta.get("mocap_lost")
            m["mocap_lost_fraction"] = (lost / sent) if sent else None
            m["mocap_burst_s"] = run["mocap_burst_s"]
        save_flight_data(d / "history.npz", h)
        (d / "metrics.json").write_text(json.dumps(m, indent=2))
        if figures:
            write_figures([h], d, f"{sc.name}: {label}", [label])
        results.append({"label": label, "dir": str(d), "metrics": m})
        by_scenario.setdefault(sc.name, []).append((h, label))
        echo(f"[{i + 1}/{len(spec['runs'])}] {sc.name:12s} {label:40s} crashed={m['crashed']!s:5s} "
             f"lost={format_values(m['sliding_lost_s'], 2)} RTF={m['real_time_factor']:.0f}")
    if figures:
        for name, runs in by_scenario.items():
            write_figures([h for h, _ in runs], out / name / "comparison", f"{name}: comparison",
                          [lab for _, lab in runs])
    kind = spec["study"]["claims"]
    claims = evaluate_claims(results, thr) if kind == "sec4" else (
        evaluate_flight_claims(results, thr) if kind == "sec5" else [])
    table = format_table(results)
    md = ["# Sec. 4 study", "", table, "", "| paper says | measured | reproduced |", "|---|---|---|"]
    md += [f"| {c['paper']} | {c['measured']} | {c['reproduced']} |" for c in claims]
    (out / "study.md").write_text("\n".join(md) + "\n")
    summary = {"study": str(path), "sliding_held_max_lost_s": thr, "runs": results, "claims": claims}
    (out / "study.json").write_text(json.dumps(summary, indent=2))
    return summary
