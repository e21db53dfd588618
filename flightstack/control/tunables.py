"""The values of a controller file, one declaration each: :data:`CONTROLLER_VALUES`.

From each :class:`Tunable` follow

- its schema entry (``flightstack.schema.CONTROLLER_SCHEMA``: kind, shape, range, unit, default);
- where a controller step reads it (:attr:`Tunable.field` of ``ControllerParams`` and how:
  :attr:`Tunable.store`), used by ``build_controller_params`` and by the MAVLink get/set of
  ``flightstack.parameter_store.ParameterStore``;
- its MAVLink parameters (:attr:`Tunable.mavlink`: one name per element; the range a
  PARAM_SET may set; locked in flight), which ``flightstack.gcs.param_protocol`` puts first in the
  parameter table, in this order (the stack's settings follow, from
  ``params/mavlink_parameters.yaml``).

A new tunable controller value: one entry here, the field of ``ControllerParams`` it fills (if
a step reads it) and its use in the step.

Stores (how the running value is kept): ``array`` (the field is an array written in place; the
file value its copy), ``element`` (one element :attr:`Tunable.element` of an array field, in
place), ``scalar`` (a float field, the parameter tuple replaced), ``code`` (an int field holding
the code :attr:`Tunable.codes` of the file's string, the tuple replaced), ``filter`` (the
wash-out cut-off: ``filter_coef`` recomputed from it; the value itself is the file's).
"""
from __future__ import annotations

from dataclasses import dataclass, field as _field
from typing import Any

from flightstack.control.laws import LAW_CODES, LAW_NAMES, Law
from flightstack.estimation.angular_acceleration import SOURCES

__all__ = ["Tunable", "MavlinkParam", "CONTROLLER_VALUES", "RATE_DERIVATIVE_CODES", "ANGULAR_ACCELERATION_CODES",
           "REQUIRED", "mavlink_params"]

REQUIRED = "__required__"          # the schema's marker of a value without default (flightstack.schema)
#: inner_loop.rate_command_derivative -> ControllerParams.rate_cmd_derivative
RATE_DERIVATIVE_CODES = {"backward_difference": 1, "zero": 0}
#: estimation.angular_acceleration -> ControllerParams.washout, in the schema's order of choices
ANGULAR_ACCELERATION_CODES = {name: SOURCES[name] for name in ("washout", "ideal", "washout_unsynchronised")}
_CHANNELS4 = (("P", "p"), ("Q", "q"), ("R", "r"), ("T", "t"))
_AXES3 = (("ROLL", "roll"), ("PITCH", "pitch"), ("YAW", "yaw"))


@dataclass(frozen=True)
class MavlinkParam:
    """The MAVLink parameter(s) of a value: ``names`` one per element (a scalar: one name),
    ``lo``/``hi`` the range a PARAM_SET may set (default: the schema's), ``type`` REAL32 or
    INT32 (a choice: its code), ``description`` (``{channel}`` stands for an element's name),
    ``suffixes`` the elements' names in ``description``."""

    names: tuple
    description: str
    lo: float | None = None
    hi: float | None = None
    type: str = "REAL32"
    unit: str | None = None
    locked_in_flight: bool = False
    suffixes: tuple = ()


@dataclass(frozen=True)
class Tunable:
    """One value of a controller file (see the module docstring)."""

    key: str                       # "section.leaf" in the controller file
    kind: str                      # 'array' | 'float' | 'choice'
    unit: str = ""
    doc: str = ""
    lo: float | None = None
    hi: float | None = None
    shape: tuple | None = None
    choices: tuple | None = None   # the file's strings (kind 'choice')
    default: Any = REQUIRED
    field: str | None = None       # the ControllerParams field a step reads
    store: str = "array"           # see the module docstring
    element: int | None = None     # store 'element': the index in the field
    codes: dict = _field(default_factory=dict)   # store 'code': file string -> code
    if_missing: Any = None         # build: the field's value when the file has none (None: required)
    mavlink: MavlinkParam | None = None

    @property
    def section(self) -> str:
        return self.key.split(".")[0]

    @property
    def leaf(self) -> str:
        return self.key.split(".")[1]


def _per_channel(prefix: str, parts, description: str, **kw) -> MavlinkParam:
    return MavlinkParam(tuple(f"{prefix}_{p}" for p, _ in parts), description,
                        suffixes=tuple(s for _, s in parts), **kw)


_G4 = dict(lo=0.0, hi=1e4)
#: every value of a controller file (the ``controller.description`` text aside), in MAVLink order
CONTROLLER_VALUES = (
    Tunable("inner_loop.k_c", "array", "1/s", "K_c of Eq. (3) for p, q, r, T/m", shape=(4,), field="k_c",
            mavlink=_per_channel("KC", _CHANNELS4, "K_c of Eq. (3), channel {channel}", lo=0.0, hi=10000.0), **_G4),
    Tunable("inner_loop.k_sigma", "array", "1/s", "K_sigma of Eqs. (10), (19)", shape=(4,), default=None,
            field="k_sigma", if_missing=(0.0, 0.0, 0.0, 0.0),
            mavlink=_per_channel("KSIG", _CHANNELS4, "K_sigma of Eqs. (10), (19), channel {channel}", lo=0.0,
                                 hi=10000.0), **_G4),
    Tunable("inner_loop.k_s", "array", "rad/s^2 | m/s^2", "SMDO switching gain K_s, Eqs. (8), (18)", shape=(4,),
            default=None, field="k_s", if_missing=(0.0, 0.0, 0.0, 0.0),
            mavlink=_per_channel("KS", _CHANNELS4, "SMDO switching gain K_s, Eqs. (8), (18), channel {channel}",
                                 lo=0.0, hi=10000.0), **_G4),
    Tunable("inner_loop.tau_s", "array", "s", "SMDO low-pass time constants", lo=1e-4, hi=10.0, shape=(4,),
            default=None, field="tau_s", if_missing=(1.0, 1.0, 1.0, 1.0),
            mavlink=_per_channel("TAU", _CHANNELS4, "SMDO low-pass time constant, channel {channel}", lo=0.002,
                                 hi=10.0)),
    Tunable("outer_loop.k_att", "array", "1/s", "attitude NDI gains K_att (Sec. 3.2)", 0.0, 1e3, shape=(3,),
            field="k_att",
            mavlink=_per_channel("KATT", _AXES3, "attitude NDI gain K_att, {channel} (Sec. 3.2)", lo=0.0, hi=1000.0)),
    Tunable("outer_loop.k_p", "float", "1/s^2", "height loop K_p", 0.0, 1e3, field="k_height", store="element",
            element=0, mavlink=MavlinkParam(("KP_H",), "height loop K_p", 0.0, 1000.0)),
    Tunable("outer_loop.k_d", "float", "1/s", "height loop K_d", 0.0, 1e3, field="k_height", store="element",
            element=1, mavlink=MavlinkParam(("KD_H",), "height loop K_d", 0.0, 1000.0)),
    Tunable("outer_loop.min_tilt_cos", "float", "", "lower bound on cos(theta)cos(phi) in T_c/m", 0.05, 1.0,
            default=0.5, field="min_tilt_cos", store="scalar",
            mavlink=MavlinkParam(("MIN_TILT_COS",), "lower bound on cos(theta)cos(phi) in T_c/m", 0.05, 1.0)),
    Tunable("estimation.washout_cutoff_hz", "float", "Hz", "2nd-order Butterworth cut-off", 0.1, 200.0,
            field="filter_coef", store="filter",
            mavlink=MavlinkParam(("WASHOUT_HZ",), "wash-out (2nd-order Butterworth) cut-off for Omega_dot_0 and u0",
                                 0.1, 200.0, locked_in_flight=True)),
    Tunable("inner_loop.rate_command_derivative", "choice", doc="how y_c_dot of the rate channels is obtained",
            choices=tuple(RATE_DERIVATIVE_CODES), default="backward_difference", field="rate_cmd_derivative",
            store="code", codes=RATE_DERIVATIVE_CODES,
            mavlink=MavlinkParam(("RATE_CMD_DIFF",), "y_c_dot of the rate channels: 1 backward difference of "
                                 "Omega_c, 0 zero", 0, 1, "INT32", locked_in_flight=True)),
    Tunable("controller.type", "choice", doc="inner-loop law: Eq. (19), Eq. (10) or plain INDI",
            choices=tuple(LAW_NAMES.values()), field="law", store="code", codes=LAW_CODES,
            mavlink=MavlinkParam(("CTRL_TYPE",), "inner-loop law: " + ", ".join(f"{int(law)} {law.label}"
                                                                              for law in Law),
                                 0, max(Law), "INT32", locked_in_flight=True)),
    Tunable("estimation.angular_acceleration", "choice",
            doc="Omega_dot_0 and u0: wash-out filter with synchronised input, ideal (the true angular acceleration, "
                "u0 unfiltered), or the wash-out filter on Omega_dot_0 with u0 unfiltered",
            choices=tuple(ANGULAR_ACCELERATION_CODES), field="washout", store="code",
            codes=ANGULAR_ACCELERATION_CODES),
)

#: the schema order of the file's sections and keys (the MAVLink order above differs)
SCHEMA_ORDER = ("controller.type", "inner_loop.k_c", "inner_loop.k_sigma", "inner_loop.k_s", "inner_loop.tau_s",
                "inner_loop.rate_command_derivative", "outer_loop.k_att", "outer_loop.k_p", "outer_loop.k_d",
                "outer_loop.min_tilt_cos", "estimation.angular_acceleration", "estimation.washout_cutoff_hz")
BY_KEY = {t.key: t for t in CONTROLLER_VALUES}
assert sorted(SCHEMA_ORDER) == sorted(BY_KEY)


def mavlink_params() -> list:
    """The controller's MAVLink parameters in table order: dicts with the keys of a
    ``params/mavlink_parameters.yaml`` entry (``file: controller``)."""
    out = []
    for t in CONTROLLER_VALUES:
        m = t.mavlink
        if m is None:
            continue
        for i, name in enumerate(m.names):
            e = {"name": name, "file": "controller", "key": t.key, "type": m.type,
                 "unit": t.unit if m.unit is None else m.unit,
                 "min": t.lo if m.lo is None else m.lo, "max": t.hi if m.hi is None else m.hi,
                 "description": m.description.format(channel=m.suffixes[i]) if m.suffixes else m.description}
            if t.kind == "array":
                e["index"] = i
            if m.locked_in_flight:
                e["locked_in_flight"] = True
            out.append(e)
    return out
