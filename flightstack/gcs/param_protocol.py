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

Each ground-station link has its own side of the service (:class:`ParameterService`): the
listing it is sending, its PREFLIGHT_STORAGE saves in flight and its counts; the table is the
vehicle's, shared by them.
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

__all__ = ["REGISTRY_FILE", "WIRE_TYPE", "Parameter", "load_registry", "ParameterTable", "ParameterService"]

#: PARAM_VALUE messages one link sends per tick while it lists the parameters (PARAM_REQUEST_LIST)
LIST_BATCH = 8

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


class ParameterService:
    """One ground-station link's side of the parameter microservice: list (paced, a few per
    tick), read by index or name, set with echo (an accepted set on every ground station), and
    the parameter files that MAV_CMD_PREFLIGHT_STORAGE writes.

    Parameters
    ----------
    table : ParameterTable, the vehicle's parameters (shared by its ground-station links)
    store : ``flightstack.parameter_store.ParameterStore``, the values in force (saved by
        :meth:`storage`)
    events : ``flightstack.vehicle.FlightEvents``: refusals, sets and saves are said and logged
    link : ``flightstack.mavlink.udp.MavUdp`` of the ground-station link: the answers go there

    Attributes
    ----------
    listing : indices of the parameters still to send after a PARAM_REQUEST_LIST
    saving : PREFLIGHT_STORAGE writes not yet said done (futures of ``ParameterStore.save``)
    sets : PARAM_SET received; refused : of them, refused
    """

    def __init__(self, table: ParameterTable, store: ParameterStore, events, link):
        self.table, self.store, self.events, self.link = table, store, events, link
        self.listing: list = []
        self.saving: list = []
        self.sets = 0
        self.refused = 0

    def handle(self, m, t_s: float, modes, fellows) -> None:
        """PARAM_REQUEST_LIST, PARAM_REQUEST_READ or PARAM_SET ``m`` addressed to this vehicle, at
        flight time ``t_s`` (s). ``modes`` (``flightstack.modes.Modes``): whether the locked
        parameters are locked now (``flight_lock``); ``fellows``: the vehicle's other
        ground-station links, on whose ``link`` an accepted set is echoed too."""
        t = m.get_type()
        table = self.table
        if t == "PARAM_REQUEST_LIST":
            self.listing = list(range(len(table)))
            return
        name = m.param_id if isinstance(m.param_id, str) else bytes(m.param_id).decode(errors="replace")
        name = name.rstrip("\x00")
        if t == "PARAM_REQUEST_READ":
            i = m.param_index if m.param_index >= 0 else table.by_name.get(name)
            if i is not None and 0 <= i < len(table):
                self.link.send(table.value_message(i))
            return
        self.sets += 1
        i, why = table.set(name, float(m.param_value), m.param_type, modes.flight_lock)
        if why is not None:
            self.refused += 1
            self.events.refuse(why, t_s)
        if i is not None:
            echo = table.value_message(i)
            for link in [self.link] if why is not None else [self.link, *(f.link for f in fellows)]:
                link.send(echo)
            if why is None:                                    # the change is in the flight log
                self.events.note(f"param {name} = {echo.param_value:g}", t_s, logged=echo)

    def send_listing(self) -> None:
        """The next parameters of the listing (at most ``LIST_BATCH``: paced, a few per tick)."""
        batch, self.listing = self.listing[:LIST_BATCH], self.listing[LIST_BATCH:]
        self.link.send(*(self.table.value_message(i) for i in batch))

    def storage(self, p) -> tuple:
        """MAV_CMD_PREFLIGHT_STORAGE (params ``p``, ``p[0]`` param1; as a command's method returns:
        MAV_RESULT, refusal reason or '', messages to send after the ACK). Writes the parameters
        to files, off the control path (``ParameterStore.save``): ACCEPTED when asked; "params
        saved" or "param save failed" said once written (:meth:`saves_done`). One save in flight
        per ground station: asked again before the last one was said done (in the same tick; real
        time, until it is written), TEMPORARILY_REJECTED and said, so requests never pile up in
        the writer's queue (lockstep waits for each save within its tick: the answers are the
        same every run)."""
        if int(p[0]) != 1:                                    # only: write the parameters to a file
            return mavlink.MAV_RESULT_UNSUPPORTED, "", []
        if self.saving:
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "param save refused: the last save is being written", []
        self.saving.append(self.store.save())
        return mavlink.MAV_RESULT_ACCEPTED, "", []

    def saves_done(self, t_s: float, wait: bool) -> None:
        """Say, at flight time ``t_s`` (s), how the saves asked for have ended: those done (real
        time), or all of them, waited for (``wait``, lockstep: the tick's answer is sent, the
        plant waits for nothing; the log is the same every run)."""
        pending = []
        for future in self.saving:
            if not (wait or future.done()):
                pending.append(future)
                continue
            try:
                self.events.say(mavlink.MAV_SEVERITY_INFO, f"params saved: {future.result().name}", t_s)
            except OSError as exc:
                self.events.say(mavlink.MAV_SEVERITY_WARNING, f"param save failed: {exc.strerror}", t_s)
        self.saving = pending
