"""Loading a flight's configuration: scenario (with its airframe), controller, sensors, stack."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from flightstack.params import (AIRFRAME_SCHEMA, CONTROLLER_SCHEMA, SCENARIO_SCHEMA, SENSORS_SCHEMA, STACK_SCHEMA,
                     ParamError, load, resolve, validate)

__all__ = ["Scenario", "load_scenario", "load_controller", "load_sensors", "load_stack", "scenario_from_data",
           "controller_from_data"]


@dataclass
class Scenario:
    """A validated scenario with its airframe."""

    name: str
    path: Path
    data: dict
    airframe: dict

    @property
    def plant_steps_per_tick(self) -> int:
        """RK4 steps of the plant per control tick: ``plant_rate_hz / control_rate_hz``, an
        integer (:func:`load_scenario` refuses any other ratio)."""
        sc = self.data["scenario"]
        return int(round(sc["plant_rate_hz"] / sc["control_rate_hz"]))

    @property
    def fault_time_s(self) -> float | None:
        """Start of the post-fault window: the metrics override, else the first fault."""
        m = self.data["metrics"]["post_fault_from_s"]
        if m is not None:
            return m
        faults = self.data["faults"]
        return min(f["time_s"] for f in faults) if faults else None


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario (a path, or a name in ``params/scenarios``)."""
    path = resolve(name_or_path, "scenarios")
    data = load(path, SCENARIO_SCHEMA)
    _check_rates(data, path)
    af_path = resolve(data["airframe"], "airframes")
    airframe = load(af_path, AIRFRAME_SCHEMA)
    return Scenario(name=path.stem, path=path, data=data, airframe=airframe)


def scenario_from_data(data: dict, airframe: dict, name: str, source: str) -> Scenario:
    """A scenario and its airframe given as dicts (a campaign's resolved run), validated as
    :func:`load_scenario` validates a file; ``source`` stands for the file in error messages."""
    data = validate(data, SCENARIO_SCHEMA, source)
    _check_rates(data, source)
    airframe = validate(airframe, AIRFRAME_SCHEMA, f"{source} (airframe)")
    return Scenario(name=name, path=Path(source), data=data, airframe=airframe)


def _check_rates(data: dict, file) -> None:
    """Refuse a plant rate that is not an integer multiple of the control rate."""
    sc = data["scenario"]
    ratio = sc["plant_rate_hz"] / sc["control_rate_hz"]
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ParamError(str(file), "scenario.plant_rate_hz",
                         f"an integer multiple of control_rate_hz ({sc['control_rate_hz']:g} Hz)",
                         sc["plant_rate_hz"])


def load_controller(name_or_path: str | Path) -> dict:
    """Load and validate a controller file (a path, or a name in ``params/controllers``)."""
    name = str(name_or_path)
    p = Path(name)
    if p.suffix not in (".yaml", ".yml") and not p.exists():
        name = name.replace("-", "_")   # bare names only: 'indi-smc' -> 'indi_smc'; never a path
    path = resolve(name, "controllers")
    data = load(path, CONTROLLER_SCHEMA)
    _check_controller(data, path)
    return data


def controller_from_data(data: dict, source: str) -> dict:
    """A controller given as a dict (a campaign's resolved run), validated as
    :func:`load_controller` validates a file; ``source`` stands for the file in error messages."""
    data = validate(data, CONTROLLER_SCHEMA, source)
    _check_controller(data, source)
    return data


def _check_controller(data: dict, file) -> None:
    """Record where the controller came from (``_path``); refuse an SMC/SMDO controller without
    its SMDO gains."""
    data["_path"] = str(file)
    if data["controller"]["type"] != "indi":
        for key in ("k_sigma", "k_s", "tau_s"):
            if data["inner_loop"][key] is None:
                raise ParamError(str(file), f"inner_loop.{key}",
                                 f"a list of 4 numbers for a {data['controller']['type']} controller",
                                 "missing value")




def load_sensors(name_or_path: str | Path) -> dict:
    """Load and validate a sensors file (a path, or a name in ``params/sensors``)."""
    return load(resolve(name_or_path, "sensors"), SENSORS_SCHEMA)


def load_stack(name_or_path: str | Path) -> dict:
    """Load and validate a flight-stack file (a path, or a name in ``params/flightstack``)."""
    return load(resolve(name_or_path, "flightstack"), STACK_SCHEMA)
