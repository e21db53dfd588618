"""Benchmark: a campaign of 200 runs of 10 s on a local Dask cluster (``sitl campaign``).

Run: ``python benchmarks/bench_campaign.py [--runs 200] [--duration-s 10] [--workers N]``.

The runs: the Sec. 4 flight (``sim_fault50``: gusts, I_bar = 0.7 I, rotor 3 fault at 5 s)
shortened to ``--duration-s``, INDI-SMC/SMDO, the fault's severity drawn at random (so every run
is a different one). Measured in the same benchmark run:

- **single-run real-time factor**: ``--single`` runs flown one after the other in this process
  through the task a worker runs (``sitl.campaign.runs.run_task``: validation, flight, metrics,
  row), simulated seconds over wall seconds (and, for reference, the flight loop's own factor,
  compilation excluded);
- **campaign**: a ``LocalCluster`` of ``--workers`` single-threaded worker processes, warmed up
  (imports and numba's cache loaded on every worker), then ``sitl campaign`` on it
  (``run_campaign(..., scheduler=ADDRESS)``: submission in bounded batches, rows to Parquet),
  timed from start to the last row stored; **throughput** in simulated seconds per wall-clock
  second; **per-run overhead** = ``workers x wall / runs`` minus the single run's wall time;
  **scaling efficiency** = throughput / (workers x single-run real-time factor) (issue target:
  at least 0.85 with 2 workers);
- **peak memory** (resident set) of every worker and of this client;
- the time a 10,000-run campaign of 12 s flights would take at this throughput.
"""
from __future__ import annotations

import argparse
import json
import logging
import resource
import sys
import tempfile
import time
from pathlib import Path

import yaml

from sitl.campaign.engine import default_workers, run_campaign
from sitl.campaign.factors import Plan
from sitl.campaign.runs import run_task
from sitl.campaign.schema import load_campaign


def _campaign(path: Path, runs: int, duration_s: float) -> Path:
    spec = {"campaign": {"description": "benchmark", "scenario": "sim_fault50", "controller": "indi_smc",
                         "seed": 0, "samples": runs, "worst_count": 0},
            "overrides": {"scenario": {"scenario": {"duration_s": duration_s},
                                       "faults": [{"rotor": 3, "effectiveness": 0.5,
                                                   "time_s": min(5.0, duration_s / 2)}]}},
            "factors": {"fault_mu": {"distribution": "uniform", "low": 0.5, "high": 1.0}}}
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0     # Linux: kB


def _warm(duration_s: float = 0.05) -> float:
    """On a worker: import everything and load the kernels (a short flight)."""
    from flightstack.config import load_controller
    from sitl.config import load_scenario
    from sitl.inprocess import fly
    sc = load_scenario("sim_fault50")
    sc.data["scenario"]["duration_s"] = duration_s
    fly(sc, load_controller("indi_smc"))
    return _peak_rss_mb()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--duration-s", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument("--single", type=int, default=5, help="runs flown alone for the single-run factor")
    ap.add_argument("--chunk", type=int, help="runs per Dask task (default: the campaign engine's)")
    args = ap.parse_args(argv)
    from distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        f = _campaign(Path(tmp) / "bench.yaml", args.runs, args.duration_s)
        plan = Plan(load_campaign(f))
        thr = plan.camp["campaign"]["sliding_held_max_lost_s"]
        _warm()
        sim = wall = loop = 0.0
        for i in range(min(args.single, len(plan))):
            t0 = time.perf_counter()
            row = run_task(plan.run(i).task(), thr)
            wall += time.perf_counter() - t0
            if row["status"] == "error":
                raise RuntimeError(row["error"])
            sim += row["simulated_s"]
            loop += row["simulated_s"] / row["real_time_factor"]
        rtf_single, t_single = sim / wall, wall / min(args.single, len(plan))
        print(f"single run ({args.duration_s:g} s flight, {min(args.single, len(plan))} flown alone through the "
              f"campaign task): real-time factor {rtf_single:.1f}x ({t_single * 1e3:.1f} ms per run; flight loop "
              f"alone {sim / loop:.1f}x)")

        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
        try:
            client.run(_warm)
            out = Path(tmp) / "out"
            t0 = time.perf_counter()
            rc = run_campaign(f, out, scheduler=cluster.scheduler_address, figures=False, progress=False,
                              chunk=args.chunk, echo=lambda *a, **k: None)
            t_campaign = time.perf_counter() - t0
            mem = client.run(_peak_rss_mb)
        finally:
            client.close()
            cluster.close()
        if rc != 0:
            raise RuntimeError(f"campaign exit status {rc}")
        from sitl.campaign.results import ResultStore
        rows, _ = ResultStore(out).read()
        bad = [r for r in rows if r["status"] == "error"]
        if len(rows) != args.runs or bad:
            raise RuntimeError(f"{len(rows)} rows of {args.runs}, {len(bad)} errors: {bad[:1]}")
        sim_total = sum(r["simulated_s"] for r in rows)
        throughput = sim_total / t_campaign
        overhead = args.workers * t_campaign / args.runs - t_single
        task_mean = sum(r["wall_s"] for r in rows) / len(rows)
        eff = throughput / (args.workers * rtf_single)
        print(f"campaign: {args.runs} runs of {args.duration_s:g} s on {args.workers} workers in {t_campaign:.1f} s: "
              f"throughput {throughput:.1f} simulated s per wall s")
        print(f"per-run overhead {overhead * 1e3:.1f} ms (workers x wall / runs - single run); a run on a worker "
              f"took {task_mean * 1e3:.1f} ms against {t_single * 1e3:.1f} ms alone")
        print(f"scaling efficiency {eff:.2f} = throughput / ({args.workers} workers x {rtf_single:.1f}x)")
        print("peak memory per worker: " + ", ".join(f"{v:.0f} MB" for v in mem.values())
              + f"; client {_peak_rss_mb():.0f} MB")
        print(f"a 10,000-run campaign of 12 s flights at this throughput: {10000 * 12.0 / throughput / 3600:.2f} h")
        print(json.dumps({"runs": args.runs, "duration_s": args.duration_s, "workers": args.workers,
                          "single_rtf": rtf_single, "throughput": throughput, "overhead_s": overhead,
                          "efficiency": eff, "worker_peak_rss_mb": list(mem.values()),
                          "campaign_wall_s": t_campaign}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
