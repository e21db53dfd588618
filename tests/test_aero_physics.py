"""The physics-based aerodynamic model (sitl.aero_physics) and the plant against RotorPy 3.

RotorPy (``rotorpy.vehicles.multirotor.Multirotor``, pure Python, scipy's ``solve_ivp``) is the
independent implementation: the loads are compared term by term at random states, then the whole
plant and RotorPy fly the same rotor-speed sequence (trim, then a step and a doublet on each rotor)
for the Hummingbird and the Crazyflie 2.0, with and without wind, after the FLU/ENU -> FRD/NED map.
RotorPy has no rotor gyroscopic moment and no spin-up torque: the plant flies with both off here
(``benchmarks/bench_rotorpy_peer.py`` measures what they add).
"""
from __future__ import annotations

import copy
import importlib

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from flightstack.config import load_airframe
from flightstack.frames import quat_to_dcm
from sitl.aero import aero_loads, build_aero_params
from sitl.aero_physics import build_physics_params, physics_loads
from sitl.vehicle import OUT_SIZE, advance, build_plant_params, initial_state

Multirotor = pytest.importorskip("rotorpy.vehicles.multirotor").Multirotor

FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])                               # body: a half turn about x
ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # world (its own inverse)
ROTORPY = {"crazyflie2": "crazyflie_params", "hummingbird": "hummingbird_params",
           "px4_sihsim_quadx": "px4_sihsim_quadx_params"}
#: coefficients each set non-zero at once, to check every term (the shipped files leave some at 0)
ALL_TERMS = {"k_d": 2e-4, "k_z": 3e-4, "k_h": 4e-3, "k_flap": 5e-6, "c_Dx": 0.01, "c_Dy": 0.02, "c_Dz": 0.03}


def _pair(name, all_terms=False):
    """(RotorPy's parameter dict, this project's airframe) with the same coefficients."""
    qp = copy.deepcopy(importlib.import_module(f"rotorpy.vehicles.{ROTORPY[name]}").quad_params)
    af = load_airframe(name)
    if all_terms:
        qp.update(ALL_TERMS)
        af = copy.deepcopy(af)
        af["aero_physics"].update(rotor_drag_k_d=ALL_TERMS["k_d"], induced_inflow_k_z=ALL_TERMS["k_z"],
                                  translational_lift_k_h=ALL_TERMS["k_h"], flapping_k_flap=ALL_TERMS["k_flap"],
                                  frame_drag_c_d=np.array([ALL_TERMS["c_Dx"], ALL_TERMS["c_Dy"], ALL_TERMS["c_Dz"]]))
    return qp, af


def _physics(v, om, w, p, mu=np.ones(4)):
    f, m, t = np.zeros(3), np.zeros(3), np.zeros(4)
    physics_loads(np.asarray(v, float), np.asarray(om, float), np.asarray(w, float), np.asarray(mu, float), p, f, m, t)
    return f, m, t


@pytest.mark.parametrize("all_terms", [False, True], ids=["shipped", "all-terms"])
@pytest.mark.parametrize("name", sorted(ROTORPY))
def test_loads_are_rotorpys(name, all_terms):
    """Force and moment of rotors and frame equal RotorPy's ``compute_body_wrench`` mapped to FRD
    (F_FRD = C F_FLU, M_FRD = C M_FLU) to rounding, at random airspeeds, rates and rotor speeds."""
    qp, af = _pair(name, all_terms)
    peer, p = Multirotor(qp, aero=True), build_physics_params(af)
    rng = np.random.default_rng(7)
    for _ in range(40):
        v, om = rng.normal(0.0, 4.0, 3), rng.normal(0.0, 3.0, 3)
        w = rng.uniform(qp["rotor_speed_min"], qp["rotor_speed_max"], 4)
        f_flu, m_flu = peer.compute_body_wrench(FLU_TO_FRD @ om, w, FLU_TO_FRD @ v)
        f, m, _ = _physics(v, om, w, p)
        np.testing.assert_allclose(f, FLU_TO_FRD @ f_flu, rtol=1e-12, atol=1e-12 * np.abs(f_flu).max())
        np.testing.assert_allclose(m, FLU_TO_FRD @ m_flu, rtol=1e-12, atol=1e-12 * np.abs(m_flu).max())


@pytest.mark.parametrize("name", ["hummingbird", "px4_sihsim_quadx"])
def test_zero_coefficients_are_the_hover_model(name):
    """All coefficients 0: the physics model is the controllers' hover model (Eq. 34) as the
    identified model's equations evaluate it (``plant.aerodynamics: hover``), with a fault scale."""
    af = copy.deepcopy(load_airframe(name))
    af["aero_physics"].update(rotor_drag_k_d=0.0, induced_inflow_k_z=0.0, translational_lift_k_h=0.0,
                              flapping_k_flap=0.0, frame_drag_c_d=np.zeros(3))
    p, hover = build_physics_params(af), build_aero_params(af, "hover")
    rng = np.random.default_rng(3)
    for _ in range(20):
        v, om, w = rng.normal(0.0, 4.0, 3), rng.normal(0.0, 3.0, 3), rng.uniform(200.0, 900.0, 4)
        mu = rng.uniform(0.3, 1.0, 4)
        f, m, t = _physics(v, om, w, p, mu)
        fh, mh, th = np.zeros(3), np.zeros(3), np.zeros(4)
        aero_loads(v, om, w, mu, hover, fh, mh, th)
        np.testing.assert_allclose(t, th, rtol=1e-12)
        np.testing.assert_allclose(f, fh, rtol=1e-12, atol=1e-12 * np.abs(fh).max())
        np.testing.assert_allclose(m, mh, rtol=1e-11, atol=1e-11 * np.abs(mh).max())


def test_each_term_off_at_zero_and_its_direction():
    """Hummingbird, hover speed, flying forward at 5 m/s: the H-force and frame drag push back
    (-x), translational lift adds thrust; each term's coefficient 0 removes exactly its share."""
    af = load_airframe("hummingbird")
    p = build_physics_params(af)
    w = np.full(4, 470.0)
    v = np.array([5.0, 0.0, 0.0])
    f, _, t = _physics(v, np.zeros(3), w, p)
    k_d, k_h, c_d = p.k_d, p.k_h, p.c_d[0]
    assert f[0] == pytest.approx(-4 * k_d * 470.0 * 5.0 - c_d * 25.0, rel=1e-12) and f[0] < 0
    np.testing.assert_allclose(t, p.k_thrust * 470.0 ** 2 + k_h * 25.0, rtol=1e-12)
    f0, _, t0 = _physics(v, np.zeros(3), w, p._replace(k_d=0.0, k_h=0.0, c_d=np.zeros(3)))
    assert f0[0] == 0.0 and np.all(t0 == p.k_thrust * 470.0 ** 2)


# -- the whole plant against RotorPy over 2 s -------------------------------------------------------
DT_S = 0.02            # the rotor command, held over each interval (RotorPy's step, the plant's advance)
N_STEPS = 100          # 2 s
N_SUB = 40             # the plant's RK4 at 2 kHz
WIND_NED = np.array([3.0, -2.0, 0.5])


def _sequence(w_hover, amplitude=0.02):
    """Trim, then on each rotor in turn a 0.14 s step of +2 % and a 2 x 0.1 s doublet of +-2 %."""
    seq = np.full((N_STEPS, 4), w_hover)
    for i in range(4):
        k0 = 10 + 22 * i
        seq[k0:k0 + 7, i] *= 1 + amplitude
        seq[k0 + 7:k0 + 12, i] *= 1 + amplitude
        seq[k0 + 12:k0 + 17, i] *= 1 - amplitude
    return seq


def fly_both(name, wind_ned, gyroscopic=False):
    """Fly the plant and RotorPy through :func:`_sequence`; the largest differences at the ends of
    its intervals of constant command (17 over the 2 s): attitude (deg, the angle of
    R_plant^T R_rotorpy), rates (rad/s), position (m)."""
    qp, af = _pair(name)
    P = build_plant_params(af, {"aerodynamics": "physics", "rotor_inplane_moments": True,
                                "gyroscopic_moment": gyroscopic, "spin_up_torque": gyroscopic})
    w_hover = np.sqrt(qp["mass"] * af["environment"]["gravity_m_s2"] / (4 * qp["k_eta"]))
    seq = _sequence(w_hover)
    x = initial_state(P, yaw_rad=0.3, on_ground=False, position_ned_m=(0.0, 0.0, -10.0), rotor_speed_rad_s=w_hover)
    R = np.empty((3, 3))
    quat_to_dcm(x[6:10], R)
    wind_enu = ENU_TO_NED @ wind_ned
    state = {"x": ENU_TO_NED @ x[0:3], "v": ENU_TO_NED @ x[3:6],
             "q": Rotation.from_matrix(ENU_TO_NED @ R @ FLU_TO_FRD).as_quat(), "w": FLU_TO_FRD @ x[10:13],
             "wind": wind_enu, "rotor_speeds": x[13:17].copy()}
    peer = Multirotor(qp, initial_state=state, aero=True,
                      integrator_kwargs={"method": "DOP853", "rtol": 1e-8, "atol": 1e-10})
    out = np.zeros(OUT_SIZE)
    worst = np.zeros(3)
    # one RotorPy call per interval of constant command (its cost is per call), compared there
    changes = [0] + [k for k in range(1, N_STEPS) if np.any(seq[k] != seq[k - 1])] + [N_STEPS]
    for k0, k1 in zip(changes[:-1], changes[1:]):
        n_sub = N_SUB * (k1 - k0)
        advance(x, seq[k0], np.tile(wind_ned, (n_sub + 1, 1)), np.ones(4), n_sub, DT_S / N_SUB, P, out)
        state = peer.step(state, {"cmd_motor_speeds": seq[k0]}, DT_S * (k1 - k0))
        state["wind"] = wind_enu
        quat_to_dcm(x[6:10], R)
        r_peer = ENU_TO_NED @ Rotation.from_quat(state["q"]).as_matrix() @ FLU_TO_FRD
        worst = np.maximum(worst, [np.degrees(np.linalg.norm(Rotation.from_matrix(R.T @ r_peer).as_rotvec())),
                                   np.abs(x[10:13] - FLU_TO_FRD @ state["w"]).max(),
                                   np.abs(x[0:3] - ENU_TO_NED @ state["x"]).max()])
    return worst, x


@pytest.mark.parametrize("wind", [False, True], ids=["still-air", "wind"])
@pytest.mark.parametrize("name", ["hummingbird", "crazyflie2"])
def test_plant_flies_as_rotorpy(name, wind):
    """The issue's tolerances over 2 s: attitude 0.1 deg, rates 0.01 rad/s, position 1 mm (the
    two integrators, RK4 at 2 kHz and DOP853 at rtol 1e-8, agree far closer: about 1e-8 deg), and the sequence
    moved the vehicle (so agreement is not two vehicles at rest)."""
    worst, x = fly_both(name, WIND_NED if wind else np.zeros(3))
    assert worst[0] < 0.1 and worst[1] < 0.01 and worst[2] < 1e-3, worst
    R = np.empty((3, 3))
    quat_to_dcm(x[6:10], R)
    assert np.degrees(np.arccos(R[2, 2])) > 1.0          # tilted by more than 1 deg at the end
