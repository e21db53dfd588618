"""The schemas of the YAML parameter files in ``params/`` and their checked loading: the
machinery (:class:`Spec`, :func:`validate`, :func:`load`), and the autopilot's schemas.

Every file kind has a schema: a nested mapping from key to a :class:`Spec`. :func:`load` reads a
file, refuses unknown keys, missing values, wrong types, wrong shapes and out-of-range numbers with
a :class:`ParamError` that names the file, the key and what was expected, and returns plain nested
dicts whose numeric arrays are ``numpy`` arrays. A file that several readers share (a scenario:
the autopilot's sections, the simulated world's, the analysis's) can be read for one reader's
sections only (``load(..., shared=...)``).

The autopilot's schemas live here: airframe, controller, flight-stack settings, and its sections
of a scenario file (:data:`SCENARIO_AUTOPILOT_SCHEMA`). The world's (the rest of a scenario, the
sensors, the studies) are the simulator's (``sitl.schemas``), the analysis's ``tools.schemas``.
Why this file is long: the machinery (about 260 lines) and the autopilot's schemas (about 170) are
one module, the one every reader of a parameter file (autopilot, ground-station parameter table,
simulator, analysis) imports; the schemas are the declarations the machinery checks against.

Parameters flow one way: YAML -> these dicts -> the typed objects the step functions use
(``flightstack.control.controller_params.build_controller_params``, ``sitl.vehicle.build_plant_params``).
"""
from __future__ import annotations

import math
import re
import reprlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from flightstack.control.laws import LAW_NAMES
from flightstack.control.tunables import BY_KEY as CONTROLLER_BY_KEY, SCHEMA_ORDER

__all__ = [
    "ParamError", "Spec", "Float", "Int", "Str", "Bool", "Array", "ListOf", "OptionalSection",
    "load", "read_yaml", "short_repr", "MAX_YAML_NODES", "MAX_YAML_BYTES", "validate", "params_dir", "resolve", "parse_ks", "check_ks", "dump_yaml", "AIRFRAME_SCHEMA",
    "CONTROLLER_SCHEMA", "SCENARIO_AUTOPILOT_SCHEMA", "STACK_SCHEMA", "CONTROLLER_TYPES",
]

CONTROLLER_TYPES = tuple(LAW_NAMES.values())      # the controller-file names of the laws


class ParamError(ValueError):
    """A parameter file or value was refused.

    The message always reads ``FILE: key 'a.b': expected ..., got ...``; the value ``got`` is
    quoted by at most :data:`QUOTE_CHARS` characters (a short prefix of a long value, built
    without formatting the whole of it).
    """

    def __init__(self, file: str, key: str, expected: str, got: Any = None):
        self.file, self.key, self.expected, self.got = str(file), key, expected, got
        msg = f"{file}: key '{key}': expected {expected}"
        if got is not None:
            msg += f", got {short_repr(got)}"
        super().__init__(msg)


QUOTE_CHARS = 80
"""The longest quotation of a refused value in an error message, characters."""

_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxdict, _SHORT.maxlist, _SHORT.maxtuple = 3, 4, 6, 6
_SHORT.maxstring = _SHORT.maxother = _SHORT.maxlong = QUOTE_CHARS


def short_repr(value: Any) -> str:
    """``repr(value)`` cut to at most :data:`QUOTE_CHARS` characters (nested containers and long
    strings abbreviated first, so the cost does not grow with the value)."""
    if isinstance(value, str) and len(value) > QUOTE_CHARS - 5:   # a prefix, not reprlib's middle cut
        return repr(value[:QUOTE_CHARS - 5])[:QUOTE_CHARS - 3] + "..."
    text = _SHORT.repr(value)
    return text if len(text) <= QUOTE_CHARS else text[:QUOTE_CHARS - 3] + "..."


@dataclass(frozen=True)
class Spec:
    """A leaf of a schema: what a value must be.

    Parameters
    ----------
    kind : {'float', 'int', 'str', 'bool', 'array', 'list'}
    shape : tuple of int, optional
        Array shape (``kind == 'array'``).
    lo, hi : float, optional
        Inclusive bounds for numbers and every array element.
    choices : tuple of str, optional
        Allowed strings.
    unit, doc : str
        Unit and one-line description (shown in error messages and docs).
    default : Any
        Used when the key is absent; ``REQUIRED`` makes the key mandatory.
    item : dict, optional
        Schema of each element of a ``'list'``.
    """

    kind: str
    shape: tuple | None = None
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None
    unit: str = ""
    doc: str = ""
    default: Any = "__required__"
    item: dict | None = field(default=None, hash=False)

    @property
    def required(self) -> bool:
        return isinstance(self.default, str) and self.default == "__required__"

    def expected(self) -> str:
        if self.kind == "array":
            what = f"a list of numbers of shape {self.shape}"
        elif self.kind == "str" and self.choices:
            what = "one of " + ", ".join(repr(c) for c in self.choices)
        elif self.kind == "list":
            what = "a list of mappings"
        else:
            what = {"float": "a number", "int": "an integer", "str": "a string",
                    "bool": "true or false"}[self.kind]
        if self.lo is not None or self.hi is not None:
            lo = "-inf" if self.lo is None else f"{self.lo:g}"
            hi = "inf" if self.hi is None else f"{self.hi:g}"
            what += f" in [{lo}, {hi}]"
        if self.unit:
            what += f" ({self.unit})"
        return what


def Float(lo=None, hi=None, unit="", doc="", default="__required__") -> Spec:
    return Spec("float", lo=lo, hi=hi, unit=unit, doc=doc, default=default)


def Int(lo=None, hi=None, unit="", doc="", default="__required__") -> Spec:
    return Spec("int", lo=lo, hi=hi, unit=unit, doc=doc, default=default)


def Str(choices=None, doc="", default="__required__") -> Spec:
    return Spec("str", choices=tuple(choices) if choices else None, doc=doc, default=default)


def Bool(doc="", default="__required__") -> Spec:
    return Spec("bool", doc=doc, default=default)


def Array(shape, lo=None, hi=None, unit="", doc="", default="__required__") -> Spec:
    return Spec("array", shape=tuple(shape), lo=lo, hi=hi, unit=unit, doc=doc, default=default)


def ListOf(item: dict, doc="", default="__required__") -> Spec:
    return Spec("list", item=item, doc=doc, default=default)


class OptionalSection(dict):
    """A schema section that a file may leave out: then it reads as None (a plain ``dict``
    section left out reads as its defaults, or is refused for its required keys)."""


def _check_number(v, spec: Spec, file, key):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParamError(file, key, spec.expected(), v)
    if spec.kind == "int" and not isinstance(v, int):
        raise ParamError(file, key, spec.expected(), v)
    if not math.isfinite(v):
        raise ParamError(file, key, spec.expected(), v)
    if (spec.lo is not None and v < spec.lo) or (spec.hi is not None and v > spec.hi):
        raise ParamError(file, key, spec.expected(), v)
    return int(v) if spec.kind == "int" else float(v)


def _check_leaf(v, spec: Spec, file, key):
    if spec.kind in ("float", "int"):
        return _check_number(v, spec, file, key)
    if spec.kind == "bool":
        if not isinstance(v, bool):
            raise ParamError(file, key, spec.expected(), v)
        return v
    if spec.kind == "str":
        if not isinstance(v, str) or (spec.choices and v not in spec.choices):
            raise ParamError(file, key, spec.expected(), v)
        return v
    if spec.kind == "array":
        try:
            arr = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise ParamError(file, key, spec.expected(), v) from None
        if arr.shape != spec.shape or any(isinstance(x, bool) for x in np.ravel(np.array(v, dtype=object))):
            raise ParamError(file, key, spec.expected(), v)
        if not np.all(np.isfinite(arr)):
            raise ParamError(file, key, spec.expected() + " (finite)", v)
        if (spec.lo is not None and np.any(arr < spec.lo)) or (spec.hi is not None and np.any(arr > spec.hi)):
            raise ParamError(file, key, spec.expected(), v)
        return arr
    if spec.kind == "list":
        if not isinstance(v, list):
            raise ParamError(file, key, spec.expected(), v)
        return [validate(item, spec.item, file, f"{key}[{i}].") for i, item in enumerate(v)]
    raise AssertionError(spec.kind)


def validate(data: Any, schema: dict, file: str, prefix: str = "") -> dict:
    """Check ``data`` against ``schema``; return it with defaults filled and arrays converted.

    Raises
    ------
    ParamError
        On an unknown key, a missing value, a wrong type or shape, or an out-of-range number.
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ParamError(file, prefix.rstrip(".") or "<top>", "a mapping of keys to values", data)
    out = {}
    for k in data:
        if k not in schema:
            allowed = ", ".join(sorted(schema))
            raise ParamError(file, f"{prefix}{k}", f"a known key (one of: {allowed})", "unknown key")
    for k, spec in schema.items():
        key = f"{prefix}{k}"
        if isinstance(spec, dict):
            if isinstance(spec, OptionalSection) and data.get(k) is None:
                out[k] = None
            elif k not in data:
                out[k] = validate({}, spec, file, key + ".")
            else:
                out[k] = validate(data[k], spec, file, key + ".")
            continue
        if k not in data or data[k] is None:
            if spec.required:
                raise ParamError(file, key, spec.expected(), "missing value")
            out[k] = spec.default
            continue
        out[k] = _check_leaf(data[k], spec, file, key)
    return out


def check_ks(values, source: str = "ks") -> list:
    """Four finite non-negative SMDO gains ``K_s`` (rad/s^2 for p, q, r; m/s^2 for T) given as
    numbers, checked as ``--ks`` checks them; ParamError on key ``ks`` of ``source`` otherwise."""
    expected = "4 finite non-negative numbers KP, KQ, KR, KT"
    try:
        vals = [float(v) for v in values]
    except (TypeError, ValueError):
        raise ParamError(source, "ks", expected, values) from None
    if len(vals) != 4 or any(not (0.0 <= v < float("inf")) for v in vals):
        raise ParamError(source, "ks", expected, vals)
    return vals


def parse_ks(text: str) -> list:
    """``KP,KQ,KR,KT`` -> four finite non-negative SMDO gains; ValueError naming the format."""
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"expected 4 comma-separated numbers KP,KQ,KR,KT, got {text!r}") from None
    if len(vals) != 4 or any(not (0.0 <= v < float("inf")) for v in vals):
        raise ValueError(f"expected 4 finite non-negative numbers KP,KQ,KR,KT, got {text!r}")
    return vals


def dump_yaml(data: dict) -> str:
    """YAML text of a validated parameter dict (arrays as lists; keys starting with ``_``, the
    loader's own annotations, left out) that :func:`load` reads back to the same values."""
    def plain(v):
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items() if not str(k).startswith("_")}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return v.tolist() if hasattr(v, "tolist") else v
    return yaml.safe_dump(plain(data), sort_keys=False)


def params_dir() -> Path:
    """The shipped parameter files: the copy a wheel carries in ``flightstack/_params``
    (``setup.py``), else ``params/`` beside the packages (a checkout, an editable install)."""
    here = Path(__file__).resolve().parent
    shipped = here / "_params"
    return shipped if shipped.is_dir() else here.parent / "params"


def resolve(name_or_path: str | Path, kind: str) -> Path:
    """A file path, or a bare name looked up in ``params/<kind>/<name>.yaml``."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.is_file():
        if not p.exists():
            raise ParamError(str(p), "<file>", "an existing YAML file", "no such file")
        return p
    cand = params_dir() / kind / f"{name_or_path}.yaml"
    if not cand.exists():
        known = sorted(f.stem for f in (params_dir() / kind).glob("*.yaml"))
        raise ParamError(str(cand), "<file>", f"a {kind[:-1]} name (one of: {', '.join(known)}) or a file path",
                         str(name_or_path))
    return cand


MAX_YAML_BYTES = 4 << 20
"""The largest parameter file read, bytes (the shipped ones are a few kB)."""

MAX_YAML_NODES = 100_000
"""The most values (scalars, lists, mappings) a parameter file may hold once its aliases are
expanded: an alias bomb is refused after composing (linear in the file) and before anything
expands it."""


class _Yaml12Loader(yaml.SafeLoader):
    """SafeLoader that reads ``5.0e4`` and ``1e-6`` as numbers (YAML 1.2), not strings, and
    refuses a document of more than :data:`MAX_YAML_NODES` values once its aliases are
    expanded (or one that contains itself)."""

    def compose_document(self):
        node = super().compose_document()
        n = _expanded_size(node, MAX_YAML_NODES)
        if n > MAX_YAML_NODES:
            raise yaml.YAMLError(f"more than {MAX_YAML_NODES} values once its aliases are expanded "
                                 f"(an alias bomb?)" if n < 2**62 else "an alias that contains itself")
        return node


def _expanded_size(root, limit: int) -> int:
    """How many nodes ``root`` holds with every alias expanded: each distinct node counted once
    with its size memoised, so the cost is linear in the composed file; stops early past
    ``limit``; 2**62 for a node that contains itself."""
    sizes: dict = {}
    stack = [(root, False)]
    open_ = set()
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            open_.discard(key)
            kids = _children(node)
            sizes[key] = min(1 + sum(sizes[id(c)] for c in kids), limit + 1)
            continue
        if key in sizes:
            continue
        if key in open_:
            return 2**62
        open_.add(key)
        stack.append((node, True))
        for c in _children(node):
            if id(c) in open_:
                return 2**62
            if id(c) not in sizes:
                stack.append((c, False))
    return sizes[id(root)]


def _children(node) -> list:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [x for pair in node.value for x in pair]
    return []


_Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                |[-+]?\.(?:inf|Inf|INF)
                |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def read_yaml(path: str | Path) -> Any:
    """The content of one YAML file, numbers read as YAML 1.2 reads them, not yet validated;
    ParamError naming the file if it cannot be read or parsed."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:
            raise ParamError(str(path), "<file>", f"a parameter file of at most {MAX_YAML_BYTES >> 20} MB",
                             f"{size / 2**20:.0f} MB")
        text = path.read_text()
    except OSError as exc:
        raise ParamError(str(path), "<file>", "a readable YAML file", exc.strerror) from None
    except UnicodeDecodeError:
        raise ParamError(str(path), "<file>", "a UTF-8 text file", "undecodable bytes") from None
    try:
        return yaml.load(text, Loader=_Yaml12Loader)
    except yaml.MarkedYAMLError as exc:            # a syntax error: what, at which line and column
        mark = exc.problem_mark or exc.context_mark
        what = exc.problem or exc.context or "a syntax error"
        err = ParamError(str(path), "<file>", "valid YAML",
                         f"{what} at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else what)
        err.line, err.column = (mark.line + 1, mark.column + 1) if mark is not None else (None, None)
        raise err from None
    except yaml.YAMLError as exc:
        raise ParamError(str(path), "<file>", "valid YAML", str(exc).splitlines()[0]) from None


def load(path: str | Path, schema: dict, shared: tuple | None = None) -> dict:
    """Read and validate one YAML file (see :func:`validate`).

    ``shared``: None, the file holds exactly what ``schema`` describes. A tuple of section names:
    the file is shared with other readers and only ``schema``'s sections are read: the file's
    other sections are theirs and ignored, and so are, in the ``shared`` sections (those that
    several readers have keys in), the keys that ``schema`` does not name. What is read is
    validated as the whole file would be, with the same messages.
    """
    data = read_yaml(path)
    if shared is not None and isinstance(data, dict):
        data = {k: v for k, v in data.items() if k in schema}
        for k in shared:
            if isinstance(data.get(k), dict):
                data[k] = {key: v for key, v in data[k].items() if key in schema[k]}
    return validate(data, schema, str(path))


# --------------------------------------------------------------------------------------------
# Schemas
# --------------------------------------------------------------------------------------------
POS = 0.0
AIRFRAME_SCHEMA = {
    "airframe": {
        "mass_kg": Float(1e-3, 100.0, "kg", "vehicle mass"),
        "inertia_kgm2": Array((3, 3), -10.0, 10.0, "kg m^2", "full inertia matrix, body FRD"),
        "arm_l_m": Float(POS, 10.0, "m", "|x| of every rotor hub (optional: derived from rotor_positions_m, "
                         "refused if it disagrees)", default=None),
        "arm_b_m": Float(POS, 10.0, "m", "|y| of every rotor hub (optional: derived from rotor_positions_m, "
                         "refused if it disagrees)", default=None),
        "rotor_radius_m": Float(1e-3, 2.0, "m", "propeller radius"),
        "rotor_inertia_kgm2": Array((3,), 0.0, 1.0, "kg m^2", "rotor+propeller inertia, diag"),
        "rotor_positions_m": Array((4, 3), -10.0, 10.0, "m", "rotor hub positions, body FRD (the one source of "
                                   "the rotor geometry)"),
        "spin_sign": Array((4,), -1.0, 1.0, "", "SN_i: +1 a rotor turning clockwise seen from above (its reaction "
                           "torque -lambda w^2 about body z down), -1 counter-clockwise"),
    },
    "simple_model": {
        "thrust_coeff_k": Float(1e-9, 1e-2, "N/(rad/s)^2", "hover thrust coefficient"),
        "torque_coeff_lambda": Float(1e-12, 1e-3, "N m/(rad/s)^2", "hover torque coefficient"),
        "rate_damping_Nms": Array((3,), 0.0, 1.0, "N m s", "rate damping (unused by the paper's controllers)"),
    },
    "actuator": {
        "time_constant_s": Float(0.0, 1.0, "s", "first-order rotor lag (0: the rotors follow their command at once)"),
        "rate_limit_rad_s2": Float(1.0, 1e7, "rad/s^2", "rotor acceleration limit"),
        "min_speed_rpm": Float(0.0, 1e5, "rpm", "minimum rotor speed"),
        "max_speed_rpm": Float(1.0, 1e5, "rpm", "maximum rotor speed"),
    },
    "environment": {
        "gravity_m_s2": Float(0.0, 30.0, "m/s^2", "gravitational acceleration"),
    },
    "aero_model": OptionalSection({   # the identified model (plant.aerodynamics: identified); optional otherwise
        "air_density_kg_m3": Float(0.1, 2.0, "kg/m^3", "air density"),
        "advance_ratio_clip": Float(0.01, 2.0, "", "advance ratio clip"),
        "k_Ct0": Array((16,), doc="thrust coefficient regressor weights"),
        "k_Cq0": Array((16,), doc="torque coefficient regressor weights"),
        "k_T0": Array((2,)), "k_X0": Array((2,)), "k_Y0": Array((2,)),
        "k4": Float(), "k5": Float(), "k6": Float(), "k7": Float(),
        "k_L0": Array((6,)), "k_M0": Array((6,)), "k_N0": Array((6,)),
    }),
    # the physics-based model (plant.aerodynamics: physics, sitl.aero_physics), RotorPy's family
    # (RotorPy 3, rotorpy/vehicles/multirotor.py); thrust and reaction torque are simple_model's
    # k and lambda; every coefficient 0 turns its term off (left out: all off)
    "aero_physics": {
        "rotor_drag_k_d": Float(0.0, 1.0, "N/(rad/s)/(m/s)", "rotor drag (H-force) -k_d w_i v_i of the in-plane "
                                "air velocity at hub i (RotorPy k_d)", default=0.0),
        "induced_inflow_k_z": Float(0.0, 1.0, "N/(rad/s)/(m/s)", "induced inflow -k_z w_i v_z,i along the rotor "
                                    "axis (RotorPy k_z)", default=0.0),
        "translational_lift_k_h": Float(0.0, 10.0, "N/(m/s)^2", "translational lift k_h (u_i^2 + v_i^2) added "
                                        "to T_i (RotorPy k_h)", default=0.0),
        "flapping_k_flap": Float(0.0, 1.0, "N m/(rad/s)/(m/s)", "blade flapping moment k_flap w_i (V_i x e_z) "
                                 "(RotorPy k_flap)", default=0.0),
        "frame_drag_c_d": Array((3,), 0.0, 10.0, "N/(m/s)^2", "parasitic frame drag -|V| c_D,j V_j per body "
                                "axis x, y, z (RotorPy c_Dx, c_Dy, c_Dz)", default=np.zeros(3)),
    },
    # PX4's simulator MAVLink API (flightstack.px4_sim_link, sitl.px4_api): how its motor
    # outputs map to this file's rotors and how a control in 0..1 maps to a rotor speed
    "simulator_api": {
        "px4_motor_rotors": Array((4,), 1.0, 4.0, "", "the rotor of this file (1..4) on PX4 motor output 1, 2, 3, "
                                  "4 (PX4 quad X: front right, rear left, front left, rear right); none: this "
                                  "airframe cannot fly a PX4-API simulator", default=None),
        "px4_control_zero_rpm": Float(0.0, 1e5, "rpm", "the rotor speed a control of 0 means (Gazebo, RotorPy: 0)",
                                      default=0.0),
        "px4_control_full_rpm": Float(0.0, 1e5, "rpm", "the rotor speed a control of 1 means (0: "
                                      "actuator.max_speed_rpm)", default=0.0),
    },
}

def _spec(t) -> Spec:
    """The schema entry of a controller value (``flightstack.control.tunables.Tunable``)."""
    if t.kind == "array":
        return Array(t.shape, t.lo, t.hi, t.unit, t.doc, default=t.default)
    if t.kind == "float":
        return Float(t.lo, t.hi, t.unit, t.doc, default=t.default)
    return Str(t.choices, t.doc, default=t.default)


def _controller_schema() -> dict:
    """The controller file's schema: its values from ``flightstack.control.tunables``, one
    declaration each, and the free-text description."""
    schema = {"controller": {}}
    for key in SCHEMA_ORDER:
        section, leaf = key.split(".")
        schema.setdefault(section, {})[leaf] = _spec(CONTROLLER_BY_KEY[key])
        if key == "controller.type":
            schema["controller"]["description"] = Str(default="")
    return schema


CONTROLLER_SCHEMA = _controller_schema()

# The autopilot's sections of a scenario file (``flightstack run`` reads these and ignores the
# world's: ``sitl.schemas`` composes the whole scenario schema from these and its own).
_DOUBLET = {
    "axis": Str(("roll", "pitch", "yaw")),
    "amplitude_deg": Float(-90.0, 90.0, "deg"),
    "start_s": Float(0.0, 1e5, "s"),
    "half_period_s": Float(0.01, 1e3, "s", "time between the up and the down transition"),
    "transition_s": Float(1e-3, 10.0, "s", "sigmoid time scale w in 1/(1+exp(-(t-t_k)/w))"),
}
SCENARIO_AUTOPILOT_SCHEMA = {
    "scenario": {
        "description": Str(default=""),
        "duration_s": Float(0.01, 3600.0, "s"),
        "control_rate_hz": Float(1.0, 10000.0, "Hz"),
    },
    "airframe": Str(doc="airframe name in params/airframes or a path", default="bebop2"),
    "controller": Str(doc="default controller name in params/controllers", default="indi_smc"),
    "stack": Str(doc="flight-stack settings in params/flightstack (MAVLink runs)", default="default"),
    "model_uncertainty": {
        "inertia_scale": Float(0.01, 10.0, "", "controller inertia = scale x plant inertia"),
    },
    "commands": {
        "height_m": Float(-100.0, 1000.0, "m", "height command h_c"),
        "height_rise_s": Float(0.0, 1000.0, "s", "0: a step to h_c at t = 0; else a (1 - cos) rise over this time", default=0.0),
        "doublets": ListOf(_DOUBLET, default=[]),
    },
}

STACK_SCHEMA = {
    "stack": {
        "description": Str(default=""),
        "loop_rate_hz": Float(10.0, 10000.0, "Hz", "control loop rate (Paparazzi PERIODIC_FREQUENCY)"),
        "system_id": Int(1, 255, default=1),
        "plant_system_id": Int(1, 255, doc="system id the plant must use", default=100),
        "realtime_poll_s": Float(0.0, 0.1, "s", "real time: the loop stops sleeping this long before the next "
                                 "IMU sample is due and polls for it (longer: steadier tick starts, more CPU)",
                                 default=5e-4),
    },
    "input": {
        "plant_max_packets": Int(16, 4096, doc="plant link: packets handled per read at most (a lockstep datagram is "
                                 "read whole up to this many); the rest of a datagram is dropped and counted",
                                 default=64),
        "plant_max_s": Float(1e-5, 1e-3, "s", "real time, plant link: no further datagram is started in a pass after "
                             "this long (the rest waits for the next pass)", default=5e-4),
        "gcs_max_packets": Int(1, 4096, doc="ground-station link: packets handled per tick at most; the rest of a "
                               "datagram is dropped and counted, further datagrams wait", default=32),
        "gcs_max_s": Float(1e-5, 1e-3, "s", "ground-station link, real time: no further datagram read and no "
                           "further message handled in a tick after this long (the rest waits for the next "
                           "tick; lockstep counts packets only)", default=2e-4),
    },
    "estimator": {
        "mocap_attitude_gain": Float(0.0, 1.0, "", "share of the mocap attitude error corrected per frame"),
        "mocap_position_gain": Float(0.0, 1.0, "", "share of the mocap position error corrected per frame"),
        "mocap_velocity_gain": Float(0.0, 1e3, "1/s", "velocity correction per metre of position error and frame"),
        "gyro_bias_gain": Float(0.0, 1.0, "", "gyro bias correction per rad of attitude error and frame"),
        "history_s": Float(0.05, 10.0, "s", "state history kept for delayed mocap"),
        "actuator_model_gain": Float(0.0, 1.0, "", "u_act += gain (u_cmd - u_act) per tick without ESC telemetry (Paparazzi 0.08)"),
        "esc_timeout_s": Float(0.001, 10.0, "s", "ESC telemetry older than this: actuator model"),
    },
    "failsafe": {
        "mocap_timeout_s": Float(0.01, 60.0, "s", "mocap older than this: FAILSAFE"),
        "descent_rate_m_s": Float(0.1, 10.0, "m/s", "FAILSAFE descent rate (Paparazzi 1.5 m/s)"),
        "landed_thrust_ratio": Float(0.0, 1.0, "", "T_c/m below ratio x g for landed_time_s in FAILSAFE: landed"),
        "landed_time_s": Float(0.01, 10.0, "s"),
        "landing_margin_s": Float(0.0, 60.0, "s", "FAILSAFE: motors idle this long after the descent from the failsafe height should have ended"),
        "imu_timeout_s": Float(0.001, 10.0, "s", "real time: no HIL_SENSOR for this long: motors safe"),
        "plant_timeout_s": Float(0.1, 600.0, "s", "no message from the plant for this long: stop"),
        "stall_s": Float(0.005, 60.0, "s", "real time: the loop not running for longer than this is a stall, "
                         "recorded as an event with its length; the flight is then not a clean one",
                         default=0.1),
    },
    "start": {
        "mode": Str(("MISSION", "POSITION", "ATTITUDE"), "mode at start (MISSION: the scenario's scripted commands)",
                    default="MISSION"),
        "armed": Bool("armed at start (scripted flights); false: a ground station arms", default=True),
    },
    "arming": {
        "max_ground_height_m": Float(0.0, 0.5, "m", "pre-arm: estimated height at most this (on the ground)", default=0.15),
        "max_ground_speed_m_s": Float(0.0, 1.0, "m/s", "pre-arm: estimated speed at most this", default=0.3),
        "auto_disarm_s": Float(0.0, 600.0, "s", "LANDED for this long: disarm (0: never)", default=2.0),
    },
    "position_control": {
        "k_p_xy": Float(0.0, 50.0, "1/s^2", "horizontal position gain", default=1.0),
        "k_d_xy": Float(0.01, 50.0, "1/s", "horizontal velocity gain", default=1.8),
        "max_speed_m_s": Float(0.05, 10.0, "m/s", "horizontal speed the position error may ask for", default=1.0),
        "max_tilt_deg": Float(1.0, 45.0, "deg", "tilt command limit of the position loop", default=20.0),
        "max_climb_m_s": Float(0.05, 5.0, "m/s", "take-off climb rate; climb rate of a full-scale thrust setpoint",
                               default=0.5),
        "takeoff_height_m": Float(0.2, 10.0, "m", "MAV_CMD_NAV_TAKEOFF height when its param7 is 0 or NaN", default=1.0),
        "land_descent_m_s": Float(0.05, 5.0, "m/s", "LAND mode descent rate", default=0.5),
    },
    "offboard": {
        "timeout_s": Float(0.02, 60.0, "s", "no offboard setpoint for this long: hold position", default=0.5),
        "hold_s": Float(0.0, 600.0, "s", "then, after holding this long: land", default=5.0),
        "max_tilt_deg": Float(1.0, 80.0, "deg", "attitude targets (SET_ATTITUDE_TARGET) tilted more than this "
                              "are refused (PX4 MPC_MAN_TILT_MAX 35 deg)", default=35.0),
    },
    "fence": {
        "max_horizontal_m": Float(0.5, 1000.0, "m", "offboard position targets at most this far from home "
                                  "horizontally (PX4 GF_MAX_HOR_DIST)", default=10.0),
        "max_height_m": Float(0.5, 1000.0, "m", "take-off heights and offboard position targets at most this high "
                              "above home (PX4 GF_MAX_VER_DIST)", default=5.0),
    },
    "safety": {
        "fault_injection": Int(0, 1, doc="MAV_CMD_INJECT_FAILURE obeyed (1) or refused (0) (PX4 SYS_FAILURE_EN); "
                               "the scenario's scheduled faults are the plant's and always happen", default=0),
    },
}
