"""The in-process runner, the metrics and the command line."""
from __future__ import annotations

import copy
import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

from sitl.cli import main as sitl_main
from sitl.inprocess import fly, load_controller, load_scenario
from tools.flightdata import load_flight_data, save_flight_data
from tools.metrics import flight_metrics, sliding_lost_time

REQUIRED_KEYS = {"controller", "scenario", "ks", "crashed", "rms_error_deg", "rms_error_post_fault_deg",
                 "height_rms_error_m", "max_abs_nu_eq", "max_abs_sigma", "sliding_lost_s",
                 "rotor_saturated_s", "real_time_factor"}


def _short(name: str, duration: float = 4.0):
    sc = load_scenario(name)
    sc.data = copy.deepcopy(sc.data)
    sc.data["scenario"]["duration_s"] = duration
    return sc


@pytest.fixture(scope="module")
def nofault_indi():
    return fly(load_scenario("sim_nofault"), load_controller("indi_smc"))


def test_takeoff_and_height_hold(nofault_indi):
    """From rest on the ground the vehicle climbs to h_c = 1 m and holds it (K_p = 10, K_d = 5:
    a damped second-order response that settles within ~2 s)."""
    h = nofault_indi
    height = -h["position_ned_m"][:, 2]
    assert height[0] == 0.0
    assert not h.meta["crashed"]
    settled = h.t >= 3.0
    assert np.max(np.abs(height[settled] - 1.0)) < 0.05
    assert np.min(height) >= 0.0                         # never below the ground


def test_metrics_schema_and_units(nofault_indi):
    m = flight_metrics(nofault_indi)
    assert REQUIRED_KEYS <= set(m)
    assert m["ks"] == [2.0, 2.0, 0.5, 1.0]
    for key in ("max_abs_nu_eq", "max_abs_sigma", "sliding_lost_s", "rotor_saturated_s"):
        assert len(m[key]) == 4
    # |nu_eq,i| is a low-pass of K_s,i sign(s_i): it can never exceed K_s,i
    assert all(nu <= ks + 1e-12 for nu, ks in zip(m["max_abs_nu_eq"], m["ks"]))
    assert set(m["rms_error_deg"]) == {"phi", "theta", "psi"}
    json.dumps(m)                                         # strict JSON: no numpy types
    assert m["real_time_factor"] > 1.0


def test_deterministic():
    sc = _short("sim_fault50", 6.0)
    a = fly(sc, load_controller("ndi_smc"))
    b = fly(sc, load_controller("ndi_smc"))
    for k in a.signals:
        np.testing.assert_array_equal(a[k], b[k])


def test_fault_lowers_rotor3_effectiveness_and_raises_its_speed():
    """After rotor 3 loses half its effectiveness, the controller must spin it faster to trim
    (paper Sec. 4.1: "w_3 increases after t = 5 s"), and INDI-SMC/SMDO flies the whole of
    sim_fault50 (README, Results: not crashed) with the attitude bounded: tracking error within
    25 deg in roll and pitch (19 and 14 deg measured, in the doublets right after the fault;
    crash at 80 deg tilt), 5 deg in yaw, height within 5 cm of 1 m from 3 s."""
    h = fly(load_scenario("sim_fault50"), load_controller("indi_smc"))
    t = h.t
    assert not h.meta["crashed"] and h.meta["crash_reason"] == ""
    assert t[-1] == pytest.approx(12.0 - 1.0 / 500)                     # flown to the end
    err = np.rad2deg(h["euler_c_rad"] - h["euler_rad"])
    err[:, 2] = (err[:, 2] + 180.0) % 360.0 - 180.0
    assert np.all(np.abs(err[t >= 1.0]).max(axis=0) < [25.0, 25.0, 5.0])
    assert np.max(np.abs(-h["position_ned_m"][t >= 3.0, 2] - 1.0)) < 0.05
    assert np.all(h["effectiveness"][t < 5.0] == 1.0)
    assert np.all(h["effectiveness"][t >= 5.0, 2] == 0.5)
    w3_before = h["rotor_speed_rad_s"][(t > 4.5) & (t < 5.0), 2].mean()
    w3_after = h["rotor_speed_rad_s"][(t > 6.5) & (t < 7.0), 2].mean()
    # thrust ~ mu w^2: holding a comparable share of the weight needs w3 up by about sqrt(2)
    assert w3_after > 1.2 * w3_before


def test_history_roundtrip(tmp_path, nofault_indi):
    p = save_flight_data(tmp_path / "h.npz", nofault_indi)
    back = load_flight_data(p)
    assert back.meta == json.loads(json.dumps(nofault_indi.meta))
    np.testing.assert_array_equal(back["sigma"], nofault_indi["sigma"])
    assert set(back.signals) == set(nofault_indi.signals)            # height_m and ks derived again
    np.testing.assert_array_equal(back.t, nofault_indi.t)


@pytest.mark.parametrize("s, band, expected_ticks", [
    (np.array([0.5, 0.2, 0.0, 0.001, -0.001, 0.3, 0.3, 0.0]), 0.01, 2),   # enters at tick 2, 2 ticks out
    (np.array([0.5, 0.4, 0.3]), 0.01, 3),                                  # never reached: all lost
    (np.array([0.5, -0.5, 0.002]), 0.01, 1),                               # sign change counts as reaching
])
def test_sliding_lost_time(s, band, expected_ticks):
    assert sliding_lost_time(s, band, 0.002) == pytest.approx(expected_ticks * 0.002)


def test_cli_fly_writes_outputs(tmp_path, capsys):
    sc_file = tmp_path / "short.yaml"
    text = (load_scenario("sim_fault25").path.read_text().replace("duration_s: 12.0", "duration_s: 2.0"))
    sc_file.write_text(text)
    rc = sitl_main(["fly", str(sc_file), "--controller", "ndi-smc", "--ks", "50,40,4,10",
                    "--out", str(tmp_path / "run")])
    assert rc == 0
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["controller"] == "ndi-smc" and m["ks"] == [50.0, 40.0, 4.0, 10.0]
    for f in ("history.npz", "tracking.png", "sliding.png", "nu_eq.png", "rotors.png"):
        assert (tmp_path / "run" / f).stat().st_size > 0
    assert "RMS attitude error" in capsys.readouterr().out


def test_figures_of_a_constant_command_leave_out_its_psd_panels(tmp_path):
    """Plain INDI has no SMC part: u_smc is zero throughout, its PSD too. Those panels are left
    out with a note (no matplotlib "no positive values" warning); the PSD of u is drawn."""
    from tools.figures import write_figures
    h = fly(_short("sim_nofault", 2.0), load_controller("indi"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        written, skipped = write_figures([h], tmp_path, "indi")
    assert tmp_path / "psd.png" in written
    assert "u_smc is constant" in skipped["psd.png panels of u_smc"] and "psd.png panels of u" not in skipped
    assert "nu_eq.png" in skipped                                    # no SMDO


@pytest.mark.parametrize("args, needle", [
    (["fly", "no_such_scenario"], "no_such_scenario"),
    (["fly", "sim_nofault", "--controller", "pid"], "pid"),
])
def test_cli_user_errors_are_one_line(args, needle, capsys):
    rc = sitl_main(args)
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err and "expected" in err and "Traceback" not in err


def test_cli_bad_ks_is_refused():
    r = subprocess.run([sys.executable, "-m", "sitl.cli", "fly", "sim_nofault", "--ks", "1,2,x"],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "KP,KQ,KR,KT" in r.stderr and "Traceback" not in r.stderr
