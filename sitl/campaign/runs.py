"""One campaign run: its configuration flown (in process, or over MAVLink) into a results row.

:func:`run_task` is what a Dask worker executes: it flies the run, computes its metrics and
returns the row (``sitl.campaign.results``), never the history, so that the client's memory
does not grow with the campaign. A run that raises is returned as a row with status ``error``
and the message; it never stops the campaign.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from flightstack.config import controller_from_data
from sitl.config import scenario_from_data
from flightstack.schema import dump_yaml
from tools.flightdata import FlightData
from tools.metrics import flight_metrics

from sitl.campaign.factors import canonical_json
from sitl.campaign.results import flatten
from sitl.campaign.schema import parse_channels
from sitl.campaign.tune import tune_gains, tune_row
from sitl.inprocess import fly
from sitl.study import sliding_held

__all__ = ["run_task", "run_chunk", "fly_config", "fly_metrics", "mavlink_flight_data", "error_row", "base_row", "sliding_held", "config_objects"]


def config_objects(config: dict) -> tuple:
    """``(Scenario, controller dict, ks)`` of a resolved configuration, validated as the files
    would be (a bad value raises ParamError naming the run)."""
    src = f"<campaign run {config.get('scenario_name', 'scenario')}>"
    sc = scenario_from_data(config["scenario"], config["airframe"], config.get("scenario_name", "campaign"), src)
    ctrl = controller_from_data(config["controller"], src.replace("run", "run controller"))
    return sc, ctrl, config["ks"]


def fly_config(config: dict) -> FlightData:
    """Fly a resolved configuration in process (a MAVLink run too: without its emulated
    sensors and link; :func:`fly_metrics` flies it as configured)."""
    sc, ctrl, ks = config_objects(config)
    return fly(sc, ctrl, ks)


def _mavlink_flight(config: dict, ks, d: Path) -> Path:
    """Fly a resolved MAVLink configuration with the gains ``ks`` (or its own) by ``sitl fly
    --mavlink`` in a process of its own, its logs in ``d / "log"`` (returned)."""
    files = {}
    for name in ("airframe", "sensors", "stack", "controller"):
        files[name] = d / f"{name}.yaml"
        files[name].write_text(dump_yaml(config[name]))
    scenario = dict(config["scenario"], airframe=str(files["airframe"]), sensors=str(files["sensors"]),
                    stack=str(files["stack"]))
    (d / "scenario.yaml").write_text(dump_yaml(scenario))
    log = d / "log"
    shutil.rmtree(log, ignore_errors=True)
    cmd = [sys.executable, "-m", "sitl.cli", "fly", str(d / "scenario.yaml"), "--mavlink", "--out", str(log),
           "--controller", str(files["controller"]), "--sensors", str(files["sensors"]),
           "--params", str(files["stack"]), "--gcs", "none", "--no-figures"]
    if ks is not None:
        cmd += ["--ks", ",".join(repr(float(v)) for v in ks)]
    r = subprocess.run(cmd, capture_output=True, text=True,
                       timeout=max(600.0, 20 * config["scenario"]["scenario"]["duration_s"]))
    if not (log / "metrics.json").exists():
        raise RuntimeError(f"the MAVLink flight left no metrics (exit status {r.returncode}): "
                           + " | ".join((r.stdout + r.stderr).strip().splitlines()[-3:]))
    return log


def mavlink_flight_data(config: dict, ks, d: Path) -> FlightData:
    """The :class:`FlightData` of a MAVLink configuration flown with the gains ``ks``
    (``sitl.launcher.mavlink_history`` of its logs): what a gains search over MAVLink probes."""
    from sitl.launcher import mavlink_history
    log = _mavlink_flight(config, ks, d)
    res = {"out": str(log)}
    for key, name in (("flightstack", "flightstack_stats.json"), ("sitl", "sitl_stats.json")):
        f = log / name
        res[key] = json.loads(f.read_text()) if f.exists() else None
    sc, _, _ = config_objects(config)
    return mavlink_history(res, sc)


def fly_metrics(config: dict) -> dict:
    """The ``metrics.json`` of a resolved configuration flown as it says: in process, or
    (``transport: mavlink``) by ``sitl fly --mavlink`` in a process of its own, which starts
    the plant and the flight stack and owns their signals (a Dask worker runs its tasks off the
    main thread, where no signal handler can be set)."""
    if config["transport"] != "mavlink":
        return flight_metrics(fly_config(config))
    config_objects(config)                      # refuse a bad configuration before starting processes
    d = Path(tempfile.mkdtemp(prefix="sitl-campaign-"))
    try:
        m = json.loads((_mavlink_flight(config, config["ks"], d) / "metrics.json").read_text())
        m["scenario"] = config.get("scenario_name", m["scenario"])
        return m
    finally:
        shutil.rmtree(d, ignore_errors=True)


def base_row(task: dict) -> dict:
    """The columns every row has, before the run is flown."""
    cfg = task["config"]
    row = {"run_id": task["run_id"], "index": task["index"], "label": task["label"],
           "scenario": cfg.get("scenario_name", ""), "controller_type": cfg["controller"]["controller"]["type"],
           "mode": cfg["mode"], "transport": cfg["transport"], "status": "error", "error": "", "wall_s": None,
           "worker": "", "config_json": canonical_json(cfg)}
    for name, v in task["factors"].items():
        row[f"factor.{name}"] = _column(name, v)
    return row


def _column(name, v):
    if name == "controller":
        return v["label"] or v["controller"]
    if name == "variant":
        return v["label"]
    return json.dumps(v) if isinstance(v, (list, dict)) else v


def error_row(task: dict, exc: BaseException, wall_s=None) -> dict:
    """The row of a run that raised (or whose worker died too often)."""
    row = base_row(task)
    row.update(status="error", error=f"{type(exc).__name__}: {exc}", wall_s=wall_s)
    return row


def _worker_name() -> str:
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        return "local"


def run_chunk(tasks_json: str, max_lost_s: float = 0.1) -> list:
    """Fly several runs (a JSON list of ``Run.task()``: one string, which Dask passes as it is
    instead of walking every key of every configuration) and return their rows, in order."""
    return [run_task(task, max_lost_s) for task in json.loads(tasks_json)]


def run_task(task: dict, max_lost_s: float = 0.1) -> dict:
    """Fly one run (``Run.task()`` of ``sitl.campaign.factors``) and return its results row."""
    t0 = time.perf_counter()
    try:
        row = base_row(task)
        row["worker"] = _worker_name()
        cfg = task["config"]
        if cfg["mode"] == "tune":
            sc, ctrl, ks = config_objects(cfg)
            t = cfg["tune"]
            d = Path(tempfile.mkdtemp(prefix="sitl-tune-")) if cfg["transport"] == "mavlink" else None
            fly_fn = None if d is None else (lambda _sc, _ctrl, k: mavlink_flight_data(cfg, k, d))
            try:
                res = tune_gains(sc, ctrl, ks, channels=parse_channels(t["channels"]), max_lost_s=t["max_lost_s"],
                                 tolerance=t["tolerance"], margin=t["margin"], max_flights=t["max_flights"],
                                 floor_fraction=t["floor_fraction"], fly_fn=fly_fn)
            finally:
                if d is not None:
                    shutil.rmtree(d, ignore_errors=True)
            row.update(tune_row(res))
            row["status"] = "ok"                      # tune.held says whether gains were found
        else:
            m = fly_metrics(cfg)
            row.update(flatten(m))
            row["sliding_held"] = sliding_held(m, max_lost_s)
            row["status"] = "crashed" if m["crashed"] else "ok"
    except Exception as exc:                      # recorded, never stops the campaign
        return error_row(task, exc, time.perf_counter() - t0) | {"worker": _worker_name()}
    row["wall_s"] = time.perf_counter() - t0
    return row
