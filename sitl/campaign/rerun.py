"""``sitl campaign rerun DIR RUN_ID``: one stored run flown again, alone, in this process.

The run's resolved configuration is stored with its row (``config_json``), so the flight is the
same one (the in-process runner is deterministic); its history, metrics and figures are written
to ``DIR/rerun/<run id>/`` (or ``--out``), and the metrics are compared with the stored row. A
MAVLink run is flown again in process (the same configuration, without the emulated sensors and
link); a gains-search run is flown with the gains it found.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from flightstack.schema import ParamError
from tools.figures import write_figures
from tools.flightdata import save_flight_data
from tools.metrics import flight_metrics, summary_text

from sitl.campaign.results import ResultStore, flatten
from sitl.campaign.runs import fly_config

__all__ = ["rerun", "find_row", "IGNORED_COLUMNS"]

#: columns that differ between two flights of the same run (the machine's speed)
IGNORED_COLUMNS = ("real_time_factor",)


def find_row(store: ResultStore, run_id: str) -> dict:
    """The stored row of ``run_id`` (or of the one id it starts); ParamError otherwise."""
    ids = store.run_ids()
    if not ids:
        raise ParamError(str(store.dir), "<folder>", "a campaign folder with stored runs", "no results")
    hits = [run_id] if run_id in ids else [i for i in ids if i.startswith(run_id)]
    if len(hits) != 1:
        raise ParamError(str(store.dir), "RUN_ID", "the id (or the start of one id) of a stored run",
                         f"{run_id} ({'no run' if not hits else f'{len(hits)} runs'})")
    return store.rows_of(hits)[0]


def rerun(out_dir, run_id: str, dest=None, figures: bool = True, echo=print) -> Path:
    """Fly stored run ``run_id`` of campaign folder ``out_dir`` again (module docstring)."""
    out = Path(out_dir)
    row = find_row(ResultStore(out), run_id)
    cfg = json.loads(row["config_json"])
    if cfg["mode"] == "tune":
        if not row.get("tune.held"):
            raise ParamError(str(out / "results"), row["run_id"], "a gains search that found its gains",
                             "not found")
        cfg["ks"] = [row[f"tune.ks.{c}"] for c in ("p", "q", "r", "T")]
    cfg["mode"] = "fly"
    dest = Path(dest or out / "rerun" / row["run_id"])
    dest.mkdir(parents=True, exist_ok=True)
    h = fly_config(cfg)
    m = flight_metrics(h)
    m["run_id"] = row["run_id"]
    m["label"] = row["label"]
    save_flight_data(dest / "history.npz", h)
    (dest / "metrics.json").write_text(json.dumps(m, indent=2))
    (dest / "config.json").write_text(json.dumps(cfg, indent=2))
    if figures:
        write_figures([h], dest, f"run {row['run_id']}: {row['label']} ({m['scenario']})", [row["label"]])
    echo(summary_text(m))
    if cfg["transport"] == "inprocess" and row.get("mode") == "fly" and row["status"] != "error":
        diff = _differences(row, flatten({k: v for k, v in m.items() if k not in ("run_id", "label")}))
        echo("metrics as stored" if not diff else "differs from the stored row: " + ", ".join(diff))
    echo(f"wrote {dest}/ (history.npz, metrics.json, config.json{', figures' if figures else ''})")
    return dest


def _differences(row: dict, flat: dict) -> list:
    out = []
    for k, v in flat.items():
        if k in IGNORED_COLUMNS or k not in row:
            continue
        a = row[k]
        same = (a == v) or (isinstance(a, float) and isinstance(v, float) and math.isnan(a) and math.isnan(v))
        if not same:
            out.append(f"{k} {a!r} -> {v!r}")
    return out
