"""The simulator half of the Python API (re-exported by :mod:`flightlab`): configurations with
overrides, one flight (in process or over MAVLink), a study, a campaign, the gains search, the
ablation's claims and bound.

Overrides are nested dicts laid over a file's content before it is validated, exactly as the file
would be (:func:`flightstack.schema.validate`): an unknown key, a wrong type or an out-of-range
value raises :class:`flightstack.schema.ParamError` naming the file and the key.

Why this file is long: it is the public simulator API, mostly numpydoc docstrings (parameters,
units, what each raises) of short functions that delegate to the runners.
"""
from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

from flightstack.control.laws import LAW_NAMES, Law, law_of
from flightstack.config import controller_from_data, load_airframe
from flightstack.schema import ParamError, check_ks, dump_yaml, read_yaml, resolve
from tools.flight import Flight

from sitl.config import SimScenario, scenario_from_data

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["load_scenario", "load_controller", "fly", "save", "study", "Study", "campaign", "Campaign", "campaign_results", "tune",
           "claims", "bound", "merge_overrides"]


def merge_overrides(base: Any, overrides: Mapping | None) -> Any:
    """A file's content with overrides laid over it.

    Parameters
    ----------
    base : any
        The file's content (as :func:`flightstack.schema.read_yaml` reads it).
    overrides : mapping or None
        Nested values: mappings are merged key by key, every other value (numbers, lists)
        replaces the file's. Neither argument is changed.

    Returns
    -------
    any
        The merged content, not yet validated.
    """
    if overrides is None:
        return base
    if not isinstance(overrides, Mapping) or not isinstance(base, Mapping):
        return overrides
    out = dict(base)
    for k, v in overrides.items():
        out[k] = merge_overrides(base[k], v) if k in base and isinstance(v, Mapping) else v
    return out


def _source(path: Path, overrides) -> str:
    return f"{path} (with overrides)" if overrides else str(path)


def load_scenario(name_or_path: str | Path | SimScenario = "sim_fault50",
             overrides: Mapping | None = None) -> SimScenario:
    """A whole scenario, validated, with its airframe.

    Parameters
    ----------
    name_or_path : str or path or SimScenario
        A name in ``params/scenarios`` (``"sim_fault50"``), a YAML file, or a scenario already
        loaded (then ``overrides`` are laid over its file).
    overrides : mapping, optional
        Nested values laid over the file, e.g. ``{"scenario": {"duration_s": 6.0},
        "faults": [{"rotor": 3, "effectiveness": 0.3, "time_s": 5.0}]}``.

    Returns
    -------
    sitl.config.SimScenario
        ``.data`` the validated sections (numbers as floats, arrays as numpy arrays), ``.airframe``.

    Raises
    ------
    flightstack.schema.ParamError
        Unknown scenario name (the message lists the known ones), or a value refused (names the
        key).
    """
    if isinstance(name_or_path, SimScenario):
        if not overrides:
            return name_or_path
        name_or_path = name_or_path.path
    path = resolve(name_or_path, "scenarios")
    data = merge_overrides(read_yaml(path), overrides)
    src = _source(path, overrides)
    airframe = data.get("airframe", "bebop2") if isinstance(data, dict) else "bebop2"
    af = load_airframe(airframe) if isinstance(airframe, str) else airframe
    return scenario_from_data(data, af, path.stem, src)


def load_controller(name_or_path: str | Path | Mapping, overrides: Mapping | None = None) -> dict:
    """A controller, validated.

    Parameters
    ----------
    name_or_path : str or path or mapping
        ``"indi-smc"``, ``"ndi-smc"``, ``"indi"``, a name in ``params/controllers``
        (``"flight_ndi_smc"``), a YAML file, or a controller dict (loaded and edited).
    overrides : mapping, optional
        Nested values laid over it, e.g. ``{"inner_loop": {"k_s": [4, 4, 1, 1]}}``.

    Returns
    -------
    dict
        The controller file's sections, validated (arrays as numpy arrays).

    Raises
    ------
    flightstack.schema.ParamError
        Unknown controller, or a value refused (names the key).
    """
    if isinstance(name_or_path, Mapping):
        data = {k: v for k, v in name_or_path.items() if not str(k).startswith("_")}
        src = str(name_or_path.get("_path") or "controller")
    else:
        name = str(name_or_path)
        p = Path(name)
        if p.suffix not in (".yaml", ".yml") and not p.exists():
            name = name.replace("-", "_")
        path = resolve(name, "controllers")
        data, src = read_yaml(path), str(path)
    return controller_from_data(merge_overrides(data, overrides), _source(Path(src), overrides))


def fly(scenario: str | Path | SimScenario = "sim_fault50", controller: str | Path | Mapping | None = None,
        ks: Sequence[float] | None = None, *, scenario_overrides: Mapping | None = None,
        controller_overrides: Mapping | None = None, mavlink: bool = False, out: str | Path | None = None,
        sensors: str | Path | None = None, stack: str | Path | None = None, realtime: bool = False) -> Flight:
    """Fly one flight: in process (the default) or over MAVLink as two processes.

    Parameters
    ----------
    scenario : str or path or SimScenario
        A scenario name (``"sim_fault50"``), a YAML file, or :func:`load_scenario`'s result.
    controller : str or path or mapping, optional
        The controller (see :func:`load_controller`); default the scenario's.
    ks : (4,) sequence of float, optional
        SMDO switching gains ``K_s`` (rad/s^2 for p, q, r; m/s^2 for T), replacing the controller's.
    scenario_overrides, controller_overrides : mapping, optional
        Nested values laid over the scenario or the controller file (validated as the files are).
    mavlink : bool
        Fly the plant and the flight stack as two processes over MAVLink UDP, lockstep unless
        ``realtime`` (as ``sitl fly --mavlink``); the flight is read back from the stack's tlog
        and the plant's truth.
    out : path, optional
        Over MAVLink: the folder for the logs (default a new temporary folder). In process:
        if given, ``history.npz`` and ``metrics.json`` are written there as ``sitl fly`` does.
    sensors, stack : str or path, optional
        Over MAVLink: the sensors and flight-stack settings (default the scenario's).
    realtime : bool
        Over MAVLink: on the wall clock instead of lockstep.

    Returns
    -------
    Flight
        Metrics, :attr:`Flight.history` (a DataFrame indexed by time), events, figures.

    Raises
    ------
    flightstack.schema.ParamError
        An unknown scenario or controller, a refused override (naming the key), ``ks`` not 4
        finite non-negative numbers.
    RuntimeError
        Over MAVLink: a process failed before a flight was logged (the message has its reason).
    """
    sc = load_scenario(scenario, scenario_overrides)
    ctrl = load_controller(controller or sc.data["controller"], controller_overrides)
    if ks is not None:
        ks = check_ks(ks)
    if not mavlink:
        if sensors or stack or realtime:
            raise ValueError("sensors, stack, realtime: only with mavlink=True")
        from sitl.inprocess import fly as fly_inprocess
        fl = Flight(fly_inprocess(sc, ctrl, ks))
        if out is not None:
            save(fl, out)
        return fl
    return _fly_mavlink(sc, ctrl, ks, scenario_overrides, out, sensors, stack, realtime)


def _fly_mavlink(sc, ctrl, ks, scenario_overrides, out, sensors, stack, realtime) -> Flight:
    from sitl.launcher import fly_mavlink, mavlink_history
    out = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix=f"flight_{sc.name}_"))
    out.mkdir(parents=True, exist_ok=True)
    sc_file = sc.path
    if scenario_overrides:                     # the processes read files: the merged ones
        sc_file = out / f"{sc.name}.yaml"
        sc_file.write_text(dump_yaml({**sc.data, "airframe": sc.data["airframe"]}))
    ctrl_file = out / "controller.yaml"
    ctrl_file.write_text(dump_yaml(ctrl))
    res = fly_mavlink(str(sc_file), out, str(ctrl_file), ks, sensors, stack, realtime)
    fd = None
    if res.get("flightstack") and (out / "flightstack.tlog").exists() and (out / "plant_history.npz").exists():
        try:
            fd = mavlink_history(res, sc)
        except KeyError:                       # a log without a single tick
            fd = None
    if fd is None or fd.t is None or not len(fd.t):
        why = []
        for name, log in (("stack", "flightstack.out"), ("plant", "sitl.out")):
            text = (out / log).read_text().strip().splitlines() if (out / log).exists() else []
            if text:
                why.append(f"{name}: {text[-1]}")
        raise RuntimeError(f"{out}: no flight logged (plant exit {res['plant_rc']}, stack exit {res['stack_rc']})"
                           + (": " + "; ".join(why) if why else ""))
    fl = Flight(fd, out=out)
    (out / "metrics.json").write_text(json.dumps(fl.metrics, indent=2))
    return fl


def save(flight: Flight, out: str | Path) -> Path:
    """Write a flight's ``history.npz`` and ``metrics.json`` (as ``sitl fly`` does).

    Parameters
    ----------
    flight : Flight
    out : path
        Folder (created if needed).

    Returns
    -------
    pathlib.Path
        ``out``.
    """
    from tools.flightdata import save_flight_data
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    save_flight_data(out / "history.npz", flight.data)
    (out / "metrics.json").write_text(json.dumps(flight.metrics, indent=2))
    flight.out = out
    return out


class Study:
    """The result of :func:`study`.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per run: label, scenario, controller, ``K_s``, crash, RMS errors (deg), time off
        the sliding band per channel (s), max ``|nu_eq|``.
    claims : pandas.DataFrame
        One row per claim of the paper: ``paper``, ``measured``, ``reproduced``.
    summary : dict
        ``study.json``'s content.
    out : pathlib.Path
        The folder written (``study.md``, ``study.json``, one folder per run).
    """

    def __init__(self, summary: dict, out: Path):
        import pandas as pd
        self.summary, self.out = summary, out
        rows = []
        for r in summary["runs"]:
            m = r["metrics"]
            row = {"label": r["label"], "scenario": m["scenario"], "controller": m["controller"], "ks": m["ks"],
                   "transport": m.get("transport"), "crashed": m["crashed"]}
            for key, names in (("rms_error_deg", ("phi", "theta", "psi")),
                               ("rms_error_post_fault_deg", ("phi", "theta", "psi")),
                               ("sliding_lost_s", ("p", "q", "r", "T")), ("max_abs_nu_eq", ("p", "q", "r", "T"))):
                vals = m.get(key) or [None] * len(names)
                for n, v in zip(names, vals):
                    row[f"{key}_{n}"] = v
            rows.append(row)
        self.table = pd.DataFrame(rows)
        self.claims = pd.DataFrame(summary["claims"])

    def __repr__(self) -> str:
        return f"<Study {self.summary['study']}: {len(self.table)} runs, {len(self.claims)} claims, in {self.out}>"

    def flight(self, label: str) -> Flight:
        """The run labelled ``label`` as a :class:`Flight` (read from its ``history.npz``)."""
        from tools.flight import load_history
        for r in self.summary["runs"]:
            if r["label"] == label:
                return load_history(Path(r["dir"]) / "history.npz")
        raise KeyError(f"no run {label!r}; runs: {', '.join(r['label'] for r in self.summary['runs'])}")


def study(name: str | Path = "sec4", out: str | Path | None = None, figures: bool = False,
          echo: Callable[[str], Any] | None = None) -> Study:
    """Fly a study (``sitl study``): its runs, the comparison table and the paper's claims.

    Parameters
    ----------
    name : str or path
        A name in ``params/studies`` (``"sec4"``, ``"sec5"``) or a YAML file.
    out : path, optional
        Output folder (default a new temporary folder).
    figures : bool
        Draw the per-run and comparison figures.
    echo : callable, optional
        Told one line per run (default: silent).

    Returns
    -------
    Study

    Raises
    ------
    flightstack.schema.ParamError
        Unknown study or a refused file (names the key).
    """
    from sitl.study import run_study
    out = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="study_"))
    return Study(run_study(str(name), out, figures=figures, echo=echo or (lambda s: None)), out)


class Campaign:
    """The result of :func:`campaign` or :func:`campaign_results`.

    Attributes
    ----------
    out : pathlib.Path
        The campaign folder (``results/`` Parquet parts, ``summary.md``).
    status : int
        0 done, 130 interrupted (every finished run is stored).
    """

    def __init__(self, out: Path, status: int = 0):
        self.out, self.status = Path(out), status

    def __repr__(self) -> str:
        return f"<Campaign {self.out}: {len(self.results)} runs stored>"

    @property
    def results(self) -> "pd.DataFrame":
        """Every stored run, one row each: ``run_id``, ``status``, the factors (``factor.*``),
        the metrics flattened (``sliding_lost_s`` as one list per row, ...)."""
        import pandas as pd
        from sitl.campaign.results import ResultStore
        rows, _meta = ResultStore(self.out).read(with_config=False)
        return pd.DataFrame(rows)

    def report(self, figures: bool = False) -> Path:
        """Write ``summary.md`` (``sitl campaign report``); returns its path."""
        from sitl.campaign.report import write_report
        return Path(write_report(self.out, figures=figures))

    def claims(self) -> dict:
        """The paper's Sec. 4 claims per variant (:func:`claims`)."""
        return claims(self.out)

    def bound(self, variants: Sequence[str] | None = None) -> dict:
        """The structural bound of its Sec. 4 runs (:func:`bound`)."""
        return bound(self.out, variants)


def campaign(name_or_path: str | Path, out: str | Path | None = None, workers: int | None = None,
             scheduler: str | None = None, limit: int | None = None, figures: bool = False,
             progress: bool = False, echo: Callable[[str], Any] | None = None) -> Campaign:
    """Fly a campaign (``sitl campaign``) on a local Dask cluster or an existing scheduler.

    Parameters
    ----------
    name_or_path : str or path
        A name in ``params/campaigns`` (``"fault_envelope"``) or a YAML file.
    out : path, optional
        The campaign folder (default ``runs/campaigns/NAME``); runs already stored there are not
        flown again.
    workers : int, optional
        Local worker processes (default one per core); not with ``scheduler``.
    scheduler : str, optional
        The address of a running Dask scheduler, ``tcp://HOST:PORT``.
    limit : int, optional
        Fly only the first ``limit`` runs.
    figures : bool
        Draw the report's figures.
    progress : bool
        Draw a progress bar.
    echo : callable, optional
        Told the campaign's lines (default: silent).

    Returns
    -------
    Campaign
        ``.results`` the runs as a DataFrame.

    Raises
    ------
    flightstack.schema.ParamError
        Unknown campaign, a refused file (names the key), or a scheduler that cannot be reached.
    """
    from sitl.campaign.engine import run_campaign
    from sitl.campaign.schema import load_campaign
    if workers is not None and scheduler is not None:
        raise ValueError("workers: only for the local cluster, not with scheduler")
    camp = load_campaign(name_or_path)
    out = Path(out or f"runs/campaigns/{camp['name']}")
    status = run_campaign(name_or_path, out, workers=workers, scheduler=scheduler, figures=figures, limit=limit,
                          progress=progress, echo=echo or (lambda s: None))
    return Campaign(out, status)


def campaign_results(out: str | Path) -> Campaign:
    """An existing campaign folder as a :class:`Campaign`.

    Parameters
    ----------
    out : path
        The folder a campaign was flown into (holding ``results/``).

    Returns
    -------
    Campaign

    Raises
    ------
    flightstack.schema.ParamError
        ``out`` has no ``results/`` folder.
    """
    out = Path(out)
    if not (out / "results").is_dir():
        raise ParamError(str(out), "<folder>", "a campaign folder (with results/)", "no results folder")
    return Campaign(out)


def tune(scenario: str | Path | SimScenario = "sim_fault50", controller: str | Path | Mapping | None = None,
         ks: Sequence[float] | None = None, channels: Sequence[str] = ("p", "q", "r", "T"), *,
         scenario_overrides: Mapping | None = None, controller_overrides: Mapping | None = None,
         max_lost_s: float | None = None, tolerance: float | None = None, margin: float | None = None,
         max_flights: int | None = None, echo: Callable[[str], Any] | None = None) -> dict:
    """The gains search (``sitl tune``): the smallest ``K_s`` per channel that keeps sliding held.

    Parameters
    ----------
    scenario, controller, scenario_overrides, controller_overrides
        As :func:`fly` (the controller must be an SMC/SMDO one).
    ks : (4,) sequence of float, optional
        Starting gains (default the controller's).
    channels : sequence of {'p', 'q', 'r', 'T'}
        Channels searched; the others keep their gains.
    max_lost_s : float, optional
        Sliding held: each searched channel off its band at most this long, s (default 0.1).
    tolerance, margin, max_flights : optional
        Stop within this fraction (0.05); ``eta`` of the start estimate as a fraction of
        ``max|eps|`` (0.1); flights at most (200).
    echo : callable, optional
        Told one line per flight (default: silent).

    Returns
    -------
    dict
        ``ks`` (the answer, or None), ``held``, ``fails_below``, ``flights``, ``note`` (why no
        answer: e.g. the rotors saturate), ``probes`` (every flight).

    Raises
    ------
    flightstack.schema.ParamError
        As :func:`fly`, a bad channel, or a plain INDI controller (no gain to search).
    """
    from flightstack.schema import validate
    from sitl.campaign.schema import TUNE_SCHEMA, parse_channels
    from sitl.campaign.tune import tune_gains
    sc = load_scenario(scenario, scenario_overrides)
    ctrl = load_controller(controller or sc.data["controller"], controller_overrides)
    if not law_of(ctrl).smc:
        raise ParamError(ctrl["_path"], "controller.type", "an SMC/SMDO controller ("
                         + " or ".join(LAW_NAMES[law] for law in Law if law.smc) + ") for the gains search",
                         ctrl["controller"]["type"])
    ks = None if ks is None else check_ks(ks)
    chans = parse_channels(",".join(channels), "channels", "channels")
    settings = {"max_lost_s": max_lost_s, "tolerance": tolerance, "margin": margin, "max_flights": max_flights}
    given = {k: v for k, v in settings.items() if v is not None}
    validate(given, {k: TUNE_SCHEMA[k] for k in given}, "tune")
    res = tune_gains(sc, ctrl, ks, channels=chans, echo=echo, **settings)
    res.update(scenario=sc.name, controller=ctrl["controller"]["type"], controller_file=ctrl["_path"])
    return res


def claims(out: str | Path) -> dict:
    """The paper's Sec. 4 claims per variant of an ablation campaign (``sitl campaign claims``).

    Parameters
    ----------
    out : path
        A campaign folder (``sec4_ablation``'s).

    Returns
    -------
    dict
        ``claims.json``'s content (the Markdown beside it in ``claims.md``): per variant the eight
        claims judged with each band and allowance.
    """
    from sitl.campaign.claims import write_claims
    md = Path(write_claims(campaign_results(out).out))
    return json.loads(md.with_suffix(".json").read_text())


def bound(out: str | Path, variants: Sequence[str] | None = None) -> dict:
    """The structural bound (the trim perturbation, Theorem 2's ``E``) of a campaign's Sec. 4
    runs (``sitl campaign bound``).

    Parameters
    ----------
    out : path
        A campaign folder.
    variants : sequence of str, optional
        Only these variants' runs (default every variant).

    Returns
    -------
    dict
        ``bound.json``'s content (the Markdown beside it in ``bound.md``).
    """
    from sitl.campaign.bound import write_bound
    md = Path(write_bound(campaign_results(out).out, list(variants) if variants else None, echo=lambda s: None))
    return json.loads(md.with_suffix(".json").read_text())
