"""The in-process runner: the Bebop 2 plant and the flight stack in one loop, no sockets.

Per control tick k (period ``1/control_rate_hz``): the ideal (noise-free) sensors read the
plant state -> ``FlightController.step`` -> rotor commands held (zero-order hold) while the
plant integrates ``plant_rate_hz / control_rate_hz`` RK4 steps. Faults in force at the start of
a tick hold over that tick. The wind of the whole flight is sampled once on the plant grid.

After the flight, the true perturbations ``eps_ndi`` and ``eps_indi`` of every tick are computed
from the logged truth (``sitl.perturbation.true_perturbation``: no work in the tick loop) and
added to the history.
"""
from __future__ import annotations

import time

import numpy as np
from numba import njit

from flightstack.control.controller_params import build_controller_params
from flightstack.control.setpoints import SP_EULER, SP_HEIGHT, setpoints_on_grid
from flightstack.config import controller_from_data, load_controller
from flightstack.control.controller import (OUT_W_CMD, OUTPUT_FIELDS, OUTPUT_SIZE, FlightController, control_step,
                                           new_state)
from flightstack.schema import check_ks
from flightstack.estimation.measurement import (MEAS_EULER, MEAS_HEIGHT, MEAS_HEIGHT_RATE, MEAS_OMEGA_DOT, MEAS_RATES,
                                                MEAS_ROTOR_SPEEDS, MEAS_SIZE, MEAS_THRUST_PER_MASS)
from tools.flight_settings import scenario_fault_window
from tools.flightdata import FlightData

from flightstack.frames import quat_to_euler
from sitl.config import SimScenario, load_scenario
from sitl.perturbation import controller_references, true_perturbation
from sitl.vehicle import (OUT_OMEGA_DOT, OUT_SPECIFIC_FORCE, X_ON_GROUND, X_POSITION, X_QUATERNION, X_RATES,
                          X_ROTOR_SPEEDS, X_VELOCITY, advance)
from sitl.world import World, crash_code, crash_reason

__all__ = ["load_scenario", "load_controller", "fly", "LOG_COLUMNS"]


# log row layout: truth, commands, controller outputs
LOG_COLUMNS = {
    "position_ned_m": slice(0, 3), "velocity_ned_m_s": slice(3, 6), "euler_rad": slice(6, 9),
    "rates_rad_s": slice(9, 12), "rotor_speed_rad_s": slice(12, 16), "specific_force_m_s2": slice(16, 19),
    "omega_dot_rad_s2": slice(19, 22),
}
_TRUTH = 22
LOG_POSITION, LOG_VELOCITY, LOG_EULER, LOG_RATES, LOG_ROTORS, LOG_SPECIFIC_FORCE, LOG_OMEGA_DOT = (
    LOG_COLUMNS[k] for k in ("position_ned_m", "velocity_ned_m_s", "euler_rad", "rates_rad_s", "rotor_speed_rad_s",
                             "specific_force_m_s2", "omega_dot_rad_s2"))
for _name, (_sl, _unit, _doc) in OUTPUT_FIELDS.items():
    LOG_COLUMNS[_name] = slice(_TRUTH + _sl.start, _TRUTH + _sl.stop)
LOG_WIDTH = _TRUTH + OUTPUT_SIZE


@njit(cache=True)
def ideal_measurement(x, plant_out, meas):
    """Noise-free sensors (paper Sec. 4) from the plant state and its last ``advance`` output."""
    meas[MEAS_RATES] = x[X_RATES]
    e = np.empty(3)
    quat_to_euler(x[X_QUATERNION], e)
    meas[MEAS_EULER] = e
    meas[MEAS_HEIGHT] = -x[X_POSITION.start + 2]
    meas[MEAS_HEIGHT_RATE] = -x[X_VELOCITY.start + 2]
    meas[MEAS_THRUST_PER_MASS] = -plant_out[OUT_SPECIFIC_FORCE.start + 2]
    meas[MEAS_ROTOR_SPEEDS] = x[X_ROTOR_SPEEDS]
    meas[MEAS_OMEGA_DOT] = plant_out[OUT_OMEGA_DOT]


@njit(cache=True)
def _log_row(row, x, meas, plant_out, ctrl_out):
    row[LOG_POSITION] = x[X_POSITION]
    row[LOG_VELOCITY] = x[X_VELOCITY]
    row[LOG_EULER] = meas[MEAS_EULER]
    row[LOG_RATES] = x[X_RATES]
    row[LOG_ROTORS] = x[X_ROTOR_SPEEDS]
    row[LOG_SPECIFIC_FORCE] = plant_out[OUT_SPECIFIC_FORCE]
    row[LOG_OMEGA_DOT] = plant_out[OUT_OMEGA_DOT]
    row[_TRUTH:] = ctrl_out


@njit(cache=True)
def _run(x, plant_out, plant, cparams, cstate, ctrl_out, setpoints, wind, mu_grid, n_sub, dt_plant, log,
         limits):
    """The tick loop (compiled): sensors -> control_step -> log -> plant advance -> crash check.

    Calls the same ``control_step`` and ``advance`` kernels that the Python-level
    ``FlightController.step`` and the MAVLink plant use; compiling the loop only removes the
    per-tick Python overhead. Returns (ticks done, ``sitl.world.crash_code``).
    """
    meas = np.zeros(MEAS_SIZE)
    airborne = False
    n_ticks = setpoints.shape[0]
    for k in range(n_ticks):
        ideal_measurement(x, plant_out, meas)
        control_step(meas, setpoints[k], cparams, cstate, ctrl_out)
        _log_row(log[k], x, meas, plant_out, ctrl_out)
        advance(x, ctrl_out[OUT_W_CMD], wind[k * n_sub:(k + 1) * n_sub + 1], mu_grid[k], n_sub, dt_plant,
                plant, plant_out)
        code = crash_code(x, plant_out, setpoints[k, SP_HEIGHT], limits[0], limits[1], limits[2], airborne)
        airborne = airborne or x[X_ON_GROUND] < 0.5
        if code != 0:
            return k + 1, code
    return n_ticks, 0


def _true_perturbations(data: dict, x_end, plant_out_end, cparams) -> tuple:
    """``(eps_ndi, eps_indi)`` (n, 4) of the logged ticks ``data`` (``sitl.perturbation``); the
    state after the last tick is ``x_end`` with its ``advance`` output ``plant_out_end``."""
    rates = data["rates_rad_s"]
    tm = -data["specific_force_m_s2"][:, 2]
    rates_end = np.vstack([rates[1:], x_end[X_RATES][None, :]])
    tm_end = np.append(tm[1:], -plant_out_end[OUT_SPECIFIC_FORCE.start + 2])
    _, _, tm0 = controller_references(rates, tm, data["rotor_speed_rad_s"], data["omega_dot_rad_s2"], cparams)
    return true_perturbation(rates, rates_end, tm, tm_end, data["u"], data["omega_dot0"], data["u0"], tm0, cparams)


def fly(scenario: SimScenario, controller: dict, ks=None) -> FlightData:
    """Fly one scenario with one controller in-process.

    Parameters
    ----------
    scenario : SimScenario
        A whole scenario (:func:`sitl.config.load_scenario`); the autopilot's sections alone
        (``flightstack.config.Scenario``) are read again whole from their file.
    controller : dict, a controller file's content (:func:`load_controller`), validated again
        here as the file is (so a dict edited in Python is refused as the file would be)
    ks : (4,) array_like, optional, replaces the controller's K_s (4 finite non-negative numbers)

    Returns
    -------
    FlightData
        Time histories (one row per control tick), the run's metadata and ``crashed`` /
        ``crash_reason`` / ``real_time_factor``.

    Raises
    ------
    flightstack.schema.ParamError
        The controller or ``ks`` refused (the message names the key).
    """
    if not isinstance(scenario, SimScenario):
        scenario = load_scenario(scenario.path)
    controller = controller_from_data(controller, controller.get("_path") or "controller")
    if ks is not None:
        ks = check_ks(ks)
    sc = scenario.data["scenario"]
    crit = scenario.data["metrics"]
    world = World(scenario)
    rate, n_sub, dt, dt_plant, n_ticks = world.rate_hz, world.n_sub, world.dt_s, world.dt_plant_s, world.n_ticks
    plant, wind, faults, mu_grid, x, plant_out = world.plant, world.wind, world.faults, world.mu_grid, world.x, world.out
    cparams = build_controller_params(controller, scenario.airframe, rate,
                                      scenario.data["model_uncertainty"]["inertia_scale"], ks)
    ctrl = FlightController(cparams)
    t_ctrl = np.arange(n_ticks) * dt
    setpoints = setpoints_on_grid(t_ctrl, scenario.data["commands"])
    log = np.full((n_ticks, LOG_WIDTH), np.nan)
    limits = np.array([np.cos(np.deg2rad(crit["crash_tilt_deg"])), crit["crash_height_error_m"],
                       crit["crash_touchdown_speed_m_s"]])
    # compile (or load from cache) before the timed call
    _run(x.copy(), plant_out.copy(), plant, cparams, new_state(), np.zeros(OUTPUT_SIZE), setpoints[:0],
         wind[:1], mu_grid[:0], n_sub, dt_plant, log[:0], limits)
    if scenario.data["scenario"]["initial_height_m"] > 0.1 and n_ticks:   # airborne start: bumpless
        ideal_measurement(x, plant_out, meas := np.zeros(MEAS_SIZE))
        ctrl.engage(meas, setpoints[0], x[X_ROTOR_SPEEDS] ** 2)
    t0 = time.perf_counter()
    n_done, code = _run(x, plant_out, plant, cparams, ctrl.state, ctrl.output, setpoints, wind, mu_grid,
                        n_sub, dt_plant, log, limits)
    wall = time.perf_counter() - t0
    crashed = code != 0
    reason = crash_reason(code, crit)
    log = log[:n_done]
    data = {name: log[:, sl] for name, sl in LOG_COLUMNS.items()}
    data["t_s"] = t_ctrl[:n_done]
    data["euler_c_rad"] = setpoints[:n_done, SP_EULER]
    data["height_c_m"] = setpoints[:n_done, SP_HEIGHT]
    data["wind_ned_m_s"] = wind[: n_done * n_sub: n_sub] if n_done else np.zeros((0, 3))
    data["effectiveness"] = mu_grid[:n_done]
    data["eps_ndi"], data["eps_indi"] = _true_perturbations(data, x, plant_out, cparams)
    sim_time = n_done * dt
    meta = {
        "scenario": scenario.name, "controller": controller["controller"]["type"],
        "controller_file": controller.get("_path", ""), "ks": [float(v) for v in cparams.k_s],
        "control_rate_hz": rate, "plant_rate_hz": sc["plant_rate_hz"], "duration_s": sc["duration_s"],
        **scenario_fault_window(scenario), "faults": faults,
        "sliding_band_factor": crit["sliding_band_factor"],
        "sliding_band_sensitivity": [float(v) for v in crit["sliding_band_sensitivity"]],
        "rotor_limits_rad_s": [plant.w_min, plant.w_max],
        "crashed": crashed, "crash_reason": reason, "simulated_s": sim_time,
        "real_time_factor": sim_time / wall if wall > 0 else float("inf"),
    }
    return FlightData.from_ticks(data, meta, "in-process runner")
