"""``sitl campaign FILE``: every run of a campaign on a Dask cluster, rows stored as they arrive.

- **Cluster.** A ``LocalCluster`` started and stopped here (one single-threaded worker process
  per core, ``--workers N``), or an existing scheduler (``--scheduler tcp://HOST:PORT``, workers
  started with ``dask worker`` where the project is installed). The numeric kernels are compiled
  (or loaded from numba's cache) once here before a local cluster starts, so its workers load
  them from the cache instead of each compiling them.
- **Bounded submission.** At most ``window`` runs are in flight (submitted, not yet stored); each
  result that arrives (``as_completed``) is stored (``sitl.campaign.results``) and the next run
  submitted, so the client holds neither all the futures nor all the rows. A task returns its
  row only, never its history. Each task's key is ``run-<run id>``.
- **Resume.** The runs already stored in ``DIR`` (by run id) are skipped.
- **Failures.** A run that raises is a row with status ``error``; a worker that dies mid-run has
  its runs flown elsewhere by Dask (``distributed.scheduler.allowed-failures``), a run whose
  workers died that many times is an ``error`` row; no run is stored twice.
- **Ctrl-C** (or SIGTERM): pending runs are cancelled, every finished run is stored, the cluster
  is closed and the command exits with status 130.
- **At the end** the summary and figures are written (``sitl.campaign.report``) and the worst
  runs by ``campaign.worst_metric`` are flown again in this process, their history, metrics and
  figures kept in ``DIR/worst/<run id>/`` (flying them again is deterministic and needs no
  shared file system between the workers and ``DIR``).
"""
from __future__ import annotations

import contextlib
import itertools
import json
import logging
import os
import signal
import sys
import threading
from pathlib import Path

from flightstack.schema import ParamError

from sitl.campaign.factors import Plan, jsonable
from sitl.campaign.report import write_report, worst_rows
from sitl.campaign.results import FolderLock, ResultStore
from sitl.campaign.rerun import rerun
from sitl.campaign.runs import error_row, fly_config, run_chunk
from sitl.campaign.schema import load_campaign

__all__ = ["run_campaign", "campaign_meta", "ALLOWED_FAILURES", "SCHEDULER_CONNECT_TIMEOUT_S", "IN_PROCESS_CHUNK", "default_workers"]

SCHEDULER_CONNECT_TIMEOUT_S = 5   #: how long a ``--scheduler`` that does not answer is waited for

ALLOWED_FAILURES = 3          #: worker deaths a run may see before it is recorded as an error

IN_PROCESS_CHUNK = 8      #: in-process flights per Dask task by default (``--chunk``); one search or MAVLink run


def default_workers() -> int:
    """One worker per core this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def campaign_meta(camp: dict, total: int) -> dict:
    """What each part file records of its campaign (``sitl.campaign.results``)."""
    factors = {n: {"kind": kind, "values" if kind == "grid" else "distribution": v}
               for n, (kind, v) in camp["factors"].items()}
    return {"name": camp["name"], "file": camp["_file"], "campaign": jsonable(camp["campaign"]),
            "tune": camp["tune"], "factors": factors, "total_runs": total}


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None, echo):
    """A Dask client: on the given scheduler, or on a LocalCluster started and closed here."""
    import dask
    from distributed import Client, LocalCluster
    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{SCHEDULER_CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParamError("--scheduler", "ADDRESS", "the address of a running Dask scheduler, tcp://HOST:PORT",
                             f"{scheduler} ({exc})") from None
        try:
            yield client
        finally:
            client.close()
        return
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.ERROR)
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
            cluster.close()


def _dashboard(client) -> str | None:
    try:
        if "dashboard" in client.scheduler_info().get("services", {}):
            return client.dashboard_link
    except Exception:
        pass
    return None


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def run_campaign(file, out=None, workers: int | None = None, scheduler: str | None = None, figures: bool = True,
                 limit: int | None = None, flush_rows: int = 64, window: int | None = None, progress: bool = True,
                 chunk: int | None = None, echo=print) -> int:
    """Fly the runs of campaign ``file`` not yet stored in ``out`` (module docstring).

    Returns the exit status: 0, or 130 when interrupted (everything finished is stored).
    """
    camp = load_campaign(file)
    plan = Plan(camp)
    total = len(plan) if limit is None else min(limit, len(plan))
    out = Path(out or f"runs/campaigns/{camp['name']}")
    out.mkdir(parents=True, exist_ok=True)
    with FolderLock(out):                # one writer per folder: a second client is refused here
        return _run_locked(camp, plan, total, out, workers, scheduler, figures, flush_rows, window, progress,
                           chunk, echo)


def _run_locked(camp, plan, total, out, workers, scheduler, figures, flush_rows, window, progress, chunk,
                echo) -> int:
    store = ResultStore(out)
    meta = campaign_meta(camp, total)
    (out / "campaign.yaml").write_text(f"# {camp['_file']}, as flown by the latest session\n"
                                       + Path(camp["_file"]).read_text())
    recovered = store.recover(meta)
    stored = store.run_ids()
    todo, seen, dup = [], set(), 0
    for i in range(total):
        rid = plan.run(i).run_id
        if rid in seen:
            dup += 1
        elif rid not in stored:
            todo.append(i)
        seen.add(rid)
    n_stored = len(seen & stored)
    echo(f"campaign {camp['name']}: {total} runs" + (f" (of {len(plan)}: --limit)" if total < len(plan) else "")
         + (f", {dup} repeating a configuration flown once" if dup else "")
         + f"; {n_stored} stored in {out}" + (f" ({recovered} recovered from an interrupted session)" if recovered else "")
         + f"; {len(todo)} to fly")
    status = 0
    if todo:
        if chunk is None:                # a Dask task flies several short in-process flights (they share
            c = camp["campaign"]         # its overhead); a gains search or a MAVLink run is one task
            chunk = IN_PROCESS_CHUNK if c["transport"] == "inprocess" and c["mode"] == "fly" else 1
        status = _fly(plan, todo, store.writer(meta, flush_rows), workers or default_workers(), scheduler, window,
                      chunk, total, total - len(todo) - dup, progress, echo)
    if status == 0 and camp["campaign"]["mode"] == "fly" and camp["campaign"]["worst_count"] > 0:
        _worst(out, camp, figures, echo)
    if status == 0:
        summary = write_report(out, figures=figures)
        echo(f"wrote {summary}")
    return status


def _warm_up(plan: Plan, i: int) -> None:
    """Compile (or load) the flight's kernels in this process once: the local workers then find
    them in numba's cache."""
    cfg = json.loads(json.dumps(plan.run(i).config))
    cfg["scenario"]["scenario"]["duration_s"] = 0.02
    cfg["mode"] = "fly"
    with contextlib.suppress(Exception):
        fly_config(cfg)


def _fly(plan, todo, writer, workers, scheduler, window, chunk, total, initial, progress, echo) -> int:
    from distributed import as_completed
    from tqdm import tqdm
    if not scheduler and plan.camp["campaign"]["transport"] == "inprocess":
        _warm_up(plan, todo[0])
    thr = plan.camp["campaign"]["sliding_held_max_lost_s"]
    main_thread = threading.current_thread() is threading.main_thread()
    old_term = signal.signal(signal.SIGTERM, _raise_interrupt) if main_thread else None   # as Ctrl-C
    if main_thread and hasattr(signal, "pthread_sigmask"):        # a parent that held them back must not
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})   # keep Ctrl-C from us
    live, counts = {}, {"crashed": 0, "error": 0, "flown": 0}
    bar = None
    try:
        with _client(workers, scheduler, echo) as client:
            n_workers = len(client.scheduler_info().get("workers", {})) or workers
            window = window or max(2 * n_workers * chunk, 8)     # runs: two tasks per worker
            link = _dashboard(client)
            where = f" on {scheduler}" if scheduler else " (local cluster)"
            echo(f"Dask: {n_workers} workers{where}" + (f"; dashboard {link}" if link else ""))
            bar = tqdm(total=total, initial=initial, unit="run", disable=not progress, file=sys.stderr,
                       dynamic_ncols=True, smoothing=0.1)
            pending = iter(todo)
            left = [len(todo)]
            ac = as_completed()

            def submit_next() -> bool:
                # chunks shrink towards the end, so that no worker idles long while another
                # finishes the last one
                n = max(1, min(chunk, left[0] // (2 * n_workers)))
                tasks = [plan.run(i).task() for i in itertools.islice(pending, n)]
                left[0] -= len(tasks)
                if not tasks:
                    return False
                key = f"runs-{tasks[0]['run_id']}-{len(tasks)}"
                f = client.submit(run_chunk, json.dumps(tasks), thr, key=key, pure=False)
                live[f.key] = (f, tasks)
                ac.add(f)
                return True

            for _ in range(max(1, window // chunk)):
                if not submit_next():
                    break
            try:
                for f in ac:
                    _, tasks = live.pop(f.key)
                    for row in _results(f, tasks):
                        _store(writer, row, counts, bar)
                    f.release()
                    submit_next()
            except KeyboardInterrupt:
                finished = [(f, t) for f, t in live.values() if f.status == "finished"]
                client.cancel([f for f, _ in live.values() if f.status != "finished"])
                for f, tasks in finished:
                    with contextlib.suppress(Exception):
                        for row in f.result(timeout=5):
                            _store(writer, row, counts, bar)
                raise
    except KeyboardInterrupt:
        writer.close()
        if bar is not None:
            bar.close()
        print(f"sitl: campaign interrupted: {counts['flown']} runs flown and stored in this session, "
              f"{len(writer.stored)} stored in all; run the same command again to fly the rest", file=sys.stderr)
        return 130
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, old_term)
    writer.close()
    bar.close()
    echo(f"flown {counts['flown']} runs: {counts['flown'] - counts['crashed'] - counts['error']} ok, "
         f"{counts['crashed']} crashed, {counts['error']} errors")
    return 0


def _results(f, tasks) -> list:
    """The rows of a finished chunk; an error row per run when the chunk could not run (e.g. its
    workers kept dying)."""
    try:
        return f.result()
    except Exception as exc:
        return [error_row(task, exc) for task in tasks]


def _store(writer, row, counts, bar) -> None:
    if writer.add(row):
        counts["flown"] += 1
        counts["crashed"] += row["status"] == "crashed"
        counts["error"] += row["status"] == "error"
        bar.update(1)
        bar.set_postfix_str(f"crashed {counts['crashed']}, errors {counts['error']}", refresh=False)


def _worst(out: Path, camp: dict, figures: bool, echo) -> None:
    """Fly the worst runs again here, keeping their history, metrics and figures."""
    rows, _ = ResultStore(out).read(with_config=False)
    c = camp["campaign"]
    for r in worst_rows(rows, c["worst_metric"], c["worst_count"], c["worst_largest"]):
        d = out / "worst" / r["run_id"]
        if (d / "metrics.json").exists():
            continue
        rerun(out, r["run_id"], d, figures=figures, echo=lambda *a, **k: None)
    echo(f"worst {c['worst_count']} runs by {c['worst_metric']}: {out / 'worst'}/")
