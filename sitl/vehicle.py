"""The Bebop 2 plant: 6-DOF rigid body, rotors, ground contact, RK4 integration.

State vector ``x`` (float64, length :data:`STATE_SIZE`), NED inertial and FRD body axes:

====== ===================================================
index  content
====== ===================================================
0:3    position NED, m
3:6    velocity NED, m/s
6:10   attitude quaternion body -> NED (w, x, y, z)
10:13  body rates p, q, r, rad/s
13:17  rotor speeds w_1..w_4, rad/s
17     1.0 while resting on the ground, else 0.0
====== ===================================================

Integration: classical RK4 at a fixed step (the scenario's ``plant_rate_hz``, at least 1 kHz).
Why RK4: the fastest plant mode is the rotor lag (tau = 0.02 s, lambda = -50 1/s); at 2 kHz,
|lambda dt| = 0.025, far inside RK4's stability region (2.78), and its O(dt^4) global error
is below 1e-9 rad over a manoeuvre (``tests/test_plant.py`` measures the order). The rotor
command is held constant over a control period (zero-order hold), so the right-hand side is
smooth within each step except where the rotor rate limit or the ground switch.

Ground contact is a unilateral constraint, not a spring: while resting, the rigid body is held
(velocity and rates zero, attitude level) until the net vertical force lifts it; when the body
reaches h = 0 from above it is stopped (no bounce), levelled at its heading and held again. So
it can neither sink into the ground nor be launched by it. The descent speed at contact is
reported so that a runner can call a hard contact a crash.

What the plant models is switchable per scenario (section ``plant``, ``sitl.schemas``): the
aerodynamics (the identified model, the controllers' hover model of Eq. 34, or the physics-based
model of any quadrotor, ``sitl.aero_physics``), the identified
model's rotor in-plane moments, the rotors' gyroscopic moment and their spin-up torque. With the
airframe's ``actuator.time_constant_s`` 0 the rotors follow their command at once: each
:func:`advance` starts by setting the speeds to the (clipped) command, and the rotors' change of
angular momentum, ``Izz_r sum(s_i Delta w_i)``, is then an impulse on the body's yaw (with the
spin-up torque on).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from flightstack.frames import RPM_TO_RAD_S, euler_to_quat, quat_to_dcm, quat_to_euler

from sitl.aero import AERODYNAMICS, AeroParams, aero_loads, build_aero_params, hover_coefficients
from sitl.aero_physics import PhysicsParams, build_physics_params, physics_loads
from sitl.rotors import rotor_acceleration

__all__ = ["PlantParams", "build_plant_params", "STATE_SIZE", "X_POSITION", "X_VELOCITY", "X_QUATERNION", "X_RATES",
           "X_ROTOR_SPEEDS", "X_ON_GROUND", "initial_state", "derivative",
           "advance", "hover_trim_speeds", "OUT_SIZE",
           "OUT_OMEGA_DOT", "OUT_SPECIFIC_FORCE", "OUT_TOUCHDOWN_SPEED", "OUT_THRUST"]

STATE_SIZE = 18
# layout of the state vector ``x`` (the table above)
X_POSITION = slice(0, 3)           # NED, m
X_VELOCITY = slice(3, 6)           # NED, m/s
X_QUATERNION = slice(6, 10)        # body -> NED (w, x, y, z)
X_RATES = slice(10, 13)            # body p, q, r, rad/s
X_ROTOR_SPEEDS = slice(13, 17)     # rad/s
X_ON_GROUND = 17                   # 1.0 while resting on the ground
_DERIV = 17
_PHYSICS = AERODYNAMICS["physics"]
# layout of the ``out`` array of :func:`advance`
OUT_OMEGA_DOT = slice(0, 3)        # body angular acceleration at the end of the step, rad/s^2
OUT_SPECIFIC_FORCE = slice(3, 6)   # specific force (what an accelerometer senses), body, m/s^2
OUT_TOUCHDOWN_SPEED = 6            # largest descent speed at a ground contact in this call, m/s
OUT_THRUST = slice(7, 11)          # rotor thrusts T_i, N
OUT_SIZE = 11


class PlantParams(NamedTuple):
    """Physical parameters of the plant (SI units)."""

    mass: float
    gravity: float
    inertia: np.ndarray        # (3, 3) kg m^2
    inertia_inv: np.ndarray    # (3, 3)
    rotor_izz: float           # rotor spin-axis inertia, kg m^2
    tau_rotor: float           # s (0: the rotors follow their command at once)
    rate_limit: float          # rad/s^2
    w_min: float               # rad/s
    w_max: float               # rad/s
    aero: AeroParams
    izz_gyroscopic: float      # the rotor inertia of the gyroscopic moment -Omega x h_r: rotor_izz, or 0 (off)
    izz_spin_up: float         # the rotor inertia of the spin-up torque -Izz_r sum(s_i dw_i/dt): rotor_izz, or 0 (off)
    aerodynamics: int          # sitl.aero.AERODYNAMICS code: physics computes the loads with ``physics``, else ``aero``
    physics: PhysicsParams     # the physics-based model's coefficients (sitl.aero_physics)


#: the scenario's ``plant`` section as the identified Bebop 2 (``sitl.schemas``)
IDENTIFIED_PLANT = {"aerodynamics": "identified", "rotor_inplane_moments": True, "gyroscopic_moment": True,
                    "spin_up_torque": True}


def build_plant_params(airframe: dict, plant: dict | None = None) -> PlantParams:
    """:class:`PlantParams` from a validated airframe file and a scenario's ``plant`` section
    (what the plant models; default :data:`IDENTIFIED_PLANT`)."""
    af, act = airframe["airframe"], airframe["actuator"]
    plant = IDENTIFIED_PLANT if plant is None else plant
    inertia = np.ascontiguousarray(af["inertia_kgm2"], dtype=float)
    izz = float(af["rotor_inertia_kgm2"][2])
    return PlantParams(
        mass=af["mass_kg"], gravity=airframe["environment"]["gravity_m_s2"],
        inertia=inertia, inertia_inv=np.ascontiguousarray(np.linalg.inv(inertia)),
        rotor_izz=izz, tau_rotor=act["time_constant_s"],
        rate_limit=act["rate_limit_rad_s2"], w_min=act["min_speed_rpm"] * RPM_TO_RAD_S,
        w_max=act["max_speed_rpm"] * RPM_TO_RAD_S,
        aero=build_aero_params(airframe, plant["aerodynamics"], plant["rotor_inplane_moments"]),
        izz_gyroscopic=izz if plant["gyroscopic_moment"] else 0.0, izz_spin_up=izz if plant["spin_up_torque"] else 0.0,
        aerodynamics=AERODYNAMICS[plant["aerodynamics"]], physics=build_physics_params(airframe))


def hover_trim_speeds(params: PlantParams, effectiveness=np.ones(4)) -> np.ndarray:
    """Rotor speeds (4,), rad/s, at which every rotor carries a quarter of the weight in still air.

    Equal thrusts balance roll and pitch (the hubs are symmetric); with ``T_i = mu_i k w_i^2`` and
    ``N_i`` scaled alike, equal thrusts also give equal reactive torques, which cancel in yaw.
    """
    k = hover_coefficients(params.aero)[0]
    mu = np.asarray(effectiveness, dtype=float)
    return np.sqrt(params.mass * params.gravity / 4.0 / (k * mu))


def initial_state(params: PlantParams, yaw_rad: float = 0.0, on_ground: bool = True,
                  position_ned_m=(0.0, 0.0, 0.0), rotor_speed_rad_s: float | None = None) -> np.ndarray:
    """A state at rest, level at ``yaw_rad``, rotors idling at ``w_min`` unless given."""
    x = np.zeros(STATE_SIZE)
    x[0:3] = position_ned_m
    x[6:10] = euler_to_quat(0.0, 0.0, yaw_rad)
    x[13:17] = params.w_min if rotor_speed_rad_s is None else rotor_speed_rad_s
    x[17] = 1.0 if on_ground else 0.0
    return x


@njit(cache=True, error_model="numpy")
def derivative(x, w_cmd, wind_ned, effectiveness, P, dx, thrusts, scratch):
    """Right-hand side of the free-flight equations (ground contact excluded).

    Parameters
    ----------
    x : (18,) state (see module docstring)
    w_cmd : (4,) rotor speed commands, rad/s
    wind_ned : (3,) wind velocity, NED, m/s (airspeed = ground velocity - wind)
    effectiveness : (4,) rotor fault scale mu_i
    P : PlantParams
    dx : (17,) output, d x[0:17] / dt
    thrusts : (4,) output, T_i, N
    scratch : (20,) work space (no allocation in the hot path)
    """
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    # R body -> NED (quat_to_dcm, inlined)
    r00 = 1 - 2 * (qy * qy + qz * qz)
    r01 = 2 * (qx * qy - qw * qz)
    r02 = 2 * (qx * qz + qw * qy)
    r10 = 2 * (qx * qy + qw * qz)
    r11 = 1 - 2 * (qx * qx + qz * qz)
    r12 = 2 * (qy * qz - qw * qx)
    r20 = 2 * (qx * qz - qw * qy)
    r21 = 2 * (qy * qz + qw * qx)
    r22 = 1 - 2 * (qx * qx + qy * qy)
    ex = x[3] - wind_ned[0]
    ey = x[4] - wind_ned[1]
    ez = x[5] - wind_ned[2]
    v_air = scratch[0:3]
    v_air[0] = r00 * ex + r10 * ey + r20 * ez      # R^T (v - wind)
    v_air[1] = r01 * ex + r11 * ey + r21 * ez
    v_air[2] = r02 * ex + r12 * ey + r22 * ez
    om = x[10:13]
    w = x[13:17]
    force = scratch[3:6]
    moment = scratch[6:9]
    if P.aerodynamics == _PHYSICS:
        physics_loads(v_air, om, w, effectiveness, P.physics, force, moment, thrusts)
    else:
        aero_loads(v_air, om, w, effectiveness, P.aero, force, moment, thrusts)
    wdot = scratch[9:13]
    rotor_acceleration(w, w_cmd, P.tau_rotor, P.rate_limit, P.w_min, P.w_max, wdot)
    # rotor angular momentum h_r = Izz_r sum(s_i w_i) e_z with s_i = SN_i (bebop2_model.md)
    h_r = 0.0
    spin = 0.0
    for i in range(4):
        h_r += P.aero.sn[i] * w[i]
        spin += P.aero.sn[i] * wdot[i]
    h_r *= P.izz_gyroscopic
    p, q, r = om[0], om[1], om[2]
    mx = moment[0] - q * h_r          # gyroscopic moment -Omega x h_r
    my = moment[1] + p * h_r
    mz = moment[2] - P.izz_spin_up * spin   # spin-up torque -Izz_r sum(s_i dw_i/dt)
    I = P.inertia
    ix = I[0, 0] * p + I[0, 1] * q + I[0, 2] * r
    iy = I[1, 0] * p + I[1, 1] * q + I[1, 2] * r
    iz = I[2, 0] * p + I[2, 1] * q + I[2, 2] * r
    bx = mx - (q * iz - r * iy)       # M - Omega x I Omega
    by = my - (r * ix - p * iz)
    bz = mz - (p * iy - q * ix)
    J = P.inertia_inv
    fx, fy, fz = force[0] / P.mass, force[1] / P.mass, force[2] / P.mass
    dx[0] = x[3]
    dx[1] = x[4]
    dx[2] = x[5]
    dx[3] = r00 * fx + r01 * fy + r02 * fz
    dx[4] = r10 * fx + r11 * fy + r12 * fz
    dx[5] = r20 * fx + r21 * fy + r22 * fz + P.gravity
    dx[6] = -0.5 * (qx * p + qy * q + qz * r)
    dx[7] = 0.5 * (qw * p + qy * r - qz * q)
    dx[8] = 0.5 * (qw * q + qz * p - qx * r)
    dx[9] = 0.5 * (qw * r + qx * q - qy * p)
    dx[10] = J[0, 0] * bx + J[0, 1] * by + J[0, 2] * bz
    dx[11] = J[1, 0] * bx + J[1, 1] * by + J[1, 2] * bz
    dx[12] = J[2, 0] * bx + J[2, 1] * by + J[2, 2] * bz
    dx[13] = wdot[0]
    dx[14] = wdot[1]
    dx[15] = wdot[2]
    dx[16] = wdot[3]


@njit(cache=True, error_model="numpy")
def _hold_on_ground(x):
    """Stop the rigid body on the ground, level at its heading."""
    e = np.empty(3)
    quat_to_euler(x[6:10], e)
    psi = e[2]
    x[2] = 0.0
    x[3:6] = 0.0
    x[6] = math.cos(psi / 2)
    x[7] = 0.0
    x[8] = 0.0
    x[9] = math.sin(psi / 2)
    x[10:13] = 0.0
    x[17] = 1.0


@njit(cache=True, error_model="numpy")
def _rotors_to_command(x, w_cmd, P):
    """Rotors without lag (``P.tau_rotor`` 0): the speeds jump to the command held in
    ``[w_min, w_max]``; with the spin-up torque on, the body takes the rotors' change of angular
    momentum about body z as an impulse, ``I Delta Omega = -Izz_r sum(s_i Delta w_i) e_z``."""
    dh = 0.0
    for i in range(4):
        w_new = min(max(w_cmd[i], P.w_min), P.w_max)
        dh += P.aero.sn[i] * (w_new - x[13 + i])
        x[13 + i] = w_new
    dh *= P.izz_spin_up
    for a in range(3):
        x[10 + a] -= P.inertia_inv[a, 2] * dh


@njit(cache=True, error_model="numpy")
def advance(x, w_cmd, wind_seq, effectiveness, n_sub, dt, P, out):
    """Integrate ``n_sub`` RK4 steps of ``dt`` seconds in place, with ground contact.

    Parameters
    ----------
    x : (18,) state, updated in place
    w_cmd : (4,) rotor speed commands held over the call, rad/s
    wind_seq : (n_sub + 1, 3) wind NED at the step boundaries, m/s (linear in between)
    effectiveness : (4,) rotor fault scale mu_i over the call
    n_sub : int, number of steps; dt : float, step, s
    P : PlantParams
    out : (OUT_SIZE,) output: angular acceleration and specific force at the final state (what
        an ideal gyro differentiator and accelerometer would sense; a ground impact during the
        call adds its impulse averaged over the call), the largest descent speed at a ground
        contact during the call, and the rotor thrusts.
    """
    k1 = np.empty(_DERIV)
    k2 = np.empty(_DERIV)
    k3 = np.empty(_DERIV)
    k4 = np.empty(_DERIV)
    xt = np.empty(STATE_SIZE)
    thr = np.empty(4)
    scratch = np.empty(20)
    wm = np.empty(3)
    touchdown = 0.0
    dv_ground = np.zeros(3)         # velocity removed by ground contact in this call (NED)
    if P.tau_rotor <= 0.0:
        _rotors_to_command(x, w_cmd, P)
    for j in range(n_sub):
        w0 = wind_seq[j]
        w1 = wind_seq[j + 1]
        for i in range(3):
            wm[i] = 0.5 * (w0[i] + w1[i])
        derivative(x, w_cmd, w0, effectiveness, P, k1, thr, scratch)
        grounded = x[17] > 0.5
        if grounded and k1[5] < 0.0:   # net upward force: lift off
            grounded = False
            x[17] = 0.0
        xt[17] = x[17]
        for i in range(_DERIV):
            xt[i] = x[i] + 0.5 * dt * k1[i]
        derivative(xt, w_cmd, wm, effectiveness, P, k2, thr, scratch)
        for i in range(_DERIV):
            xt[i] = x[i] + 0.5 * dt * k2[i]
        derivative(xt, w_cmd, wm, effectiveness, P, k3, thr, scratch)
        for i in range(_DERIV):
            xt[i] = x[i] + dt * k3[i]
        derivative(xt, w_cmd, w1, effectiveness, P, k4, thr, scratch)
        for i in range(_DERIV):
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        n = math.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2 + x[9] ** 2)
        x[6:10] /= n
        if grounded:
            _hold_on_ground(x)
        elif x[2] > 0.0:                # reached the ground from above
            touchdown = max(touchdown, x[5])
            for a in range(3):
                dv_ground[a] -= x[3 + a]
            _hold_on_ground(x)
    # what the sensors see at the final state
    derivative(x, w_cmd, wind_seq[n_sub], effectiveness, P, k1, thr, scratch)
    R = np.empty((3, 3))
    quat_to_dcm(x[6:10], R)
    if x[17] > 0.5:
        acc = np.zeros(3)
        out[0:3] = 0.0
    else:
        acc = k1[3:6].copy()
        out[0:3] = k1[10:13]
    if n_sub > 0:
        # the impact: its impulse averaged over the call, as a sampled accelerometer senses it
        for a in range(3):
            acc[a] += dv_ground[a] / (n_sub * dt)
    acc[2] -= P.gravity
    out[3:6] = R.T @ acc
    out[6] = touchdown
    out[7:11] = thr
