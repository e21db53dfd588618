"""Flight-control tests: SMDO (Eqs. 5-9), NDI / INDI inversion (Eqs. 10, 19), G_bar (Eqs. 34-35),
allocation, outer loops (Eq. 32, height law), wash-out filter and setpoints.

Expected values are derived from the paper's equations (../shared/paper.md Sec. 2, 3.2), the
errata (../shared/reference/paper_errata.md) and indi_practice.md, never copied from a run.
"""
from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

from flightstack.control.allocation import allocate
from flightstack.frames import RPM_TO_RAD_S
from flightstack.control.controller_params import LAW_INDI, LAW_INDI_SMC, LAW_NDI_SMC, build_controller_params
from flightstack.control.model import effectiveness_matrix, f_bar
from flightstack.control.outer import (attitude_rate_command, euler_rates_to_body_rates,
                                       height_thrust_command, wrap_pi)
from flightstack.control.setpoints import SETPOINT_SIZE, setpoints_on_grid, sigmoid_doublet
from flightstack.control.smc import sliding_variable
from flightstack.control.smdo import smdo_integrate, smdo_switching
from flightstack.estimation.washout import butterworth2_coefficients, filter_reset, filter_step
from flightstack.control.controller import OUTPUT_FIELDS, OUTPUT_SIZE, control_step, new_state
from flightstack.estimation.measurement import MEAS_EULER, MEAS_HEIGHT, MEAS_HEIGHT_RATE, MEAS_OMEGA_DOT, MEAS_RATES, MEAS_ROTOR_SPEEDS, MEAS_SIZE, MEAS_THRUST_PER_MASS
from sitl.inprocess import load_controller

CONTROL_RATE_HZ = 500.0          # paper Sec. 4 (and params/scenarios/*.yaml)
DT = 1.0 / CONTROL_RATE_HZ


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------
# ``airframe`` (the validated bebop2.yaml) is the session fixture of conftest.py.


def make_params(airframe, name, *, ideal=False, zero_smc=False, inertia_scale=1.0):
    ctrl = copy.deepcopy(load_controller(name))
    if ideal:
        ctrl["estimation"]["angular_acceleration"] = "ideal"
    P = build_controller_params(ctrl, airframe, CONTROL_RATE_HZ, inertia_scale)
    if zero_smc:
        P = P._replace(k_s=np.zeros(4), k_sigma=np.zeros(4))
    return P


def measurement(rates, euler, h, h_dot, t_m, w, omega_dot=(0.0, 0.0, 0.0)):
    m = np.zeros(MEAS_SIZE)
    m[MEAS_RATES] = rates
    m[MEAS_EULER] = euler
    m[MEAS_HEIGHT] = h
    m[MEAS_HEIGHT_RATE] = h_dot
    m[MEAS_THRUST_PER_MASS] = t_m
    m[MEAS_ROTOR_SPEEDS] = w
    m[MEAS_OMEGA_DOT] = omega_dot
    return m


def setpoint(euler_c=(0.0, 0.0, 0.0), euler_rate_c=(0.0, 0.0, 0.0), h_c=1.0, h_c_dot=0.0, h_c_ddot=0.0):
    sp = np.zeros(SETPOINT_SIZE)
    sp[0:3] = euler_c
    sp[3:6] = euler_rate_c
    sp[6], sp[7], sp[8] = h_c, h_c_dot, h_c_ddot
    return sp


def field(out, name):
    return out[OUTPUT_FIELDS[name][0]].copy()


def r_theta(euler):
    """Eq. (32), standard ZYX (Etkin): theta_dot = R_theta(theta) Omega."""
    phi, th = euler[0], euler[1]
    sp, cp, tt, ct = math.sin(phi), math.cos(phi), math.tan(th), math.cos(th)
    return np.array([[1.0, sp * tt, cp * tt],
                     [0.0, cp, -sp],
                     [0.0, sp / ct, cp / ct]])


def f_bar_ref(omega, inertia):
    """Eq. (35) drift without aerodynamics: -I^-1 (Omega x I Omega)."""
    return -np.linalg.solve(inertia, np.cross(omega, inertia @ omega))


def g_m_paper(airframe):
    """Eq. (34) with the roll row corrected to the plant geometry (paper_errata.md): rotor 1 FL,
    2 FR, 3 RR, 4 RL; roll +b k for the left rotors (y < 0), pitch +l k for the front ones,
    yaw (l1, -l2, l3, -l4), thrust k."""
    af, sm = airframe["airframe"], airframe["simple_model"]
    b, l = af["arm_b_m"], af["arm_l_m"]
    k, lam = sm["thrust_coeff_k"], sm["torque_coeff_lambda"]
    return np.array([[b * k, -b * k, -b * k, b * k],
                     [l * k, l * k, -l * k, -l * k],
                     [lam, -lam, lam, -lam],
                     [k, k, k, k]])


def expected_outer(P, meas, sp):
    """Omega_c and T_c/m computed here from Sec. 3.2 (errata height law)."""
    euler = meas[MEAS_EULER]
    err = np.array(sp[0:3]) - euler
    err[2] = (err[2] + math.pi) % (2 * math.pi) - math.pi
    v_att = sp[3:6] + P.k_att * err
    omega_c = np.linalg.solve(r_theta(euler), v_att)
    kp, kd = P.k_height
    a_zc = -sp[8] - kd * (sp[7] - meas[MEAS_HEIGHT_RATE]) - kp * (sp[6] - meas[MEAS_HEIGHT])
    tc_m = (P.gravity - a_zc) / max(math.cos(euler[0]) * math.cos(euler[1]), P.min_tilt_cos)
    return omega_c, tc_m


# Two consecutive near-hover measurements (rotor speeds ~ 700 rad/s, small errors: no saturation).
MEAS_A = dict(rates=[0.10, -0.05, 0.03], euler=[0.05, -0.03, 0.20], h=0.95, h_dot=0.02, t_m=9.70,
              w=[690.0, 700.0, 705.0, 695.0], omega_dot=[0.30, -0.20, 0.10])
MEAS_B = dict(rates=[0.12, -0.06, 0.02], euler=[0.052, -0.031, 0.2005], h=0.951, h_dot=0.025,
              t_m=9.75, w=[692.0, 699.0, 704.0, 696.0], omega_dot=[0.25, -0.15, 0.12])
SP_A = setpoint(euler_c=(0.08, -0.01, 0.25), euler_rate_c=(0.01, 0.0, -0.02), h_c=1.0)


# ------------------------------------------------------------------------------------------------
# 1. SMDO on a known scalar system (Eqs. 5, 6, 8, 9)
# ------------------------------------------------------------------------------------------------
# eps(t), max |eps|, max |eps_dot|
EPS_CASES = {
    "1.5+0.5sin(2t)": (lambda t: 1.5 + 0.5 * np.sin(2.0 * t), 2.0, 1.0),
    "-1+0.8cos(3t)": (lambda t: -1.0 + 0.8 * np.cos(3.0 * t), 1.8, 2.4),
}


def simulate_smdo(ch, eps, k_s_val, s0, tau=0.05, dt=0.002, t_end=3.0):
    """sigma_dot = Psi_bar + dPsi - G_bar u with Psi_bar = 0, G_bar u = 0 and dPsi = -eps, so that
    z_dot = -nu0 (Eq. 5) and s_dot = -eps - nu0 (Eq. 6). Channel ``ch`` only; the others idle."""
    k_s = np.zeros(4)
    k_s[ch] = k_s_val
    tau_s = np.full(4, tau)
    sigma = np.zeros(4)
    sigma[ch] = s0
    z, s, nu0, nu_eq, zero = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)
    n = int(round(t_end / dt))
    t = np.arange(n) * dt
    log_s, log_nu_eq, log_other = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        smdo_switching(sigma, z, k_s, tau_s, dt, s, nu0, nu_eq)
        log_s[k], log_nu_eq[k] = s[ch], nu_eq[ch]
        log_other[k] = np.abs(np.delete(np.concatenate([s, nu0, nu_eq]), [ch, 4 + ch, 8 + ch])).max()
        smdo_integrate(z, zero, zero, nu0, dt)
        sigma[ch] += dt * (-eps(t[k]))
    return t, log_s, log_nu_eq, log_other


@pytest.mark.parametrize("s0", [0.5, -0.4])
@pytest.mark.parametrize("case", list(EPS_CASES))
@pytest.mark.parametrize("ch", range(4))
def test_smdo_reaching_band_and_equivalent_control(ch, case, s0):
    dt, k_s, tau = 0.002, 3.0, 0.05
    eps, eps_max, epsdot_max = EPS_CASES[case]
    eta = k_s - eps_max                    # Eq. (8): K_s >= eta + |eps|
    assert eta > 0
    t, s, nu_eq, other = simulate_smdo(ch, eps, k_s, s0, tau, dt)

    # eta reaching law (Eq. 9), discrete: |s| drops by at least eta dt per tick until the surface
    # (k_r: the first tick at or across s = 0)
    band = 2.0 * k_s * dt
    crossed = np.nonzero(s * np.sign(s0) <= 0.0)[0]
    assert crossed.size
    k_r = crossed[0]
    t_r = t[k_r]
    assert t_r <= abs(s0) / eta + dt
    assert np.all(np.diff(np.abs(s[:k_r])) <= -eta * dt + 1e-12)
    # once there it stays: one tick moves s by at most dt (K_s + |eps|) < 2 K_s dt
    assert np.abs(s[k_r:]).max() <= dt * (k_s + eps_max) + 1e-12
    assert np.abs(s[k_r:]).max() < band

    # |nu_eq| <= K_s always (low-pass of K_s sign(s))
    assert np.abs(nu_eq).max() <= k_s + 1e-12

    # on the surface nu_eq estimates -eps (Eq. 6). Error bound of the discrete first-order
    # low-pass (a = 1 - exp(-dt/tau)): lag  <= tau |eps_dot|max, chattering (summation by parts
    # of nu0 = -eps - ds/dt)  <= 2 a max|s|/dt = 2 a (K_s + |eps|max), plus decayed transients.
    a = 1.0 - math.exp(-dt / tau)
    tol = tau * epsdot_max + 2.0 * a * (k_s + eps_max) + 0.01
    assert 0.3 < tol < 0.6                 # "a few tenths"
    after = t >= t_r + 8.0 * tau
    err = nu_eq[after] + eps(t[after])
    assert np.abs(err).max() <= tol
    # on average the chattering cancels: mean error <= mean lag tau (eps_end - eps_start)/T_win
    # plus the mean of the low-passed ds/dt, <= 2 max|s| / T_win
    t_win = t[after][-1] - t[after][0]
    e_end = eps(t[after][[0, -1]])
    mean_tol = (tau + dt) * abs(e_end[1] - e_end[0]) / t_win + 2 * dt * (k_s + eps_max) / t_win + 0.005
    assert abs(err.mean()) <= mean_tol

    # channels are decoupled: the idle channels (K_s = 0, sigma = 0) never move
    assert other.max() == 0.0


def test_smdo_with_insufficient_gain_leaves_surface():
    """Eq. (8) violated (K_s = 1 < |eps| = 2): s_dot = -eps + K_s < 0 for ever, nu_eq saturates at
    -K_s instead of observing -eps (the observer saturation of paper Sec. 5)."""
    k_s, eps_c = 1.0, 2.0
    t, s, nu_eq, _ = simulate_smdo(0, lambda t: eps_c + 0.0 * t, k_s, 0.0, t_end=2.0)
    # s(t) = -(eps - K_s) (t - dt): the first tick has sign(0) = 0
    np.testing.assert_allclose(s[2:], -(eps_c - k_s) * (t[2:] - t[1]) - eps_c * t[1], atol=1e-9)
    assert nu_eq[-1] == pytest.approx(-k_s, abs=1e-6)


def test_sliding_variable_eq3():
    e = np.array([0.1, -0.2, 0.3, 0.05])
    ie = np.array([1.0, 2.0, -0.5, 0.4])
    kc = np.array([8.0, 8.0, 6.0, 0.0])
    sigma = np.empty(4)
    sliding_variable(e, ie, kc, sigma)
    np.testing.assert_allclose(sigma, [0.1 + 8.0, -0.2 + 16.0, 0.3 - 3.0, 0.05], rtol=0, atol=1e-15)


# ------------------------------------------------------------------------------------------------
# 2. NDI (Eq. 10) and INDI (Eq. 19) invert an exactly known model
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("inertia_scale", [1.0, 0.7])
def test_ndi_inverts_exact_model(airframe, inertia_scale):
    P = make_params(airframe, "ndi_smc", zero_smc=True, inertia_scale=inertia_scale)
    assert P.law == LAW_NDI_SMC
    S, out = new_state(), np.zeros(OUTPUT_SIZE)
    omega_c_prev = None
    for tick, md in enumerate((MEAS_A, MEAS_B)):
        meas = measurement(**md)
        control_step(meas, SP_A, P, S, out)
        e, u, omega_c, tc_m = field(out, "e"), field(out, "u"), field(out, "omega_c"), field(out, "thrust_c")[0]
        assert np.all(field(out, "saturated") == 0.0)
        # the outer loops and the error, recomputed here
        oc_ref, tc_ref = expected_outer(P, meas, SP_A)
        np.testing.assert_allclose(omega_c, oc_ref, rtol=1e-12, atol=1e-12)
        assert tc_m == pytest.approx(tc_ref, rel=1e-12)
        np.testing.assert_allclose(e[:3], omega_c - meas[MEAS_RATES], atol=1e-14)
        if tick == 0:
            assert e[3] == pytest.approx(DT * (tc_m - meas[MEAS_THRUST_PER_MASS]), rel=1e-12)
        # plant = the controller's model: Omega_dot = f_bar + G_bar u, T/m = G_bar[3] u
        omega_dot = f_bar_ref(meas[MEAS_RATES], P.inertia) + P.g_bar[:3] @ u
        t_over_m = P.g_bar[3] @ u
        ydot_c = np.zeros(3) if omega_c_prev is None else (omega_c - omega_c_prev) / DT
        np.testing.assert_allclose(omega_dot, ydot_c + P.k_c[:3] * e[:3], rtol=1e-9, atol=1e-9)
        assert t_over_m == pytest.approx(tc_m + P.k_c[3] * e[3], rel=1e-10)
        # with K_s = K_sigma = 0 the SMC/SMDO part is exactly zero
        np.testing.assert_array_equal(field(out, "u_smc"), np.zeros(4))
        omega_c_prev = omega_c


@pytest.mark.parametrize("name, law", [("indi_smc", LAW_INDI_SMC), ("indi", LAW_INDI)])
def test_indi_inverts_exact_incremental_model(airframe, name, law):
    P = make_params(airframe, name, ideal=True, zero_smc=True)
    assert P.law == law and P.washout == 0
    S, out = new_state(), np.zeros(OUTPUT_SIZE)
    omega_c_prev = None
    for md in (MEAS_A, MEAS_B):
        meas = measurement(**md)
        control_step(meas, SP_A, P, S, out)
        e, u, u0, omega_c = field(out, "e"), field(out, "u"), field(out, "u0"), field(out, "omega_c")
        tc_m = field(out, "thrust_c")[0]
        assert np.all(field(out, "saturated") == 0.0)
        # ideal sources: u0 = w^2 of the measured rotor speeds, Omega_dot_0 as measured
        np.testing.assert_allclose(u0, np.square(md["w"]), rtol=1e-15)
        np.testing.assert_array_equal(field(out, "omega_dot0"), md["omega_dot"])
        np.testing.assert_allclose(field(out, "du"), u - u0, rtol=1e-12)
        # plant = incremental model (Eq. 36 with delta = 0): y_dot = y_dot_0 + G_bar (u - u0)
        omega_dot = np.array(md["omega_dot"]) + P.g_bar[:3] @ (u - u0)
        t_over_m = md["t_m"] + P.g_bar[3] @ (u - u0)
        ydot_c = np.zeros(3) if omega_c_prev is None else (omega_c - omega_c_prev) / DT
        np.testing.assert_allclose(omega_dot, ydot_c + P.k_c[:3] * e[:3], rtol=1e-9, atol=1e-8)
        assert t_over_m == pytest.approx(tc_m + P.k_c[3] * e[3], rel=1e-9)
        omega_c_prev = omega_c


def _closed_loop(P, d, n_ticks):
    """Exact-model plant (Euler at the control rate, no rotor lag) with a constant angular
    acceleration disturbance d; level attitude held, setpoints zero, h = h_c."""
    S, out = new_state(), np.zeros(OUTPUT_SIZE)
    sp = setpoint(h_c=1.0)
    u_hover = P.mass * P.gravity / (4.0 * P.g_m[3, 0])
    u_prev = np.full(4, u_hover)
    omega = np.zeros(3)
    omega_dot_prev = f_bar_ref(omega, P.inertia) + P.g_bar[:3] @ u_prev + d
    nu_eq, sigma = np.empty((n_ticks, 4)), np.empty((n_ticks, 4))
    for k in range(n_ticks):
        meas = measurement(omega, [0.0, 0.0, 0.0], 1.0, 0.0, P.g_bar[3] @ u_prev, np.sqrt(u_prev),
                           omega_dot_prev)
        control_step(meas, sp, P, S, out)
        u = field(out, "u")
        omega_dot_prev = f_bar_ref(omega, P.inertia) + P.g_bar[:3] @ u + d
        omega = omega + DT * omega_dot_prev
        u_prev = u
        nu_eq[k], sigma[k] = field(out, "nu_eq"), field(out, "sigma")
    return nu_eq, sigma


def test_smdo_in_the_loop_observes_constant_disturbance(airframe):
    """Exact-model plant plus a constant angular acceleration d.

    NDI (Eq. 7): eps_ndi = d, so nu_eq -> -d (K_s = (4, 5, 3) > |d|); while nu_eq converges
    (low-pass, tau) sigma picks up at most |d| tau, then Eq. (11) with eps + nu_eq = 0 gives
    sigma_dot = -K_sigma sigma: an exponential decay at rate K_sigma.
    INDI (Eq. 17): Omega_dot_0 already contains d (eps_indi ~ Delta d = 0), so nu_eq stays near
    zero and sigma stays at the chattering level."""
    d = np.array([3.0, -2.0, 1.0])           # rad/s^2
    n = int(1.5 * CONTROL_RATE_HZ)
    last = slice(n - int(0.5 * CONTROL_RATE_HZ), n)
    P = make_params(airframe, "ndi_smc")
    assert np.all(P.k_s[:3] > np.abs(d))
    nu_eq, sigma = _closed_loop(P, d, n)
    assert np.all(np.abs(nu_eq) <= P.k_s + 1e-12)
    np.testing.assert_allclose(nu_eq[last, :3].mean(axis=0), -d, atol=0.05)
    assert np.all(np.abs(sigma[:, :3]).max(axis=0) <= 1.1 * np.abs(d) * P.tau_s[:3])
    k1, k2 = int(0.5 * CONTROL_RATE_HZ), n - 1
    np.testing.assert_allclose(sigma[k2, :3] / sigma[k1, :3],
                               np.exp(-P.k_sigma[:3] * (k2 - k1) * DT), rtol=0.05)

    P = make_params(airframe, "indi_smc", ideal=True)
    nu_eq, sigma = _closed_loop(P, d, n)
    assert np.abs(nu_eq[last, :3].mean(axis=0)).max() < 0.05 * np.abs(d).min()
    assert np.abs(sigma[:, :3]).max() < 0.01


# ------------------------------------------------------------------------------------------------
# 3. G_m (Eq. 34, corrected roll row) and G_bar (Eq. 35)
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("inertia_scale", [1.0, 0.7])
def test_g_bar_is_blockdiag_inverse_inertia_mass_times_g_m(airframe, inertia_scale):
    P = make_params(airframe, "indi_smc", inertia_scale=inertia_scale)
    I_bar = inertia_scale * np.asarray(airframe["airframe"]["inertia_kgm2"])
    m = airframe["airframe"]["mass_kg"]
    np.testing.assert_allclose(P.inertia, I_bar, rtol=1e-15)
    scale = np.zeros((4, 4))
    scale[:3, :3] = np.linalg.inv(I_bar)
    scale[3, 3] = 1.0 / m
    gm = g_m_paper(airframe)
    np.testing.assert_allclose(P.g_m, gm, rtol=1e-12)
    np.testing.assert_allclose(P.g_bar, scale @ gm, rtol=1e-12)
    np.testing.assert_allclose(P.g_bar_inv @ P.g_bar, np.eye(4), atol=1e-10)
    # the thrust row of G_bar is k/m per rotor
    np.testing.assert_allclose(P.g_bar[3], airframe["simple_model"]["thrust_coeff_k"] / m, rtol=1e-12)


def test_g_m_signs_follow_geometry(airframe):
    af, sm = airframe["airframe"], airframe["simple_model"]
    pos, sn = np.asarray(af["rotor_positions_m"]), np.asarray(af["spin_sign"])
    gm = effectiveness_matrix(pos, sn, sm["thrust_coeff_k"], sm["torque_coeff_lambda"])
    # rotors 1, 4 are on the left (y < 0), rotors 1, 2 in front (x > 0)
    np.testing.assert_array_equal(pos[:, 1] < 0, [True, False, False, True])
    np.testing.assert_array_equal(pos[:, 0] > 0, [True, True, False, False])
    np.testing.assert_array_equal(np.sign(gm[0]), [1, -1, -1, 1])
    np.testing.assert_array_equal(np.sign(gm[1]), [1, 1, -1, -1])
    np.testing.assert_allclose(gm[2], -sn * sm["torque_coeff_lambda"], rtol=1e-15)
    np.testing.assert_array_equal(np.sign(gm[2]), [1, -1, 1, -1])        # Eq. (34) yaw row
    np.testing.assert_allclose(gm[3], sm["thrust_coeff_k"], rtol=1e-15)
    # r x F with F = -T e_z at every hub gives the moment arms
    for i in range(4):
        M = np.cross(pos[i], [0.0, 0.0, -sm["thrust_coeff_k"]])
        np.testing.assert_allclose(gm[:2, i], M[:2], rtol=1e-12)


def test_g_m_hover_balance_and_agreement_with_plant(airframe):
    """Equal rotor speeds give zero moment and T = m g at ~695 rad/s (bebop2_model.md); the
    controller's G_m matches the identified plant's per-rotor sensitivities at hover."""
    from sitl.aero import aero_loads, build_aero_params
    P = make_params(airframe, "indi_smc")
    u_h = P.mass * P.gravity / (4.0 * P.g_m[3, 0])
    assert math.sqrt(u_h) == pytest.approx(695.0, abs=5.0)
    assert P.u_min < u_h < P.u_max
    np.testing.assert_allclose(P.g_m[:3] @ np.full(4, u_h), 0.0, atol=1e-15)

    ap = build_aero_params(airframe)
    f, mom, thr = np.zeros(3), np.zeros(3), np.zeros(4)

    def loads(u):
        aero_loads(np.zeros(3), np.zeros(3), np.sqrt(u), np.ones(4), ap, f, mom, thr)
        return np.array([mom[0], mom[1], mom[2], -f[2]])

    base = loads(np.full(4, u_h))
    for i in range(4):
        du = np.zeros(4)
        du[i] = 0.02 * u_h
        sens = (loads(u_h + du) - base) / du[i]
        np.testing.assert_array_equal(np.sign(sens), np.sign(P.g_m[:, i]))
        np.testing.assert_allclose(sens[[0, 1, 3]], P.g_m[[0, 1, 3], i], rtol=0.01)  # k: 1.9006e-6 vs 1.9035e-6
        np.testing.assert_allclose(sens[2], P.g_m[2, i], rtol=0.10)  # lambda of simple_model vs Cq(0)


def test_f_bar_is_gyroscopic_drift(airframe):
    P = make_params(airframe, "ndi_smc")
    omega = np.array([1.0, -2.0, 0.5])
    out = np.empty(4)
    f_bar(omega, P.inertia, P.inertia_inv, out)
    np.testing.assert_allclose(out[:3], f_bar_ref(omega, P.inertia), rtol=1e-12)
    assert out[3] == 0.0
    # a rotation about a principal axis produces no drift
    f_bar(np.array([0.0, 3.0, 0.0]), P.inertia, P.inertia_inv, out)
    np.testing.assert_allclose(out, 0.0, atol=1e-15)


# ------------------------------------------------------------------------------------------------
# 4. Allocation and SMDO integration of the applied (clipped) input
# ------------------------------------------------------------------------------------------------
U_MIN = (3000.0 * 2 * math.pi / 60.0) ** 2
U_MAX = (12000.0 * 2 * math.pi / 60.0) ** 2


@pytest.mark.parametrize("u_cmd, u_exp, sat_exp", [
    (1.5 * U_MAX, U_MAX, 1.0),
    (U_MAX, U_MAX, 1.0),
    (0.5 * U_MIN, U_MIN, -1.0),
    (-1e5, U_MIN, -1.0),
    (4.8e5, 4.8e5, 0.0),
    (1.01 * U_MIN, 1.01 * U_MIN, 0.0),
])
def test_allocate_clips_and_flags(u_cmd, u_exp, sat_exp):
    u_in = np.array([u_cmd, 4.0e5, 4.0e5, 4.0e5])
    u, w, sat = np.empty(4), np.empty(4), np.empty(4)
    allocate(u_in, U_MIN, U_MAX, u, w, sat)
    assert u[0] == pytest.approx(u_exp, rel=1e-15)
    assert sat[0] == sat_exp
    assert w[0] == pytest.approx(math.sqrt(u_exp), rel=1e-15)
    np.testing.assert_array_equal(sat[1:], 0.0)
    np.testing.assert_allclose(w[1:], math.sqrt(4.0e5), rtol=1e-15)   # w_cmd = sqrt(u)


def test_params_rotor_limits_in_u(airframe):
    P = make_params(airframe, "indi_smc")
    assert P.u_min == pytest.approx(U_MIN, rel=1e-12)
    assert P.u_max == pytest.approx(U_MAX, rel=1e-12)
    assert RPM_TO_RAD_S == pytest.approx(math.pi / 30.0)


@pytest.mark.parametrize("name", ["ndi_smc", "indi_smc"])
def test_smdo_integrates_clipped_input(airframe, name):
    """A large yaw-rate error drives rotors 2 and 4 below w_min: z must integrate the applied
    input (Eq. 5 / 14 with the saturated u), not the command."""
    P = make_params(airframe, name, ideal=True)
    S, out = new_state(), np.zeros(OUTPUT_SIZE)
    md = dict(MEAS_A, rates=[0.0, 0.0, -6.0])
    meas = measurement(**md)
    control_step(meas, SP_A, P, S, out)
    sat, u, u0 = field(out, "saturated"), field(out, "u"), field(out, "u0")
    sigma, s, nu_eq, e = field(out, "sigma"), field(out, "s"), field(out, "nu_eq"), field(out, "e")
    tc_m = field(out, "thrust_c")[0]
    assert np.any(sat != 0.0)
    np.testing.assert_allclose(u[sat == -1.0], P.u_min, rtol=1e-15)
    # psi of Eq. (4) (NDI) or (13) (INDI) at the first tick (y_c_dot of the rates is 0)
    if P.law == LAW_NDI_SMC:
        psi = np.append(P.k_c[:3] * e[:3] - f_bar_ref(meas[MEAS_RATES], P.inertia),
                        tc_m + P.k_c[3] * e[3])
        u_in = u
        u_in_cmd_offset = np.zeros(4)
    else:
        psi = np.append(P.k_c[:3] * e[:3] - meas[MEAS_OMEGA_DOT], tc_m + P.k_c[3] * e[3] - md["t_m"])
        u_in = u - u0
        u_in_cmd_offset = u0
    np.testing.assert_allclose(s, sigma, atol=0)          # z(0) = 0
    nu0 = P.k_s * np.sign(s)
    z_expected = DT * (-psi + P.g_bar @ u_in - nu0)
    np.testing.assert_allclose(S.z, z_expected, rtol=1e-9, atol=1e-12)
    # the unclipped command would have given a different z
    u_cmd = P.g_bar_inv @ (psi + P.k_sigma * sigma + nu_eq) + u_in_cmd_offset
    assert np.any(np.abs(u_cmd - u) > 1e4)
    z_unclipped = DT * (-psi + P.g_bar @ (u_cmd - u_in_cmd_offset) - nu0)
    np.testing.assert_allclose(z_unclipped, DT * (P.k_sigma * sigma + nu_eq - nu0), atol=1e-9)
    assert np.abs(S.z - z_unclipped).max() > 1e-3
    # next tick: s = sigma + z
    control_step(meas, SP_A, P, S, out)
    np.testing.assert_allclose(field(out, "s"), field(out, "sigma") + z_expected, rtol=1e-12, atol=1e-15)


# ------------------------------------------------------------------------------------------------
# 5. Outer loops (Sec. 3.2)
# ------------------------------------------------------------------------------------------------
def test_euler_rates_to_body_rates_inverts_r_theta():
    rng = np.random.default_rng(7)
    out = np.empty(3)
    for _ in range(200):
        euler = np.array([rng.uniform(-1.4, 1.4), rng.uniform(-1.4, 1.4), rng.uniform(-math.pi, math.pi)])
        v = rng.normal(size=3)
        euler_rates_to_body_rates(euler, v, out)
        np.testing.assert_allclose(r_theta(euler) @ out, v, rtol=1e-10, atol=1e-10)


def test_euler_rates_level_is_identity():
    out = np.empty(3)
    euler_rates_to_body_rates(np.array([0.0, 0.0, 1.0]), np.array([0.1, 0.2, 0.3]), out)
    np.testing.assert_allclose(out, [0.1, 0.2, 0.3], atol=1e-15)


@pytest.mark.parametrize("cmd_deg, att_deg, err_deg", [
    (179.0, -179.0, -2.0),     # short way from -179 to 179 is through -180: decreasing yaw
    (-179.0, 179.0, 2.0),
    (10.0, -10.0, 20.0),
    (0.0, 350.0, 10.0),
])
def test_yaw_error_wrapping(cmd_deg, att_deg, err_deg):
    assert math.degrees(wrap_pi(math.radians(cmd_deg - att_deg))) == pytest.approx(err_deg, abs=1e-9)
    k_att = np.array([2.0, 2.0, 1.5])
    omega_c = np.empty(3)
    attitude_rate_command(np.array([0.0, 0.0, math.radians(att_deg)]),
                          np.array([0.0, 0.0, math.radians(cmd_deg)]), np.zeros(3), k_att, omega_c)
    # level: R_theta = I, so r_c = K_att,psi * wrapped error
    np.testing.assert_allclose(omega_c, [0.0, 0.0, 1.5 * math.radians(err_deg)], atol=1e-12)


def test_wrap_pi_range():
    a = np.linspace(-20.0, 20.0, 4001)
    w = np.array([wrap_pi(x) for x in a])
    assert w.min() >= -math.pi and w.max() < math.pi
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)


G = 9.8124
KP, KD = 10.0, 5.0


def test_height_hover_equilibrium_gives_g():
    tc = height_thrust_command(1.0, 0.0, 1.0, 0.0, 0.0, np.zeros(3), KP, KD, G, 0.5)
    assert tc == pytest.approx(G, rel=1e-15)


@pytest.mark.parametrize("phi, theta", [(0.3, 0.0), (0.0, -0.4), (0.2, 0.25), (-0.5, 0.3)])
def test_height_tilt_compensation(phi, theta):
    tc = height_thrust_command(1.0, 0.0, 1.0, 0.0, 0.0, np.array([phi, theta, 0.7]), KP, KD, G, 0.5)
    assert tc == pytest.approx(G / (math.cos(phi) * math.cos(theta)), rel=1e-14)
    # the vertical component of the thrust balances gravity
    assert tc * math.cos(phi) * math.cos(theta) == pytest.approx(G, rel=1e-14)


def test_height_tilt_bound_and_nonnegative():
    tc = height_thrust_command(1.0, 0.0, 1.0, 0.0, 0.0, np.array([1.4, 0.0, 0.0]), KP, KD, G, 0.5)
    assert tc == pytest.approx(G / 0.5, rel=1e-14)       # cos(1.4) = 0.17 < min_tilt_cos
    assert height_thrust_command(50.0, 0.0, 1.0, 0.0, 0.0, np.zeros(3), KP, KD, G, 0.5) == 0.0


@pytest.mark.parametrize("h, h_dot, h_c, h_c_dot, h_c_ddot, expected", [
    (0.8, 0.0, 1.0, 0.0, 0.0, G + KP * 0.2),       # below the command: climb
    (1.2, 0.0, 1.0, 0.0, 0.0, G - KP * 0.2),
    (1.0, -0.1, 1.0, 0.0, 0.0, G + KD * 0.1),      # sinking: more thrust
    (1.0, 0.0, 1.0, 0.3, 0.0, G + KD * 0.3),       # commanded climb rate
    (1.0, 0.0, 1.0, 0.0, 0.5, G + 0.5),            # commanded upward acceleration
])
def test_height_law_signs(h, h_dot, h_c, h_c_dot, h_c_ddot, expected):
    """Errata: a_zc = -h_c_ddot - K_d (h_c_dot - h_dot) - K_p (h_c - h), T_c/m = g - a_zc (level)."""
    tc = height_thrust_command(h, h_dot, h_c, h_c_dot, h_c_ddot, np.zeros(3), KP, KD, G, 0.5)
    assert tc == pytest.approx(expected, rel=1e-13)


# ------------------------------------------------------------------------------------------------
# 6. Wash-out filter (indi_practice.md)
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("fc, fs", [(3.2, 512.0), (20.0, 500.0), (50.0, 500.0), (1.0, 100.0)])
def test_butterworth_matches_scipy(fc, fs):
    c = butterworth2_coefficients(fc, fs)
    b, a = scipy.signal.butter(2, fc, fs=fs)
    np.testing.assert_allclose(c[:3], b, rtol=1e-12)
    np.testing.assert_allclose(c[3:], a[1:], rtol=1e-12)
    assert a[0] == 1.0
    # DC gain 1
    assert c[:3].sum() / (1.0 + c[3] + c[4]) == pytest.approx(1.0, abs=1e-12)


def test_butterworth_paparazzi_numbers():
    c = butterworth2_coefficients(3.2, 512.0)
    assert c[0] == pytest.approx(3.7507e-4, rel=1e-4)
    assert c[1] == pytest.approx(2 * 3.7507e-4, rel=1e-4)
    assert c[2] == pytest.approx(3.7507e-4, rel=1e-4)
    assert c[3] == pytest.approx(-1.944477, abs=1e-6)
    assert c[4] == pytest.approx(0.945977, abs=1e-6)


@pytest.mark.parametrize("fc, fs", [(0.0, 500.0), (250.0, 500.0), (300.0, 500.0)])
def test_butterworth_refuses_cutoff_outside_nyquist(fc, fs):
    with pytest.raises(ValueError):
        butterworth2_coefficients(fc, fs)


def _run_filter(coef, x, reset=None):
    state = np.zeros((1, 4))
    if reset is not None:
        filter_reset(state, np.array([reset]))
    y = np.empty(len(x))
    yi = np.empty(1)
    for k, xk in enumerate(x):
        filter_step(coef, state, np.array([xk]), yi)
        y[k] = yi[0]
    return y


def test_filter_step_equals_scipy_lfilter_and_dc_gain():
    coef = butterworth2_coefficients(20.0, 500.0)
    rng = np.random.default_rng(3)
    x = rng.normal(size=400)
    np.testing.assert_allclose(_run_filter(coef, x), scipy.signal.lfilter(coef[:3], [1.0, *coef[3:]], x),
                               rtol=1e-10, atol=1e-12)
    y = _run_filter(coef, np.full(1000, 2.5))
    assert y[-1] == pytest.approx(2.5, rel=1e-9)


@pytest.mark.parametrize("fc", [3.2, 20.0])
def test_washout_derivative_of_ramp_converges_to_slope(fc):
    fs, slope = 500.0, 0.7
    coef = butterworth2_coefficients(fc, fs)
    t = np.arange(int(3.0 * fs)) / fs
    y = _run_filter(coef, 1.0 + slope * t)
    d = np.diff(y) * fs
    assert d[-1] == pytest.approx(slope, rel=1e-6)
    # the filtered ramp lags by the DC group delay sqrt(2)/omega_c of the Butterworth, with the
    # pre-warped omega_c = 2 fs tan(pi fc / fs) of the bilinear transform
    lag = (1.0 + slope * t[-1] - y[-1]) / slope
    assert lag == pytest.approx(math.sqrt(2.0) / (2.0 * fs * math.tan(math.pi * fc / fs)), rel=1e-6)
    assert lag == pytest.approx(math.sqrt(2.0) / (2 * math.pi * fc), rel=0.01)


def test_filter_reset_is_steady_state():
    coef = butterworth2_coefficients(20.0, 500.0)
    y = _run_filter(coef, np.full(50, 7.3), reset=7.3)
    np.testing.assert_allclose(y, 7.3, rtol=1e-14)


def test_control_step_washout_estimates(airframe):
    """In the stack: constant signals give Omega_dot_0 = 0 and u0 = w^2 from the first tick;
    a rate ramp gives Omega_dot_0 -> ramp slope."""
    P = make_params(airframe, "indi_smc")
    assert P.washout == 1
    S, out = new_state(), np.zeros(OUTPUT_SIZE)
    slope = np.array([0.5, -0.3, 0.2])
    n = int(1.0 * CONTROL_RATE_HZ)
    for k in range(n):
        md = dict(MEAS_A, rates=np.array(MEAS_A["rates"]) + (slope * k * DT if k > 0 else 0.0))
        control_step(measurement(**md), SP_A, P, S, out)
        if k == 0:
            np.testing.assert_allclose(field(out, "omega_dot0"), 0.0, atol=1e-9)
            np.testing.assert_allclose(field(out, "u0"), np.square(MEAS_A["w"]), rtol=1e-12)
    np.testing.assert_allclose(field(out, "omega_dot0"), slope, rtol=1e-4)
    np.testing.assert_allclose(field(out, "u0"), np.square(MEAS_A["w"]), rtol=1e-12)


# ------------------------------------------------------------------------------------------------
# 7. Setpoints: sigmoid doublets
# ------------------------------------------------------------------------------------------------
DOUBLETS = [
    (np.deg2rad(10.0), 1.0, 1.5, 0.1),
    (-0.2, 0.5, 2.0, 0.05),
    (np.deg2rad(25.0), 2.0, 2.0, 0.1),
]


@pytest.mark.parametrize("A, t0, T, w", DOUBLETS)
def test_sigmoid_doublet_shape(A, t0, T, w):
    t = np.linspace(0.0, t0 + 2 * T + 40 * w, 20001)
    v, dv = sigmoid_doublet(t, A, t0, T, w)
    # starts and returns to zero
    assert abs(v[0]) < abs(A) * 2 * math.exp(-t0 / w) + 1e-12
    assert abs(v[-1]) < abs(A) * 1e-12 + abs(A) * 4 * math.exp(-40)
    # extremes near +A (plateau between t0 and t0 + T) and -A (between t0 + T and t0 + 2T)
    tol = 2.0 * (1.0 / (1.0 + math.exp(0.5 * T / w))) * 4
    up = v[np.argmin(np.abs(t - (t0 + 0.5 * T)))]
    dn = v[np.argmin(np.abs(t - (t0 + 1.5 * T)))]
    assert up == pytest.approx(A, abs=abs(A) * tol)
    assert dn == pytest.approx(-A, abs=abs(A) * tol)
    assert np.max(np.abs(v)) <= abs(A) * (1.0 + tol)
    # zero crossing of the down-transition at t0 + T (S = 1/2 there: v = A (1 - 1 + ~0))
    # (exactly: S(T/w) - 2 S(0) + S(-T/w) = 0 because S(x) + S(-x) = 1)
    assert sigmoid_doublet(np.array([t0 + T]), A, t0, T, w)[0][0] == pytest.approx(0.0, abs=abs(A) * 1e-14)
    # analytic derivative vs finite differences
    np.testing.assert_allclose(dv, np.gradient(v, t), atol=abs(A) / w * 1e-4)
    # net area ~ 0 (up lobe A T, down lobe -A T)
    area = scipy.integrate.trapezoid(v, t)
    assert abs(area) < abs(A) * T * 1e-3
    # up lobe: A T less the down-transition's half, 2 A w int_{-inf}^0 S(y) dy = 2 ln(2) A w
    up_area = scipy.integrate.trapezoid(np.where(t < t0 + T, v, 0.0), t)
    assert up_area == pytest.approx(A * (T - 2.0 * math.log(2.0) * w), rel=1e-3)
    # max rate ~ 2 A / (4 w) at the down transition (two sigmoids, slope 1/(4 w) each)
    assert np.max(np.abs(dv)) == pytest.approx(2 * abs(A) / (4 * w), rel=0.01)


def test_setpoints_on_grid_superposes_doublets():
    commands = {"height_m": 1.0, "doublets": [
        {"axis": "roll", "amplitude_deg": 10.0, "start_s": 1.0, "half_period_s": 1.5, "transition_s": 0.1},
        {"axis": "roll", "amplitude_deg": -5.0, "start_s": 1.2, "half_period_s": 1.0, "transition_s": 0.1},
        {"axis": "yaw", "amplitude_deg": 10.0, "start_s": 2.0, "half_period_s": 1.5, "transition_s": 0.1},
    ]}
    t = np.linspace(0.0, 8.0, 801)
    sp = setpoints_on_grid(t, commands)
    assert sp.shape == (t.size, SETPOINT_SIZE)
    r1, dr1 = sigmoid_doublet(t, np.deg2rad(10.0), 1.0, 1.5, 0.1)
    r2, dr2 = sigmoid_doublet(t, np.deg2rad(-5.0), 1.2, 1.0, 0.1)
    y, dy = sigmoid_doublet(t, np.deg2rad(10.0), 2.0, 1.5, 0.1)
    np.testing.assert_allclose(sp[:, 0], r1 + r2, atol=1e-15)
    np.testing.assert_allclose(sp[:, 3], dr1 + dr2, atol=1e-14)
    np.testing.assert_allclose(sp[:, 2], y, atol=1e-15)
    np.testing.assert_allclose(sp[:, 5], dy, atol=1e-14)
    np.testing.assert_array_equal(sp[:, 1], 0.0)
    np.testing.assert_array_equal(sp[:, 4], 0.0)
    np.testing.assert_array_equal(sp[:, 6], 1.0)
    np.testing.assert_array_equal(sp[:, 7:9], 0.0)


def test_the_kernel_cache_is_keyed_by_every_source_file(tmp_path):
    """numba reuses a cached kernel while its own file is unchanged, even when a kernel it calls
    changed elsewhere; the cache folder is named for all the sources, so any edit starts afresh."""
    import numba

    from flightstack.jit import CACHE_PACKAGES, source_key
    for pkg in CACHE_PACKAGES:
        (tmp_path / pkg / "sub").mkdir(parents=True)
        (tmp_path / pkg / "sub" / "kernel.py").write_text("x = 1\n")
    (tmp_path / "tests").mkdir()
    key = source_key(tmp_path)
    (tmp_path / "tests" / "test_x.py").write_text("y = 2\n")          # not a package source
    assert source_key(tmp_path) == key
    for pkg in CACHE_PACKAGES:
        f = tmp_path / pkg / "sub" / "kernel.py"
        f.write_text("x = 2\n")
        assert source_key(tmp_path) != key, pkg
        f.write_text("x = 1\n")
        assert source_key(tmp_path) == key
    assert Path(numba.config.CACHE_DIR).name == source_key(Path(__file__).resolve().parent.parent)
