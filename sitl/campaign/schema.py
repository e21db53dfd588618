"""The campaign file (``params/campaigns/*.yaml``): its schema and loading.

A campaign file has four sections::

    campaign:                       # what to fly and how (CAMPAIGN_SCHEMA below)
      scenario: sim_fault50         # base scenario (name in params/scenarios or a path)
      controller: indi_smc          # base controller (default: the scenario's)
      transport: inprocess          # or mavlink: the two-process SITL with emulated sensors
      mode: fly                     # or tune: the gains search (sitl.campaign.tune) for every case
      seed: 0                       # random draws of the distribution factors
      samples: 1000                 # number of random draws (only with distribution factors)
      sliding_held_max_lost_s: 0.1  # sliding held: no channel off its band longer, no crash
      held_allowances_s: [0.1, 0.5, 1.0]   # sitl campaign claims: the allowances also judged with
      worst_metric: rms_error_post_fault_deg   # a results column, or a prefix (max over its columns)
      worst_count: 5                # the worst runs flown again at the end, history and figures kept
    overrides:                      # fixed changes of every run, merged into the files' dicts
      scenario: {scenario: {duration_s: 8.0}}
      controller: {}
    factors:                        # what varies (sitl.campaign.factors: names, paths, forms)
      fault_rotor: [1, 2, 3, 4]
      fault_mu: {start: 0.0, stop: 1.0, step: 0.05}
      fault_time_s: {distribution: uniform, low: 2.0, high: 8.0}
    tune:                           # mode tune: the search's settings (sitl tune's options)
      channels: p,q,r,T

Every key is checked; a refusal names the file, the key and what was expected, as for every
parameter file (``flightstack.schema.ParamError``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from flightstack.config import load_controller
from sitl.config import load_scenario
from flightstack.schema import Array, Bool, Float, Int, ParamError, Str, read_yaml, resolve, validate
from sitl.schemas import STUDY_SCHEMA

from sitl.campaign.factors import check_overrides, parse_factor

__all__ = ["CAMPAIGN_SCHEMA", "TUNE_SCHEMA", "load_campaign", "parse_channels", "CHANNEL_NAMES"]

CHANNEL_NAMES = ("p", "q", "r", "T")
HELD_MAX_LOST_S = STUDY_SCHEMA["study"]["sliding_held_max_lost_s"].default      # 0.1 s, as sitl study

TUNE_SCHEMA = {
    "channels": Str(doc="comma-separated channels to search, of p, q, r, T", default="p,q,r,T"),
    "max_lost_s": Float(0.0, 1e4, "s", "sliding held: each searched channel off its band at most this long",
                        default=HELD_MAX_LOST_S),
    "tolerance": Float(1e-3, 1.0, "", "the search stops when the smallest holding gain is within this "
                                      "fraction of the largest failing one", default=0.05),
    "margin": Float(0.0, 10.0, "", "eta of the start estimate, a fraction of max|eps| (fsa gains --margin)",
                    default=0.1),
    "max_flights": Int(2, 100000, doc="flights at most per search", default=200),
    "floor_fraction": Float(1e-6, 0.5, "", "a channel that holds down to this fraction of its first "
                                           "holding gain is reported at that gain", default=0.01),
}
CAMPAIGN_SCHEMA = {
    "campaign": {
        "description": Str(default=""),
        "scenario": Str(doc="base scenario name in params/scenarios or a path"),
        "controller": Str(doc="base controller name or path (default: the scenario's)", default=None),
        "transport": Str(("inprocess", "mavlink"), "in one process, or plant and stack as two MAVLink "
                                                   "processes", default="inprocess"),
        "mode": Str(("fly", "tune"), "fly every run, or search the smallest K_s for every run", default="fly"),
        "seed": Int(0, 2**31 - 1, doc="seed of the random draws", default=0),
        "samples": Int(1, 10**7, doc="random draws of the distribution factors", default=None),
        "sliding_held_max_lost_s": Float(0.0, 1e4, "s", "sliding held: no channel off its band longer",
                                         default=HELD_MAX_LOST_S),
        "held_allowances_s": Array((3,), 0.0, 1e4, "s", "the allowances `sitl campaign claims` also judges "
                                   "sliding with", default=np.array([0.1, 0.5, 1.0])),
        "worst_metric": Str(doc="results column (or column prefix: the largest of its columns) that ranks "
                                "the worst runs", default="rms_error_post_fault_deg"),
        "worst_largest": Bool("the worst runs have the largest values (false: the smallest)", default=True),
        "worst_count": Int(0, 1000, doc="worst runs flown again at the end, history and figures kept",
                           default=5),
    },
    "tune": TUNE_SCHEMA,
}


def parse_channels(text: str, file: str = "--channels", key: str = "channels") -> list:
    """``"p,q,T"`` -> channel indices ``[0, 1, 3]``; ParamError naming ``key``."""
    names = [c.strip() for c in str(text).split(",") if c.strip()]
    bad = [c for c in names if c not in CHANNEL_NAMES]
    if not names or bad or len(set(names)) != len(names):
        raise ParamError(file, key, "distinct channels of p, q, r, T separated by commas", text)
    return [CHANNEL_NAMES.index(c) for c in names]


def load_campaign(name_or_path: str | Path) -> dict:
    """Read and check a campaign file (a path, or a name in ``params/campaigns``).

    Returns the validated ``campaign`` and ``tune`` sections, ``overrides`` (``scenario`` and
    ``controller`` mappings), ``factors`` (name -> ``("grid", values)`` or ``("random",
    distribution)``), ``_file`` and ``name`` (the file's stem).
    """
    path = resolve(name_or_path, "campaigns")
    file = str(path)
    raw = read_yaml(path)
    if not isinstance(raw, dict):
        raise ParamError(file, "<top>", "a mapping of keys to values", raw)
    raw = dict(raw)
    factors_raw = raw.pop("factors", None) or {}
    overrides_raw = raw.pop("overrides", None) or {}
    camp = validate(raw, CAMPAIGN_SCHEMA, file)
    if not isinstance(factors_raw, dict):
        raise ParamError(file, "factors", "a mapping of factor names to values", factors_raw)
    if not isinstance(overrides_raw, dict) or set(overrides_raw) - {"scenario", "controller"}:
        bad = sorted(set(overrides_raw) - {"scenario", "controller"}) if isinstance(overrides_raw, dict) else []
        raise ParamError(file, f"overrides.{bad[0]}" if bad else "overrides",
                         "a mapping with the keys scenario and controller", bad[0] if bad else overrides_raw)
    over = {}
    for k in ("scenario", "controller"):
        v = overrides_raw.get(k) or {}
        if not isinstance(v, dict):
            raise ParamError(file, f"overrides.{k}", "a mapping of keys to values", v)
        over[k] = v
    c = camp["campaign"]
    for key in ("scenario", "controller"):                  # the base files exist and are valid
        if c[key] is not None:
            _load_base(key, c[key], file, f"campaign.{key}")
    factors = {name: parse_factor(name, spec, file) for name, spec in factors_raw.items()}
    for key in ("scenario", "controller"):
        if key in factors:
            kind, vals = factors[key]
            vals = vals if kind == "grid" else vals["values"]
            for i, v in enumerate(vals):
                _load_base(key, v if key == "scenario" else v["controller"], file, f"factors.{key}[{i}]")
    for i, v in enumerate(_values(factors, "variant")):     # a variant's factors are not factors of the file
        clash = sorted(set(v["set"]) & set(factors))
        if clash:
            raise ParamError(file, f"factors.variant[{i}].set.{clash[0]}", "a factor that is not also a factor of "
                                                                         "the file", "set twice")
    if c["transport"] != "mavlink":                          # the emulated sensors exist only over MAVLink
        where = ["factors.sensors_set"] if "sensors_set" in factors else []
        where += [f"factors.variant[{i}].set.sensors_set" for i, v in enumerate(_values(factors, "variant"))
                  if "sensors_set" in v["set"]]
        if where:
            raise ParamError(file, where[0], "no sensors_set in an in-process campaign (its sensors are ideal; "
                                             "campaign.transport: mavlink flies the emulated ones)", "sensors_set")
    randoms = [n for n, (kind, _) in factors.items() if kind == "random"]
    if randoms and c["samples"] is None:
        raise ParamError(file, "campaign.samples", f"the number of random draws (factor {randoms[0]} is a "
                                                   "distribution)", "missing value")
    if not randoms and c["samples"] is not None:
        raise ParamError(file, "campaign.samples", "no value without a distribution factor", c["samples"])
    parse_channels(camp["tune"]["channels"], file, "tune.channels")
    scen = _values(factors, "scenario") or [c["scenario"]]
    ctrls = [v["controller"] for v in _values(factors, "controller")] or [
        c["controller"] or _load_base("scenario", c["scenario"], file, "campaign.scenario").data["controller"]]
    check_overrides(file, over, scen, ctrls)
    camp.update(overrides=over, factors=factors, _file=file, name=path.stem)
    return camp


def _values(factors: dict, name: str) -> list:
    if name not in factors:
        return []
    kind, v = factors[name]
    return v if kind == "grid" else v["values"]


def _load_base(kind: str, name: str, file: str, key: str):
    """Load a base scenario or controller; a missing or invalid one is refused naming the
    campaign file and ``key`` (and the file's own error)."""
    try:
        return load_scenario(name) if kind == "scenario" else load_controller(name)
    except ParamError as exc:
        raise ParamError(file, key, f"a valid {kind} name or path ({exc})", name) from None
