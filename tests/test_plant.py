"""Physics of the Bebop 2 plant (sitl.aero, sitl.vehicle, sitl.rotors).

Every expected value comes from physics or from ``shared/reference/bebop2_model.md`` (the model
page), never from a previous run of the code. Conventions: NED inertial axes, FRD body axes,
rotor 1 front-left, 2 front-right, 3 rear-right, 4 rear-left, ``SN = [-1, 1, -1, 1]``.
"""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from flightstack.control.model import effectiveness_matrix
from sitl.aero import aero_loads, rotor_coefficients, thrust_coefficient_regressor
from sitl.rotors import effectiveness_at
from flightstack.frames import euler_to_quat, quat_to_dcm, quat_to_euler
from sitl.vehicle import (OUT_SIZE, OUT_SPECIFIC_FORCE, OUT_TOUCHDOWN_SPEED, advance,
                          derivative, initial_state)

ONES = np.ones(4)
ZERO3 = np.zeros(3)
DT = 5e-4            # the scenarios' plant step (2 kHz)


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------
def loads(p, w_rot, v_air=ZERO3, omega=ZERO3, eff=ONES):
    """(force, moment, thrusts) of :func:`sitl.aero.aero_loads`."""
    f, m, t = np.empty(3), np.empty(3), np.empty(4)
    aero_loads(np.asarray(v_air, float), np.asarray(omega, float), np.asarray(w_rot, float),
               np.asarray(eff, float), p, f, m, t)
    return f, m, t


def deriv(P, x, w_cmd, wind=ZERO3, eff=ONES):
    """d x[0:17]/dt of the free-flight equations."""
    dx, thr, scratch = np.empty(17), np.empty(4), np.empty(20)
    derivative(x, np.asarray(w_cmd, float), np.asarray(wind, float), np.asarray(eff, float), P,
               dx, thr, scratch)
    return dx


def run(P, x, w_cmd, duration, dt=DT, eff=ONES, wind=ZERO3):
    """Integrate ``duration`` s in one :func:`advance` call (x updated in place); return ``out``."""
    n = int(round(duration / dt))
    assert abs(n * dt - duration) < 1e-9 * max(duration, 1.0), "duration must be a multiple of dt"
    wind_seq = np.tile(np.asarray(wind, float), (n + 1, 1))
    out = np.empty(OUT_SIZE)
    advance(x, np.asarray(w_cmd, float), wind_seq, np.asarray(eff, float), n, dt, P, out)
    return out


def hover_speed(P):
    """Rotor speed at which the four rotors lift m g at zero airspeed (root of aero_loads)."""
    weight = P.mass * P.gravity
    return brentq(lambda w: loads(P.aero, np.full(4, w))[2].sum() - weight, P.w_min, P.w_max,
                  xtol=1e-12, rtol=1e-14)


def hover_state(P, w, z=-5.0):
    return initial_state(P, on_ground=False, position_ned_m=(0.0, 0.0, z), rotor_speed_rad_s=w)


def body_moment(P, x, dx):
    """Total moment on the body recovered from Euler's equation: I Omega_dot + Omega x I Omega."""
    om = x[10:13]
    return P.inertia @ dx[10:13] + np.cross(om, P.inertia @ om)


def disk_factor(p):
    """rho R^2 (pi R^2) of the model page's T_i = Ct rho w^2 R^2 (pi R^2)."""
    return p.rho * p.radius ** 2 * math.pi * p.radius ** 2


# ------------------------------------------------------------------------------------------------
# 1. hover equilibrium
# ------------------------------------------------------------------------------------------------
def test_hover_rotor_speed_matches_model_page(plant):
    w = hover_speed(plant)
    # model page, "Sanity figures": sum T_i = m g at about 695 rad/s for m = 0.374 kg
    assert plant.mass == pytest.approx(0.374)
    assert w == pytest.approx(695.0, rel=5e-3)
    # at mu = 0 the thrust is Ct(0, 0) rho w^2 R^2 pi R^2, so w = sqrt(m g / (4 k_hover))
    k_hover = plant.aero.k_ct[0] * disk_factor(plant.aero)
    assert w == pytest.approx(math.sqrt(plant.mass * plant.gravity / (4.0 * k_hover)), rel=1e-10)


def test_hover_is_an_equilibrium(plant):
    w = hover_speed(plant)
    x = hover_state(plant, w)
    dx = deriv(plant, x, np.full(4, w))
    # vertical: sum T_i = m g
    assert abs(dx[5]) < 1e-10
    assert np.all(np.abs(dx[0:5]) < 1e-12)
    # roll and pitch: equal thrusts on a symmetric arm layout (sum SL_i = sum SM_i = 0).
    # Yaw: the reactive torques N_i = SN_i Cq w^2 ... cancel for equal speeds since sum SN_i = 0,
    # the rotor angular momentum Izz_r sum(SN_i w_i) is 0 and there is no spin-up (w = w_cmd),
    # so there is no residual yaw effect at all at a symmetric hover.
    assert np.all(np.abs(dx[10:13]) < 1e-10)
    assert np.all(dx[13:17] == 0.0)
    # and it stays there over 1 s of integration
    run(plant, x, np.full(4, w), 1.0)
    np.testing.assert_allclose(x[0:3], [0.0, 0.0, -5.0], atol=1e-9)
    np.testing.assert_allclose(x[3:6], 0.0, atol=1e-9)
    np.testing.assert_allclose(x[10:13], 0.0, atol=1e-9)
    np.testing.assert_allclose(x[6:10], [1.0, 0.0, 0.0, 0.0], atol=1e-12)


def test_hover_accelerometer_reads_minus_g(plant):
    """At hover the specific force sensed by an accelerometer is -g along body z (thrust up)."""
    w = hover_speed(plant)
    x = hover_state(plant, w)
    out = run(plant, x, np.full(4, w), 0.01)
    np.testing.assert_allclose(out[OUT_SPECIFIC_FORCE], [0.0, 0.0, -plant.gravity], atol=1e-9)


# ------------------------------------------------------------------------------------------------
# 2. thrust coefficient
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("alpha, ratio", [(-0.5, 0.76), (0.0, 1.18), (0.5, 1.48)])
def test_ct_ratio_at_mu_02(plant, alpha, ratio):
    """Model page, "Sanity figures": Ct(alpha, 0.2)/Ct(0, 0) (checks the regressor order)."""
    ct0 = rotor_coefficients(0.0, 0.0, plant.aero)[0]
    ct = rotor_coefficients(alpha, 0.2, plant.aero)[0]
    assert ct / ct0 == pytest.approx(ratio, abs=0.01)


def test_hover_thrust_coefficient(plant):
    """Model page: at mu = 0, T_i = 1.9006e-6 w_i^2 (N, rad/s)."""
    w = 600.0
    _, _, t = loads(plant.aero, np.full(4, w))
    np.testing.assert_allclose(t / w ** 2, 1.9006e-6, rtol=1e-4)


@pytest.mark.parametrize("alpha", [-1.2, -0.5, 0.0, 0.3, 1.0])
@pytest.mark.parametrize("mu", [0.0, 0.05, 0.2, 0.6])
def test_coefficients_equal_regressor_dot_weights(plant, alpha, mu):
    """The unrolled Ct, Cq of rotor_coefficients equal P(alpha, mu) . k of the model page."""
    P = np.empty(16)
    thrust_coefficient_regressor(alpha, mu, P)
    a = alpha
    expected = np.array([1, mu, mu**2, mu**3, mu**4, mu**5, mu*a, mu**2*a, mu**3*a, mu**4*a,
                         mu*a**2, mu**2*a**2, mu**3*a**2, mu*a**3, mu**2*a**3, mu*a**4])
    np.testing.assert_allclose(P, expected, rtol=1e-14, atol=1e-300)
    ct, cq = rotor_coefficients(alpha, mu, plant.aero)
    assert ct == pytest.approx(P @ plant.aero.k_ct, rel=1e-12, abs=1e-17)
    assert cq == pytest.approx(P @ plant.aero.k_cq, rel=1e-12, abs=1e-17)


def test_cq_is_negative_at_hover_so_reaction_has_sign_minus_sn(plant):
    """Model page: k_Cq0[0] < 0, so N_i has the sign -SN_i: rotors 1 and 3 push yaw positive."""
    for i in range(4):
        w = np.zeros(4)
        w[i] = 700.0
        _, m, _ = loads(plant.aero, w)
        assert np.sign(m[2]) == -plant.aero.sn[i]


# ------------------------------------------------------------------------------------------------
# 3. free fall
# ------------------------------------------------------------------------------------------------
@pytest.fixture
def stopped(plant):
    """The plant with the rotor floor removed, so that rotors can be stopped (w = 0)."""
    return plant._replace(w_min=0.0)


def test_free_fall_acceleration_is_exactly_g_at_rest(stopped):
    x = initial_state(stopped, on_ground=False, position_ned_m=(0, 0, -20), rotor_speed_rad_s=0.0)
    dx = deriv(stopped, x, np.zeros(4))
    # stopped rotors give no force or moment, and at zero airspeed the airframe has no load
    assert np.array_equal(dx[3:6], [0.0, 0.0, stopped.gravity])
    assert np.array_equal(dx[10:17], np.zeros(7))


def test_free_fall_in_vacuum_is_parabolic(stopped):
    """With rho = 0 there is no aerodynamic load: z = z0 + g t^2 / 2, v = g t; RK4 is exact for
    this quadratic, and an accelerometer in free fall reads 0."""
    vac = stopped._replace(aero=stopped.aero._replace(rho=0.0))
    z0, t = -20.0, 1.5
    x = initial_state(vac, on_ground=False, position_ned_m=(0, 0, z0), rotor_speed_rad_s=0.0)
    out = run(vac, x, np.zeros(4), t)
    g = vac.gravity
    assert x[2] == pytest.approx(z0 + 0.5 * g * t * t, rel=1e-13)
    assert x[5] == pytest.approx(g * t, rel=1e-13)
    np.testing.assert_array_equal(x[[0, 1, 3, 4]], 0.0)
    np.testing.assert_allclose(out[OUT_SPECIFIC_FORCE], 0.0, atol=1e-12)


@pytest.mark.parametrize("t", [0.2, 1.0])
def test_free_fall_with_airframe_drag_follows_quadratic_drag_law(stopped, t):
    """Falling level with stopped rotors, the body air velocity is (0, 0, V): ub = vb = 0, wb = 1,
    so only T0 = -qS (k_T0[0] + k_T0[1]) acts (all airframe moments have a sign(ub) or sign(vb)
    factor and vanish). That is a drag c V^2 per unit mass with c = -(k_T0[0]+k_T0[1]) rho S/(2m),
    whose exact solution is v = vt tanh(g t / vt), z - z0 = vt^2/g ln cosh(g t / vt), vt^2 = g/c."""
    p = stopped.aero
    c = -(p.k_t0[0] + p.k_t0[1]) * 0.5 * p.rho * p.area_s / stopped.mass
    assert c > 0.0          # the airframe drag opposes the fall
    g = stopped.gravity
    vt = math.sqrt(g / c)
    z0 = -20.0
    x = initial_state(stopped, on_ground=False, position_ned_m=(0, 0, z0), rotor_speed_rad_s=0.0)
    out = run(stopped, x, np.zeros(4), t)
    # (the model switches the airframe terms on at V = 0.01 m/s; the missed drag is < 1e-8 m)
    assert x[5] == pytest.approx(vt * math.tanh(g * t / vt), rel=1e-7)
    assert x[2] - z0 == pytest.approx(vt * vt / g * math.log(math.cosh(g * t / vt)), rel=1e-7)
    assert x[2] - z0 < 0.5 * g * t * t
    np.testing.assert_allclose(x[10:13], 0.0, atol=1e-15)       # no rotation
    # the accelerometer senses the drag only: -c V^2 along body z (pointing up)
    np.testing.assert_allclose(out[OUT_SPECIFIC_FORCE], [0.0, 0.0, -c * x[5] ** 2], rtol=1e-9,
                               atol=1e-12)


# ------------------------------------------------------------------------------------------------
# 4. torque-free rotation
# ------------------------------------------------------------------------------------------------
@pytest.fixture
def torque_free(stopped):
    """No gravity (a falling body would see airspeed and airframe moments), rotors stopped."""
    return stopped._replace(gravity=0.0)


@pytest.mark.parametrize("rates", [(3.0, -2.0, 5.0), (-1.0, 4.0, 0.5), (6.0, 0.2, -0.3)])
def test_torque_free_rotation_conserves_angular_momentum_and_energy(torque_free, rates):
    """With no load (w = 0 so the rotor terms vanish and h_r = 0; v = 0 so the airframe terms
    vanish), the world-frame angular momentum R I Omega and the energy Omega.I Omega/2 are
    constants of the motion, for the full inertia with its x-z product."""
    P = torque_free
    assert P.inertia[0, 2] != 0.0
    x = initial_state(P, on_ground=False, position_ned_m=(0, 0, -10), rotor_speed_rad_s=0.0)
    x[6:10] = euler_to_quat(0.3, -0.2, 1.0)
    x[10:13] = rates
    R = np.empty((3, 3))

    def momentum_energy():
        quat_to_dcm(x[6:10], R)
        h = P.inertia @ x[10:13]
        return R @ h, 0.5 * x[10:13] @ h

    h0, e0 = momentum_energy()
    for _ in range(20):                     # 2 s in 20 calls, checked along the way
        run(P, x, np.zeros(4), 0.1)
        h, e = momentum_energy()
        np.testing.assert_allclose(h, h0, rtol=0, atol=1e-8 * np.linalg.norm(h0))
        assert e == pytest.approx(e0, rel=1e-8)
    # the body really tumbled (otherwise the test would prove little)
    assert np.linalg.norm(x[10:13] - rates) > 0.1 * np.linalg.norm(rates)
    np.testing.assert_allclose(x[0:6], [0, 0, -10, 0, 0, 0], atol=1e-15)


@pytest.mark.parametrize("w0, w_cmd", [((700.0, 500.0, 650.0, 400.0),) * 2,
                                        ((700.0, 500.0, 650.0, 400.0), (450.0, 720.0, 380.0, 640.0))])
def test_body_plus_rotor_angular_momentum_is_conserved(plant, w0, w_cmd):
    """Spinning rotors whose aerodynamic loads are switched off (effectiveness 0 removes T_i and
    N_i, k4..k7 = 0 the in-plane terms, v = 0 and g = 0 the airframe terms) exert only internal
    torques on the body: the gyroscopic moment -Omega x h_r and, while the speeds change, the
    spin-up torque -Izz_r sum(s_i dw_i/dt). Then the total angular momentum of body and rotors,
    R (I Omega + h_r e_z) with h_r = Izz_r sum(SN_i w_i), is constant in the world frame. This
    fixes the signs of both rotor-inertia terms of the model page."""
    P = plant._replace(gravity=0.0, aero=plant.aero._replace(k_inplane=np.zeros(4)))
    eff = np.zeros(4)
    x = initial_state(P, on_ground=False, position_ned_m=(0, 0, -10))
    x[13:17] = w0
    x[10:13] = (3.0, -2.0, 5.0)
    R = np.empty((3, 3))

    def total():
        quat_to_dcm(x[6:10], R)
        h_r = P.rotor_izz * (P.aero.sn @ x[13:17])
        return R @ (P.inertia @ x[10:13] + np.array([0.0, 0.0, h_r])), h_r

    L0, hr0 = total()
    for _ in range(10):
        run(P, x, w_cmd, 0.1, eff=eff)
        L, hr = total()
        np.testing.assert_allclose(L, L0, rtol=0, atol=1e-8 * np.linalg.norm(L0))
    # the rotors carry a sizeable share of the momentum (and it changed when speeds changed)
    assert abs(hr0) > 0.1 * np.linalg.norm(L0)
    if w0 != w_cmd:
        assert np.sign(hr) == -np.sign(hr0)


def test_rotation_about_principal_axis_is_steady(torque_free):
    """Body y is a principal axis (I_xy = I_yz = 0): a spin q = 2 rad/s about it stays constant
    and the pitch angle grows as theta = q t (checks the quaternion kinematics and their sign)."""
    P = torque_free
    x = initial_state(P, on_ground=False, position_ned_m=(0, 0, -10), rotor_speed_rad_s=0.0)
    x[11] = 2.0
    run(P, x, np.zeros(4), 0.5)
    np.testing.assert_allclose(x[10:13], [0.0, 2.0, 0.0], atol=1e-14)
    eul = np.empty(3)
    quat_to_euler(x[6:10], eul)
    np.testing.assert_allclose(eul, [0.0, 1.0, 0.0], atol=1e-12)


# ------------------------------------------------------------------------------------------------
# 5. RK4 order
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("v0", [(1.0, 0.8, 0.6), (1.5, -1.0, 0.8)])
def test_rk4_global_error_is_fourth_order(plant, v0):
    """A smooth 0.25 s (12 rotor time constants) manoeuvre: descending forward flight, unequal
    rotor commands a few 0.1 % off hover (rotor accelerations ~1e2 rad/s^2, far below the 5e4
    rate limit), no ground. Halving the step must divide the global error by 2^4 = 16.

    Smoothness matters: the model page's N0 = qS sign(vb) sign(ub) Q(|vb|, |ub|) . k_N0 jumps when
    ub changes sign at vb != 0 (its k_N0[0] sign(ub) vb term), and a jump in the right-hand side
    drops any one-step method to first order. Uncontrolled, the airframe moments tumble the
    vehicle within ~0.4 s, so the window is kept short and the test checks that no body air
    velocity component changes sign in it."""
    w = hover_speed(plant)
    w_cmd = w * (1.0 + np.array([2e-3, -1e-3, 1.5e-3, -2.5e-3]))
    x0 = hover_state(plant, w, z=-50.0)
    x0[3:6] = v0
    T = 0.25

    # precondition: body air velocity keeps the signs of its components over the window
    x, R = x0.copy(), np.empty((3, 3))
    signs = np.sign(v0)                       # level at t = 0: body axes = NED axes
    for _ in range(250):
        run(plant, x, w_cmd, 1e-3, dt=2.5e-4)
        quat_to_dcm(x[6:10], R)
        assert np.all(np.sign(R.T @ x[3:6]) == signs)

    def final(dt):
        x = x0.copy()
        run(plant, x, w_cmd, T, dt=dt)
        return x[:17]

    dts = [1 / 200, 1 / 400, 1 / 800, 1 / 1600]
    xs = [final(dt) for dt in dts]
    assert np.all(np.abs(xs[-1][13:17] - w_cmd) < 1e-3 * np.abs(x0[13:17] - w_cmd))  # settled
    assert np.max(np.abs(xs[-1][10:13])) > 1.0               # and it really manoeuvred
    for blk in (slice(0, 17), slice(6, 13)):     # the whole state, and attitude + rates alone
        errs = [np.linalg.norm(a[blk] - b[blk]) for a, b in zip(xs[:-1], xs[1:])]
        ratios = [errs[i] / errs[i + 1] for i in range(len(errs) - 1)]
        for r in ratios:
            assert 10.0 < r < 22.0, (blk, errs, ratios)


# ------------------------------------------------------------------------------------------------
# 6. faults
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("rotor", [0, 1, 2, 3])
@pytest.mark.parametrize("mu", [0.0, 0.45, 0.5, 1.0])
def test_fault_scales_thrust_and_yaw_torque_of_one_rotor(plant, rotor, mu):
    p = plant.aero
    eff = np.ones(4)
    eff[rotor] = mu
    w_one = np.zeros(4)
    w_one[rotor] = 700.0
    # only this rotor spinning, still air: T_i and N_i scale with mu_i
    f1, m1, t1 = loads(p, w_one)
    fm, mm, tm = loads(p, w_one, eff=eff)
    assert tm[rotor] == pytest.approx(mu * t1[rotor], rel=1e-14, abs=1e-15)
    assert -fm[2] == pytest.approx(-mu * f1[2], rel=1e-14, abs=1e-15)
    assert mm[2] == pytest.approx(mu * m1[2], rel=1e-14, abs=1e-18)      # N_i alone here
    np.testing.assert_allclose(mm, mu * m1, rtol=1e-14, atol=1e-18)
    # all rotors spinning: the others are unchanged
    w_all = np.array([650.0, 700.0, 720.0, 680.0])
    _, _, ta = loads(p, w_all)
    _, _, tb = loads(p, w_all, eff=eff)
    others = [i for i in range(4) if i != rotor]
    np.testing.assert_array_equal(tb[others], ta[others])
    assert tb[rotor] == pytest.approx(mu * ta[rotor], rel=1e-14, abs=1e-15)


@pytest.mark.parametrize("mu", [0.0, 0.5])
def test_fault_leaves_inplane_terms_unscaled_in_forward_flight(plant, mu):
    """aero_loads' contract: mu_i scales T_i and N_i only. In forward flight the change of the
    loads is then exactly (1 - mu) times rotor 3's T_3 (force and arm moments) and N_3."""
    p = plant.aero
    i = 2                                              # rotor 3, rear right
    v, om, w = np.array([4.0, -1.0, 0.5]), np.array([0.2, -0.1, 0.3]), np.full(4, 700.0)
    eff = np.ones(4)
    eff[i] = mu
    f1, m1, t1 = loads(p, w, v, om)
    f2, m2, t2 = loads(p, w, v, om, eff)
    dT = t1[i] - t2[i]
    assert dT == pytest.approx((1 - mu) * t1[i], rel=1e-13)
    np.testing.assert_allclose(f1 - f2, [0.0, 0.0, -dT], atol=1e-14)
    assert m1[0] - m2[0] == pytest.approx(p.sl[i] * p.arm_b * dT, rel=1e-9)
    assert m1[1] - m2[1] == pytest.approx(p.sm[i] * p.arm_l * dT, rel=1e-9)
    # yaw: the unscaled N_3 from the definition N_i = SN_i Cq_i rho w^2 R^2 pi R^2 R
    d = p.rotor_pos[i]
    vi = v + np.cross(om, d)
    mu_i = min(np.linalg.norm(vi) / (w[i] * p.radius), p.mu_clip)
    alpha_i = math.atan(vi[2] / math.hypot(vi[0], vi[1]))
    cq = rotor_coefficients(alpha_i, mu_i, p)[1]
    n3 = p.sn[i] * cq * disk_factor(p) * p.radius * w[i] ** 2
    assert m1[2] - m2[2] == pytest.approx((1 - mu) * n3, rel=1e-9)


def test_effectiveness_at_multiplies_faults_and_respects_time():
    faults = [{"rotor": 3, "effectiveness": 0.5, "time_s": 5.0},
              {"rotor": 1, "effectiveness": 0.8, "time_s": 6.0},
              {"rotor": 3, "effectiveness": 0.5, "time_s": 7.0},
              {"rotor": 4, "effectiveness": 0.0, "time_s": 9.0}]
    np.testing.assert_array_equal(effectiveness_at(0.0, faults), [1, 1, 1, 1])
    np.testing.assert_array_equal(effectiveness_at(4.999, faults), [1, 1, 1, 1])
    np.testing.assert_array_equal(effectiveness_at(5.0, faults), [1, 1, 0.5, 1])   # from t_f on
    np.testing.assert_allclose(effectiveness_at(6.5, faults), [0.8, 1, 0.5, 1])
    np.testing.assert_allclose(effectiveness_at(7.0, faults), [0.8, 1, 0.25, 1])   # multiplied
    np.testing.assert_allclose(effectiveness_at(100.0, faults), [0.8, 1, 0.25, 0.0])
    np.testing.assert_array_equal(effectiveness_at(3.0, []), np.ones(4))


# ------------------------------------------------------------------------------------------------
# 7. ground contact
# ------------------------------------------------------------------------------------------------
def test_resting_at_idle_stays_exactly_on_ground(plant):
    x = initial_state(plant, yaw_rad=0.7)
    assert x[17] == 1.0 and x[2] == 0.0
    # idle thrust 4 k w_min^2 is well below the weight
    assert 4 * 1.9006e-6 * plant.w_min ** 2 < 0.5 * plant.mass * plant.gravity
    q0 = x[6:10].copy()
    for _ in range(250):                           # 1 s in control ticks of 4 steps
        out = run(plant, x, np.full(4, plant.w_min), 4 * DT)
        assert x[2] == 0.0 and x[17] == 1.0
        assert np.all(x[3:6] == 0.0) and np.all(x[10:13] == 0.0)
    np.testing.assert_allclose(x[6:10], q0, atol=1e-15)        # level, heading kept
    assert out[OUT_TOUCHDOWN_SPEED] == 0.0
    np.testing.assert_array_equal(out[0:3], 0.0)               # no angular acceleration
    np.testing.assert_allclose(out[OUT_SPECIFIC_FORCE], [0, 0, -plant.gravity], atol=1e-12)


@pytest.mark.parametrize("thrust_ratio, lifts", [(0.9, False), (1.1, True), (None, True)])
def test_lift_off_iff_thrust_exceeds_weight(plant, thrust_ratio, lifts):
    """From the ground, a command giving thrust/weight = thrust_ratio (None: full thrust)."""
    w_h = hover_speed(plant)
    w = plant.w_max if thrust_ratio is None else w_h * math.sqrt(thrust_ratio)
    x = initial_state(plant)
    run(plant, x, np.full(4, w), 0.5)
    if lifts:
        assert x[2] < 0.0 and x[17] == 0.0 and x[5] < 0.0
    else:
        assert x[2] == 0.0 and x[17] == 1.0


@pytest.mark.parametrize("h", [0.5, 1.0])
def test_drop_at_idle_does_not_penetrate_or_bounce(plant, h):
    g = plant.gravity
    x = initial_state(plant, on_ground=False, position_ned_m=(0.0, 0.0, -h))
    x[6:10] = euler_to_quat(0.0, 0.0, 0.4)
    touchdown, landed_at = 0.0, None
    for k in range(1000):                         # 2 s in control ticks
        out = run(plant, x, np.full(4, plant.w_min), 4 * DT)
        assert x[2] <= 0.0                        # never below ground
        touchdown = max(touchdown, out[OUT_TOUCHDOWN_SPEED])
        if landed_at is None and x[17] == 1.0:
            landed_at = k
        if landed_at is not None:                 # once down: held, not launched back up
            assert x[2] == 0.0 and x[17] == 1.0
            assert np.all(x[3:6] == 0.0) and np.all(x[10:13] == 0.0)
    assert landed_at is not None
    eul = np.empty(3)
    quat_to_euler(x[6:10], eul)
    np.testing.assert_allclose(eul, [0.0, 0.0, 0.4], atol=1e-12)   # level at its heading
    # impact speed: below free fall sqrt(2 g h) (idle thrust and drag brake it), and below the
    # drag-free value with the idle thrust, sqrt(2 (g - T_idle/m) h)
    v_ff = math.sqrt(2 * g * h)
    t_idle = 4 * 1.9006e-6 * plant.w_min ** 2
    v_thrust = math.sqrt(2 * (g - t_idle / plant.mass) * h)
    assert 0.5 * v_ff < touchdown < 1.05 * v_ff
    assert touchdown < 1.01 * v_thrust


# ------------------------------------------------------------------------------------------------
# 8. spin-up torque
# ------------------------------------------------------------------------------------------------
def test_spin_up_torque_has_the_sign_of_the_drag_torque(plant):
    """Model page: speeding rotor 1 up gives a yaw moment with the sign of N_1 (= -SN_1 = +),
    first through the spin-up torque -Izz_r s_1 dw_1/dt, then through the larger drag torque."""
    P = plant
    w = hover_speed(P)
    dw = 50.0
    sign_n1 = -P.aero.sn[0]
    assert sign_n1 == 1.0
    w_cmd = np.full(4, w)
    w_cmd[0] += dw
    # initially: speeds still equal (drag torques cancel), rotor 1 accelerating at dw/tau
    x = hover_state(P, w)
    dx = deriv(P, x, w_cmd)
    assert dx[13] == pytest.approx(dw / P.tau_rotor, rel=1e-12)
    mz = body_moment(P, x, dx)[2]
    assert np.sign(mz) == sign_n1
    assert mz == pytest.approx(-P.rotor_izz * P.aero.sn[0] * dw / P.tau_rotor, rel=1e-9)
    assert np.sign(dx[12]) == sign_n1
    # in the simulation the yaw rate builds up with that sign
    xs = x.copy()
    run(P, xs, w_cmd, 0.02)
    assert np.sign(xs[12]) == sign_n1
    # steady, after spin-up (w_1 = w + dw, no rotor acceleration, body at rest): the extra drag
    # torque N_1(w + dw) - N_1(w) of the model page, with the same sign
    x = hover_state(P, w)
    x[13] += dw
    dx = deriv(P, x, x[13:17].copy())
    assert np.all(dx[13:17] == 0.0)
    mz = body_moment(P, x, dx)[2]
    cq0 = P.aero.k_cq[0]
    n_extra = P.aero.sn[0] * cq0 * disk_factor(P.aero) * P.aero.radius * ((w + dw) ** 2 - w ** 2)
    assert np.sign(mz) == sign_n1
    assert mz == pytest.approx(n_extra, rel=1e-9)


# ------------------------------------------------------------------------------------------------
# 9. controller model G_m against the plant
# ------------------------------------------------------------------------------------------------
def test_controller_effectiveness_matches_plant_at_hover(plant, airframe):
    af, sm = airframe["airframe"], airframe["simple_model"]
    gm = effectiveness_matrix(af["rotor_positions_m"], af["spin_sign"], sm["thrust_coeff_k"],
                              sm["torque_coeff_lambda"])
    # finite-difference linearisation of [Mx, My, Mz, T] of the plant w.r.t. u_i = w_i^2
    u0 = hover_speed(plant) ** 2
    jac = np.empty((4, 4))
    for i in range(4):
        ys = []
        for s in (+1, -1):
            u = np.full(4, u0)
            u[i] += s * 1e-3 * u0
            f, m, _ = loads(plant.aero, np.sqrt(u))
            ys.append(np.array([m[0], m[1], m[2], -f[2]]))
        jac[:, i] = (ys[0] - ys[1]) / (2e-3 * u0)
    assert np.all(np.sign(gm) == np.sign(jac)) and np.all(gm != 0)
    # roll, pitch, thrust: same geometry, k = 1.9035e-6 against the identified 1.9006e-6
    np.testing.assert_allclose(gm[[0, 1, 3]], jac[[0, 1, 3]], rtol=0.01)
    # yaw: the simple model's lambda = 1.920e-8 is about 7 % below the identified
    # |Cq(0)| rho R^2 pi R^2 R = 2.07e-8, so the yaw row agrees within 10 % only
    np.testing.assert_allclose(gm[2], jac[2], rtol=0.10)


# ------------------------------------------------------------------------------------------------
# wind enters as airspeed = ground velocity - wind
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("v", [(3.0, 0.0, 0.0), (1.0, -2.0, 0.5), (-4.0, 2.5, -1.0)])
def test_only_airspeed_matters(plant, v):
    """A vehicle moving with the wind sees still air (Galilean invariance): same accelerations
    as at rest in still air; and wind blowing on a vehicle at rest pushes it downwind."""
    w = hover_speed(plant)
    x_rest = hover_state(plant, w)
    x_mov = x_rest.copy()
    x_mov[3:6] = v
    d_mov = deriv(plant, x_mov, np.full(4, w), wind=v)
    d_rest = deriv(plant, x_rest, np.full(4, w))
    np.testing.assert_allclose(d_mov[3:17], d_rest[3:17], atol=1e-12)
    d_wind = deriv(plant, x_rest, np.full(4, w), wind=v)
    horiz = np.array([v[0], v[1]])
    assert d_wind[3:5] @ horiz > 0.0
