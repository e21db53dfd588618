"""``fsa identify`` (tools.identify): the INDI effectiveness from a flight, against the plant's own
linearisation at hover (``sitl.airframe_check.plant_linearisation``).

The fits run on the per-tick records of in-process flights of the excitation scenarios (the same
gyro, specific force and rotor speeds a flight stack's tlog carries with ideal sensors); the slow
test flies over MAVLink and runs the command on the stack's tlog.
"""
from __future__ import annotations

import copy
import subprocess
import sys

import numpy as np
import pytest

from flightstack.config import load_airframe, load_controller
from sitl.airframe_check import plant_linearisation
from sitl.config import load_scenario
from sitl.inprocess import fly
from sitl.launcher import fly_mavlink
from sitl.vehicle import build_plant_params
from tools.identify import identify, row_error

CUTOFF_HZ = load_controller("indi_smc")["estimation"]["washout_cutoff_hz"]


def _flown(name, plant=None):
    sc = load_scenario(name)
    if plant is not None:
        sc.data = copy.deepcopy(sc.data)
        sc.data["plant"].update(plant)
    h = fly(sc, load_controller(sc.data["controller"]), None)
    assert not h.meta["crashed"]
    mu = np.ones(4)
    for f in sc.data["faults"]:
        mu[f["rotor"] - 1] *= f["effectiveness"]
    P = build_plant_params(sc.airframe, sc.data["plant"])
    signals = {"t_s": h.t, "gyro_rad_s": h.signals["rates_rad_s"].values,
               "specific_thrust_m_s2": -h.signals["specific_force_m_s2"].values[:, 2],
               "rotor_speed_rad_s": h.signals["rotor_speed_rad_s"].values}
    return signals, P, mu, sc


def _row_errors(g1, reference):
    return [row_error(g1[i], reference[i]) for i in range(4)]


def test_exact_on_the_controllers_model():
    """On the hover-model plant (Eq. 34: no aerodynamic term beyond thrust and torque) the fit
    is the plant: every row within 0.5 %, and G2 the spin-up term -Izz_r SN_i / Izz within 1 %."""
    signals, P, mu, sc = _flown("identify_excitation", {"aerodynamics": "hover"})
    r = identify(signals, CUTOFF_HZ, 1.0)
    errors = _row_errors(r["g1"], plant_linearisation(P))
    assert max(errors) < 0.005, errors
    I = sc.airframe["airframe"]["inertia_kgm2"]
    spin_up = -P.rotor_izz * np.linalg.inv(I)[2, 2] * sc.airframe["airframe"]["spin_sign"]
    np.testing.assert_allclose(r["g2"], spin_up, rtol=0.01)
    assert np.all(r["g1_ci95"] < 0.1 * np.abs(r["g1"]).max(axis=1, keepdims=True))     # intervals resolve each entry


ROWS_WITHIN_5 = [("identify_excitation", 0), ("identify_excitation", 1), ("identify_excitation", 2),
                 ("identify_excitation", 3), ("identify_excitation_hummingbird", 0),
                 ("identify_excitation_hummingbird", 1), ("identify_excitation_hummingbird", 3),
                 pytest.param("identify_excitation_hummingbird", 2, marks=pytest.mark.xfail(
                     strict=True, reason="measured 8.7 %: the Hummingbird's yaw effectiveness (lambda/Izz) is small "
                     "beside its spin-up and yaw damping; the doublets do not separate them to 5 %")),
                 *[(f"identify_excitation_{airframe}", row) for airframe in ("crazyflie2", "px4_sihsim_quadx")
                   for row in range(4)]]
_FITS = {}


def _fit(name):
    """The fit from 1 s of the in-process flight of ``name`` and the plant's linearisation, once."""
    if name not in _FITS:
        signals, P, mu, sc = _flown(name)
        _FITS[name] = identify(signals, CUTOFF_HZ, 1.0), plant_linearisation(P), P, sc
    return _FITS[name]


@pytest.mark.parametrize("name, row", ROWS_WITHIN_5, ids=lambda v: str(v))
def test_rows_within_5_percent_of_the_linearisation(name, row):
    """The issue's accuracy: each row of G1 within 5 % of the plant's linearisation at hover, for
    the Bebop 2 with its identified aerodynamics and three airframes with the physics model, all
    with the same excitation design (the Hummingbird's file with only the airframe changed). The
    Bebop's rows come out 2-3.5 % low: its identified thrust and moments change with the airflow
    the excitation itself makes, which the static linearisation leaves out. Measured: Crazyflie
    2.0 (rotor drag, induced inflow, a spin-up term) 0.15, 0.14, 0.03, 0.97 %; PX4 quad-X (rotor
    terms off, frame drag only, rotor inertia 0: close to the hover model) 0.01-0.02 %."""
    r, reference, _, _ = _fit(name)
    errors = _row_errors(r["g1"], reference)
    assert errors[row] < 0.05, errors


def test_crazyflie_spin_up_term():
    """The Crazyflie's G2 (yaw row against the rotor acceleration) is its spin-up term
    -Izz_r SN_i / Izz within 1 % (measured within 0.1 %), beside a yaw row within 5 %: the fit
    separates the two on an airframe whose rotor inertia is not 0."""
    r, reference, P, sc = _fit("identify_excitation_crazyflie2")
    I = sc.airframe["airframe"]["inertia_kgm2"]
    spin_up = -P.rotor_izz * np.linalg.inv(I)[2, 2] * np.asarray(sc.airframe["airframe"]["spin_sign"])
    np.testing.assert_allclose(r["g2"], spin_up, rtol=0.01)


def test_damaged_rotor_column_halved():
    """50 % off rotor 3 at 4.2 s, identified from 4.4 s: its column of G1 is 0.5 of the healthy
    plant's within 10 %, the other columns 1 within 10 %."""
    signals, P, mu, _ = _flown("identify_excitation_fault50")
    r = identify(signals, CUTOFF_HZ, 4.4)
    healthy = plant_linearisation(P)
    ratio = [float(r["g1"][:, j] @ healthy[:, j] / (healthy[:, j] @ healthy[:, j])) for j in range(4)]
    assert abs(ratio[2] / 0.5 - 1.0) < 0.10, ratio
    assert all(abs(ratio[j] - 1.0) < 0.10 for j in (0, 1, 3)), ratio


@pytest.mark.slow
def test_fsa_identify_on_a_mavlink_tlog(tmp_path):
    """Over MAVLink: ``fsa identify`` on the stack's tlog prints G1 and writes an airframe file
    that loads, whose thrust coefficient is the plant's within 5 %."""
    res = fly_mavlink("identify_excitation", tmp_path / "flight", gcs=None)
    assert res["plant_rc"] == 0 and res["stack_rc"] == 0
    out = tmp_path / "identified.yaml"
    run = subprocess.run([sys.executable, "-m", "tools.cli", "identify", str(tmp_path / "flight" / "flightstack.tlog"),
                          "--out", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "G1 (rows p, q, r" in run.stdout and "G2 (yaw row" in run.stdout
    af = load_airframe(out)
    P = build_plant_params(load_airframe("bebop2"))
    k_plant = plant_linearisation(P)[3].mean() * af["airframe"]["mass_kg"]
    assert abs(af["simple_model"]["thrust_coeff_k"] / k_plant - 1.0) < 0.05
