"""One control tick of the flight stack: the paper's Fig. 1 block diagram, composed.

measurements -> estimation (``flightstack.estimation.angular_acceleration``: Omega_dot_0,
T_0/m, u0) -> outer loops (``control.outer``: attitude NDI, height) -> inner law
(``control.smc`` sigma, ``control.smdo`` the observer, ``control.inner`` the NDI or INDI core)
-> allocation (``control.allocation``) -> rotor-speed commands.

:func:`control_step` is a pure function of (measurement, setpoint, parameters, state): no
clock, no I/O. :class:`FlightController` holds the state and is what every runner calls (the
in-process simulation, the MAVLink flight stack, batch runs).

Layouts (float64 vectors)
-------------------------
Measurement: ``flightstack.estimation.measurement`` (``MEAS_*``).

Setpoint: ``flightstack.control.setpoints`` (``SP_*``).

Output: the named slices of :data:`OUTPUT_FIELDS`.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from flightstack.control.allocation import allocate
from flightstack.control.inner import command_derivative, input_command, psi_bar, virtual_input
from flightstack.control.controller_params import LAW_INDI, LAW_NDI_SMC, ControllerParams
from flightstack.control.outer import attitude_rate_command, height_thrust_command
from flightstack.control.setpoints import (SETPOINT_SIZE, SP_EULER, SP_EULER_RATE, SP_HEIGHT, SP_HEIGHT_ACCEL,
                                             SP_HEIGHT_RATE)
from flightstack.control.smc import sliding_variable, tracking_error
from flightstack.control.smdo import smdo_integrate, smdo_switching
from flightstack.estimation.angular_acceleration import indi_references
from flightstack.estimation.measurement import (MEAS_EULER, MEAS_HEIGHT, MEAS_HEIGHT_RATE, MEAS_RATES,
                                                MEAS_SIZE, MEAS_THRUST_PER_MASS)
from flightstack.jit import bound_kernel

__all__ = ["OUTPUT_FIELDS", "OUTPUT_SIZE",
           "ControllerState", "new_state", "control_step", "FlightController"]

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
    """One tick of Fig. 1: estimation -> outer loops -> inner law (SMC, SMDO) -> allocation.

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
    rates = meas[MEAS_RATES]
    euler = meas[MEAS_EULER]
    t_m = meas[MEAS_THRUST_PER_MASS]
    smc = P.law != LAW_INDI

    # estimation: the measured state the INDI increment starts from
    omega_dot0 = np.empty(3)
    u0 = np.empty(4)
    tm0 = indi_references(meas, P.washout, P.filter_coef, S.filt, S.filt_rate_prev, first, dt, omega_dot0, u0)
    # outer loops: attitude -> body-rate command, height -> specific-thrust command
    omega_c = np.empty(3)
    attitude_rate_command(euler, sp[SP_EULER], sp[SP_EULER_RATE], P.k_att, omega_c)
    tc_m = height_thrust_command(meas[MEAS_HEIGHT], meas[MEAS_HEIGHT_RATE], sp[SP_HEIGHT], sp[SP_HEIGHT_RATE],
                                 sp[SP_HEIGHT_ACCEL], euler, P.k_height[0],
                                 P.k_height[1], P.gravity, P.min_tilt_cos)
    # inner law: SMC on the tracking error, the SMDO's estimate, the NDI or INDI core
    e = np.empty(4)
    tracking_error(omega_c, rates, tc_m, t_m, dt, S.e_thrust, S.int_e, e)
    sigma = np.empty(4)
    sliding_variable(e, S.int_e, P.k_c, sigma)
    ydot_c = np.empty(4)
    command_derivative(omega_c, tc_m, P.rate_cmd_derivative, S.omega_c_prev, first, dt, ydot_c)
    psi = np.empty(4)
    psi_bar(P.law, P.k_c, P.inertia, P.inertia_inv, ydot_c, e, rates, omega_dot0, tm0, psi)
    s = np.zeros(4)
    nu0 = np.zeros(4)
    v_smc = np.zeros(4)
    if smc:
        smdo_switching(sigma, S.z, P.k_s, P.tau_s, dt, s, nu0, S.nu_eq)
        virtual_input(sigma, S.nu_eq, P.k_sigma, v_smc)
    u_cmd = input_command(P.law, P.g_bar_inv, psi, v_smc, u0)
    # allocation; the SMDO integrates the input actually applied
    u = np.empty(4)
    w_cmd = np.empty(4)
    sat = np.empty(4)
    allocate(u_cmd, P.u_min, P.u_max, u, w_cmd, sat)
    applied = u.copy() if P.law == LAW_NDI_SMC else u - u0
    if smc:
        smdo_integrate(S.z, psi, P.g_bar @ applied, nu0, dt)
    S.ticks[0] += 1.0

    out[0:4] = sigma
    out[4:8] = s
    out[8:12] = S.nu_eq if smc else np.zeros(4)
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

    def reset(self) -> None:
        """Back to the state before the first tick (a new flight from the ground)."""
        for a in self.state:
            a[:] = 0.0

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


