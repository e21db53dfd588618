"""The Bebop 2 plant: 6-DOF rigid body, rotors, ground contact, RK4 integration.

State vector ``x`` (float64, length :data:`STATE_SIZE`), NED inertial and FRD body axes:

================== ===== ===========================================
name               index content
================== ===== ===========================================
``X_POSITION``     0:3   position NED, m
``X_VELOCITY``     3:6   velocity NED, m/s
``X_QUATERNION``   6:10  attitude quaternion body -> NED (w, x, y, z)
``X_RATES``        10:13 body rates p, q, r, rad/s
``X_ROTOR_SPEEDS`` 13:17 rotor speeds w_1..w_4, rad/s
``X_ON_GROUND``    17    1.0 while resting on the ground, else 0.0
================== ===== ===========================================

Code indexes the state by these names only (``tests/test_architecture.py`` checks it); the
derivative of :func:`derivative` has the same layout without the ground flag.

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
           "X_ROTOR_SPEEDS", "X_ON_GROUND", "DERIVATIVE_SIZE", "initial_state", "derivative",
           "advance", "hover_trim_speeds", "OUT_SIZE",
           "OUT_OMEGA_DOT", "OUT_SPECIFIC_FORCE", "OUT_TOUCHDOWN_SPEED", "OUT_THRUST",
           "SCRATCH_AIR_VELOCITY", "SCRATCH_FORCE", "SCRATCH_MOMENT", "SCRATCH_ROTOR_ACCEL", "SCRATCH_SIZE"]

STATE_SIZE = 18
# layout of the state vector ``x`` (the table above)
X_POSITION = slice(0, 3)           # NED, m
X_VELOCITY = slice(3, 6)           # NED, m/s
X_QUATERNION = slice(6, 10)        # body -> NED (w, x, y, z)
X_RATES = slice(10, 13)            # body p, q, r, rad/s
X_ROTOR_SPEEDS = slice(13, 17)     # rad/s
X_ON_GROUND = 17                   # 1.0 while resting on the ground
#: the derivative ``dx`` of :func:`derivative` has the state's layout up to the ground flag
DERIVATIVE_SIZE = X_ON_GROUND
# the first element of each field, for the kernels' element-wise code (numba compiles them in)
_P, _V, _Q, _W, _R = (X_POSITION.start, X_VELOCITY.start, X_QUATERNION.start, X_RATES.start, X_ROTOR_SPEEDS.start)
_PHYSICS = AERODYNAMICS["physics"]
# layout of the ``out`` array of :func:`advance`
OUT_OMEGA_DOT = slice(0, 3)        # body angular acceleration at the end of the step, rad/s^2
OUT_SPECIFIC_FORCE = slice(3, 6)   # specific force (what an accelerometer senses), body, m/s^2
OUT_TOUCHDOWN_SPEED = 6            # largest descent speed at a ground contact in this call, m/s
OUT_THRUST = slice(7, 11)          # rotor thrusts T_i, N
OUT_SIZE = 11
# layout of the work space ``scratch`` of :func:`derivative`
SCRATCH_AIR_VELOCITY = slice(0, 3)  # air velocity, body, m/s
SCRATCH_FORCE = slice(3, 6)         # aerodynamic force, body, N
SCRATCH_MOMENT = slice(6, 9)        # aerodynamic moment, body, N m
SCRATCH_ROTOR_ACCEL = slice(9, 13)  # rotor accelerations, rad/s^2
SCRATCH_SIZE = 20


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
    x[X_POSITION] = position_ned_m
    x[X_QUATERNION] = euler_to_quat(0.0, 0.0, yaw_rad)
    x[X_ROTOR_SPEEDS] = params.w_min if rotor_speed_rad_s is None else rotor_speed_rad_s
    x[X_ON_GROUND] = 1.0 if on_ground else 0.0
    return x


# inline="always": the four calls per RK4 step take PlantParams (with the physics model's coefficients) by
# value; inlined into the step, the flight runs 12 % fewer instructions, results bit-identical
# (docs/results/speed.md, "A/B against 91394e7")
@njit(cache=True, error_model="numpy", inline="always")
def derivative(x, w_cmd, wind_ned, effectiveness, P, dx, thrusts, scratch):
    """Right-hand side of the free-flight equations (ground contact excluded).

    Parameters
    ----------
    x : (STATE_SIZE,) state (see module docstring)
    w_cmd : (4,) rotor speed commands, rad/s
    wind_ned : (3,) wind velocity, NED, m/s (airspeed = ground velocity - wind)
    effectiveness : (4,) rotor fault scale mu_i
    P : PlantParams
    dx : (DERIVATIVE_SIZE,) output, d x / dt of every field but the ground flag (the state's layout)
    thrusts : (4,) output, T_i, N
    scratch : (SCRATCH_SIZE,) work space (no allocation in the hot path; its layout ``SCRATCH_*``)
    """
    qw, qx, qy, qz = x[_Q], x[_Q + 1], x[_Q + 2], x[_Q + 3]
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
    ex = x[_V] - wind_ned[0]
    ey = x[_V + 1] - wind_ned[1]
    ez = x[_V + 2] - wind_ned[2]
    v_air = scratch[SCRATCH_AIR_VELOCITY]
    v_air[0] = r00 * ex + r10 * ey + r20 * ez      # R^T (v - wind)
    v_air[1] = r01 * ex + r11 * ey + r21 * ez
    v_air[2] = r02 * ex + r12 * ey + r22 * ez
    om = x[X_RATES]
    w = x[X_ROTOR_SPEEDS]
    force = scratch[SCRATCH_FORCE]
    moment = scratch[SCRATCH_MOMENT]
    if P.aerodynamics == _PHYSICS:
        physics_loads(v_air, om, w, effectiveness, P.physics, force, moment, thrusts)
    else:
        aero_loads(v_air, om, w, effectiveness, P.aero, force, moment, thrusts)
    wdot = scratch[SCRATCH_ROTOR_ACCEL]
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
    dx[_P] = x[_V]
    dx[_P + 1] = x[_V + 1]
    dx[_P + 2] = x[_V + 2]
    dx[_V] = r00 * fx + r01 * fy + r02 * fz
    dx[_V + 1] = r10 * fx + r11 * fy + r12 * fz
    dx[_V + 2] = r20 * fx + r21 * fy + r22 * fz + P.gravity
    dx[_Q] = -0.5 * (qx * p + qy * q + qz * r)
    dx[_Q + 1] = 0.5 * (qw * p + qy * r - qz * q)
    dx[_Q + 2] = 0.5 * (qw * q + qz * p - qx * r)
    dx[_Q + 3] = 0.5 * (qw * r + qx * q - qy * p)
    dx[_W] = J[0, 0] * bx + J[0, 1] * by + J[0, 2] * bz
    dx[_W + 1] = J[1, 0] * bx + J[1, 1] * by + J[1, 2] * bz
    dx[_W + 2] = J[2, 0] * bx + J[2, 1] * by + J[2, 2] * bz
    dx[_R] = wdot[0]
    dx[_R + 1] = wdot[1]
    dx[_R + 2] = wdot[2]
    dx[_R + 3] = wdot[3]


@njit(cache=True, error_model="numpy")
def _hold_on_ground(x):
    """Stop the rigid body on the ground, level at its heading."""
    e = np.empty(3)
    quat_to_euler(x[X_QUATERNION], e)
    psi = e[2]
    x[_P + 2] = 0.0
    x[X_VELOCITY] = 0.0
    x[_Q] = math.cos(psi / 2)
    x[_Q + 1] = 0.0
    x[_Q + 2] = 0.0
    x[_Q + 3] = math.sin(psi / 2)
    x[X_RATES] = 0.0
    x[X_ON_GROUND] = 1.0


@njit(cache=True, error_model="numpy")
def _rotors_to_command(x, w_cmd, P):
    """Rotors without lag (``P.tau_rotor`` 0): the speeds jump to the command held in
    ``[w_min, w_max]``; with the spin-up torque on, the body takes the rotors' change of angular
    momentum about body z as an impulse, ``I Delta Omega = -Izz_r sum(s_i Delta w_i) e_z``."""
    dh = 0.0
    for i in range(4):
        w_new = min(max(w_cmd[i], P.w_min), P.w_max)
        dh += P.aero.sn[i] * (w_new - x[_R + i])
        x[_R + i] = w_new
    dh *= P.izz_spin_up
    for a in range(3):
        x[_W + a] -= P.inertia_inv[a, 2] * dh


@njit(cache=True, error_model="numpy")
def advance(x, w_cmd, wind_seq, effectiveness, n_sub, dt, P, out):
    """Integrate ``n_sub`` RK4 steps of ``dt`` seconds in place, with ground contact.

    Parameters
    ----------
    x : (STATE_SIZE,) state, updated in place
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
    k1 = np.empty(DERIVATIVE_SIZE)
    k2 = np.empty(DERIVATIVE_SIZE)
    k3 = np.empty(DERIVATIVE_SIZE)
    k4 = np.empty(DERIVATIVE_SIZE)
    xt = np.empty(STATE_SIZE)
    thr = np.empty(4)
    scratch = np.empty(SCRATCH_SIZE)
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
        grounded = x[X_ON_GROUND] > 0.5
        if grounded and k1[_V + 2] < 0.0:   # net upward force: lift off
            grounded = False
            x[X_ON_GROUND] = 0.0
        xt[X_ON_GROUND] = x[X_ON_GROUND]
        for i in range(DERIVATIVE_SIZE):
            xt[i] = x[i] + 0.5 * dt * k1[i]
        derivative(xt, w_cmd, wm, effectiveness, P, k2, thr, scratch)
        for i in range(DERIVATIVE_SIZE):
            xt[i] = x[i] + 0.5 * dt * k2[i]
        derivative(xt, w_cmd, wm, effectiveness, P, k3, thr, scratch)
        for i in range(DERIVATIVE_SIZE):
            xt[i] = x[i] + dt * k3[i]
        derivative(xt, w_cmd, w1, effectiveness, P, k4, thr, scratch)
        for i in range(DERIVATIVE_SIZE):
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        n = math.sqrt(x[_Q] ** 2 + x[_Q + 1] ** 2 + x[_Q + 2] ** 2 + x[_Q + 3] ** 2)
        x[X_QUATERNION] /= n
        if grounded:
            _hold_on_ground(x)
        elif x[_P + 2] > 0.0:           # reached the ground from above
            touchdown = max(touchdown, x[_V + 2])
            for a in range(3):
                dv_ground[a] -= x[_V + a]
            _hold_on_ground(x)
    # what the sensors see at the final state
    derivative(x, w_cmd, wind_seq[n_sub], effectiveness, P, k1, thr, scratch)
    R = np.empty((3, 3))
    quat_to_dcm(x[X_QUATERNION], R)
    if x[X_ON_GROUND] > 0.5:
        acc = np.zeros(3)
        out[OUT_OMEGA_DOT] = 0.0
    else:
        acc = k1[X_VELOCITY].copy()
        out[OUT_OMEGA_DOT] = k1[X_RATES]
    if n_sub > 0:
        # the impact: its impulse averaged over the call, as a sampled accelerometer senses it
        for a in range(3):
            acc[a] += dv_ground[a] / (n_sub * dt)
    acc[2] -= P.gravity
    out[OUT_SPECIFIC_FORCE] = R.T @ acc
    out[OUT_TOUCHDOWN_SPEED] = touchdown
    out[OUT_THRUST] = thr
