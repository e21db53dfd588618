"""``sitl tune`` (``sitl.campaign.tune``) on a case whose answer is known.

The known case: the vehicle hovers at 1 m with every rotor at effectiveness ``mu`` from t = 0
(its trim is that of the damaged rotors), no commands, no wind, the controller's inertia exact.
NDI-SMC/SMDO's model of the thrust channel is ``T/m = k sum(w^2) / m`` (the hover model, blind to
``mu``): while the true thrust holds ``g``, the model says ``g / mu``, so the perturbation of the
thrust channel is the constant ``eps_T = g (1 - 1/mu)`` (Eq. 7). The SMDO keeps ``s_T`` on its
band if and only if ``K_s,T >= |eps_T|`` (Eq. 8): below it, ``s_T`` drifts off at
``|eps_T| - K_s,T`` for the rest of the flight. So the smallest holding ``K_s,T`` is
``E = g (1/mu - 1)`` (9.81 (1/0.8 - 1) = 2.45 m/s^2), up to the hover model's own thrust error
(the identified model against ``k``: about 0.02 m/s^2, under 1 %). The search must bracket it:
its answer holds, its largest failing gain fails, the two within the 5 % tolerance, and ``E``
between them (allowing 2 % for the model's thrust error).
"""
from __future__ import annotations

import json

import pytest
import yaml

from sitl.config import load_scenario
from sitl.campaign.factors import Plan
from sitl.campaign.runs import run_task
from sitl.campaign.schema import load_campaign
from sitl.cli import main as sitl_main

TOL = 0.05                  # the search's tolerance (the default)
MODEL_SLACK = 0.02          # the hover model's own thrust error, relative


def _known_case(path, mu: float):
    """The hover with every rotor at ``mu`` (module docstring)."""
    sc = {"scenario": {"description": f"known answer: hover, every rotor at {mu} from t = 0", "duration_s": 3.0,
                       "control_rate_hz": 500.0, "plant_rate_hz": 2000.0, "initial_height_m": 1.0},
          "controller": "ndi_smc", "model_uncertainty": {"inertia_scale": 1.0}, "commands": {"height_m": 1.0},
          "faults": [{"rotor": r, "effectiveness": mu, "time_s": 0.0} for r in (1, 2, 3, 4)]}
    path.write_text(yaml.safe_dump(sc))
    sc = load_scenario(path)
    return sc.airframe["environment"]["gravity_m_s2"] * (1.0 / mu - 1.0)


@pytest.mark.parametrize("mu", [0.8, 0.6])
def test_tune_brackets_a_known_thrust_perturbation(tmp_path, mu, capsys):
    f = tmp_path / "hover_weak_rotors.yaml"
    E = _known_case(f, mu)
    out = tmp_path / "tune"
    assert sitl_main(["tune", str(f), "--controller", "ndi-smc", "--channels", "T", "--out", str(out)]) == 0
    res = json.loads((out / "tune.json").read_text())
    ks, lo = res["ks"][3], res["fails_below"][3]
    assert res["held"] and res["channels"] == ["T"]
    assert lo <= E * (1 + MODEL_SLACK) and ks >= E * (1 - MODEL_SLACK)          # E between them
    assert lo < ks <= lo * (1 + TOL) + 1e-12                                      # within the tolerance
    assert res["ks"][:3] == [4.0, 5.0, 3.0] and res["fails_below"][:3] == [None, None, None]   # not searched
    # every probe recorded; the answer's flight holds, the largest failing one fails
    assert res["flights"] == len(res["probes"]) >= 3
    assert [p["n"] for p in res["probes"]] == list(range(1, res["flights"] + 1))
    for p in res["probes"]:
        assert len(p["ks"]) == 4 and len(p["lost_s"]) == 4 and isinstance(p["crashed"], bool)
        assert p["held"] == (not p["crashed"] and p["lost_s"][3] <= 0.1)
    assert any(p["held"] and p["ks"] == res["ks"] for p in res["probes"])
    assert any(not p["held"] and p["ks"][3] == lo for p in res["probes"])
    assert res["probes"][0]["stage"] == "start" and res["probes"][0]["ks"] == [4.0, 5.0, 3.0, 8.0]
    # the start estimate (fsa gains: eta + max|eps|, eta 10 %) bounds the perturbation from above
    assert E <= res["start_estimate"][3] <= 2.0 * E
    md = (out / "tune.md").read_text()
    assert md.count("\n| ") >= res["flights"] + 4 and f"found in {res['flights']} flights" in md
    assert f"in {res['flights']} flights" in capsys.readouterr().out


def test_tune_in_a_campaign_gives_the_same_answer(tmp_path):
    """``mode: tune``: the same search, run as a campaign task, gives the same gains."""
    f = tmp_path / "hover_weak_rotors.yaml"
    E = _known_case(f, 0.8)
    camp = tmp_path / "tune_campaign.yaml"
    camp.write_text(yaml.safe_dump({"campaign": {"scenario": str(f), "controller": "ndi_smc", "mode": "tune"},
                                    "tune": {"channels": "T"}}))
    run = Plan(load_campaign(camp)).run(0)
    row = run_task(run.task())
    assert row["status"] == "ok" and row["tune.held"] is True, row["error"]
    assert row["tune.fails_below.T"] <= E * (1 + MODEL_SLACK) and row["tune.ks.T"] >= E * (1 - MODEL_SLACK)
    assert row["tune.ks.T"] <= row["tune.fails_below.T"] * (1 + TOL) + 1e-12
    out = tmp_path / "cli"
    assert sitl_main(["tune", str(f), "--controller", "ndi_smc", "--channels", "T", "--out", str(out)]) == 0
    assert json.loads((out / "tune.json").read_text())["ks"][3] == row["tune.ks.T"]
    assert len(json.loads(row["tune.probes_json"])) == row["tune.flights"]


def test_tune_refuses_plain_indi_and_bad_channels(tmp_path, capsys):
    assert sitl_main(["tune", "sim_nofault", "--controller", "indi", "--out", str(tmp_path / "a")]) == 2
    assert "key 'controller.type': expected an SMC/SMDO controller" in capsys.readouterr().err
    assert sitl_main(["tune", "sim_nofault", "--channels", "p,x", "--out", str(tmp_path / "b")]) == 2
    assert "--channels: key 'channels': expected distinct channels of p, q, r, T" in capsys.readouterr().err
