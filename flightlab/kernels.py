"""The controller's kernels for a simulator of one's own: the Fig. 1 chain as one pure step
function, its parameters and state, and the layouts of its input and output vectors.

One tick::

    import numpy as np
    from flightlab import kernels as k

    P = k.controller_params("indi-smc", control_rate_hz=500.0)      # the Bebop 2 airframe
    ctrl = k.FlightController(P)
    meas = np.zeros(k.MEAS_SIZE); sp = np.zeros(k.SETPOINT_SIZE)
    meas[k.MEAS_THRUST_PER_MASS] = 9.81; sp[k.SP_HEIGHT] = 1.0
    w_cmd_rad_s = ctrl.step(meas, sp)                                # (4,) rotor speeds, rad/s

:func:`control_step` ``(meas, sp, P, S, out)`` is a numba kernel (no clock, no I/O): it compiles
on its first call, not on import. :class:`FlightController` binds it to one parameter set and
state. The measurement vector (``MEAS_*``): body rates (rad/s, FRD), Euler angles ZYX (rad), height
(m, up) and its rate (m/s), specific thrust ``T/m`` (m/s^2), rotor speeds (rad/s), angular
acceleration (rad/s^2, used by INDI without the wash-out filter). The setpoint vector (``SP_*``):
attitude command and its rate, height command, rate and acceleration. The output (``OUTPUT_FIELDS``:
name -> (slice, unit, meaning)).
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

from flightstack.control.controller import (OUTPUT_FIELDS, OUTPUT_SIZE, ControllerState, FlightController,
                                            control_step, new_state)
from flightstack.control.controller_params import ControllerParams, build_controller_params
from flightstack.control.laws import LAW_NAMES, Law
from flightstack.control.setpoints import (SETPOINT_SIZE, SP_EULER, SP_EULER_RATE, SP_HEIGHT, SP_HEIGHT_ACCEL,
                                           SP_HEIGHT_RATE, setpoints_on_grid)
from flightstack.estimation.measurement import (MEAS_EULER, MEAS_HEIGHT, MEAS_HEIGHT_RATE, MEAS_OMEGA_DOT,
                                                MEAS_RATES, MEAS_ROTOR_SPEEDS, MEAS_SIZE, MEAS_THRUST_PER_MASS)

__all__ = [
    "control_step", "new_state", "ControllerState", "FlightController", "ControllerParams", "controller_params",
    "build_controller_params", "setpoints_on_grid", "OUTPUT_FIELDS", "OUTPUT_SIZE",
    "MEAS_SIZE", "MEAS_RATES", "MEAS_EULER", "MEAS_HEIGHT", "MEAS_HEIGHT_RATE", "MEAS_THRUST_PER_MASS",
    "MEAS_ROTOR_SPEEDS", "MEAS_OMEGA_DOT",
    "SETPOINT_SIZE", "SP_EULER", "SP_EULER_RATE", "SP_HEIGHT", "SP_HEIGHT_RATE", "SP_HEIGHT_ACCEL",
]


def controller_params(controller: str | Path | Mapping = LAW_NAMES[Law.INDI_SMC], airframe: str | Path = "bebop2",
                      control_rate_hz: float = 500.0, inertia_scale: float = 1.0, ks=None,
                      overrides: Mapping | None = None) -> ControllerParams:
    """The parameters :func:`control_step` takes, from a controller and an airframe.

    Parameters
    ----------
    controller : str or path or mapping
        A controller name (``"indi-smc"``), file or dict (see :func:`flightlab.load_controller`).
    airframe : str or path
        An airframe name in ``params/airframes`` or a file.
    control_rate_hz : float
        The rate ``control_step`` is called at, Hz (the paper: 500 in Sec. 4, 512 in flight).
    inertia_scale : float
        The controllers' inertia ``I_bar`` as a fraction of the airframe's (Sec. 4: 0.7).
    ks : (4,) sequence of float, optional
        SMDO switching gains ``K_s`` replacing the controller's (rad/s^2 for p, q, r; m/s^2 for T).
    overrides : mapping, optional
        Nested values laid over the controller (validated as the file is).

    Returns
    -------
    ControllerParams

    Raises
    ------
    flightstack.schema.ParamError
        A refused controller, airframe, override or ``ks`` (names the key).
    """
    from flightstack.config import load_airframe
    from flightstack.schema import check_ks
    from sitl.api import load_controller
    ctrl = load_controller(controller, overrides)
    return build_controller_params(ctrl, load_airframe(airframe), float(control_rate_hz), float(inertia_scale),
                                   None if ks is None else check_ks(ks))
