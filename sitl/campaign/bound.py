"""``sitl campaign bound DIR [--variant LABEL ...]``: the structural bound of the Sec. 4 runs of a
campaign beside the gains flown and the perturbation measured.

The runs are those ``sitl campaign claims`` judges the paper's claims on (INDI-SMC/SMDO with
``diag(2, 2, 0.5, 1)``, NDI-SMC/SMDO with the paper's gains of each case; not NDI-SMC/SMDO with
INDI's gains), of every variant or of those named. Each is flown again from its stored
configuration (the in-process runner is deterministic) and judged by
``sitl.perturbation.structural_bound``: per window (before the fault from 1 s, after it), the
perturbation the flown law's SMDO must cover at the hover trim (Eqs. 8, 18 with the plant's own
model), Theorem 2's ``E = I - G G_bar^-1`` there, the largest ``|term|`` of Eq. 7 or 17 along
the flight and their sum (the bound over the manoeuvre), the largest measured ``|eps|`` and
``|nu_eq|``. Writes ``DIR/bound.md`` and ``DIR/bound.json``. Channels p, q, r (rad/s^2), T/m
(m/s^2).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from flightstack.control.laws import LAW_NAMES, Law
from flightstack.control.controller_params import build_controller_params
from flightstack.schema import ParamError
from tools.metrics import FROM_S

from sitl.campaign.claims import sec4_rows
from sitl.campaign.results import ResultStore
from sitl.campaign.runs import config_objects
from sitl.inprocess import fly
from sitl.perturbation import structural_bound
from sitl.study import INDI_KS
from tools.text import format_values
from sitl.vehicle import build_plant_params

__all__ = ["run_bound", "write_bound"]


def run_bound(config: dict) -> dict:
    """Fly one resolved run configuration and return its :func:`sitl.perturbation.structural_bound`
    (with ``crashed``)."""
    sc, ctrl, ks = config_objects(config)
    fd = fly(sc, ctrl, ks)
    cparams = build_controller_params(ctrl, sc.airframe, sc.data["scenario"]["control_rate_hz"],
                                      sc.data["model_uncertainty"]["inertia_scale"], ks)
    tf = fd.meta.get("post_fault_from_s")
    res = structural_bound(fd, build_plant_params(sc.airframe, sc.data["plant"]), cparams, FROM_S, tf)
    res["crashed"] = bool(fd.meta["crashed"])
    return res


def write_bound(out_dir, variants=None, echo=print) -> Path:
    """Write ``DIR/bound.md`` and ``bound.json`` (module docstring); returns the Markdown's path."""
    out = Path(out_dir)
    rows, _ = ResultStore(out).read(with_config=True)
    if not rows:
        raise ParamError(str(out / "results"), "<folder>", "a campaign folder with stored runs", "no results")
    chosen = [(r, m) for r, m in sec4_rows(sorted(rows, key=lambda r: r["index"]))
              if m["controller"] == LAW_NAMES[Law.INDI_SMC] or not np.allclose(m["ks"], INDI_KS)]
    known = list(dict.fromkeys(r.get("factor.variant") or "(base)" for r, _ in chosen))
    missing = [v for v in (variants or []) if v not in known]
    if missing:
        raise ParamError(str(out / "results"), "--variant", "a variant of the campaign (" + ", ".join(known) + ")",
                         missing[0])
    lines = ["# The structural bound of the Sec. 4 runs", "",
             "Per window (pre: from 1 s to the fault, post: from the fault): `trim eps` the perturbation of the "
             "flown law at the hover trim (Eqs. 8, 18; 0 for INDI), `rho(E)` and `max row sum |E|` of Theorem 2's "
             "E = I - G G_bar^-1 at trim, `bound` the sum over the terms of Eq. 7 / 17 of their largest |term| along "
             "the flight, `largest term` the one with the largest entry, beside K_s and the measured max |eps| and "
             "max |nu_eq|. Channels p, q, r [rad/s^2], T/m [m/s^2].", "",
             "| variant | scenario | law | K_s | crashed | window | trim eps | rho(E) | max row sum abs E | bound "
             "| largest term | max abs eps | max abs nu_eq |", "|---|" + "---|" * 12]
    result = []
    for r, m in chosen:
        v = r.get("factor.variant") or "(base)"
        if variants and v not in variants:
            continue
        b = run_bound(json.loads(r["config_json"]))
        result.append({"variant": v, "run_id": r["run_id"], "scenario": m["scenario"], "label": r["label"], **b})
        for name, w in b["windows"].items():
            top = max(w["terms"], key=lambda k: max(w["terms"][k] or [0.0]))
            lines.append(f"| {v} | {m['scenario']} | {b['law']} | {format_values(b['ks'])} | {'yes' if b['crashed'] else 'no'} | "
                         f"{name} | {format_values(w['trim_eps'])} | {format_values(w['E_spectral_radius'])} | {format_values(max(w['E_row_norm']))} | "
                         f"{format_values(w['bound'])} | {top} | {format_values(w['max_abs_eps'])} | {format_values(w['max_abs_nu_eq'])} |")
        echo(f"bound: {v} / {m['scenario']} / {b['law']}")
    path = out / "bound.md"
    path.write_text("\n".join(lines) + "\n")
    (out / "bound.json").write_text(json.dumps(result, indent=2, default=lambda x: np.asarray(x).tolist()))
    return path
