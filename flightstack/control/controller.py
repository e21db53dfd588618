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
from flightstack.control.controller_params import ControllerParams
from flightstack.control.laws import LAW_INDI, LAW_NDI_SMC
from flightstack.control.outer import attitude_rate_command, height_thrust_command
from flightstack.control.setpoints import (SETPOINT_SIZE, SP_EULER, SP_EULER_RATE, SP_HEIGHT, SP_HEIGHT_ACCEL,
                                             SP_HEIGHT_RATE)
from flightstack.control.smc import sliding_variable, tracking_error
from flightstack.control.smdo import clip_to_bound, smdo_integrate, smdo_switching
from flightstack.estimation.angular_acceleration import indi_references
from flightstack.estimation.measurement import (MEAS_EULER, MEAS_HEIGHT, MEAS_HEIGHT_RATE, MEAS_RATES,
                                                MEAS_SIZE, MEAS_THRUST_PER_MASS)
from flightstack.jit import bound_kernel

__all__ = ["OUTPUT_FIELDS", "OutputField", "OUTPUT_SIZE", "OUT_W_CMD", "OUT_U_CMD",
           "ControllerState", "new_state", "control_step", "FlightController"]

#: the output vector's fields in their order: (name, size, unit, description); every offset follows
_OUTPUT_ORDER = (
    ("sigma", 4, "rad/s | m/s", "sliding variable, Eq. (3), channels p, q, r, T/m"),
    ("s", 4, "rad/s | m/s", "SMDO auxiliary sliding variable, Eq. (5)/(14)"),
    ("nu_eq", 4, "rad/s^2 | m/s^2", "SMDO equivalent control (low-passed K_s sign(s))"),
    ("u", 4, "(rad/s)^2", "applied control u = w^2 after saturation"),
    ("du", 4, "(rad/s)^2", "increment u - u0 (INDI) or u (NDI)"),
    ("u0", 4, "(rad/s)^2", "u0: last rotor input (filtered when wash-out)"),
    ("omega_dot0", 3, "rad/s^2", "Omega_dot_0 used by INDI"),
    ("omega_c", 3, "rad/s", "body-rate command of the attitude loop"),
    ("thrust_c", 1, "m/s^2", "specific thrust command T_c/m"),
    ("w_cmd", 4, "rad/s", "rotor-speed commands sqrt(u)"),
    ("saturated", 4, "", "+1 upper, -1 lower rotor limit, 0 inside"),
    ("u_smc", 4, "(rad/s)^2", "SMC/SMDO part G_bar^-1 (K_sigma sigma + nu_eq) (Fig. 20)"),
    ("e", 4, "rad/s | m/s", "tracking error e = y_c - y"),
    ("u_cmd", 4, "(rad/s)^2", "control before saturation"),
)


class OutputField(NamedTuple):
    """One field of the output vector."""

    columns: slice            # its elements in the output vector
    unit: str
    doc: str


def _output_fields() -> dict:
    fields, at = {}, 0
    for name, size, unit, doc in _OUTPUT_ORDER:
        fields[name] = OutputField(slice(at, at + size), unit, doc)
        at += size
    return fields


#: name -> OutputField (slice of the output vector, unit, description)
OUTPUT_FIELDS = _output_fields()
OUTPUT_SIZE = max(sl.stop for sl, _, _ in OUTPUT_FIELDS.values())
#: the rotor-speed commands (4,), rad/s: the slice every runner sends to the rotors
OUT_W_CMD = OUTPUT_FIELDS["w_cmd"].columns
#: the command before saturation (4,), (rad/s)^2
OUT_U_CMD = OUTPUT_FIELDS["u_cmd"].columns
# the kernel's slices (module constants: numba compiles them in)
_O_SIGMA, _O_S, _O_NU_EQ, _O_U, _O_DU, _O_U0, _O_OMEGA_DOT0, _O_OMEGA_C, _O_SAT, _O_U_SMC, _O_E = (
    OUTPUT_FIELDS[n].columns for n in ("sigma", "s", "nu_eq", "u", "du", "u0", "omega_dot0", "omega_c", "saturated",
                                  "u_smc", "e"))
_O_THRUST_C = OUTPUT_FIELDS["thrust_c"].columns.start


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

    out[_O_SIGMA] = sigma
    out[_O_S] = s
    out[_O_NU_EQ] = S.nu_eq if smc else np.zeros(4)
    out[_O_U] = u
    out[_O_DU] = applied
    out[_O_U0] = u0
    out[_O_OMEGA_DOT0] = omega_dot0
    out[_O_OMEGA_C] = omega_c
    out[_O_THRUST_C] = tc_m
    out[OUT_W_CMD] = w_cmd
    out[_O_SAT] = sat
    out[_O_U_SMC] = P.g_bar_inv @ v_smc
    out[_O_E] = e
    out[OUT_U_CMD] = u_cmd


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
        return self.output[OUT_W_CMD]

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
        nu = P.g_bar @ (np.asarray(u_target, dtype=float) - out[OUT_U_CMD])
        self.state.nu_eq[:] = clip_to_bound(nu, P.k_s)

    def field(self, name: str) -> np.ndarray:
        """A named part of the last output (see :data:`OUTPUT_FIELDS`)."""
        return self.output[OUTPUT_FIELDS[name].columns]


