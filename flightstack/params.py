"""Typed, validated parameters loaded from the YAML files in ``params/``: the machinery, and the
autopilot's schemas.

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = [
    "ParamError", "Spec", "Float", "Int", "Str", "Bool", "Array", "ListOf",
    "load", "read_yaml", "validate", "params_dir", "resolve", "parse_ks", "check_ks", "dump_yaml", "AIRFRAME_SCHEMA",
    "CONTROLLER_SCHEMA", "SCENARIO_AUTOPILOT_SCHEMA", "STACK_SCHEMA", "CONTROLLER_TYPES",
]

CONTROLLER_TYPES = ("indi-smc", "ndi-smc", "indi")


class ParamError(ValueError):
    """A parameter file or value was refused.

    The message always reads ``FILE: key 'a.b': expected ..., got ...``.
    """

    def __init__(self, file: str, key: str, expected: str, got: Any = None):
        self.file, self.key, self.expected, self.got = str(file), key, expected, got
        msg = f"{file}: key '{key}': expected {expected}"
        if got is not None:
            msg += f", got {got!r}"
        super().__init__(msg)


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
            if k not in data:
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


class _Yaml12Loader(yaml.SafeLoader):
    """SafeLoader that reads ``5.0e4`` and ``1e-6`` as numbers (YAML 1.2), not strings."""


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
        text = path.read_text()
    except OSError as exc:
        raise ParamError(str(path), "<file>", "a readable YAML file", exc.strerror) from None
    try:
        return yaml.load(text, Loader=_Yaml12Loader)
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
        "arm_l_m": Float(POS, 10.0, "m", "|x| of every rotor hub"),
        "arm_b_m": Float(POS, 10.0, "m", "|y| of every rotor hub"),
        "rotor_radius_m": Float(1e-3, 2.0, "m", "propeller radius"),
        "rotor_inertia_kgm2": Array((3,), 0.0, 1.0, "kg m^2", "rotor+propeller inertia, diag"),
        "rotor_positions_m": Array((4, 3), -10.0, 10.0, "m", "rotor hub positions, body FRD"),
        "spin_sign": Array((4,), -1.0, 1.0, "", "SN_i of the identified model"),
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
    "aero_model": {
        "air_density_kg_m3": Float(0.1, 2.0, "kg/m^3", "air density"),
        "advance_ratio_clip": Float(0.01, 2.0, "", "advance ratio clip"),
        "k_Ct0": Array((16,), doc="thrust coefficient regressor weights"),
        "k_Cq0": Array((16,), doc="torque coefficient regressor weights"),
        "k_T0": Array((2,)), "k_X0": Array((2,)), "k_Y0": Array((2,)),
        "k4": Float(), "k5": Float(), "k6": Float(), "k7": Float(),
        "k_L0": Array((6,)), "k_M0": Array((6,)), "k_N0": Array((6,)),
    },
}

_G4 = dict(lo=0.0, hi=1e4)
CONTROLLER_SCHEMA = {
    "controller": {
        "type": Str(CONTROLLER_TYPES, "inner-loop law: Eq. (19), Eq. (10) or plain INDI"),
        "description": Str(default=""),
    },
    "inner_loop": {
        "k_c": Array((4,), unit="1/s", doc="K_c of Eq. (3) for p, q, r, T/m", **_G4),
        "k_sigma": Array((4,), unit="1/s", doc="K_sigma of Eqs. (10), (19)", default=None, **_G4),
        "k_s": Array((4,), unit="rad/s^2 | m/s^2", doc="SMDO switching gain K_s, Eqs. (8), (18)", default=None, **_G4),
        "tau_s": Array((4,), lo=1e-4, hi=10.0, unit="s", doc="SMDO low-pass time constants", default=None),
        "rate_command_derivative": Str(("backward_difference", "zero"),
                                       "how y_c_dot of the rate channels is obtained",
                                       default="backward_difference"),
    },
    "outer_loop": {
        "k_att": Array((3,), 0.0, 1e3, "1/s", "attitude NDI gains K_att (Sec. 3.2)"),
        "k_p": Float(0.0, 1e3, "1/s^2", "height loop K_p"),
        "k_d": Float(0.0, 1e3, "1/s", "height loop K_d"),
        "min_tilt_cos": Float(0.05, 1.0, "", "lower bound on cos(theta)cos(phi) in T_c/m", default=0.5),
    },
    "estimation": {
        "angular_acceleration": Str(("washout", "ideal", "washout_unsynchronised"),
                                    "Omega_dot_0 and u0: wash-out filter with synchronised input, ideal (the true "
                                    "angular acceleration, u0 unfiltered), or the wash-out filter on Omega_dot_0 "
                                    "with u0 unfiltered"),
        "washout_cutoff_hz": Float(0.1, 200.0, "Hz", "2nd-order Butterworth cut-off"),
    },
}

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
