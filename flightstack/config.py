"""Loading a flight's configuration as the autopilot reads it: its sections of a scenario (with
the airframe), the controller, the flight-stack settings.

A scenario file is shared: the autopilot reads its own sections
(:data:`flightstack.params.SCENARIO_AUTOPILOT_SCHEMA`) and ignores the simulated world's, which the
plant and ``sitl fly`` validate (``sitl.config``, the whole file).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from flightstack.params import (AIRFRAME_SCHEMA, CONTROLLER_SCHEMA, SCENARIO_AUTOPILOT_SCHEMA, STACK_SCHEMA,
                                ParamError, load, resolve, validate)

__all__ = ["Scenario", "load_airframe", "load_scenario", "load_controller", "controller_from_data", "load_stack"]


@dataclass
class Scenario:
    """A scenario file's validated sections (those of the schema it was read with) and its
    validated airframe file."""

    name: str
    path: Path
    data: dict
    airframe: dict


def load_airframe(name_or_path: str | Path) -> dict:
    """Load and validate an airframe file (a path, or a name in ``params/airframes``)."""
    return load(resolve(name_or_path, "airframes"), AIRFRAME_SCHEMA)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """The autopilot's sections of a scenario (a path, or a name in ``params/scenarios``),
    validated, and its airframe; the world's sections are not read."""
    path = resolve(name_or_path, "scenarios")
    data = load(path, SCENARIO_AUTOPILOT_SCHEMA, shared=("scenario",))
    return Scenario(name=path.stem, path=path, data=data, airframe=load_airframe(data["airframe"]))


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
    :func:`load_controller` validates a file; ``source`` stands for the file in error messages.
    The loader's own annotations (keys starting with ``_``, as ``_path``) are left out, so a
    loaded controller, edited, can be given back."""
    if isinstance(data, dict):
        data = {k: v for k, v in data.items() if not str(k).startswith("_")}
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


def load_stack(name_or_path: str | Path) -> dict:
    """Load and validate a flight-stack file (a path, or a name in ``params/flightstack``)."""
    return load(resolve(name_or_path, "flightstack"), STACK_SCHEMA)
