"""What the flight stack's messages do to the plant (``sitl.plant_process``): its
HIL_ACTUATOR_CONTROLS become the rotor command in force (:class:`ActuatorInput`), its
MAV_CMD_INJECT_FAILURE a rotor's effectiveness from a tick on (:class:`FaultInjection`). Both write
the arrays of ``sitl.plant_simulation.PlantSimulation`` in place.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from flightstack.jit import bound_kernel
from flightstack.mavlink.messages import speeds_from_controls
from flightstack.mavlink.protocol import layout, mavlink

__all__ = ["ActuatorInput", "FaultInjection", "CONTROLS_LAYOUT", "C_TIME"]

#: the HIL_ACTUATOR_CONTROLS values' layout (``flightstack.mavlink.protocol.layout``)
CONTROLS_LAYOUT = layout(mavlink.MAVLink_hil_actuator_controls_message)
_CONTROLS = CONTROLS_LAYOUT.index
_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_C0, _C_MODE, _C_TIME = _CONTROLS["controls"].start, _CONTROLS["mode"].start, _CONTROLS["time_usec"].start
#: the index of ``time_usec`` (us, the sample answered) in the HIL_ACTUATOR_CONTROLS values
C_TIME = _C_TIME


@njit(cache=True)
def _apply_controls(values, t_us, w_min, w_max, w_cmd, engaged):
    """HIL_ACTUATOR_CONTROLS values (wire order) to the rotor command ``w_cmd`` (4,), rad/s
    (``flightstack.mavlink.messages.speeds_from_controls``). Armed: the command in force, and
    ``engaged[0]`` set. Disarmed: before the stack's first armed answer the plant keeps its
    initial command (idle on the ground, the trim in the air); after it, disarmed means the
    motors at idle, ``w_min`` (a forced disarm in flight is a kill switch). Returns -1
    (refused: a control not finite), 1 (applied or kept), 2 (and it answers ``t_us``)."""
    new = np.empty(4)
    if not speeds_from_controls(values[_C0:_C0 + 4], w_min, w_max, new):
        return -1
    if np.int64(values[_C_MODE]) & _ARMED:
        w_cmd[:] = new
        engaged[0] = 1.0
    elif engaged[0] != 0.0:
        w_cmd[:] = w_min
    return 2 if values[_C_TIME] == t_us else 1


class ActuatorInput:
    """The stack's HIL_ACTUATOR_CONTROLS to the rotor command in force (the own protocol's
    mapping, ``_apply_controls``; ``sitl.px4_api`` has PX4's).

    Parameters
    ----------
    w_cmd : (4,) the rotor command in force, rad/s, written in place
    w_min, w_max : the rotors' speed range, rad/s

    Attributes
    ----------
    values : the HIL_ACTUATOR_CONTROLS values buffer of the link's single-packet lane
        (:data:`CONTROLS_LAYOUT`)
    engaged : (1,) 1.0 once the stack has sent an armed answer
    commands : answers applied or refused so far (the real-time ESC watch reads it)
    rejected_values : answers refused (a control not finite), ``sitl_stats.json``
    """

    def __init__(self, w_cmd, w_min: float, w_max: float):
        self.w_cmd, self.w_min, self.w_max = w_cmd, w_min, w_max
        self.values = np.zeros(CONTROLS_LAYOUT.n_values)
        self.engaged = np.zeros(1)
        self.commands = 0
        self.rejected_values = 0
        self._apply_controls = bound_kernel(_apply_controls, self.values, 0, 0.0, 1.0, self.w_cmd, self.engaged)

    def apply(self, values, t_us: int) -> bool:
        """HIL_ACTUATOR_CONTROLS values: the command in force unless refused (not finite) or
        disarmed; True if they answer sample ``t_us`` (its time, us)."""
        code = self._apply_controls(values, t_us, self.w_min, self.w_max, self.w_cmd, self.engaged)
        self.commands += 1
        if code < 0:
            self.rejected_values += 1
        return code == 2


class FaultInjection:
    """MAV_CMD_INJECT_FAILURE from the stack: a rotor's effectiveness from a tick on.

    Parameters
    ----------
    mu_grid : (n_ticks, 4) rotor effectiveness per tick, written in place
    dt_s : the tick, s

    Attributes
    ----------
    injected : the faults accepted, ``{"t_s", "rotor", "effectiveness"}`` (``sitl_stats.json``)
    """

    def __init__(self, mu_grid, dt_s: float):
        self.mu_grid, self.dt_s = mu_grid, dt_s
        self.injected: list = []

    def inject(self, m, k: int) -> int:
        """The command ``m`` at tick ``k``: rotor param3 (1..4, 0: all) keeps the effectiveness
        param4 from the next tick, or from simulated time param5 (s) if that is later, to the
        end of the flight. Returns the MAV_RESULT."""
        rotor, mu, at_s = int(m.param3), m.param4, m.param5
        if int(m.param1) != mavlink.FAILURE_UNIT_SYSTEM_MOTOR or not 0 <= rotor <= 4 \
                or not (math.isfinite(mu) and 0.0 <= mu <= 1.0) or not math.isfinite(at_s):
            return mavlink.MAV_RESULT_DENIED
        k0 = max(k + 1, int(math.ceil(at_s / self.dt_s - 1e-9)))
        cols = slice(None) if rotor == 0 else slice(rotor - 1, rotor)
        self.mu_grid[k0:, cols] = mu
        self.injected.append({"t_s": round(k0 * self.dt_s, 6), "rotor": rotor, "effectiveness": mu})
        return mavlink.MAV_RESULT_ACCEPTED
