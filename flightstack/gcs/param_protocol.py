"""The MAVLink parameter microservice: every tunable value of the flight stack's parameter files.

Which values, their names, types, units, ranges and descriptions are declared with each value:
the controller's in ``flightstack.control.tunables`` (first, in its order), the flight-stack
settings' in ``params/mavlink_parameters.yaml`` (after them); both validated here against the file
schemas of ``flightstack.schema`` (the key must exist, the range must lie inside the schema's). Each
parameter is a value of the :class:`~flightstack.parameter_store.ParameterStore`, so a PARAM_SET
changes what the next control tick uses and nothing else holds a copy.

On the wire every parameter is MAV_PARAM_TYPE_REAL32, the choices (``INT32`` in the registry)
as whole-number floats: for a vehicle of MAV_AUTOPILOT_GENERIC, MAVSDK and QGroundControl read an
INT32 PARAM_VALUE bytewise (PX4's encoding) and MAVProxy C-cast (ArduPilot's), so no INT32
encoding reads right in both; a float does in every client.

Refused, with the value in force echoed and a STATUSTEXT saying why: an unknown name, a type
other than REAL32, NaN, infinity, an out-of-range value, a choice that is not a whole number, a
read-only parameter, a locked one while armed or in the air (``locked_in_flight``: the controller
type, the wash-out cut-off, the rate-command derivative, and the safety limits: the failsafe and
arming settings, the offboard timeouts, the fence and the attitude-target tilt).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from flightstack.control.tunables import mavlink_params
from flightstack.parameter_store import ParameterStore
from flightstack.schema import CONTROLLER_SCHEMA, STACK_SCHEMA, ParamError, params_dir
from flightstack.mavlink.protocol import mavlink

__all__ = ["REGISTRY_FILE", "WIRE_TYPE", "Parameter", "load_registry", "ParameterTable"]

REGISTRY_FILE = "mavlink_parameters.yaml"
_TYPES = {"REAL32": mavlink.MAV_PARAM_TYPE_REAL32, "INT32": mavlink.MAV_PARAM_TYPE_INT32}
WIRE_TYPE = mavlink.MAV_PARAM_TYPE_REAL32      # every PARAM_VALUE and PARAM_SET (module docstring)
_SCHEMAS = {"controller": CONTROLLER_SCHEMA, "stack": STACK_SCHEMA}
_ENTRY_KEYS = {"name", "file", "key", "index", "type", "unit", "min", "max", "description",
               "locked_in_flight", "read_only"}


@dataclass
class Parameter:
    """One MAVLink parameter (see ``params/mavlink_parameters.yaml``)."""

    name: str
    file: str
    key: str
    index: int | None
    type: str
    unit: str
    lo: float
    hi: float
    description: str
    locked_in_flight: bool = False
    read_only: bool = False


def load_registry(path: str | Path | None = None) -> list[Parameter]:
    """The declared parameters, validated: the controller's (``flightstack.control.tunables``),
    then those of the registry file ``path`` (default ``params/mavlink_parameters.yaml``); raises
    ParamError naming the file and the entry."""
    path = Path(path) if path is not None else params_dir() / REGISTRY_FILE
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ParamError(str(path), "<top>", "a readable YAML file", str(exc)) from None
    entries = (data or {}).get("parameters")
    if not isinstance(entries, list):
        raise ParamError(str(path), "parameters", "a list of parameter entries")
    out, seen = [], set()
    declared = [("flightstack/control/tunables.py", e["name"], e) for e in mavlink_params()]
    for source, where, e in declared + [(path, f"parameters[{i}]", e) for i, e in enumerate(entries)]:
        if not isinstance(e, dict) or not {"name", "file", "key", "type", "min", "max", "description"} <= set(e) \
                or not set(e) <= _ENTRY_KEYS:
            raise ParamError(str(source), where, f"a mapping with keys from {sorted(_ENTRY_KEYS)}", e)
        name = e["name"]
        if not (isinstance(name, str) and 0 < len(name) <= 16 and name == name.upper()) or name in seen:
            raise ParamError(str(source), f"{where}.name", "a new upper-case name of at most 16 characters", name)
        seen.add(name)
        if e["file"] not in _SCHEMAS or e["type"] not in _TYPES:
            raise ParamError(str(source), where, "file controller|stack and type REAL32|INT32", e)
        spec = _SCHEMAS[e["file"]]
        for part in e["key"].split("."):
            spec = spec.get(part) if isinstance(spec, dict) else None
            if spec is None:
                raise ParamError(str(source), f"{where}.key", f"a key of the {e['file']} file schema", e["key"])
        lo, hi = float(e["min"]), float(e["max"])
        if not lo <= hi or (spec.lo is not None and lo < spec.lo) or (spec.hi is not None and hi > spec.hi):
            raise ParamError(str(source), f"{where}.min/max", f"a range inside the schema's [{spec.lo}, {spec.hi}]",
                             [lo, hi])
        out.append(Parameter(name, e["file"], e["key"], e.get("index"), e["type"], e.get("unit", ""), lo, hi,
                             e["description"], bool(e.get("locked_in_flight", False)), bool(e.get("read_only", False))))
    return out


class ParameterTable:
    """The declared parameters as MAVLink parameters (names, indices, types), over the values of
    a :class:`~flightstack.parameter_store.ParameterStore`.

    Parameters
    ----------
    store : the values in force (read and written)
    registry : list of Parameter, default :func:`load_registry`
    """

    def __init__(self, store: ParameterStore, registry: list[Parameter] | None = None):
        self.store = store
        self.rows = registry if registry is not None else load_registry()
        self.by_name = {r.name: i for i, r in enumerate(self.rows)}

    def __len__(self) -> int:
        return len(self.rows)

    def get(self, index: int) -> float:
        """The value in force of parameter ``index`` (as MAVLink carries it: a float)."""
        r = self.rows[index]
        return self.store.get(r.file, r.key, r.index)

    def value_message(self, index: int):
        r = self.rows[index]
        return mavlink.MAVLink_param_value_message(r.name.encode(), self.get(index), WIRE_TYPE, len(self.rows), index)

    def set(self, name: str, value: float, param_type: int, lock: str):
        """Apply a PARAM_SET; returns (index or None, refusal reason or None). ``lock``: why the
        parameters locked in flight are locked now ('while armed', ``Modes.flight_lock``), '' if not."""
        i = self.by_name.get(name)
        if i is None:
            return None, f"param {name}: unknown name"
        r = self.rows[i]
        if param_type != WIRE_TYPE:
            return i, f"param {name}: wrong type {param_type}, expected {WIRE_TYPE} (REAL32)"
        if not math.isfinite(value):
            return i, f"param {name}: not a finite number"
        if r.read_only:
            return i, f"param {name}: read-only"
        if r.locked_in_flight and lock:
            return i, f"param {name}: locked {lock}"
        if value < r.lo or value > r.hi:
            return i, f"param {name}: {value:g} outside [{r.lo:g}, {r.hi:g}]"
        if r.type == "INT32" and value != int(value):
            return i, f"param {name}: {value:g} is not a whole number"
        self.store.set(r.file, r.key, r.index, value)
        return i, None
