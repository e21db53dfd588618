"""``sitl airframe check`` (sitl.airframe_check) and the refusals of an airframe the plant or the
controllers cannot fly; a flight that never leaves the ground says so."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from flightstack.schema import ParamError, params_dir
from sitl import cli
from sitl.airframe_check import airframe_report
from sitl.config import load_scenario

AIRFRAMES = sorted(p.stem for p in (params_dir() / "airframes").glob("*.yaml"))


@pytest.mark.parametrize("name", AIRFRAMES)
def test_hover_and_fault_trims(name):
    """Hover: 4 k w^2 = m g; thrust-to-weight 4 k w_max^2 / (m g); with rotor i at mu the trim
    is the same thrusts (mu_i w_i^2 = w_h^2, the others unchanged) on these symmetric frames."""
    r = airframe_report(name)
    w_h = math.sqrt(r["weight_n"] / (4 * r["k_plant"]))
    np.testing.assert_allclose(r["hover_speeds_rad_s"], w_h, rtol=1e-9)
    assert r["thrust_to_weight"] == pytest.approx(4 * r["k_plant"] * r["speed_limits_rad_s"][1] ** 2 / r["weight_n"])
    assert len(r["fault_trims"]) == 8
    for f in r["fault_trims"]:
        w = np.array(f["speeds_rad_s"])
        mu = np.array(f["effectiveness"])
        np.testing.assert_allclose(mu * w ** 2, w_h ** 2, rtol=1e-9)
        assert f["exists"] == (w.max() <= r["speed_limits_rad_s"][1])
    assert 1.0 <= r["g_m_condition"] < 1e3


def test_px4_quadx_after_half_a_rotor_says_how_tight():
    """PX4's SIH quad-X: 700 of 1000 rad/s at hover (thrust-to-weight 2.04); 50 % off one rotor
    leaves 990 rad/s needed, 10 rad/s to control with: the check says so before any flight."""
    r = airframe_report("px4_sihsim_quadx")
    assert r["thrust_to_weight"] == pytest.approx(4 * 5e-6 * 1000.0 ** 2 / 9.81)
    half = [f for f in r["fault_trims"] if f["loss"] == 0.5]
    assert all(f["exists"] and 9.0 < f["margin_to_max_rad_s"] < 11.0 for f in half)
    assert sum("990 of 1000 rad/s" in n for n in r["notes"]) == 4


def _airframe(tmp_path, mutate, base="bebop2"):
    data = yaml.safe_load((params_dir() / "airframes" / f"{base}.yaml").read_text())
    data["actuator"]["rate_limit_rad_s2"] = float(data["actuator"]["rate_limit_rad_s2"])
    mutate(data)
    p = tmp_path / "af.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


@pytest.mark.parametrize("mutate, key", [
    (lambda d: d["airframe"].update(spin_sign=[1.0, 1.0, 1.0, 1.0]), "airframe.spin_sign"),
    (lambda d: d["airframe"].update(rotor_positions_m=[[0.1, 0.0, 0.0]] * 4, arm_l_m=None, arm_b_m=None),
     "airframe.rotor_positions_m"),
    (lambda d: d["actuator"].update(max_speed_rpm=5000.0), "actuator.max_speed_rpm"),
    (lambda d: d["actuator"].update(min_speed_rpm=7000.0, max_speed_rpm=12000.0), "actuator.min_speed_rpm"),
    (lambda d: d["airframe"].update(mass_kg=-0.374), "airframe.mass_kg"),
    (lambda d: d["airframe"].update(inertia_kgm2=[[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 0.0]]), "airframe.inertia_kgm2"),
    (lambda d: d["airframe"].update(arm_l_m=0.30), "airframe.arm_l_m"),
], ids=["singular-Gm-spins", "singular-Gm-hubs", "no-trim-max", "no-trim-min", "negative-mass", "inertia-not-pd",
        "geometries-disagree"])
def test_check_refuses_in_one_line(tmp_path, capsys, mutate, key):
    """``sitl airframe check BAD``: exit 2, one line on stderr naming the file and the key."""
    p = _airframe(tmp_path, mutate)
    assert cli.main(["airframe", "check", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"sitl: error: {p}: key '{key}'") and "\n" not in err


def test_identified_model_without_thrust_refused(tmp_path):
    """An identified model whose hover thrust coefficient is 0 (the Bebop's file with k_Ct0
    zeroed): the scenario with identified aerodynamics is refused naming aero_model.k_Ct0."""
    p = _airframe(tmp_path, lambda d: d["aero_model"].update(k_Ct0=[0.0] * 16))
    data = yaml.safe_load((params_dir() / "scenarios" / "sim_nofault.yaml").read_text())
    data["airframe"] = str(p)
    sc = tmp_path / "sc.yaml"
    sc.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ParamError) as ei:
        load_scenario(sc)
    assert str(ei.value).startswith(f"{p}: key 'aero_model.k_Ct0'")


def test_check_json_of_a_shipped_airframe(capsys):
    assert cli.main(["airframe", "check", "hummingbird", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["aerodynamics"] == "physics" and len(r["g_m"]) == 4


def test_flight_that_never_leaves_the_ground_says_so(tmp_path, capsys):
    """All four rotors at 20 % from the start: the vehicle stays on the ground with its rotors at
    the maximum; the summary and metrics.json say both (not just ``crashed: False``)."""
    data = yaml.safe_load((params_dir() / "scenarios" / "sim_nofault.yaml").read_text())
    data["scenario"]["duration_s"] = 2.0
    data["commands"]["doublets"] = []
    data["wind"] = {"gusts": []}
    data["faults"] = [{"rotor": i, "time_s": 0.0, "effectiveness": 0.2} for i in range(1, 5)]
    sc = tmp_path / "stuck.yaml"
    sc.write_text(yaml.safe_dump(data, sort_keys=False))
    assert cli.main(["fly", str(sc), "--no-figures", "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert any(w.startswith("never left the ground") for w in m["warnings"])
    assert any(w.startswith("rotors saturated") for w in m["warnings"])
    assert "WARNING: never left the ground" in out


def test_a_flight_started_in_hover_is_not_said_to_stay_on_the_ground(tmp_path):
    """Started in hover at 1 m and held there (no doublet): airborne from the first tick, so no
    "never left the ground" although it climbs less than LEFT_GROUND_M."""
    data = yaml.safe_load((params_dir() / "scenarios" / "sim_nofault.yaml").read_text())
    data["scenario"].update(duration_s=1.0, initial_height_m=1.0)
    data["commands"].update(doublets=[], height_m=1.0)
    data["commands"].pop("height_steps", None)
    data["wind"] = {"gusts": []}
    sc = tmp_path / "hover.yaml"
    sc.write_text(yaml.safe_dump(data, sort_keys=False))
    assert cli.main(["fly", str(sc), "--no-figures", "--out", str(tmp_path / "out")]) == 0
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert not any(w.startswith("never left the ground") for w in m.get("warnings", []))
