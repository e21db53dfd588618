"""``sitl study`` and the verdicts on the paper's Sec. 4 claims (``sitl.study``).

The verdict rules (README, "Reading the results"; ``sitl/study.py``): sliding is "held" when the
run did not crash and no channel was off its band longer than ``sliding_held_max_lost_s``
(0.1 s); the ``nu_eq`` and ``sigma`` ratio claims are "n/a" when a run crashed, and a ``nu_eq``
ratio also when an observer in the compared channels saturated at its gain (``|nu_eq,i| >= 0.98
K_s,i``: the ratio then only restates the gain ratio); a claim whose run is not in the study
cannot be spoken to either: "n/a". The verdicts are computed on constructed metrics with known
outcomes, and once end to end on a tiny study (three 2 s runs).
"""
from __future__ import annotations

import json
import re

import numpy as np
import pytest
import yaml

from flightstack.config import load_scenario
from flightstack.schema import load, resolve
from sitl.cli import main as sitl_main
from sitl.schemas import STUDY_SCHEMA
from sitl.study import FLIGHT_INDI_KS, FLIGHT_NDI_HG, FLIGHT_NDI_VHG, INDI_KS, PAPER_NDI_KS, evaluate_claims, paper_gains

THR = 0.1
SCENARIOS = tuple(PAPER_NDI_KS)                     # sim_nofault, sim_fault25, sim_fault50


def _m(scenario, controller, ks, lost=(0.0, 0.0, 0.0, 0.0), lost_post=None, crashed=False, nu=None, sigma=None):
    return {"scenario": scenario, "controller": controller, "ks": list(ks), "crashed": crashed,
            "crash_reason": "tilt beyond 80 deg" if crashed else "", "sliding_lost_s": list(lost),
            "sliding_lost_post_fault_s": list(lost if lost_post is None else lost_post),
            "max_abs_nu_eq": list(nu or (0.1, 0.1, 0.1, 0.1)), "max_abs_sigma": list(sigma or (0.1, 0.1, 0.1, 0.1))}


def _runs(*metrics) -> list:
    return [{"label": f"run {i}", "metrics": m} for i, m in enumerate(metrics)]


def _verdict(claims, start: str) -> str:
    hits = [c["reproduced"] for c in claims if c["paper"].startswith(start)]
    assert len(hits) == 1, start
    return hits[0]


INDI_ALL = "INDI-SMC/SMDO with fixed K_s"
NDI_SAME = "NDI-SMC/SMDO with the same K_s does not keep sliding"
NU_PQ = "50 % fault: |nu_eq,p|, |nu_eq,q|"
NU_RT = "50 % fault: |nu_eq,r|, |nu_eq,T/m|"
SIGMA_PQ = "50 % fault: |sigma_p|, |sigma_q|"


def _indi(lost=((0, 0, 0, 0),) * 3, crashed=(False,) * 3):
    return [_m(s, "indi-smc", INDI_KS, lost=lo, crashed=c) for s, lo, c in zip(SCENARIOS, lost, crashed)]


@pytest.mark.parametrize("runs, expected", [
    (_indi(lost=((0, 0.1, 0, 0), (0.05, 0, 0, 0), (0, 0, 0, 0.1))), "yes"),     # at most 0.1 s: held
    (_indi(lost=((0, 0, 0, 0), (0, 0.11, 0, 0), (0, 0, 0, 0))), "no"),          # one channel 0.11 s
    (_indi(crashed=(False, False, True)), "no"),                                  # a crash holds nothing
    (_indi()[::2], "n/a"),                                                        # sim_fault25 not flown
], ids=["held", "lost", "crashed", "not-run"])
def test_claim_indi_holds_in_all_cases(runs, expected):
    assert _verdict(evaluate_claims(_runs(*runs), THR), INDI_ALL) == expected


@pytest.mark.parametrize("run, expected", [
    (_m("sim_fault50", "ndi-smc", INDI_KS, lost=(0, 0, 0, 0), lost_post=(0.3, 0, 0, 0)), "yes"),
    (_m("sim_fault50", "ndi-smc", INDI_KS, lost=(0.5, 0, 0, 0), lost_post=(0, 0.1, 0, 0)), "no"),  # before t_f only
    (_m("sim_fault50", "ndi-smc", INDI_KS, crashed=True), "yes"),
    (_m("sim_fault50", "ndi-smc", (150.0, 90.0, 5.0, 12.0), lost_post=(0.3, 0, 0, 0)), "n/a"),    # other gains
], ids=["lost-after-fault", "held-after-fault", "crashed", "not-run"])
def test_claim_ndi_loses_sliding_after_the_50_percent_fault(run, expected):
    """The claim is about the post-fault window only, and a crash counts as not held."""
    assert _verdict(evaluate_claims(_runs(run), THR), NDI_SAME) == expected


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("lost, crashed, expected", [((0, 0.1, 0, 0), False, "yes"), ((0, 0, 0.2, 0), False, "no"),
                                                     ((0, 0, 0, 0), True, "no"), (None, False, "n/a")],
                         ids=["held", "lost", "crashed", "not-run"])
def test_claim_ndi_keeps_sliding_with_the_papers_gains(scenario, lost, crashed, expected):
    ks = PAPER_NDI_KS[scenario]
    runs = [] if lost is None else [_m(scenario, "ndi-smc", ks, lost=lost, crashed=crashed)]
    runs.append(_m(scenario, "ndi-smc", INDI_KS, lost=(0, 0, 0, 0)))     # the same scenario, other gains
    claim = f"NDI-SMC/SMDO keeps sliding in {scenario} with K_s = diag{ks}"
    assert _verdict(evaluate_claims(_runs(*runs), THR), claim) == expected


def _ratio_runs(ndi_nu, indi_nu=(1.0, 1.0, 0.4, 0.5), ndi_sigma=(3.0, 2.0, 0.5, 0.5), ndi_crashed=False):
    indi = _indi()
    indi[2]["max_abs_nu_eq"], indi[2]["max_abs_sigma"] = list(indi_nu), [0.1, 0.1, 0.1, 0.1]
    ndi = _m("sim_fault50", "ndi-smc", PAPER_NDI_KS["sim_fault50"], nu=ndi_nu, sigma=ndi_sigma, crashed=ndi_crashed)
    return _runs(*indi, ndi)


@pytest.mark.parametrize("runs, expected", [
    # K_s NDI (150, 90, 5, 12), INDI (2, 2, 0.5, 1): nothing within 2 % of its gain
    (_ratio_runs((100.0, 60.0, 4.0, 9.0)), {NU_PQ: "yes", NU_RT: "yes", SIGMA_PQ: "yes"}),   # 100, 60; 10, 18; 30, 20
    (_ratio_runs((100.0, 20.0, 1.0, 9.0), ndi_sigma=(3.0, 0.2, 1, 1)),                       # q 20 < 30; r 2.5 < 3
     {NU_PQ: "no", NU_RT: "no", SIGMA_PQ: "no"}),                                             # sigma q 2 < 3
    (_ratio_runs((148.0, 60.0, 4.0, 9.0)), {NU_PQ: "n/a", NU_RT: "yes", SIGMA_PQ: "yes"}),   # p at 0.99 K_s
    (_ratio_runs((100.0, 60.0, 4.0, 9.0), indi_nu=(1.0, 1.0, 0.4, 0.99)),                    # INDI T at 0.99 K_s
     {NU_PQ: "yes", NU_RT: "n/a", SIGMA_PQ: "yes"}),
    (_ratio_runs((100.0, 60.0, 4.0, 9.0), ndi_crashed=True), {NU_PQ: "n/a", NU_RT: "n/a", SIGMA_PQ: "n/a"}),
], ids=["larger", "not-larger", "ndi-p-saturated", "indi-T-saturated", "crashed"])
def test_claims_nu_eq_and_sigma_ratios(runs, expected):
    """Two orders of magnitude read as a ratio >= 30 for p, q; one order as >= 3."""
    claims = evaluate_claims(runs, THR)
    assert {k: _verdict(claims, k) for k in expected} == expected


# --------------------------------------------------------------------------- end to end
def _g(v) -> str:
    """The table's number format (3 significant digits, 2 for the time columns)."""
    return "-" if v is None else f"{v:.3g}"


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory):
    """``sitl study`` on three 2 s runs of sim_fault50 (the fault moved to 1 s), no figures."""
    d = tmp_path_factory.mktemp("study")
    data = yaml.safe_load(load_scenario("sim_fault50").path.read_text())
    data["scenario"]["duration_s"] = 2.0
    data["faults"][0]["time_s"] = 1.0
    sc = d / "sim_fault50.yaml"                       # the name is the scenario's: the claims find it
    sc.write_text(yaml.safe_dump(data))
    runs = [{"scenario": str(sc), "controller": "indi_smc", "label": "INDI-SMC/SMDO"},
            {"scenario": str(sc), "controller": "ndi_smc", "ks": list(INDI_KS), "label": "NDI, INDI's K_s"},
            {"scenario": str(sc), "controller": "ndi_smc", "ks": list(PAPER_NDI_KS["sim_fault50"]),
             "label": "NDI, paper's 50 % K_s"}]
    study = d / "tiny.yaml"
    study.write_text(yaml.safe_dump({"study": {"description": "tiny"}, "runs": runs}))
    return d, study


def test_study_end_to_end(tiny_study, capsys):
    """The printed table has one row per run with that run's metrics (metrics.json), and each
    printed verdict is what the rules give on those metrics; claims whose runs are not in the
    study are "n/a"."""
    d, study = tiny_study
    rc = sitl_main(["study", "--study", str(study), "--out", str(d / "out"), "--no-figures"])
    out = capsys.readouterr().out
    assert rc == 0
    summary = json.loads((d / "out" / "study.json").read_text())
    ms = [json.loads((p / "metrics.json").read_text()) for p in sorted((d / "out" / "sim_fault50").iterdir())]
    assert len(ms) == 3 and [r["metrics"] for r in summary["runs"]] == ms
    assert not any((d / "out").rglob("*.png"))
    rows = [line for line in out.splitlines() if line.startswith("| sim_fault50 |")]
    assert len(rows) == 3
    for row, m, label in zip(rows, ms, ("INDI-SMC/SMDO", "NDI, INDI's K_s", "NDI, paper's 50 % K_s")):
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[1] == label and m["fault_time_s"] == 1.0
        assert cells[2] == "(" + ", ".join(_g(v) for v in m["ks"]) + ")"
        assert cells[3] == ("yes" if m["crashed"] else "no")
        assert cells[4] == "(" + ", ".join(f"{v:.2g}" for v in m["rms_error_post_fault_deg"].values()) + ")"
        assert cells[5] == "(" + ", ".join(f"{v:.2g}" for v in m["sliding_lost_s"]) + ")"
        assert cells[7] == "(" + ", ".join(_g(v) for v in m["max_abs_sigma"]) + ")"
        assert cells[8] == f"{sum(m['rotor_saturated_s']):.2g}"
    verdicts = {paper: v for v, paper in re.findall(r"\[reproduced: (yes|no|n/a)\] (.+)", out)}
    assert len(verdicts) == len(summary["claims"]) == 8
    assert all(verdicts[c["paper"]] == c["reproduced"] for c in summary["claims"])
    indi, ndi_low, ndi_paper = ms

    def held(m, key="sliding_lost_s"):
        return not m["crashed"] and max(m[key]) <= THR

    def v(start):
        return next(val for paper, val in verdicts.items() if paper.startswith(start))
    assert v(INDI_ALL) == "n/a"                                   # sim_nofault, sim_fault25 not flown
    assert v(NDI_SAME) == ("no" if held(ndi_low, "sliding_lost_post_fault_s") else "yes")
    assert v("NDI-SMC/SMDO keeps sliding in sim_fault50") == ("yes" if held(ndi_paper) else "no")
    assert v("NDI-SMC/SMDO keeps sliding in sim_nofault") == v("NDI-SMC/SMDO keeps sliding in sim_fault25") == "n/a"
    if indi["crashed"] or ndi_paper["crashed"]:
        assert v(NU_PQ) == v(NU_RT) == v(SIGMA_PQ) == "n/a"
    else:
        sg = [a / b for a, b in zip(ndi_paper["max_abs_sigma"], indi["max_abs_sigma"])]
        assert v(SIGMA_PQ) == ("yes" if min(sg[:2]) >= 3.0 else "no")
        nu = [a / b for a, b in zip(ndi_paper["max_abs_nu_eq"], indi["max_abs_nu_eq"])]
        sat = {i for i in range(4) for m in (indi, ndi_paper) if m["max_abs_nu_eq"][i] >= 0.98 * m["ks"][i]}
        for claim, chans, need in ((NU_PQ, (0, 1), 30.0), (NU_RT, (2, 3), 3.0)):
            assert v(claim) == ("n/a" if sat & set(chans) else ("yes" if min(nu[i] for i in chans) >= need else "no"))
    assert (d / "out" / "study.md").read_text().count("| sim_fault50 |") == 3


def test_the_papers_gains_are_the_papers():
    """The gains the claims read (from the study files) are those the paper gives: Sec. 4.2
    INDI-SMC/SMDO diag(2, 2, 0.5, 1) in every case, NDI-SMC/SMDO (4, 5, 3, 8), (50, 40, 4, 10),
    (150, 90, 5, 12) without fault and with the 25 % and 50 % faults; Sec. 5.2 (20, 20, 1, 1), the
    high gain (20, 50, 20, 10) and the very high gain (80, 100, 20, 10)."""
    assert INDI_KS == (2.0, 2.0, 0.5, 1.0)
    assert PAPER_NDI_KS == {"sim_nofault": (4.0, 5.0, 3.0, 8.0), "sim_fault25": (50.0, 40.0, 4.0, 10.0),
                            "sim_fault50": (150.0, 90.0, 5.0, 12.0)}
    assert (FLIGHT_INDI_KS, FLIGHT_NDI_HG, FLIGHT_NDI_VHG) == ((20.0, 20.0, 1.0, 1.0), (20.0, 50.0, 20.0, 10.0),
                                                              (80.0, 100.0, 20.0, 10.0))


@pytest.mark.parametrize("study", ["sec4", "sec5"])
def test_the_papers_gains_are_written_once_in_the_study_file_that_flies_them(study):
    """``paper_gains`` of the study file is where the claims' gains come from, and every one of
    them is flown by a run of that file (in its case, if it is a case's)."""
    spec = load(resolve(study, "studies"), STUDY_SCHEMA)
    gains = paper_gains(study)
    assert len(gains) == len(spec["paper_gains"]) >= 3         # one entry per (name, case)
    for (name, scenario), ks in gains.items():
        assert any(r["ks"] is not None and np.array_equal(r["ks"], ks) and scenario in (None, r["scenario"])
                   for r in spec["runs"]), (study, name, scenario)


def test_the_papers_gains_per_scenario_and_law():
    """``paper_ks``: the Sec. 5 gains in the two flight tests (INDI's diag(20, 20, 1, 1); NDI's high
    gains without fault and very high gains with the damaged rotor, those the paper found holding),
    the Sec. 4 gains in the simulation cases, none for plain INDI."""
    from sitl.study import paper_ks
    assert paper_ks("flight_nofault", "indi-smc") == paper_ks("flight_fault55", "indi-smc") == (20.0, 20.0, 1.0, 1.0)
    assert paper_ks("flight_nofault", "ndi-smc") == (20.0, 50.0, 20.0, 10.0)
    assert paper_ks("flight_fault55", "ndi-smc") == (80.0, 100.0, 20.0, 10.0)
    assert paper_ks("sim_fault50", "indi-smc") == (2.0, 2.0, 0.5, 1.0)
    assert paper_ks("sim_fault50", "ndi-smc") == (150.0, 90.0, 5.0, 12.0)
    assert paper_ks("sim_nofault", "ndi-smc") == (4.0, 5.0, 3.0, 8.0)
    assert paper_ks("flight_nofault", "indi") is None and paper_ks("my_scenario", "ndi-smc") is None
