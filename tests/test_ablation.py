"""The Sec. 4 ablation: each switch does what it says, and the true perturbation is what the SMDO
observes.

The switches (``params/``: the scenario's ``plant`` section, the airframe's actuator, the
controller's estimation, the scenario's commands, wind and model uncertainty; the campaign
factors set them): each plant switch removes exactly its term of the equations of motion
(checked against the term written out); the rotors without lag follow their command and keep the
angular momentum of body and rotors; the wash-out cut-off is the filter's -3 dB frequency; the
undelayed source reads the true angular acceleration and the unsynchronised one the unfiltered
input; the factors land where ``sitl.campaign.factors`` says, down to the world and the
controller built from them.

The true perturbation (``sitl.perturbation``) on a case whose answer is known: the hover plant
(the controllers' own model), the exact inertia, hovering with every rotor at effectiveness
``mu``: NDI's perturbation is then ``[0, 0, 0, g (1 - 1/mu)]`` (Eq. 7: the model predicts
``g / mu`` from a trim that gives ``g``), INDI's is 0 once the filter has settled (Eq. 17), and
the SMDO's ``nu_eq`` converges to ``-eps`` where ``K_s`` exceeds it (Eq. 8) and stays at ``K_s``
where it does not. With one rotor damaged, the steady hover's perturbation equals the trim
perturbation ``[0, 0, 0, g] - G_bar u_trim`` (``trim_perturbation``), computed from the
effectiveness matrices alone.

The claims under other thresholds (``sitl campaign claims``): judged from each band factor's
stored times and each allowance, on constructed rows with a known outcome.
"""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from flightstack.config import load_controller
from flightstack.control.controller_params import build_controller_params
from flightstack.control.model import effectiveness_matrix
from flightstack.control.setpoints import SP_EULER, setpoints_on_grid
from flightstack.estimation.angular_acceleration import (SOURCE_IDEAL, SOURCE_WASHOUT, SOURCE_WASHOUT_UNSYNCHRONISED,
                                                         indi_references)
from flightstack.estimation.measurement import (MEAS_OMEGA_DOT, MEAS_RATES, MEAS_ROTOR_SPEEDS, MEAS_SIZE,
                                                MEAS_THRUST_PER_MASS)
from flightstack.estimation.washout import butterworth2_coefficients
from flightstack.frames import quat_to_dcm
from sitl.aero import aero_loads
from sitl.campaign.claims import row_metrics, variant_claims
from sitl.campaign.factors import Plan
from sitl.campaign.results import flatten
from sitl.campaign.runs import config_objects
from sitl.campaign.schema import load_campaign
from sitl.config import load_scenario
from sitl.inprocess import fly
from sitl.perturbation import trim_perturbation
from sitl.study import INDI_KS
from sitl.vehicle import IDENTIFIED_PLANT, OUT_SIZE, advance, build_plant_params, derivative, initial_state
from sitl.world import World
from tools.metrics import flight_metrics

ONES = np.ones(4)
ZERO3 = np.zeros(3)
DT = 5e-4                                            # the scenarios' plant step, s
STATES = [((3.0, -1.0, 0.5), (0.5, -0.3, 0.2), (700.0, 520.0, 650.0, 430.0), (1.0, 1.0, 0.5, 1.0)),
          ((-2.0, 2.5, -0.4), (-1.0, 0.8, -0.6), (480.0, 610.0, 560.0, 700.0), (0.7, 1.0, 1.0, 0.0))]


def _plant(airframe, **switches):
    return build_plant_params(airframe, dict(IDENTIFIED_PLANT, **switches))


def _loads(P, v_air, omega, w, mu):
    f, m, t = np.empty(3), np.empty(3), np.empty(4)
    aero_loads(np.asarray(v_air, float), np.asarray(omega, float), np.asarray(w, float), np.asarray(mu, float),
               P.aero, f, m, t)
    return f, m, t


def _body_moment(P, x, w_cmd):
    """The moment on the body, I Omega_dot + Omega x I Omega, and the rotor accelerations."""
    dx, thr, scratch = np.empty(17), np.empty(4), np.empty(20)
    derivative(x, np.asarray(w_cmd, float), ZERO3, ONES, P, dx, thr, scratch)
    om = x[10:13]
    return P.inertia @ dx[10:13] + np.cross(om, P.inertia @ om), dx[13:17]


# --------------------------------------------------------------------------------------- the plant
@pytest.mark.parametrize("v_air, omega, w, mu", STATES)
def test_hover_aerodynamics_is_the_controllers_model(airframe, v_air, omega, w, mu):
    """``plant.aerodynamics: hover``: at any airspeed and rate, the loads are Eq. 34 with the
    controllers' k and lambda and the rotors' fault scale: [Mx, My, Mz, T] = G_m diag(mu) w^2,
    no in-plane force; the identified model at the same state differs."""
    af, sm = airframe["airframe"], airframe["simple_model"]
    gm = effectiveness_matrix(af["rotor_positions_m"], af["spin_sign"], sm["thrust_coeff_k"], sm["torque_coeff_lambda"])
    f, m, t = _loads(_plant(airframe, aerodynamics="hover"), v_air, omega, w, mu)
    expected = gm @ (np.asarray(mu) * np.square(w))
    np.testing.assert_allclose([*m, -f[2]], expected, rtol=1e-12, atol=1e-15)
    assert f[0] == 0.0 and f[1] == 0.0
    np.testing.assert_allclose(t, sm["thrust_coeff_k"] * np.asarray(mu) * np.square(w), rtol=1e-12)
    fi, mi, _ = _loads(_plant(airframe), v_air, omega, w, mu)
    assert np.abs(mi - m).max() > 1e-3 and abs(fi[0]) > 1e-3


@pytest.mark.parametrize("v_air, omega, w, mu", STATES)
def test_without_rotor_inplane_moments_only_the_k6_k7_terms_go(airframe, v_air, omega, w, mu):
    """``plant.rotor_inplane_moments: false`` removes the rotor moments L_i, M_i (the k6, k7
    terms of the identified model) and nothing else: the loads equal those of the identified
    model with k6 = k7 = 0, the in-plane forces (k4, k5) and the yaw moment stay."""
    on = _plant(airframe)
    off = _plant(airframe, rotor_inplane_moments=False)
    ref = on._replace(aero=on.aero._replace(k_inplane=np.array([*on.aero.k_inplane[:2], 0.0, 0.0])))
    f_off, m_off, t_off = _loads(off, v_air, omega, w, mu)
    f_ref, m_ref, t_ref = _loads(ref, v_air, omega, w, mu)
    np.testing.assert_allclose(np.r_[f_off, m_off, t_off], np.r_[f_ref, m_ref, t_ref], rtol=1e-13, atol=1e-15)
    f_on, m_on, _ = _loads(on, v_air, omega, w, mu)
    np.testing.assert_allclose(f_on, f_off, rtol=1e-13)
    assert m_on[2] == pytest.approx(m_off[2], rel=1e-13)
    assert np.abs(m_on[:2] - m_off[:2]).max() > 1e-3          # the switch does remove something


def test_gyroscopic_moment_switch_removes_minus_omega_cross_h_r(airframe):
    """``plant.gyroscopic_moment: false``: the body moment differs from the full plant's by
    exactly the rotors' gyroscopic moment -Omega x (0, 0, h_r), h_r = Izz_r sum(SN_i w_i)."""
    on = _plant(airframe)
    off = _plant(airframe, gyroscopic_moment=False)
    x = initial_state(on, on_ground=False, position_ned_m=(0.0, 0.0, -5.0))
    x[13:17] = (700.0, 520.0, 650.0, 430.0)
    x[10:13] = (1.0, -2.0, 0.5)
    m_on, _ = _body_moment(on, x, x[13:17].copy())
    m_off, _ = _body_moment(off, x, x[13:17].copy())
    h_r = on.rotor_izz * (on.aero.sn @ x[13:17])
    assert abs(h_r) > 1e-5
    np.testing.assert_allclose(m_on - m_off, -np.cross(x[10:13], [0.0, 0.0, h_r]), rtol=1e-10, atol=1e-14)


def test_spin_up_torque_switch_removes_minus_izz_sum_s_wdot(airframe):
    """``plant.spin_up_torque: false``: with equal rotor speeds (the drag torques cancel) and one
    rotor accelerating, the full plant's yaw moment is the spin-up torque -Izz_r sum(SN_i dw_i/dt)
    and the switched plant's is 0."""
    on = _plant(airframe)
    off = _plant(airframe, spin_up_torque=False)
    x = initial_state(on, on_ground=False, position_ned_m=(0.0, 0.0, -5.0), rotor_speed_rad_s=600.0)
    w_cmd = np.array([650.0, 600.0, 600.0, 600.0])
    m_on, wdot = _body_moment(on, x, w_cmd)
    m_off, _ = _body_moment(off, x, w_cmd)
    assert wdot[0] > 0.0
    assert m_on[2] == pytest.approx(-on.rotor_izz * (on.aero.sn @ wdot), rel=1e-10)
    assert abs(m_off[2]) < 1e-12 * abs(m_on[2])
    np.testing.assert_allclose(m_on[:2], m_off[:2], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("spin_up", [True, False])
def test_rotors_without_lag_follow_their_command_and_keep_the_angular_momentum(airframe, spin_up):
    """``actuator.time_constant_s: 0``: after a tick the rotor speeds are the command held in
    [w_min, w_max]; with the aerodynamic loads off (effectiveness 0, k4..k7 = 0, no airspeed,
    no gravity) the speeds' jump is an internal impulse, so the angular momentum of body and
    rotors, R (I Omega + h_r e_z), is the same before and after (spin-up torque on); without the
    spin-up torque the body's rates do not see the jump."""
    P = _plant(airframe, spin_up_torque=spin_up)
    P = P._replace(tau_rotor=0.0, gravity=0.0, aero=P.aero._replace(k_inplane=np.zeros(4)))
    x = initial_state(P, on_ground=False, position_ned_m=(0.0, 0.0, -10.0))
    x[13:17] = (700.0, 500.0, 650.0, 400.0)
    x[10:13] = (0.3, -0.2, 0.5)
    w_cmd = np.array([450.0, 2000.0, 380.0, 640.0])            # rotor 2 above w_max
    R = np.empty((3, 3))

    def momentum():
        quat_to_dcm(x[6:10], R)
        return R @ (P.inertia @ x[10:13] + np.array([0.0, 0.0, P.rotor_izz * (P.aero.sn @ x[13:17])]))

    L0, r0 = momentum(), x[10:13].copy()
    out = np.empty(OUT_SIZE)
    n = 4
    advance(x, w_cmd, np.zeros((n + 1, 3)), np.zeros(4), n, DT, P, out)
    np.testing.assert_allclose(x[13:17], np.clip(w_cmd, P.w_min, P.w_max), rtol=0, atol=0)
    if spin_up:
        np.testing.assert_allclose(momentum(), L0, rtol=0, atol=1e-9 * np.linalg.norm(L0))
        assert abs(x[12] - r0[2]) > 0.1                    # the jump did turn the body
    else:
        assert abs(x[12] - r0[2]) < 1e-3                   # only the (small) gyroscopic coupling


# ------------------------------------------------------------------------------- INDI's references
def _meas(k, dt):
    """A measurement with a rate ramp, a step of rotor 1's speed at tick 10, T/m constant."""
    m = np.zeros(MEAS_SIZE)
    m[MEAS_RATES] = np.array([0.5, -0.3, 0.2]) * k * dt
    m[MEAS_OMEGA_DOT] = (0.5, -0.3, 0.2)
    m[MEAS_THRUST_PER_MASS] = 9.81
    m[MEAS_ROTOR_SPEEDS] = (600.0 + (80.0 if k >= 10 else 0.0), 600.0, 600.0, 600.0)
    return m


def _references(source, coef, dt, n=40):
    filt, prev = np.zeros((8, 4)), np.zeros(3)
    od, u0 = np.empty(3), np.empty(4)
    out = []
    for k in range(n):
        tm0 = indi_references(_meas(k, dt), source, coef, filt, prev, k == 0, dt, od, u0)
        out.append((od.copy(), u0.copy(), tm0))
    return out


def test_undelayed_and_unsynchronised_sources():
    """``estimation.angular_acceleration``: ``ideal`` gives Omega_dot_0 = the true angular
    acceleration and u0 = w^2 of the same tick; ``washout_unsynchronised`` gives the wash-out's
    Omega_dot_0 and T_0/m unchanged but the unfiltered u0 = w^2; ``washout`` delays u0 with
    the same filter (the step of rotor 1 arrives in it gradually)."""
    dt = 1.0 / 500.0
    coef = butterworth2_coefficients(20.0, 500.0)
    ideal = _references(SOURCE_IDEAL, coef, dt)
    sync = _references(SOURCE_WASHOUT, coef, dt)
    unsync = _references(SOURCE_WASHOUT_UNSYNCHRONISED, coef, dt)
    for k in range(40):
        raw_u = np.square(_meas(k, dt)[MEAS_ROTOR_SPEEDS])
        np.testing.assert_array_equal(ideal[k][0], (0.5, -0.3, 0.2))
        np.testing.assert_array_equal(ideal[k][1], raw_u)
        np.testing.assert_array_equal(unsync[k][1], raw_u)
        np.testing.assert_array_equal(unsync[k][0], sync[k][0])
        assert unsync[k][2] == sync[k][2]
    assert 0.0 < sync[10][1][0] - 600.0 ** 2 < 0.5 * (680.0 ** 2 - 600.0 ** 2)     # delayed by the filter
    assert sync[39][1][0] == pytest.approx(680.0 ** 2, rel=1e-3)


@pytest.mark.parametrize("cutoff_hz", [5.0, 10.0, 20.0, 40.0])
@pytest.mark.parametrize("rate_hz", [500.0, 1000.0])
def test_washout_cutoff_is_the_filters_half_power_frequency(airframe, cutoff_hz, rate_hz):
    """``estimation.washout_cutoff_hz`` becomes the controller's filter: its gain is 1 at DC and
    1/sqrt(2) at the cut-off (the Butterworth -3 dB point), at both control rates."""
    ctrl = load_controller("indi_smc")
    ctrl["estimation"]["washout_cutoff_hz"] = cutoff_hz
    b0, b1, b2, a1, a2 = build_controller_params(ctrl, airframe, rate_hz).filter_coef

    def gain(f):
        z = np.exp(-2j * np.pi * f / rate_hz)
        return abs((b0 + b1 * z + b2 * z * z) / (1.0 + a1 * z + a2 * z * z))
    assert gain(0.0) == pytest.approx(1.0, rel=1e-12)
    assert gain(cutoff_hz) == pytest.approx(2.0 ** -0.5, rel=1e-9)


# ------------------------------------------------------------------------------ the campaign factors
ABLATION = {"campaign": {"scenario": "sim_fault50"},
            "factors": {"variant": [
                {"label": "paper", "set": {}},
                {"label": "switched", "set": {
                    "plant_model": "simplified", "rotor_inplane_moments": False, "inertia_scale": 1.0,
                    "gust_peak_m_s": 0.0, "doublet_amplitude_deg": 20.0, "washout_cutoff_hz": 5.0,
                    "angular_acceleration": "washout_unsynchronised", "actuator_time_constant_s": 0.0,
                    "control_rate_hz": 1000.0}}]}}


def test_ablation_factors_reach_the_world_and_the_controller(tmp_path):
    """Every switch of the ablation, set by a campaign variant, reaches the plant, the wind, the
    commands and the controller built from the run's configuration; the paper's variant flies
    the scenario file as it is."""
    path = tmp_path / "ablation.yaml"
    path.write_text(yaml.safe_dump(ABLATION))
    plan = Plan(load_campaign(path))
    paper, switched = (config_objects(plan.run(i).config) for i in range(2))
    base = load_scenario("sim_fault50")
    sc, ctrl, _ = paper
    assert sc.data["plant"] == IDENTIFIED_PLANT and sc.data["wind"]["gusts"] == base.data["wind"]["gusts"]
    assert sc.airframe["actuator"]["time_constant_s"] == 0.02 and sc.data["model_uncertainty"]["inertia_scale"] == 0.7
    assert ctrl["estimation"] == {"angular_acceleration": "washout", "washout_cutoff_hz": 20.0}
    sc, ctrl, _ = switched
    w = World(sc)
    assert w.plant.aero.hover_model == 1 and (w.plant.izz_gyroscopic, w.plant.izz_spin_up) == (0.0, 0.0)
    assert not w.plant.aero.k_inplane.any() and not w.plant.aero.k_ct[1:].any()
    assert w.plant.tau_rotor == 0.0 and w.rate_hz == 1000.0 and w.n_sub == 2
    assert not np.any(w.wind)                                                     # no gusts
    grid = np.arange(0.0, 12.0, 1e-3)
    sp, sp_base = (setpoints_on_grid(grid, s.data["commands"])[:, SP_EULER] for s in (sc, base))
    assert {abs(d["amplitude_deg"]) for d in base.data["commands"]["doublets"]} == {10.0}
    np.testing.assert_allclose(sp, 2.0 * sp_base, rtol=1e-12, atol=1e-15)        # 20 deg
    assert np.abs(sp_base).max() > np.deg2rad(9.9)
    cp = build_controller_params(ctrl, sc.airframe, w.rate_hz, sc.data["model_uncertainty"]["inertia_scale"])
    np.testing.assert_allclose(cp.inertia, sc.airframe["airframe"]["inertia_kgm2"], rtol=1e-15)
    assert cp.washout == SOURCE_WASHOUT_UNSYNCHRONISED
    np.testing.assert_allclose(cp.filter_coef, butterworth2_coefficients(5.0, 1000.0), rtol=1e-15)


# --------------------------------------------------------------------------- the true perturbation
def _hover_case(tmp_path, faults, duration_s=4.0):
    """Hover at 1 m on the controllers' own model (hover aerodynamics, no gyroscopic moment or
    spin-up torque), exact inertia, no commands, no wind; ``faults`` from 1 s."""
    sc = {"scenario": {"description": "known perturbation", "duration_s": duration_s, "control_rate_hz": 500.0,
                       "plant_rate_hz": 2000.0, "initial_height_m": 1.0},
          "controller": "ndi_smc", "model_uncertainty": {"inertia_scale": 1.0}, "commands": {"height_m": 1.0},
          "plant": {"aerodynamics": "hover", "gyroscopic_moment": False, "spin_up_torque": False},
          "faults": faults}
    p = tmp_path / "hover_known.yaml"
    p.write_text(yaml.safe_dump(sc))
    return load_scenario(p)


MU = 0.8


@pytest.mark.parametrize("controller, ks_t", [("ndi_smc", 8.0), ("ndi_smc", 1.0), ("indi_smc", 1.0)])
def test_true_perturbation_and_nu_eq_on_a_known_disturbance(tmp_path, controller, ks_t):
    """Every rotor at mu = 0.8 from 1 s (module docstring): the logged eps_ndi is (0, 0, 0,
    g (1 - 1/mu)) in the steady hover after the fault and 0 before it, eps_indi is 0 in both; with
    K_s,T = 8 > |eps_T| NDI's nu_eq,T converges to -eps_T (nu_eq_tracking_rms small), with
    K_s,T = 1 < |eps_T| it saturates at K_s,T and s_T leaves its band (Eq. 8)."""
    sc = _hover_case(tmp_path, [{"rotor": r, "effectiveness": MU, "time_s": 1.0} for r in (1, 2, 3, 4)])
    g = sc.airframe["environment"]["gravity_m_s2"]
    eps_t = g * (1.0 - 1.0 / MU)
    fd = fly(sc, load_controller(controller), [4.0, 5.0, 3.0, ks_t])
    assert not fd.meta["crashed"]
    t = fd.t
    pre, steady = (t > 0.5) & (t < 1.0), t > 3.0
    ndi, indi, nu = fd["eps_ndi"], fd["eps_indi"], fd["nu_eq"]
    # the SMDO's switching makes u alternate from tick to tick and the rotor lag (on w) lets w^2
    # follow it only partly: a ripple of eps_T about its mean (the chattering), and a mean of w^2
    # below that of u by its second-order share, under 0.5 % of |eps_T|
    tol = 0.005 * abs(eps_t)
    np.testing.assert_allclose(ndi[pre | steady][:, :3], 0.0, atol=1e-9)
    np.testing.assert_allclose(indi[pre | steady][:, :3], 0.0, atol=1e-9)
    np.testing.assert_allclose(ndi[pre].mean(axis=0), 0.0, atol=tol)
    np.testing.assert_allclose(ndi[steady].mean(axis=0), [0.0, 0.0, 0.0, eps_t], rtol=0, atol=tol)
    np.testing.assert_allclose(indi[pre | steady].mean(axis=0), 0.0, atol=tol)
    m = flight_metrics(fd)
    if controller == "indi_smc":
        assert m["eps_law"] == "eps_indi" and m["max_abs_eps_post_fault"][3] > 0.5 * abs(eps_t)   # the fault step
        return
    assert m["eps_law"] == "eps_ndi" and m["max_abs_eps_post_fault"][3] >= (1 - 0.005) * abs(eps_t)
    if ks_t > abs(eps_t):
        assert np.mean(nu[steady][:, 3]) == pytest.approx(-eps_t, rel=0.01)
        assert m["nu_eq_tracking_rms"][3] < 0.15 * abs(eps_t)
        assert m["sliding_lost_s"][3] <= 0.1
    else:
        np.testing.assert_allclose(nu[steady][:, 3], ks_t, rtol=1e-3)
        assert m["nu_eq_tracking_rms"][3] > 0.5 * (abs(eps_t) - ks_t)
        assert m["sliding_lost_s"][3] > 1.0


def test_steady_perturbation_after_one_rotor_fault_is_the_trim_perturbation(tmp_path):
    """Rotor 3 at 0.75 from 1 s, NDI-SMC/SMDO with the paper's 25 % gains: once the hover has
    settled, the logged eps_ndi equals ``trim_perturbation``'s [0, 0, 0, g] - G_bar u_trim
    (computed from the plant's and the controller's effectiveness matrices alone)."""
    sc = _hover_case(tmp_path, [{"rotor": 3, "effectiveness": 0.75, "time_s": 1.0}], duration_s=5.0)
    ctrl = load_controller("ndi_smc")
    fd = fly(sc, ctrl, [50.0, 40.0, 4.0, 10.0])
    assert not fd.meta["crashed"]
    world = World(sc)
    cp = build_controller_params(ctrl, sc.airframe, world.rate_hz, 1.0, [50.0, 40.0, 4.0, 10.0])
    trim = trim_perturbation(world.plant, cp, np.array([1.0, 1.0, 0.75, 1.0]))
    assert np.abs(trim["eps_ndi"]).min() > 0.1                          # every channel perturbed
    np.testing.assert_allclose(fd["eps_ndi"][fd.t > 4.0].mean(axis=0), trim["eps_ndi"], rtol=0.01)


# ------------------------------------------------------------------- the claims under other thresholds
def _row(scenario, controller, ks, lost_by_band, variant="v", crashed=False):
    """A results row (``sitl.campaign.results.flatten`` of a run's metrics) with the time off the
    band per band factor ``lost_by_band`` {"3": [4], "10": [4]} (band 3 is the study's)."""
    m = {"scenario": scenario, "controller": controller, "ks": list(ks), "crashed": crashed, "crash_reason": "",
         "sliding_lost_s": lost_by_band["3"], "sliding_lost_post_fault_s": lost_by_band["3"],
         "sliding_lost_s_by_band": lost_by_band, "sliding_lost_post_fault_s_by_band": lost_by_band,
         "max_abs_nu_eq": [0.1] * 4, "max_abs_sigma": [0.1] * 4}
    return dict(flatten(m), **{"factor.variant": variant, "status": "crashed" if crashed else "ok"})


def test_claims_are_judged_with_each_band_and_allowance():
    """``sitl campaign claims``: a variant's verdicts as ``sitl study`` gives them (band 3,
    0.1 s), and again with each band factor's stored times and each allowance: INDI off its band
    0.3 s with the band at 3 ``K_s dt`` and 0 s at 10 fails claim 1 at (3, 0.1 s), holds at
    (3, 0.5 s) and at (10, 0.1 s); a row read back from its flattened columns judges as the
    metrics do."""
    zero = {"3": [0.0] * 4, "10": [0.0] * 4}
    rows = [_row("sim_nofault", "indi-smc", INDI_KS, {"3": [0.0, 0.3, 0.0, 0.0], "10": [0.0] * 4}),
            _row("sim_fault25", "indi-smc", INDI_KS, zero), _row("sim_fault50", "indi-smc", INDI_KS, zero)]
    metrics = [row_metrics(r) for r in rows]
    assert metrics[0]["sliding_lost_s_by_band"] == {"3": [0.0, 0.3, 0.0, 0.0], "10": [0.0] * 4}
    res = variant_claims(metrics, 0.1, ["3", "10"], [0.1, 0.5])
    assert res["claims"][0]["reproduced"] == "no"
    assert res["sensitivity"]["3/0.1"][0] == "no"
    assert res["sensitivity"]["3/0.5"][0] == "yes"
    assert res["sensitivity"]["10/0.1"][0] == "yes"
    assert res["claims"][1]["reproduced"] == "n/a"                 # no NDI run with INDI's gains
