"""Loading a simulated flight's configuration: the whole scenario (the autopilot's, the analysis's
and the world's sections, :data:`sitl.schemas.SCENARIO_SCHEMA`) with its airframe, and the sensors.

The controller and flight-stack files are the autopilot's (``flightstack.config``).
"""
from __future__ import annotations

from pathlib import Path

from flightstack.config import airframe_path, check_airframe, load_airframe
from flightstack.schema import AIRFRAME_SCHEMA, ParamError, load, resolve, validate
from flightstack.frames import RPM_TO_RAD_S
from tools.schemas import JudgedScenario

from sitl.aero import build_aero_params, hover_coefficients

from sitl.schemas import SCENARIO_SCHEMA, SENSORS_SCHEMA

__all__ = ["SimScenario", "load_scenario", "scenario_from_data", "load_sensors"]


class SimScenario(JudgedScenario):
    """A whole scenario, validated, with its airframe."""

    @property
    def plant_steps_per_tick(self) -> int:
        """RK4 steps of the plant per control tick: ``plant_rate_hz / control_rate_hz``, an
        integer (:func:`load_scenario` refuses any other ratio)."""
        sc = self.data["scenario"]
        return int(round(sc["plant_rate_hz"] / sc["control_rate_hz"]))


def load_scenario(name_or_path: str | Path) -> SimScenario:
    """Load and validate a whole scenario (a path, or a name in ``params/scenarios``) and its
    airframe; the plant rate must be an integer multiple of the control rate."""
    path = resolve(name_or_path, "scenarios")
    data = load(path, SCENARIO_SCHEMA)
    _check_rates(data, path)
    airframe = load_airframe(airframe_path(data["airframe"], path))
    _check_aerodynamics(data, airframe, resolve(airframe_path(data["airframe"], path), "airframes"))
    return SimScenario(name=path.stem, path=path, data=data, airframe=airframe)


def scenario_from_data(data: dict, airframe: dict, name: str, source: str) -> SimScenario:
    """A whole scenario and its airframe given as dicts (a campaign's resolved run), validated as
    :func:`load_scenario` validates a file; ``source`` stands for the file in error messages."""
    data = validate(data, SCENARIO_SCHEMA, source)
    _check_rates(data, source)
    airframe = check_airframe(validate(airframe, AIRFRAME_SCHEMA, f"{source} (airframe)"), f"{source} (airframe)")
    _check_aerodynamics(data, airframe, f"{source} (airframe)")
    return SimScenario(name=name, path=Path(source), data=data, airframe=airframe)


def _check_aerodynamics(data: dict, airframe: dict, airframe_file) -> None:
    """Refuse the identified aerodynamics for an airframe without an identified model, or with
    one whose hover thrust cannot carry the weight inside the rotor speed limits."""
    if data["plant"]["aerodynamics"] != "identified":
        return
    if airframe["aero_model"] is None:
        raise ParamError(str(airframe_file), "aero_model",
                         "an aero_model section (the identified model's coefficients) for the scenario's "
                         "plant.aerodynamics 'identified', or a scenario with plant.aerodynamics 'physics' or 'hover'",
                         "missing section")
    k = hover_coefficients(build_aero_params(airframe, "identified"))[0]
    a = airframe["airframe"]
    w_max = airframe["actuator"]["max_speed_rpm"] * RPM_TO_RAD_S
    if not 4.0 * k * w_max ** 2 > a["mass_kg"] * airframe["environment"]["gravity_m_s2"]:
        raise ParamError(str(airframe_file), "aero_model.k_Ct0",
                         f"an identified hover thrust coefficient that carries the weight below the maximum rotor "
                         f"speed ({w_max:.0f} rad/s): no hover trim (Ct(0) rho pi R^4 = {k:.3g} N/(rad/s)^2)",
                         float(airframe["aero_model"]["k_Ct0"][0]))


def _check_rates(data: dict, file) -> None:
    """Refuse a plant rate that is not an integer multiple of the control rate."""
    sc = data["scenario"]
    ratio = sc["plant_rate_hz"] / sc["control_rate_hz"]
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ParamError(str(file), "scenario.plant_rate_hz",
                         f"an integer multiple of control_rate_hz ({sc['control_rate_hz']:g} Hz)",
                         sc["plant_rate_hz"])


def load_sensors(name_or_path: str | Path) -> dict:
    """Load and validate a sensors file (a path, or a name in ``params/sensors``)."""
    return load(resolve(name_or_path, "sensors"), SENSORS_SCHEMA)
