"""One control tick of the flight stack, following the paper's Fig. 1 block diagram:

measurements -> estimation (Omega_dot_0, T_0/m, u0: ideal or wash-out with synchronised input)
-> outer loops (attitude NDI, height) -> inner loop (NDI or INDI core + SMC + SMDO, or plain
INDI) -> allocation -> rotor-speed commands.

:func:`control_step` is a pure function of (measurement, setpoint, parameters, state): no
clock, no I/O. :class:`FlightController` holds the state and is what every runner calls (the
in-process simulation now, the MAVLink loop later).

Layouts (float64 vectors)
-------------------------
Measurement (``MEAS_*``): body rates p, q, r (rad/s); Euler angles phi, theta, psi (rad);
height h (m, up); height rate (m/s); specific thrust T/m = -(specific force z), m/s^2; rotor
speeds w_1..w_4 (rad/s); ideal angular acceleration (rad/s^2, read only when
``estimation.angular_acceleration = ideal``).

Setpoint: see ``flightstack.control.setpoints``.

Output: the named slices of :data:`OUTPUT_FIELDS`.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from flightstack.control.allocation import allocate
from flightstack.control.model import LAW_INDI, LAW_NDI_SMC, ControllerParams, f_bar
from flightstack.control.outer import attitude_rate_command, height_thrust_command
from flightstack.control.setpoints import SETPOINT_SIZE
from flightstack.control.sliding import sliding_variable, smdo_integrate, smdo_switching
from flightstack.estimation.washout import filter_reset, filter_step
from flightstack.jit import bound_kernel

__all__ = ["MEAS_RATES", "MEAS_EULER", "MEAS_HEIGHT", "MEAS_HEIGHT_RATE", "MEAS_THRUST_PER_MASS",
           "MEAS_ROTOR_SPEEDS", "MEAS_OMEGA_DOT", "MEAS_SIZE", "OUTPUT_FIELDS", "OUTPUT_SIZE",
           "ControllerState", "new_state", "control_step", "FlightController"]

MEAS_RATES = slice(0, 3)
MEAS_EULER = slice(3, 6)
MEAS_HEIGHT = 6
MEAS_HEIGHT_RATE = 7
MEAS_THRUST_PER_MASS = 8
MEAS_ROTOR_SPEEDS = slice(9, 13)
MEAS_OMEGA_DOT = slice(13, 16)
MEAS_SIZE = 16

#: name -> (slice of the output vector, unit, description)
OUTPUT_FIELDS = {
    "sigma": (slice(0, 4), "rad/s | m/s", "sliding variable, Eq. (3), channels p, q, r, T/m"),
    "s": (slice(4, 8), "rad/s | m/s", "SMDO auxiliary sliding variable, Eq. (5)/(14)"),
    "nu_eq": (slice(8, 12), "rad/s^2 | m/s^2", "SMDO equivalent control (low-passed K_s sign(s))"),
    "u": (slice(12, 16), "(rad/s)^2", "applied control u = w^2 after saturation"),
    "du": (slice(16, 20), "(rad/s)^2", "increment u - u0 (INDI) or u (NDI)"),
    "u0": (slice(20, 24), "(rad/s)^2", "u0: last rotor input (filtered when wash-out)"),
    "omega_dot0": (slice(24, 27), "rad/s^2", "Omega_dot_0 used by INDI"),
    "omega_c": (slice(27, 30), "rad/s", "body-rate command of the attitude loop"),
    "thrust_c": (slice(30, 31), "m/s^2", "specific thrust command T_c/m"),
    "w_cmd": (slice(31, 35), "rad/s", "rotor-speed commands sqrt(u)"),
    "saturated": (slice(35, 39), "", "+1 upper, -1 lower rotor limit, 0 inside"),
    "u_smc": (slice(39, 43), "(rad/s)^2", "SMC/SMDO part G_bar^-1 (K_sigma sigma + nu_eq) (Fig. 20)"),
    "e": (slice(43, 47), "rad/s | m/s", "tracking error e = y_c - y"),
    "u_cmd": (slice(47, 51), "(rad/s)^2", "control before saturation"),
}
OUTPUT_SIZE = 51


class ControllerState(NamedTuple):
    """Explicit state of one controller (arrays, mutated by :func:`control_step`)."""

    int_e: np.ndarray         # (4,) integral of e, for Eq. (3)
    e_thrust: np.ndarray      # (1,) e_4 = integral of (T_c/m - T/m) dt
    z: np.ndarray             # (4,) SMDO state
    nu_eq: np.ndarray         # (4,) SMDO equivalent control
    omega_c_prev: np.ndarray  # (3,) previous Omega_c, for y_c_dot
    filt: np.ndarray          # (8, 4) wash-out filter bank: p, q, r, T/m, u_1..u_4
    filt_rate_prev: np.ndarray  # (3,) previous filtered rate
    ticks: np.ndarray         # (1,) ticks done


def new_state() -> ControllerState:
    """A controller state before its first tick."""
    return ControllerState(np.zeros(4), np.zeros(1), np.zeros(4), np.zeros(4), np.zeros(3),
                           np.zeros((8, 4)), np.zeros(3), np.zeros(1))


@njit(cache=True)
def control_step(meas, sp, P, S, out):
    """One tick: estimation -> outer loops -> inner loop -> allocation.

    Parameters
    ----------
    meas : (MEAS_SIZE,) measurement vector
    sp : (SETPOINT_SIZE,) setpoint vector
    P : ControllerParams
    S : ControllerState, updated in place
    out : (OUTPUT_SIZE,) outputs (see OUTPUT_FIELDS), overwritten
    """
    dt = P.dt
    first = S.ticks[0] == 0.0
    rates = meas[0:3]
    euler = meas[3:6]
    t_m = meas[8]
    w_meas = meas[9:13]

    # ---- estimation: Omega_dot_0, T_0/m and u0 (Eqs. 19, 36; indi_practice.md) -------------
    raw = np.empty(8)
    raw[0:3] = rates
    raw[3] = t_m
    for i in range(4):
        raw[4 + i] = w_meas[i] * w_meas[i]
    omega_dot0 = np.empty(3)
    u0 = np.empty(4)
    if P.washout == 1:
        if first:
            filter_reset(S.filt, raw)
            S.filt_rate_prev[:] = rates
        y = np.empty(8)
        filter_step(P.filter_coef, S.filt, raw, y)
        for i in range(3):
            omega_dot0[i] = (y[i] - S.filt_rate_prev[i]) / dt
            S.filt_rate_prev[i] = y[i]
        tm0 = y[3]
        u0[:] = y[4:8]
    else:
        omega_dot0[:] = meas[13:16]
        tm0 = t_m
        u0[:] = raw[4:8]

    # ---- outer loops (Sec. 3.2) ------------------------------------------------------------
    omega_c = np.empty(3)
    attitude_rate_command(euler, sp[0:3], sp[3:6], P.k_att, omega_c)
    tc_m = height_thrust_command(meas[6], meas[7], sp[6], sp[7], sp[8], euler, P.k_height[0],
                                 P.k_height[1], P.gravity, P.min_tilt_cos)

    # ---- inner loop: y = [Omega, int T/m], y_c = [Omega_c, int T_c/m] -----------------------
    e = np.empty(4)
    for i in range(3):
        e[i] = omega_c[i] - rates[i]
    S.e_thrust[0] += dt * (tc_m - t_m)
    e[3] = S.e_thrust[0]
    for i in range(4):
        S.int_e[i] += dt * e[i]
    sigma = np.empty(4)
    sliding_variable(e, S.int_e, P.k_c, sigma)                       # Eq. (3)
    ydot_c = np.empty(4)
    for i in range(3):
        if P.rate_cmd_derivative == 1 and not first:
            ydot_c[i] = (omega_c[i] - S.omega_c_prev[i]) / dt
        else:
            ydot_c[i] = 0.0
        S.omega_c_prev[i] = omega_c[i]
    ydot_c[3] = tc_m
    psi = np.empty(4)
    if P.law == LAW_NDI_SMC:
        fb = np.empty(4)
        f_bar(rates, P, fb)
        for i in range(4):
            psi[i] = ydot_c[i] + P.k_c[i] * e[i] - fb[i]                 # Psi_bar, Eq. (4)
    else:
        for i in range(3):
            psi[i] = ydot_c[i] + P.k_c[i] * e[i] - omega_dot0[i]         # Psi_bar', Eq. (13)
        psi[3] = ydot_c[3] + P.k_c[3] * e[3] - tm0

    s = np.zeros(4)
    nu0 = np.zeros(4)
    v_smc = np.zeros(4)
    if P.law != LAW_INDI:
        smdo_switching(sigma, S.z, P.k_s, P.tau_s, dt, s, nu0, S.nu_eq)  # Eqs. (5, 8) / (14, 18)
        for i in range(4):
            v_smc[i] = P.k_sigma[i] * sigma[i] + S.nu_eq[i]
    v = psi + v_smc
    du = P.g_bar_inv @ v                     # Eq. (10) (u) or Eq. (19) (du)
    u_cmd = du.copy()
    if P.law != LAW_NDI_SMC:
        u_cmd += u0                          # u = u0 + du
    u = np.empty(4)
    w_cmd = np.empty(4)
    sat = np.empty(4)
    allocate(u_cmd, P.u_min, P.u_max, u, w_cmd, sat)
    if P.law == LAW_NDI_SMC:
        applied = u.copy()
    else:
        applied = u - u0
    if P.law != LAW_INDI:
        smdo_integrate(S.z, psi, P.g_bar @ applied, nu0, dt)
    S.ticks[0] += 1.0

    out[0:4] = sigma
    out[4:8] = s
    out[8:12] = S.nu_eq if P.law != LAW_INDI else np.zeros(4)
    out[12:16] = u
    out[16:20] = applied
    out[20:24] = u0
    out[24:27] = omega_dot0
    out[27:30] = omega_c
    out[30] = tc_m
    out[31:35] = w_cmd
    out[35:39] = sat
    out[39:43] = P.g_bar_inv @ v_smc
    out[43:47] = e
    out[47:51] = u_cmd


class FlightController:
    """A controller instance: parameters, state and the output of its last tick.

    Parameters
    ----------
    params : ControllerParams
    """

    def __init__(self, params: ControllerParams):
        self.params = params
        self.state = new_state()
        self.output = np.zeros(OUTPUT_SIZE)
        self._step = bound_kernel(control_step, np.zeros(MEAS_SIZE), np.zeros(SETPOINT_SIZE), params,
                                  self.state, self.output)

    def step(self, measurement: np.ndarray, setpoint: np.ndarray) -> np.ndarray:
        """Run one tick; return the rotor-speed commands (4,), rad/s (a view of the output).

        ``measurement`` (MEAS_SIZE,) and ``setpoint`` (SETPOINT_SIZE,): C-contiguous float64.
        """
        self._step(measurement, setpoint, self.params, self.state, self.output)
        return self.output[31:35]

    def engage(self, measurement: np.ndarray, setpoint: np.ndarray, u_target: np.ndarray) -> None:
        """Bumpless engagement in flight: preset the SMDO's ``nu_eq`` so that the first command
        equals ``u_target`` (the rotors' current ``w^2``), within ``|nu_eq,i| <= K_s,i``.

        A dry run on a copy of the state gives the command ``u_base`` with ``nu_eq = 0``; since
        ``u`` is affine in ``nu_eq`` (Eqs. 10, 19), ``nu_eq = G_bar (u_target - u_base)``. No-op
        for plain INDI.
        """
        P = self.params
        if P.law == LAW_INDI:
            return
        dry = ControllerState(*(a.copy() for a in self.state))
        dry.nu_eq[:] = 0.0
        out = np.zeros(OUTPUT_SIZE)
        control_step(measurement, setpoint, P, dry, out)
        nu = P.g_bar @ (np.asarray(u_target, dtype=float) - out[OUTPUT_FIELDS["u_cmd"][0]])
        self.state.nu_eq[:] = np.clip(nu, -P.k_s, P.k_s)

    def field(self, name: str) -> np.ndarray:
        """A named part of the last output (see :data:`OUTPUT_FIELDS`)."""
        return self.output[OUTPUT_FIELDS[name][0]]


