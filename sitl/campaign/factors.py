"""Campaign factors: what a campaign may vary, where each value lands in a run's configuration,
and how the factors of a campaign file expand into runs.

A run's configuration is fully resolved and JSON-able (numbers and lists only)::

    {"scenario": S, "airframe": A, "controller": C, "ks": [4] or None, "scenario_name": NAME,
     "transport": "inprocess" | "mavlink", "mode": "fly" | "tune", "tune": {...} (tune mode),
     "sensors": ..., "stack": ... (mavlink transport)}

``S``, ``A``, ``C`` are the validated scenario, airframe and controller files as dicts (the
``description`` texts left out), ``ks`` replaces ``C.inner_loop.k_s`` as ``sitl fly --ks`` does,
``NAME`` is the scenario file's name (the metrics' ``scenario``).

Why this file is long: the catalogue of factors (each one's check and what it sets, the table
below and :func:`_apply`) and their expansion into runs are one concept, read together when a
factor is added.
The run id is the first 16 hex digits of the SHA-256 of its canonical JSON (sorted keys, no
spaces): the same configuration always has the same id, whichever file or factor made it.

Factor -> where its value goes (``S`` scenario, ``A`` airframe, ``C`` controller, applied in
this order, after the campaign's ``overrides``):

==================== =============================================================================
``scenario``         ``S, A`` := the named scenario file (a name in ``params/scenarios`` or a path)
                     and its airframe
``controller``       ``C`` := the named controller file; a mapping ``{controller: NAME, ks: [4],
                     label: TEXT}`` also sets ``ks`` and the run's label
``ks``               ``ks`` := the 4 switching gains (p, q, r, T/m)
``fault_rotor``      ``S.faults`` := one fault of that rotor (1-4)
``fault_rotors``     ``S.faults`` := one fault per rotor of the list, all with the same mu and time
``fault_mu``         ``S.faults[*].effectiveness``
``fault_time_s``     ``S.faults[*].time_s``
``inertia_scale``    ``S.model_uncertainty.inertia_scale``
``gust_peak_m_s``    ``S.wind.gusts[*].peak_m_s``
``gust_delay_s``     ``S.wind.gusts[*].start_s`` += value
``gust_direction_deg`` every horizontal gust (axis x or y) turned about the vertical by the value
                     (deg, from x = north towards y = east): replaced by an x and a y gust of
                     peaks ``P cos a`` and ``P sin a`` (a gust is linear in its peak)
``wind_speed_m_s``   ``S.wind.constant_ned_m_s[0:2]`` := value (cos d, sin d), ``d`` the
                     ``wind_direction_deg`` factor or the base wind's direction (0 without one)
``wind_direction_deg`` the same, with the base wind's horizontal speed if not a factor too
``dryden_sigma_m_s`` ``S.wind.dryden.sigma_m_s`` := value x (1, 1, 0.5);
                     ``S.wind.dryden.enabled`` := value > 0
``seed``             ``S.scenario.seed`` (the Dryden turbulence; over MAVLink also the sensor noise)
``duration_s``       ``S.scenario.duration_s``
``control_rate_hz``  ``S.scenario.control_rate_hz`` (the plant rate stays: a value that does not
                     divide it makes the run fail, recorded as an error, unless ``plant_rate_multiple``)
``plant_rate_multiple`` ``S.scenario.plant_rate_hz`` := ``R max(N, ceil(P / R))``, ``R`` the run's control
                     rate, ``P`` the scenario's plant rate: the smallest whole multiple of the control
                     rate that is at least ``N`` times it and at least ``P`` (2 kHz, N = 4: 100 Hz ->
                     2 kHz, 300 Hz -> 2.1 kHz, 4 kHz -> 16 kHz)
``washout_cutoff_hz`` ``C.estimation.washout_cutoff_hz``
``washout_cutoff_per_rate`` ``C.estimation.washout_cutoff_hz`` := value x the run's control rate (the
                     wash-out scaled with the rate, as a user keeps its cut-off a fixed fraction of the
                     sampling rate: the paper's 20 Hz at 500 Hz is 0.04); applied after
                     ``washout_cutoff_hz``
``angular_acceleration`` ``C.estimation.angular_acceleration`` (washout | ideal | washout_unsynchronised)
``doublet_amplitude_deg`` ``S.commands.doublets[*].amplitude_deg`` := the value, each doublet's sign kept
``doublet_transition_s`` ``S.commands.doublets[*].transition_s`` (the doublet's sigmoid filter)
``sensors_set``      the emulated sensors and link of a MAVLink run (``transport: mavlink``):
                     ``{SECTION: {KEY: VALUE}}`` merged into its sensors file, each key one of
                     ``sitl.schemas.SENSORS_SCHEMA`` (``{imu: {quantization_bits: 0}}``,
                     ``{wifi: {loss: 0.0}}``); refused for an in-process campaign
``actuator_time_constant_s`` ``A.actuator.time_constant_s`` (0: the rotors follow their command at once)
``plant_model``      ``S.plant``: ``identified`` (identified aerodynamics, gyroscopic moment and spin-up
                     torque on) or ``simplified`` (the controllers' model: hover aerodynamics, both off)
``plant_aerodynamics`` ``S.plant.aerodynamics`` (identified | hover)
``rotor_inplane_moments`` ``S.plant.rotor_inplane_moments`` (true | false)
``gyroscopic_moment`` ``S.plant.gyroscopic_moment`` (true | false)
``spin_up_torque``   ``S.plant.spin_up_torque`` (true | false)
``variant``          several factors at once: ``{label: TEXT, set: {FACTOR: VALUE, ...}}``; its factors
                     are applied as if given one by one (none of them may also be a factor of the
                     file), ``factor.variant`` is its label
==================== =============================================================================

A ``variant`` list is how a campaign flies changes one at a time (and chosen combinations)
instead of a grid: ``variant: [{label: paper, set: {}}, {label: no gusts, set: {gust_peak_m_s:
0.0}}, ...]``. Two variants that resolve to the same configuration are one run (one run id), so a
variant should not restate the base.

The fault factors edit a template fault: the base scenario's first fault, else ``{rotor: 3,
effectiveness: 1.0, time_s: 5.0}`` (no loss until ``fault_mu`` says so); without any fault
factor the base's faults are kept as they are.

A factor is given as a list of values (a grid), a range ``{start, stop, step}`` (a grid, ``stop``
included), one value, or a distribution ``{distribution: uniform | loguniform, low, high}``,
``{distribution: integers, low, high}`` (``high`` included) or ``{distribution: choice, values:
[...]}``. The runs are every combination of the grid factors (the first factor varies slowest)
for each of ``campaign.samples`` random draws of the distribution factors (drawn once with
``numpy.random.default_rng(campaign.seed)``, in file order): each random case is flown with
every grid combination, e.g. by every controller.
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightstack.config import load_controller, load_stack
from sitl.config import load_scenario, load_sensors
from flightstack.schema import AIRFRAME_SCHEMA, CONTROLLER_SCHEMA, Array, Bool, Float, Int, ParamError, Str, validate
from sitl.schemas import SCENARIO_SCHEMA
from tools.text import format_values

__all__ = ["FACTORS", "Factor", "Plan", "Run", "run_id", "jsonable", "canonical_json", "parse_factor",
           "check_value", "check_overrides", "DISTRIBUTIONS", "PLANT_MODELS", "expand_variant"]

DISTRIBUTIONS = ("uniform", "loguniform", "integers", "choice")
_TEMPLATE_FAULT = {"rotor": 3, "effectiveness": 1.0, "time_s": 5.0}
_ROUND_DIGITS = 12          # grid values start + i step, rounded: 0.35, not 0.35000000000000003
#: ``plant_model`` -> the scenario's ``plant`` keys it sets
PLANT_MODELS = {"identified": {"aerodynamics": "identified", "gyroscopic_moment": True, "spin_up_torque": True},
                "simplified": {"aerodynamics": "hover", "gyroscopic_moment": False, "spin_up_torque": False}}


@dataclass(frozen=True)
class Factor:
    """One factor of the catalogue: its name, the :class:`flightstack.schema.Spec` of one value
    (``None``: a check of its own, ``_CUSTOM_CHECKS``) and what it sets (``doc``)."""

    name: str
    spec: object
    doc: str


def _check_controller_value(v, file, key):
    if isinstance(v, str):
        return {"controller": v, "ks": None, "label": ""}
    spec = {"controller": Str(doc="controller name or path"),
            "ks": Array((4,), 0.0, 1e4, doc="K_s of this controller", default=None),
            "label": Str(default="")}
    out = validate(v, spec, file, key + ".")
    out["ks"] = None if out["ks"] is None else [float(x) for x in out["ks"]]
    return out


def _check_variant(v, file, key):
    if not isinstance(v, dict):
        raise ParamError(file, key, "a mapping {label: TEXT, set: {FACTOR: VALUE, ...}}", v)
    out = validate({k: x for k, x in v.items() if k != "set"}, {"label": Str(doc="the variant's name")}, file,
                   key + ".")
    given = v.get("set") or {}
    if not isinstance(given, dict):
        raise ParamError(file, f"{key}.set", "a mapping of factor names to one value each", given)
    checked = {}
    for name, val in given.items():
        if name not in FACTORS or name == "variant":
            raise ParamError(file, f"{key}.set.{name}", "a known factor other than variant (one of: "
                             + ", ".join(n for n in FACTORS if n != "variant") + ")", "unknown factor")
        checked[name] = check_value(name, val, file, f"{key}.set.{name}")
    return {"label": out["label"], "set": checked}


def _check_rotors(v, file, key):
    ok = (isinstance(v, list) and v and all(isinstance(r, int) and not isinstance(r, bool) and 1 <= r <= 4
                                            for r in v) and len(set(v)) == len(v))
    if not ok:
        raise ParamError(file, key, "a list of distinct rotor numbers 1-4", v)
    return [int(r) for r in v]


def _check_sensors_set(v, file, key):
    from sitl.schemas import SENSORS_SCHEMA
    if not isinstance(v, dict) or not v:
        raise ParamError(file, key, "a mapping {SECTION: {KEY: VALUE}} of sensors-file keys", v)
    out = {}
    for sec, vals in v.items():
        if sec not in SENSORS_SCHEMA or sec == "sensors":
            raise ParamError(file, f"{key}.{sec}", "a sensors-file section (one of: "
                             + ", ".join(k for k in SENSORS_SCHEMA if k != "sensors") + ")", "unknown section")
        if not isinstance(vals, dict):
            raise ParamError(file, f"{key}.{sec}", "a mapping of keys to values", vals)
        bad = sorted(set(vals) - set(SENSORS_SCHEMA[sec]))
        if bad:
            raise ParamError(file, f"{key}.{sec}.{bad[0]}", "a key of the sensors file's " + sec + " section (one of: "
                             + ", ".join(SENSORS_SCHEMA[sec]) + ")", "unknown key")
        out[sec] = jsonable(validate(vals, {k: SENSORS_SCHEMA[sec][k] for k in vals}, file, f"{key}.{sec}."))
    return out


FACTORS = {f.name: f for f in (
    Factor("scenario", Str(doc="scenario name or path"), "S, A := the scenario file and its airframe"),
    Factor("controller", None, "C := the controller file; {controller, ks, label}"),
    Factor("ks", Array((4,), 0.0, 1e4, "rad/s^2 | m/s^2"), "ks := the 4 switching gains"),
    Factor("fault_rotor", Int(1, 4), "S.faults := one fault of this rotor"),
    Factor("fault_rotors", None, "S.faults := one fault per rotor of the list"),
    Factor("fault_mu", Float(0.0, 1.0), "S.faults[*].effectiveness"),
    Factor("fault_time_s", Float(0.0, 1e5, "s"), "S.faults[*].time_s"),
    Factor("inertia_scale", Float(0.01, 10.0), "S.model_uncertainty.inertia_scale"),
    Factor("gust_peak_m_s", Float(-50.0, 50.0, "m/s"), "S.wind.gusts[*].peak_m_s"),
    Factor("gust_delay_s", Float(-1e5, 1e5, "s"), "S.wind.gusts[*].start_s += value"),
    Factor("gust_direction_deg", Float(-360.0, 360.0, "deg"), "horizontal gusts turned about the vertical"),
    Factor("wind_speed_m_s", Float(0.0, 50.0, "m/s"), "S.wind.constant_ned_m_s horizontal speed"),
    Factor("wind_direction_deg", Float(-360.0, 360.0, "deg"), "S.wind.constant_ned_m_s direction"),
    Factor("dryden_sigma_m_s", Float(0.0, 20.0, "m/s"), "S.wind.dryden.sigma_m_s := v (1, 1, 0.5), enabled"),
    Factor("seed", Int(0, 2**31 - 1), "S.scenario.seed"),
    Factor("duration_s", Float(0.01, 3600.0, "s"), "S.scenario.duration_s"),
    Factor("control_rate_hz", Float(1.0, 10000.0, "Hz"), "S.scenario.control_rate_hz"),
    Factor("plant_rate_multiple", Int(1, 1000), "S.scenario.plant_rate_hz := R max(N, ceil(P / R))"),
    Factor("washout_cutoff_hz", Float(0.1, 200.0, "Hz"), "C.estimation.washout_cutoff_hz"),
    Factor("washout_cutoff_per_rate", Float(1e-4, 0.5), "C.estimation.washout_cutoff_hz := value x control rate"),
    Factor("angular_acceleration", CONTROLLER_SCHEMA["estimation"]["angular_acceleration"],
           "C.estimation.angular_acceleration"),
    Factor("doublet_amplitude_deg", Float(0.0, 90.0, "deg"), "S.commands.doublets[*].amplitude_deg, sign kept"),
    Factor("doublet_transition_s", Float(0.001, 100.0, "s"), "S.commands.doublets[*].transition_s"),
    Factor("sensors_set", None, "the MAVLink run's sensors: {section: {key: value}} merged"),
    Factor("actuator_time_constant_s", AIRFRAME_SCHEMA["actuator"]["time_constant_s"], "A.actuator.time_constant_s"),
    Factor("plant_model", Str(PLANT_MODELS), "S.plant: the identified model, or the controllers' simplified one"),
    Factor("plant_aerodynamics", SCENARIO_SCHEMA["plant"]["aerodynamics"], "S.plant.aerodynamics"),
    Factor("rotor_inplane_moments", Bool(), "S.plant.rotor_inplane_moments"),
    Factor("gyroscopic_moment", Bool(), "S.plant.gyroscopic_moment"),
    Factor("spin_up_torque", Bool(), "S.plant.spin_up_torque"),
    Factor("variant", None, "several factors at once: {label, set: {factor: value}}"),
)}
_CUSTOM_CHECKS = {"controller": _check_controller_value, "fault_rotors": _check_rotors, "variant": _check_variant,
                  "sensors_set": _check_sensors_set}


def check_value(name: str, v, file: str, key: str):
    """A factor value checked against its catalogue entry (ParamError naming ``key``), converted
    to plain JSON values."""
    if name in _CUSTOM_CHECKS:
        return _CUSTOM_CHECKS[name](v, file, key)
    out = validate({key: v}, {key: FACTORS[name].spec}, file)[key]
    return [float(x) for x in out] if isinstance(out, np.ndarray) else out


def parse_factor(name: str, spec, file: str) -> tuple:
    """``(kind, values)`` of one factor of a campaign file: ``("grid", [v, ...])`` or
    ``("random", dist)`` with ``dist`` the checked distribution mapping (module docstring)."""
    key = f"factors.{name}"
    if name not in FACTORS:
        raise ParamError(file, key, f"a known factor (one of: {', '.join(FACTORS)})", "unknown factor")
    kind = FACTORS[name].spec.kind if FACTORS[name].spec is not None else "other"
    if isinstance(spec, dict) and "distribution" in spec:
        allowed = ("choice",) + {"float": ("uniform", "loguniform"), "int": ("integers",)}.get(kind, ())
        dist = spec["distribution"]
        if dist not in allowed:
            raise ParamError(file, f"{key}.distribution", "one of " + ", ".join(repr(a) for a in allowed), dist)
        if dist == "choice":
            extra = sorted(set(spec) - {"distribution", "values"})
            if extra:
                raise ParamError(file, f"{key}.{extra[0]}", "a known key (one of: distribution, values)",
                                 "unknown key")
            vals = spec.get("values")
            if not isinstance(vals, list) or not vals:
                raise ParamError(file, f"{key}.values", "a non-empty list of values", vals)
            return "random", {"distribution": "choice",
                              "values": [check_value(name, v, file, f"{key}.values[{i}]") for i, v in enumerate(vals)]}
        bound = Int() if dist == "integers" else Float()
        d = validate(spec, {"distribution": Str(DISTRIBUTIONS), "low": bound, "high": bound}, file, key + ".")
        lo = check_value(name, d["low"], file, f"{key}.low")
        hi = check_value(name, d["high"], file, f"{key}.high")
        if not hi >= lo:
            raise ParamError(file, f"{key}.high", f"a number >= low ({lo:g})", hi)
        if dist == "loguniform" and not lo > 0:
            raise ParamError(file, f"{key}.low", "a number > 0 for a loguniform distribution", lo)
        return "random", {"distribution": dist, "low": lo, "high": hi}
    if isinstance(spec, dict) and kind in ("float", "int") :
        d = validate(spec, {"start": Float(), "stop": Float(), "step": Float(1e-9)}, file, key + ".")
        n = int(math.floor((d["stop"] - d["start"]) / d["step"] + 1e-9)) + 1
        if not 1 <= n <= 10**6:
            raise ParamError(file, f"{key}.stop", "a number >= start, at most 1e6 steps from it", d["stop"])
        vals = [round(d["start"] + i * d["step"], _ROUND_DIGITS) for i in range(n)]
        if kind == "int":
            vals = [int(round(v)) for v in vals]
        return "grid", [check_value(name, v, file, f"{key}[{i}]") for i, v in enumerate(vals)]
    vector = name in ("ks", "fault_rotors")           # one value is itself a list
    if isinstance(spec, list) and (not vector or (spec and isinstance(spec[0], list))):
        if not spec:
            raise ParamError(file, key, "a non-empty list of values", spec)
        return "grid", [check_value(name, v, file, f"{key}[{i}]") for i, v in enumerate(spec)]
    return "grid", [check_value(name, spec, file, key)]


def jsonable(v):
    """``v`` with arrays as lists and numpy scalars as Python numbers; keys starting with ``_``
    (a loader's annotations) and ``description`` texts left out."""
    if isinstance(v, dict):
        return {k: jsonable(x) for k, x in v.items() if not str(k).startswith("_") and k != "description"}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, np.generic):
        return v.item()
    return v


def canonical_json(obj) -> str:
    """The canonical JSON text of ``obj``: sorted keys, no spaces, no NaN."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_id(config: dict) -> str:
    """The run id of a resolved configuration: 16 hex digits of the SHA-256 of its canonical JSON."""
    return hashlib.sha256(canonical_json(config).encode()).hexdigest()[:16]


def _merge(base: dict, over: dict) -> dict:
    """A copy of ``base`` with ``over`` merged in: mappings recursively, anything else replaced
    (``base`` and ``over`` are left as they are)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def _apply(name: str, v, S: dict, A: dict, C: dict, run: dict, factors: dict) -> None:
    """Set factor ``name`` = ``v`` in the scenario ``S`` / airframe ``A`` / controller ``C`` /
    ``run`` (module docstring)."""
    if name == "ks":
        run["ks"] = list(v)
    elif name in ("fault_rotor", "fault_rotors"):
        tmpl = dict(S["faults"][0]) if S["faults"] else dict(_TEMPLATE_FAULT)
        rotors = [v] if name == "fault_rotor" else v
        S["faults"] = [dict(tmpl, rotor=r) for r in rotors]
    elif name in ("fault_mu", "fault_time_s"):
        if not S["faults"]:
            S["faults"] = [dict(_TEMPLATE_FAULT)]
        for f in S["faults"]:
            f["effectiveness" if name == "fault_mu" else "time_s"] = v
    elif name == "inertia_scale":
        S["model_uncertainty"]["inertia_scale"] = v
    elif name == "gust_peak_m_s":
        for g in S["wind"]["gusts"]:
            g["peak_m_s"] = v
    elif name == "gust_delay_s":
        for g in S["wind"]["gusts"]:
            g["start_s"] = g["start_s"] + v
    elif name == "gust_direction_deg":
        a = math.radians(v)
        out = []
        for g in S["wind"]["gusts"]:
            if g["axis"] == "z":
                out.append(g)
                continue
            p = g["peak_m_s"]
            px, py = (p * math.cos(a), p * math.sin(a)) if g["axis"] == "x" else (-p * math.sin(a), p * math.cos(a))
            out += [dict(g, axis="x", peak_m_s=px), dict(g, axis="y", peak_m_s=py)]
        S["wind"]["gusts"] = out
    elif name in ("wind_speed_m_s", "wind_direction_deg"):
        w = S["wind"]["constant_ned_m_s"]
        speed = factors.get("wind_speed_m_s", math.hypot(w[0], w[1]))
        d = math.radians(factors.get("wind_direction_deg", math.degrees(math.atan2(w[1], w[0]))))
        S["wind"]["constant_ned_m_s"] = [speed * math.cos(d), speed * math.sin(d), w[2]]
    elif name == "dryden_sigma_m_s":
        S["wind"]["dryden"]["sigma_m_s"] = [v, v, 0.5 * v]
        S["wind"]["dryden"]["enabled"] = v > 0
    elif name in ("seed", "duration_s", "control_rate_hz"):
        S["scenario"][name] = v
    elif name == "plant_rate_multiple":
        rate = S["scenario"]["control_rate_hz"]
        S["scenario"]["plant_rate_hz"] = rate * max(v, math.ceil(S["scenario"]["plant_rate_hz"] / rate - 1e-9))
    elif name in ("washout_cutoff_hz", "angular_acceleration"):
        C["estimation"][name] = v
    elif name == "washout_cutoff_per_rate":
        C["estimation"]["washout_cutoff_hz"] = round(v * S["scenario"]["control_rate_hz"], _ROUND_DIGITS)
    elif name == "doublet_amplitude_deg":
        for d in S["commands"]["doublets"]:
            d["amplitude_deg"] = math.copysign(v, d["amplitude_deg"])
    elif name == "doublet_transition_s":
        for d in S["commands"]["doublets"]:
            d["transition_s"] = v
    elif name == "sensors_set":
        run["sensors_set"] = v
    elif name == "actuator_time_constant_s":
        A["actuator"]["time_constant_s"] = v
    elif name == "plant_model":
        S["plant"].update(PLANT_MODELS[v])
    elif name == "plant_aerodynamics":
        S["plant"]["aerodynamics"] = v
    elif name in ("rotor_inplane_moments", "gyroscopic_moment", "spin_up_torque"):
        S["plant"][name] = v
    else:                                   # scenario, controller, variant: applied before (Plan.config)
        raise AssertionError(name)


def expand_variant(factors: dict) -> dict:
    """The factor values of a run with its ``variant`` (if any) replaced by the factors it sets."""
    if "variant" not in factors:
        return factors
    out = {k: v for k, v in factors.items() if k != "variant"}
    out.update(factors["variant"]["set"])
    return out


@dataclass
class Run:
    """One run of a campaign: its position in the plan, id, factor values, label, configuration."""

    index: int
    run_id: str
    factors: dict
    label: str
    config: dict

    def task(self) -> dict:
        """What a worker needs to fly the run (:func:`sitl.campaign.runs.run_task`)."""
        return {"index": self.index, "run_id": self.run_id, "factors": self.factors, "label": self.label,
                "config": self.config}


class Plan:
    """The runs of a validated campaign (:func:`sitl.campaign.schema.load_campaign`), generated
    one at a time from their index (sample-major: all grid combinations of draw 0, then draw 1,
    ...), so that the client never holds them all."""

    def __init__(self, camp: dict):
        self.camp = camp
        c = camp["campaign"]
        self.file = camp["_file"]
        self.grid = [(n, v) for n, (kind, v) in camp["factors"].items() if kind == "grid"]
        self.random = [(n, d) for n, (kind, d) in camp["factors"].items() if kind == "random"]
        self.samples = c["samples"] or 1
        rng = np.random.default_rng(c["seed"])
        self.draws = {n: _draw(d, self.samples, rng) for n, d in self.random}
        self.grid_size = int(np.prod([len(v) for _, v in self.grid])) if self.grid else 1
        self._scenarios, self._controllers = {}, {}
        self.base_scenario = c["scenario"]
        self.base_controller = c["controller"] or load_scenario(c["scenario"]).data["controller"]

    def __len__(self) -> int:
        return self.grid_size * self.samples

    @property
    def factor_names(self) -> list:
        return [n for n, _ in self.grid] + [n for n, _ in self.random]

    def factors(self, i: int) -> dict:
        """The factor values of run ``i`` (file order)."""
        s, g = divmod(i, self.grid_size)
        out = {}
        for name, values in reversed(self.grid):          # the first grid factor varies slowest
            g, k = divmod(g, len(values))
            out[name] = values[k]
        out = {n: out[n] for n, _ in self.grid}
        for name, _ in self.random:
            out[name] = self.draws[name][s]
        return out

    def _scenario(self, name):
        if name not in self._scenarios:
            sc = load_scenario(name)
            self._scenarios[name] = (sc.name, jsonable(sc.data), jsonable(sc.airframe))
        return self._scenarios[name]

    def _controller(self, name):
        if name not in self._controllers:
            self._controllers[name] = jsonable(load_controller(name))
        return self._controllers[name]

    def config(self, factors: dict) -> tuple:
        """``(config, label, scenario name)`` of a run with these factor values (module docstring)."""
        c = self.camp["campaign"]
        factors = expand_variant(factors)
        name, S, A = self._scenario(factors.get("scenario", self.base_scenario))
        S = _merge(S, self.camp["overrides"]["scenario"])
        A = _merge(A, {})
        cv = factors.get("controller") or {"controller": self.base_controller, "ks": None, "label": ""}
        C = _merge(self._controller(cv["controller"]), self.camp["overrides"]["controller"])
        run = {"ks": cv["ks"]}
        for fname in FACTORS:
            if fname in factors and fname not in ("scenario", "controller"):
                _apply(fname, factors[fname], S, A, C, run, factors)
        label = cv["label"] or _stem(cv["controller"]) + (f" K_s {_gains(cv['ks'])}" if cv["ks"] else "")
        config = {"scenario": S, "airframe": A, "controller": C, "ks": run["ks"], "transport": c["transport"],
                  "mode": c["mode"], "scenario_name": name}
        if c["mode"] == "tune":
            config["tune"] = dict(self.camp["tune"])
        if c["transport"] == "mavlink":
            config["sensors"] = _merge(jsonable(load_sensors(S["sensors"])), run.get("sensors_set") or {})
            config["stack"] = jsonable(load_stack(S["stack"]))
        return config, label, name

    def run(self, i: int) -> Run:
        """Run ``i`` of the plan."""
        f = self.factors(i)
        config, label, _ = self.config(f)
        return Run(index=i, run_id=run_id(config), factors=f, label=label, config=config)


def _stem(name: str) -> str:
    return Path(name).stem


def _gains(ks) -> str:
    return format_values(list(ks), spec="g")


def _draw(d: dict, n: int, rng: np.random.Generator) -> list:
    """``n`` draws of the distribution ``d`` (plain Python values)."""
    kind = d["distribution"]
    if kind == "uniform":
        return [float(x) for x in rng.uniform(d["low"], d["high"], n)]
    if kind == "loguniform":
        return [float(x) for x in np.exp(rng.uniform(math.log(d["low"]), math.log(d["high"]), n))]
    if kind == "integers":
        return [int(x) for x in rng.integers(d["low"], d["high"] + 1, n)]
    idx = rng.integers(0, len(d["values"]), n)
    return [d["values"][int(k)] for k in idx]


def check_overrides(camp_file: str, over: dict, scenarios: list, controllers: list) -> None:
    """Refuse ``overrides`` that make a base scenario or controller invalid (ParamError naming
    ``overrides.scenario.KEY`` / ``overrides.controller.KEY`` in the campaign file)."""
    for name in scenarios:
        validate(_merge(jsonable(load_scenario(name).data), over["scenario"]), SCENARIO_SCHEMA, camp_file,
                 "overrides.scenario.")
    for name in controllers:
        validate(_merge(jsonable(load_controller(name)), over["controller"]), CONTROLLER_SCHEMA, camp_file,
                 "overrides.controller.")
