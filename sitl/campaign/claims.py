"""``sitl campaign claims DIR``: the paper's eight Sec. 4 claims (or, for a campaign of the Sec. 5
flight tests, its seven Sec. 5 claims) judged on every variant of a campaign
(``factors.variant``), from its stored rows alone, and how each sliding verdict depends on the
band and the allowance.

Sec. 5: the rows of ``flight_nofault`` and ``flight_fault55`` are handed to
``sitl.study.evaluate_flight_claims`` (INDI-SMC/SMDO with ``diag(20, 20, 1, 1)`` in both flights,
NDI-SMC/SMDO with INDI's gains in both, the HG gains in both, the VHG gains with the damaged
rotor), judged in the same way under every band and allowance. A campaign with rows of both
kinds is judged on its Sec. 4 rows.

For each variant, the rows of the Sec. 4 cases are handed to ``sitl.study.evaluate_claims``, the
function ``sitl study`` judges the claims with: a claim needs INDI-SMC/SMDO with ``diag(2, 2,
0.5, 1)`` in the three cases, NDI-SMC/SMDO with the paper's gains per case and NDI-SMC/SMDO with
INDI's gains at 50 %. Judged first as ``sitl study`` does (the band ``F K_s dt`` with the
scenario's ``metrics.sliding_band_factor``, the campaign's ``sliding_held_max_lost_s``), then with
every band factor of the rows' ``sliding_lost_s_by_band`` (``metrics.sliding_band_sensitivity``,
3, 10 and 30 by default) and every allowance of ``campaign.held_allowances_s`` (0.1, 0.5 and
1 s): nothing is flown again.

Writes ``DIR/claims.md`` and ``DIR/claims.json``: the verdicts per variant, the numbers behind them
(crash, time off the band, the largest true perturbation before and after the fault, the largest
``nu_eq``, the post-fault RMS error), the verdicts under every band and allowance, and, for every
run, whether sliding held under each.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from flightstack.control.laws import Law, law_of
from flightstack.schema import ParamError

from sitl.campaign.results import CHANNEL_KEYS, ResultStore
from sitl.campaign.schema import HELD_MAX_LOST_S
from tools.text import format_values
from sitl.study import (FLIGHT_INDI_KS, FLIGHT_NDI_HG, FLIGHT_NDI_VHG, INDI_KS, N_SEC4_CLAIMS, N_SEC5_CLAIMS,
                        PAPER_NDI_KS, SEC4_RUNS, evaluate_claims, evaluate_flight_claims, matches,
                        sliding_held)

__all__ = ["write_claims", "sec4_rows", "sec5_rows", "row_metrics", "judged", "variant_claims", "DEFAULT_ALLOWANCES_S",
           "SEC5_SCENARIOS"]

SEC5_SCENARIOS = ("flight_nofault", "flight_fault55")

DEFAULT_ALLOWANCES_S = (0.1, 0.5, 1.0)
_VECTORS = ("ks", "sliding_lost_s", "sliding_lost_post_fault_s", "max_abs_nu_eq", "max_abs_sigma", "max_abs_eps",
            "max_abs_eps_pre_fault", "max_abs_eps_post_fault", "nu_eq_tracking_rms")


def _vector(row: dict, key: str):
    vals = [row.get(f"{key}.{c}") for c in CHANNEL_KEYS]
    return None if all(v is None for v in vals) else vals


def row_metrics(row: dict) -> dict:
    """The metrics of one flown row as ``metrics.json`` has them (the keys the claims and this
    report read), from its flattened columns (``sitl.campaign.results.flatten``)."""
    m = {k: row.get(k) for k in ("scenario", "controller", "crashed", "crash_reason")}
    for k in _VECTORS:
        m[k] = _vector(row, k)
    m["rms_error_post_fault_deg"] = {a: row.get(f"rms_error_post_fault_deg.{a}") for a in ("phi", "theta", "psi")}
    sat = [row.get(f"rotor_saturated_s.r{i}") for i in range(1, 5)]
    m["rotor_saturated_s"] = None if all(v is None for v in sat) else [v or 0.0 for v in sat]
    for key in ("sliding_lost_s_by_band", "sliding_lost_post_fault_s_by_band"):
        bands = sorted({k[len(key) + 1:].rsplit(".", 1)[0] for k in row if k.startswith(key + ".")}, key=float)
        m[key] = {b: _vector(row, f"{key}.{b}") for b in bands} or None
    return m


def judged(m: dict, band: str) -> dict:
    """``m`` with its times off the band replaced by those of the band factor ``band`` (a key of
    ``sliding_lost_s_by_band``); ``m`` itself for a row without them (plain INDI)."""
    by = m.get("sliding_lost_s_by_band")
    if not by:
        return m
    post = m.get("sliding_lost_post_fault_s_by_band") or {}
    return dict(m, sliding_lost_s=by.get(band), sliding_lost_post_fault_s=post.get(band))


def _held(m: dict, allowance_s: float):
    return sliding_held(m, allowance_s)


def variant_claims(metrics: list, allowance_s: float, bands: list, allowances: list, evaluate=evaluate_claims) -> dict:
    """The claims of one variant's runs (``metrics``: their :func:`row_metrics`): ``claims`` as
    ``sitl study`` judges them (``allowance_s``, the rows' own band) and ``sensitivity``:
    ``"F/a"`` -> the verdicts with band factor ``F`` and allowance ``a``; ``evaluate``:
    ``sitl.study.evaluate_claims`` (Sec. 4) or ``evaluate_flight_claims`` (Sec. 5)."""
    res = [{"metrics": m} for m in metrics]
    out = {"claims": evaluate(res, allowance_s), "sensitivity": {}}
    for b in bands:
        jm = [{"metrics": judged(m, b)} for m in metrics]
        for a in allowances:
            out["sensitivity"][f"{b}/{a:g}"] = [c["reproduced"] for c in evaluate(jm, a)]
    return out


def _mark(v) -> str:
    return {"yes": "y", "no": "n", "n/a": "-", True: "y", False: "n", None: "-"}[v]


def sec4_rows(rows: list) -> list:
    """The rows that speak to the claims: a run of ``sitl.study.SEC4_RUNS`` (INDI-SMC/SMDO with
    INDI_KS, NDI-SMC/SMDO with the paper's gains of the case or with INDI_KS, in a Sec. 4 case),
    found as the study finds them (``sitl.study.matches``)."""
    out = []
    for r in rows:
        if r.get("status") not in ("ok", "crashed"):
            continue
        m = row_metrics(r)
        if any(matches(m, *run) for run in SEC4_RUNS):
            out.append((r, m))
    return out


def _group(row: dict) -> str:
    """The runs judged together: the row's variant, and the value of every other factor but the
    scenario and the controller (``fault_mu 0.55``), ``(base)`` without any."""
    parts = [row["factor.variant"]] if row.get("factor.variant") else []
    parts += [f"{k[len('factor.'):]} {row[k]}" for k in sorted(row) if k.startswith("factor.")
              and k not in ("factor.variant", "factor.scenario", "factor.controller") and row[k] is not None]
    return ", ".join(parts) or "(base)"


def sec5_rows(rows: list) -> list:
    """The rows that speak to the Sec. 5 claims: a flight-test scenario, INDI-SMC/SMDO with
    diag(20, 20, 1, 1), NDI-SMC/SMDO with INDI's, the HG or the VHG gains."""
    out = []
    for r in rows:
        if r.get("status") not in ("ok", "crashed") or r.get("scenario") not in SEC5_SCENARIOS:
            continue
        m = row_metrics(r)
        if m["ks"] is None:
            continue
        ks = np.array(m["ks"])
        law = law_of(m["controller"])
        if (law is Law.INDI_SMC and np.allclose(ks, FLIGHT_INDI_KS)) or (
                law is Law.NDI_SMC and any(np.allclose(ks, k) for k in
                                                     (FLIGHT_INDI_KS, FLIGHT_NDI_HG, FLIGHT_NDI_VHG))):
            out.append((r, m))
    return out


def write_claims(out_dir, allowances=None) -> Path:
    """Write ``DIR/claims.md`` and ``claims.json`` (module docstring); returns the Markdown's path."""
    out = Path(out_dir)
    rows, meta = ResultStore(out).read(with_config=False)
    if not rows:
        raise ParamError(str(out / "results"), "<folder>", "a campaign folder with stored runs", "no results")
    camp = (meta or {}).get("campaign", {})
    thr = camp.get("sliding_held_max_lost_s", HELD_MAX_LOST_S)
    allowances = list(allowances or camp.get("held_allowances_s") or DEFAULT_ALLOWANCES_S)
    flown = sec4_rows(sorted(rows, key=lambda r: r["index"]))
    sec = "Sec. 4"
    evaluate = evaluate_claims
    if not flown:
        flown, sec, evaluate = sec5_rows(sorted(rows, key=lambda r: r["index"])), "Sec. 5", evaluate_flight_claims
    variants = list(dict.fromkeys(_group(r) for r, _ in flown))
    bands = sorted({b for _, m in flown for b in (m.get("sliding_lost_s_by_band") or {})}, key=float)
    result = {"name": meta["name"] if meta else out.name, "allowance_s": thr, "bands": bands,
              "allowances_s": allowances, "variants": {}}
    claim_text = None
    nc = N_SEC4_CLAIMS if sec == "Sec. 4" else N_SEC5_CLAIMS
    cols = "| variant | " + " | ".join(f"C{i}" for i in range(1, nc + 1)) + " |"
    md_v = [cols, "|---|" + "---|" * nc]
    md_s = [cols, "|---|" + "---|" * nc]
    md_n = ["| variant | scenario | controller | K_s | crashed | lost [s] (p, q, r, T) | max abs eps before t_f | "
            "max abs eps after t_f | max abs nu_eq | RMS err after t_f [deg] | " + ("rotor sat. [s] | " if nc == 7 else "")
            + "held: F " + ", ".join(bands) + " x " + ", ".join(f"{a:g}" for a in allowances) + " s |",
            "|---|" + "---|" * (10 + (nc == 7))]
    for v in variants:
        vm = [(r, m) for r, m in flown if _group(r) == v]
        res = variant_claims([m for _, m in vm], thr, bands, allowances, evaluate)
        claim_text = claim_text or [c["paper"] for c in res["claims"]]
        runs = []
        for r, m in vm:
            held = {f"{b}/{a:g}": _held(judged(m, b), a) for b in bands for a in allowances}
            runs.append({"run_id": r["run_id"], "scenario": m["scenario"], "label": r["label"], "metrics": m,
                         "held": held})
            pf = m["rms_error_post_fault_deg"]
            md_n.append(f"| {v} | {m['scenario']} | {r['label']} | {format_values(m['ks'])} | {'yes' if m['crashed'] else 'no'} | "
                        f"{format_values(m['sliding_lost_s'], 2)} | {format_values(m['max_abs_eps_pre_fault'])} | "
                        f"{format_values(m['max_abs_eps_post_fault'])} | {format_values(m['max_abs_nu_eq'])} | "
                        f"{format_values([pf['phi'], pf['theta'], pf['psi']], 2)} | "
                        + (f"{format_values(m['rotor_saturated_s'], 2)} | " if nc == 7 else "")
                        + " ".join("".join(_mark(held[f"{b}/{a:g}"]) for a in allowances) for b in bands) + " |")
        result["variants"][v] = {"claims": res["claims"], "sensitivity": res["sensitivity"], "runs": runs}
        md_v.append(f"| {v} | " + " | ".join(c["reproduced"] for c in res["claims"]) + " |")
        md_s.append(f"| {v} | " + " | ".join(
            " ".join("".join(_mark(res["sensitivity"][f"{b}/{a:g}"][i]) for a in allowances) for b in bands)
            for i in range(len(res["claims"]))) + " |")
    runs_text = ("INDI-SMC/SMDO with diag(2, 2, 0.5, 1), NDI-SMC/SMDO with the paper's gains of each case and "
                 "with INDI's gains." if sec == "Sec. 4" else
                 "INDI-SMC/SMDO with diag(20, 20, 1, 1), NDI-SMC/SMDO with INDI's gains, the HG gains diag(20, 50, "
                 "20, 10) and the VHG gains diag(80, 100, 20, 10), in the two flight tests ("
                 + ", ".join(sorted({r.get("transport") or "inprocess" for r, _ in flown})) + ").")
    result["section"] = sec
    lines = [f"# {sec} claims per variant: {result['name']}", "",
             f"Judged as `sitl study` judges them (each scenario's sliding band, allowance {thr:g} s); the "
             f"runs: {runs_text}", ""]
    lines += [f"- C{i + 1}: {t}" for i, t in enumerate(claim_text or [])]
    lines += ["", *md_v, "", "## The verdicts with other bands and allowances", "",
              f"Per claim, one group per band factor F ({', '.join(bands)}; band F K_s dt), one letter per "
              f"allowance ({', '.join(f'{a:g}' for a in allowances)} s): y reproduced, n not, - n/a.", "",
              *md_s, "", "## The runs", "",
              "`held`: sliding held (no crash, no channel off its band longer than the allowance) with each band "
              "factor (groups) and allowance (letters).", "", *md_n]
    path = out / "claims.md"
    path.write_text("\n".join(lines) + "\n")
    (out / "claims.json").write_text(json.dumps(result, indent=2))
    return path
