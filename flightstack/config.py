"""Loading a flight's configuration as the autopilot reads it: its sections of a scenario (with
the airframe), the controller, the flight-stack settings.

A scenario file is shared: the autopilot reads its own sections
(:data:`flightstack.schema.SCENARIO_AUTOPILOT_SCHEMA`) and ignores the simulated world's, which the
plant and ``sitl fly`` validate (``sitl.config``, the whole file).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightstack.control.model import effectiveness_matrix, hover_trim
from flightstack.control.laws import law_of
from flightstack.schema import (AIRFRAME_SCHEMA, CONTROLLER_SCHEMA, SCENARIO_AUTOPILOT_SCHEMA, STACK_SCHEMA,
                                ParamError, load, resolve, validate)

__all__ = ["Scenario", "load_airframe", "check_airframe", "airframe_path", "load_scenario", "load_controller",
           "controller_from_data", "load_stack"]


@dataclass
class Scenario:
    """A scenario file's validated sections (those of the schema it was read with) and its
    validated airframe file."""

    name: str
    path: Path
    data: dict
    airframe: dict


def load_airframe(name_or_path: str | Path) -> dict:
    """Load and validate an airframe file (a path, or a name in ``params/airframes``), with the
    physical checks of :func:`check_airframe`."""
    path = resolve(name_or_path, "airframes")
    return check_airframe(load(path, AIRFRAME_SCHEMA), path)


def airframe_path(name_or_path: str, scenario_path: Path) -> str | Path:
    """A scenario's ``airframe:`` entry as a file to load: a bare name (``params/airframes``) as
    given, a relative path against the scenario file's folder, not the working directory."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and not p.is_absolute():
        return Path(scenario_path).parent / p
    return name_or_path


#: the largest condition number of G_m an airframe may have (a larger one: refused as singular)
MAX_GM_CONDITION = 1e8
#: relative tolerance of two descriptions of the same geometry (hub position against an arm length)
_GEOMETRY_RTOL = 1e-9


def check_airframe(data: dict, file) -> dict:
    """The physical checks of a validated airframe (``data`` completed in place and returned).

    The rotor geometry has one source, ``airframe.rotor_positions_m`` (body FRD): the arm lengths
    ``arm_l_m`` (|x| of the hubs) and ``arm_b_m`` (|y|) are derived from it when left out and
    refused when given and they disagree. Refused as well: an inertia that is not symmetric
    positive definite, a maximum rotor speed not above the minimum, a singular ``G_m`` (Eq. 34
    with ``simple_model``'s coefficients) and no hover trim within the rotor speed limits.
    """
    af, file = data["airframe"], str(file)
    inertia = af["inertia_kgm2"]
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12 * np.abs(inertia).max()) \
            or np.linalg.eigvalsh(0.5 * (inertia + inertia.T)).min() <= 0.0:
        raise ParamError(file, "airframe.inertia_kgm2", "a symmetric positive definite matrix",
                         f"eigenvalues {np.round(np.linalg.eigvals(inertia).real, 8).tolist()}")
    pos = af["rotor_positions_m"]
    for key, axis, what in (("arm_l_m", 0, "|x|"), ("arm_b_m", 1, "|y|")):
        hub = np.abs(pos[:, axis])
        if af[key] is None:
            af[key] = float(hub.mean()) if np.ptp(hub) > 0.0 else float(hub[0])
        elif not np.allclose(hub, af[key], rtol=_GEOMETRY_RTOL, atol=0.0):
            raise ParamError(file, f"airframe.{key}",
                             f"{what} of every hub in airframe.rotor_positions_m ({', '.join(f'{h:g}' for h in hub)} m)"
                             " or the key left out (the hub positions are the one source of the geometry)", af[key])
    act = data["actuator"]
    if act["max_speed_rpm"] <= act["min_speed_rpm"]:
        raise ParamError(file, "actuator.max_speed_rpm", f"above actuator.min_speed_rpm ({act['min_speed_rpm']:g})",
                         act["max_speed_rpm"])
    sm = data["simple_model"]
    gm = effectiveness_matrix(pos, af["spin_sign"], sm["thrust_coeff_k"], sm["torque_coeff_lambda"])
    cond = np.linalg.cond(gm)
    if not cond < MAX_GM_CONDITION:
        # the hubs alone (roll, pitch, thrust rows) singular: their fault; else the spin signs'
        rows = gm[[0, 1, 3]]
        scale = np.abs(rows).max(axis=1, keepdims=True)
        hubs_singular = bool(np.any(scale == 0.0)) or np.linalg.matrix_rank(rows / scale, tol=1e-8) < 3
        key = "airframe.rotor_positions_m" if hubs_singular else "airframe.spin_sign"
        raise ParamError(file, key, f"hub positions and spin signs that give a nonsingular G_m (Eq. 34, "
                         f"condition number below {MAX_GM_CONDITION:g})", f"condition number {cond:.3g}")
    rpm = np.sqrt(np.maximum(hover_trim(gm, af["mass_kg"] * data["environment"]["gravity_m_s2"]), 0.0)) \
        * 60.0 / (2.0 * np.pi)
    if rpm.max() > act["max_speed_rpm"]:
        raise ParamError(file, "actuator.max_speed_rpm",
                         f"at least the hover trim's rotor speeds ({', '.join(f'{v:.0f}' for v in rpm)} rpm: "
                         "simple_model's k with the mass, gravity and hubs; no trim within the limits)",
                         act["max_speed_rpm"])
    if rpm.min() < act["min_speed_rpm"]:
        raise ParamError(file, "actuator.min_speed_rpm",
                         f"at most the hover trim's rotor speeds ({', '.join(f'{v:.0f}' for v in rpm)} rpm; "
                         "no trim within the limits)", act["min_speed_rpm"])
    return data


def load_scenario(name_or_path: str | Path) -> Scenario:
    """The autopilot's sections of a scenario (a path, or a name in ``params/scenarios``),
    validated, and its airframe; the world's sections are not read."""
    path = resolve(name_or_path, "scenarios")
    data = load(path, SCENARIO_AUTOPILOT_SCHEMA, shared=("scenario",))
    return Scenario(name=path.stem, path=path, data=data, airframe=load_airframe(airframe_path(data["airframe"], path)))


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
    if law_of(data).smc:
        for key in ("k_sigma", "k_s", "tau_s"):
            if data["inner_loop"][key] is None:
                raise ParamError(str(file), f"inner_loop.{key}",
                                 f"a list of 4 numbers for a {data['controller']['type']} controller",
                                 "missing value")


def load_stack(name_or_path: str | Path) -> dict:
    """Load and validate a flight-stack file (a path, or a name in ``params/flightstack``)."""
    return load(resolve(name_or_path, "flightstack"), STACK_SCHEMA)
