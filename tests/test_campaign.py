"""``sitl campaign`` (``sitl.campaign``): plans, refusals, the engine on Dask, resume, failures.

The campaign of the engine tests is small: 12 runs of a 2 s Sec. 4 flight (fault at 1 s), two
controllers x two severities x three control rates, one of which (300 Hz: not a divisor of the
2000 Hz plant rate) makes every run that uses it fail when it is flown: those runs must be rows
with status ``error`` and the loader's message. Flights are deterministic, so the same campaign
on a local cluster and on a ``dask scheduler`` with two ``dask worker`` processes (started here
on 127.0.0.1) must give the same rows, column for column, but for the machine's speed (wall
time, real-time factor) and the worker's name.

Every test acts on records written (part files, the scheduler's task states), never on wall
time; the waits poll a record and fail with a message if a process dies.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from sitl.campaign.engine import run_campaign
from sitl.campaign.factors import Plan, run_id
from sitl.campaign.rerun import rerun
from sitl.campaign.results import ResultStore, flatten
from sitl.campaign.schema import load_campaign
from sitl.cli import main as sitl_main

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable
DASK = str(Path(PY).with_name("dask"))
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
SPEED_COLUMNS = {"wall_s", "worker", "real_time_factor"}         # the machine's speed, who flew it
NDI50 = {"controller": "ndi_smc", "ks": [150.0, 90.0, 5.0, 12.0], "label": "NDI-SMC/SMDO 50 %"}

SMALL = {
    "campaign": {"description": "test: 12 short runs, 4 of which fail", "scenario": "sim_fault50", "worst_count": 1},
    "overrides": {"scenario": {"scenario": {"duration_s": 2.0},
                               "faults": [{"rotor": 3, "effectiveness": 0.5, "time_s": 1.0}]}},
    "factors": {"fault_mu": [0.5, 0.8], "control_rate_hz": [500.0, 250.0, 300.0],
                "controller": ["indi_smc", NDI50]},
}


def _write(path: Path, spec: dict) -> Path:
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def _long(n_mu: int, duration_s: float) -> dict:
    """``n_mu`` runs of ``duration_s`` (INDI-SMC/SMDO, rotor 3 fault at 1 s)."""
    return {"campaign": {"scenario": "sim_fault50", "worst_count": 0},
            "overrides": {"scenario": {"scenario": {"duration_s": duration_s},
                                       "faults": [{"rotor": 3, "effectiveness": 0.9, "time_s": 1.0}]}},
            "factors": {"fault_mu": [round(0.95 - 0.01 * i, 2) for i in range(n_mu)]}}


def _quiet(*a, **k):
    pass


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def _assert_same_rows(rows_a: list, rows_b: list) -> None:
    a = {r["run_id"]: r for r in rows_a}
    b = {r["run_id"]: r for r in rows_b}
    assert set(a) == set(b)
    for rid in a:
        keys = (set(a[rid]) | set(b[rid])) - SPEED_COLUMNS
        diff = [k for k in keys if not _same(a[rid].get(k), b[rid].get(k))]
        assert not diff, (rid, {k: (a[rid].get(k), b[rid].get(k)) for k in diff})


def _raw_ids(out: Path) -> list:
    """Every run id in every part file, duplicates included."""
    ids = []
    for p in ResultStore(out).parts():
        ids += pq.read_table(p, columns=["run_id"]).column("run_id").to_pylist()
    return ids


def _wait_for_part(out: Path, proc: subprocess.Popen) -> None:
    """Until the campaign process has written a part file (it must still be running)."""
    while not ResultStore(out).parts():
        if proc.poll() is not None:
            pytest.fail(f"the campaign ended (rc {proc.returncode}) before writing a part file: "
                        f"{proc.stdout.read() if proc.stdout else ''}")
        time.sleep(0.02)


def _campaign_process(args: list, **kw) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", "sitl.cli", "campaign"] + [str(a) for a in args]
                            + ["--no-figures", "--no-progress"], cwd=ROOT, env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, **kw)


# ------------------------------------------------------------------------------------------- plans
def test_plan_is_the_same_for_the_same_file_and_varies_the_first_factor_slowest(tmp_path):
    f = _write(tmp_path / "c.yaml", SMALL)
    p1, p2 = Plan(load_campaign(f)), Plan(load_campaign(f))
    assert len(p1) == 12
    runs = [p1.run(i) for i in range(len(p1))]
    assert [r.run_id for r in runs] == [p2.run(i).run_id for i in range(len(p2))]
    assert len({r.run_id for r in runs}) == 12
    assert [r.factors["fault_mu"] for r in runs] == [0.5] * 6 + [0.8] * 6
    assert [r.label for r in runs[:2]] == ["indi_smc", "NDI-SMC/SMDO 50 %"]
    for r in runs:                      # the id is the hash of the resolved configuration
        assert run_id(json.loads(json.dumps(r.config))) == r.run_id
        S = r.config["scenario"]
        assert S["scenario"]["duration_s"] == 2.0 and S["scenario"]["control_rate_hz"] == r.factors["control_rate_hz"]
        assert S["faults"] == [{"rotor": 3, "effectiveness": r.factors["fault_mu"], "time_s": 1.0}]
        assert r.config["ks"] == (None if r.label == "indi_smc" else NDI50["ks"])
    # the same configuration spelt differently is the same run
    g = _write(tmp_path / "g.yaml", dict(SMALL, factors={"fault_mu": {"start": 0.5, "stop": 0.8, "step": 0.3},
                                                         "control_rate_hz": [500.0, 250.0, 300.0],
                                                         "controller": ["indi_smc", NDI50]}))
    assert [Plan(load_campaign(g)).run(i).run_id for i in range(12)] == [r.run_id for r in runs]


def test_random_factors_are_seeded_bounded_and_shared_by_the_grid(tmp_path):
    spec = {"campaign": {"scenario": "sim_nofault", "seed": 7, "samples": 50},
            "factors": {"fault_mu": {"distribution": "uniform", "low": 0.2, "high": 0.9},
                        "inertia_scale": {"distribution": "loguniform", "low": 0.5, "high": 2.0},
                        "fault_rotor": {"distribution": "integers", "low": 1, "high": 4},
                        "seed": {"distribution": "choice", "values": [3, 5]},
                        "controller": ["indi_smc", "indi"]}}
    plan = Plan(load_campaign(_write(tmp_path / "mc.yaml", spec)))
    assert len(plan) == 100
    runs = [plan.run(i) for i in range(100)]
    again = Plan(load_campaign(tmp_path / "mc.yaml"))
    assert [r.run_id for r in runs] == [again.run(i).run_id for i in range(100)]
    for a, b in zip(runs[0::2], runs[1::2]):        # each random case flown by both controllers
        assert {k: v for k, v in a.factors.items() if k != "controller"} == \
               {k: v for k, v in b.factors.items() if k != "controller"}
        assert (a.label, b.label) == ("indi_smc", "indi")
    f = [r.factors for r in runs]
    assert all(0.2 <= x["fault_mu"] <= 0.9 and 0.5 <= x["inertia_scale"] <= 2.0 for x in f)
    assert {x["fault_rotor"] for x in f} == {1, 2, 3, 4} and {x["seed"] for x in f} == {3, 5}
    r = runs[0]                         # no base fault: the template (rotor 3 at 5 s) with the drawn values
    assert r.config["scenario"]["faults"] == [{"rotor": r.factors["fault_rotor"],
                                               "effectiveness": r.factors["fault_mu"], "time_s": 5.0}]
    assert r.config["scenario"]["model_uncertainty"]["inertia_scale"] == r.factors["inertia_scale"]
    assert r.config["scenario"]["scenario"]["seed"] == r.factors["seed"]


def test_wind_factors_land_where_documented(tmp_path):
    spec = {"campaign": {"scenario": "sim_fault50"},
            "factors": {"gust_peak_m_s": 2.0, "gust_delay_s": 0.5, "gust_direction_deg": 90.0,
                        "wind_speed_m_s": 2.0, "wind_direction_deg": 180.0, "dryden_sigma_m_s": 0.4,
                        "fault_rotors": [[1, 2]], "fault_time_s": 4.0, "washout_cutoff_hz": 15.0,
                        "ks": [1.0, 2.0, 3.0, 4.0]}}
    cfg = Plan(load_campaign(_write(tmp_path / "w.yaml", spec))).run(0).config
    w = cfg["scenario"]["wind"]
    gx, gy = [g for g in w["gusts"] if g["start_s"] == 2.5]   # the x gust (2 s + 0.5 s) turned 90 deg: along y
    assert (gx["axis"], gy["axis"]) == ("x", "y") and abs(gx["peak_m_s"]) < 1e-12 and gy["peak_m_s"] == 2.0
    hx, hy = [g for g in w["gusts"] if g["start_s"] == 6.5]   # the y gust turned 90 deg: along -x
    assert hx["peak_m_s"] == -2.0 and abs(hy["peak_m_s"]) < 1e-12
    assert w["constant_ned_m_s"][0] == -2.0 and abs(w["constant_ned_m_s"][1]) < 1e-12
    assert w["dryden"] == dict(w["dryden"], enabled=True, sigma_m_s=[0.4, 0.4, 0.2])
    assert cfg["scenario"]["faults"] == [{"rotor": 1, "effectiveness": 0.5, "time_s": 4.0},
                                         {"rotor": 2, "effectiveness": 0.5, "time_s": 4.0}]
    assert cfg["controller"]["estimation"]["washout_cutoff_hz"] == 15.0 and cfg["ks"] == [1.0, 2.0, 3.0, 4.0]


@pytest.mark.parametrize("rate_hz, multiple, plant_hz, cutoff_hz", [
    (100.0, 4, 2000.0, 4.0), (300.0, 4, 2100.0, 12.0), (500.0, 4, 2000.0, 20.0), (4000.0, 4, 16000.0, 160.0),
    (1000.0, 8, 8000.0, 40.0)])
def test_the_rate_factors_scale_the_plant_rate_and_the_washout_with_the_control_rate(tmp_path, rate_hz, multiple,
                                                                                      plant_hz, cutoff_hz):
    """sim_fault50's plant runs at 2 kHz: the plant rate is the smallest whole multiple of the control rate
    at least ``multiple`` times it and at least 2 kHz; the wash-out at 0.04 of the rate is the paper's 20 Hz
    at 500 Hz."""
    spec = {"campaign": {"scenario": "sim_fault50"},
            "factors": {"control_rate_hz": rate_hz, "plant_rate_multiple": multiple, "washout_cutoff_hz": 15.0,
                        "washout_cutoff_per_rate": 0.04}}
    cfg = Plan(load_campaign(_write(tmp_path / "r.yaml", spec))).run(0).config
    sc = cfg["scenario"]["scenario"]
    assert (sc["control_rate_hz"], sc["plant_rate_hz"]) == (rate_hz, plant_hz)
    assert (sc["plant_rate_hz"] / rate_hz).is_integer() and sc["plant_rate_hz"] / rate_hz >= multiple
    assert cfg["controller"]["estimation"]["washout_cutoff_hz"] == pytest.approx(cutoff_hz, rel=1e-12)


def test_the_shipped_campaigns_load_with_their_sizes():
    sizes = {"fault_envelope": 756, "monte_carlo": 3000, "sec4_gains": 6, "sec4_ablation": 630, "sec4_ablation_gains": 30}
    for name, n in sizes.items():
        plan = Plan(load_campaign(name))
        assert len(plan) == n, name
        ids = {plan.run(i).run_id for i in range(0, n, max(1, n // 60))}
        assert len(ids) == len(range(0, n, max(1, n // 60))), name
    plan = Plan(load_campaign("sec4_gains"))
    assert {(plan.run(i).config["scenario_name"], plan.run(i).config["controller"]["controller"]["type"])
            for i in range(6)} == {(s, c) for s in ("sim_nofault", "sim_fault25", "sim_fault50")
                                   for c in ("indi-smc", "ndi-smc")}


def test_the_rate_and_sec5_campaigns_load_with_their_sizes():
    """The 500 Hz runs of the fixed and the scaled wash-out are one configuration each (12 runs);
    every Sec. 5 run is over MAVLink with the emulated sensors."""
    sizes = {"sec4_rate": (252, 240), "sec4_rate_gains": (72, 72),
             "sec4_rate_gains_washout": (15, 15), "sec5_ablation": (144, 144),
             "sec5_ablation_rest": (64, 64), "sec5_severity": (4, 4), "sec5_yaw_gain": (8, 8), "sec5_gains": (4, 4)}
    for name, (n, distinct) in sizes.items():
        plan = Plan(load_campaign(name))
        assert len(plan) == n, name
        if name.startswith("sec4"):
            assert len({plan.run(i).run_id for i in range(n)}) == distinct, name
        else:
            runs = [plan.run(i) for i in range(0, n, max(1, n // 12))]
            assert len({r.run_id for r in runs}) == len(runs), name
            assert {r.config["transport"] for r in runs} == {"mavlink"}, name
            assert {r.config["scenario"]["scenario"]["control_rate_hz"] for r in runs} == {512.0}
    plan = Plan(load_campaign("sec4_rate_gains_washout"))      # the wash-out a fixed fraction of the rate
    cut = {(r.config["scenario"]["scenario"]["control_rate_hz"], r.config["controller"]["estimation"]["washout_cutoff_hz"])
           for r in (plan.run(i) for i in range(len(plan)))}
    assert cut == {(100.0, 4.0), (200.0, 8.0), (1000.0, 40.0), (2000.0, 80.0), (4000.0, 160.0)}


def test_the_second_sitting_of_the_sec5_ablation_is_its_last_64_runs():
    """sec5_ablation_rest flies the same configurations as the last 64 of sec5_ablation (the
    variants from "ESC telemetry absent" on), in the same order, so that the two sittings together
    are the 144-run grid and their rows are the same runs (the same run ids)."""
    whole, rest = Plan(load_campaign("sec5_ablation")), Plan(load_campaign("sec5_ablation_rest"))
    ids_whole = [whole.run(i).run_id for i in range(len(whole))]
    ids_rest = [rest.run(i).run_id for i in range(len(rest))]
    assert ids_rest == ids_whole[-64:]
    assert [rest.run(i).label for i in range(len(rest))] == [whole.run(i).label for i in range(80, 144)]


BAD = [
    ({"factors": {"fault_rotr": [1]}}, "factors.fault_rotr", "a known factor"),
    ({"factors": {"fault_mu": [0.5, 1.5]}}, "factors.fault_mu[1]", "a number in [0, 1]"),
    ({"factors": {"fault_mu": {"start": 0.0, "stop": 1.0, "step": 0.0}}}, "factors.fault_mu.step", "a number in"),
    ({"factors": {"fault_time_s": {"distribution": "normal", "low": 1, "high": 2}}, "campaign": {"samples": 3}},
     "factors.fault_time_s.distribution", "one of 'choice', 'uniform', 'loguniform'"),
    ({"factors": {"inertia_scale": {"distribution": "loguniform", "low": 0.0, "high": 1.0}},
      "campaign": {"samples": 3}}, "factors.inertia_scale.low", "a number in [0.01, 10]"),
    ({"factors": {"fault_mu": {"distribution": "uniform", "low": 0.1, "high": 0.9}}}, "campaign.samples",
     "the number of random draws"),
    ({"campaign": {"samples": 10}}, "campaign.samples", "no value without a distribution factor"),
    ({"campaign": {"scenario": "no_such_scenario"}}, "campaign.scenario", "a valid scenario name or path"),
    ({"factors": {"controller": ["indi_smc", "no_such_controller"]}}, "factors.controller[1]",
     "a valid controller name or path"),
    ({"factors": {"controller": [{"controller": "ndi_smc", "ks": [1, 2, 3]}]}}, "factors.controller[0].ks",
     "a list of numbers of shape (4,)"),
    ({"factors": {"ks": [[1.0, 2.0, 3.0]]}}, "factors.ks[0]", "a list of numbers of shape (4,)"),
    ({"overrides": {"scenario": {"scenario": {"duration_s": -1.0}}}}, "overrides.scenario.scenario.duration_s",
     "a number in [0.01, 3600]"),
    ({"overrides": {"controller": {"inner_loop": {"k_x": 1}}}}, "overrides.controller.inner_loop.k_x",
     "a known key"),
    ({"campaign": {"transport": "tcp"}}, "campaign.transport", "one of 'inprocess', 'mavlink'"),
    ({"campaign": {"scenario": None}}, "campaign.scenario", "a string"),
    ({"tune": {"channels": "p,x"}}, "tune.channels", "distinct channels of p, q, r, T"),
    ({"factors": {"fault_rotors": [[1, 1]]}}, "factors.fault_rotors[0]", "a list of distinct rotor numbers"),
]


@pytest.mark.parametrize("change, key, expected", BAD, ids=[b[1] for b in BAD])
def test_bad_campaign_file_refused_with_file_and_key(tmp_path, capsys, change, key, expected):
    spec = {"campaign": {"scenario": "sim_fault50"}, "factors": {"fault_mu": [0.5]}}
    for section, v in change.items():
        spec[section] = dict(spec.get(section, {}), **v) if section == "campaign" else v
    f = _write(tmp_path / "bad.yaml", spec)
    assert sitl_main(["campaign", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"sitl: error: {f}: key '{key}': expected {expected}"), err
    assert len(err.splitlines()) == 1 and not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------- engine on Dask
@pytest.fixture(scope="module")
def local_campaign(tmp_path_factory):
    """The small campaign flown on the default local cluster with 2 workers."""
    d = tmp_path_factory.mktemp("local")
    f = _write(d / "small.yaml", SMALL)
    out = d / "out"
    rc = run_campaign(f, out, workers=2, figures=False, progress=False, echo=_quiet)
    rows, meta = ResultStore(out).read()
    return f, out, rc, rows, meta


@pytest.mark.slow
def test_local_cluster_campaign_stores_every_run_once_with_errors_recorded(local_campaign):
    f, out, rc, rows, meta = local_campaign
    assert rc == 0 and len(rows) == 12 and sorted(_raw_ids(out)) == sorted(r["run_id"] for r in rows)
    plan = Plan(load_campaign(f))
    assert {r["run_id"] for r in rows} == {plan.run(i).run_id for i in range(12)}
    assert meta["name"] == "small" and meta["total_runs"] == 12
    for r in rows:
        assert r["run_id"] == run_id(json.loads(r["config_json"]))
        assert r["factor.controller"] == r["label"] and r["factor.fault_mu"] in (0.5, 0.8)
        if r["factor.control_rate_hz"] == 300.0:
            assert r["status"] == "error"
            assert "key 'scenario.plant_rate_hz': expected an integer multiple of control_rate_hz (300 Hz)" \
                in r["error"], r["error"]
        else:
            assert r["status"] in ("ok", "crashed") and r["error"] == "", r["error"]
            assert r["status"] == ("crashed" if r["crashed"] else "ok")
            assert r["simulated_s"] > 0 and r["wall_s"] > 0 and r["ks.p"] > 0
            assert isinstance(r["sliding_lost_s.p"], float) and isinstance(r["rms_error_deg.phi"], float)
    summary = (out / "summary.md").read_text()
    assert "12 runs stored of 12" in summary and "errors 4" in summary
    assert "key 'scenario.plant_rate_hz'" in summary
    worst = list((out / "worst").iterdir())
    assert len(worst) == 1 and (worst[0] / "history.npz").exists()
    # one run flown again alone: the same metrics as its row
    row = next(r for r in rows if r["status"] == "ok")
    d = rerun(out, row["run_id"][:8], out / "again", figures=True, echo=_quiet)
    assert (d / "tracking.png").stat().st_size > 0 and (d / "rotors.png").stat().st_size > 0
    again = flatten(json.loads((d / "metrics.json").read_text()))
    diff = [k for k, v in again.items() if k in row and k not in SPEED_COLUMNS and not _same(v, row[k])]
    assert not diff
    # started again: nothing flown twice, the rows as they were
    assert run_campaign(f, out, workers=2, figures=False, progress=False, echo=_quiet) == 0
    rows2, _ = ResultStore(out).read()
    _assert_same_rows(rows, rows2)
    assert [r["wall_s"] for r in rows2] == [r["wall_s"] for r in rows]
    assert sorted(_raw_ids(out)) == sorted(r["run_id"] for r in rows)
    # the report again, from the stored results alone
    (out / "summary.md").unlink()
    assert sitl_main(["campaign", "report", str(out), "--no-figures"]) == 0
    assert (out / "summary.md").read_text() == summary


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A ``dask scheduler`` and two single-threaded ``dask worker`` processes on 127.0.0.1 (no
    nanny: a killed worker stays dead); yields (address, {name: Popen}, {name: address}, client)."""
    from distributed import Client
    d = tmp_path_factory.mktemp("dask")
    sf = d / "scheduler.json"
    logs = open(d / "dask.log", "w")
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sf)], cwd=d, env=ENV, stdout=logs, stderr=subprocess.STDOUT)]
    while not sf.exists():                      # the scheduler writes its address when it listens
        if procs[0].poll() is not None:
            pytest.fail(f"dask scheduler exited: {(d / 'dask.log').read_text()}")
        time.sleep(0.02)
    workers = {}
    for name in ("wA", "wB"):
        workers[name] = subprocess.Popen([DASK, "worker", "--scheduler-file", str(sf), "--nthreads", "1",
                                          "--no-nanny", "--no-dashboard", "--name", name, "--death-timeout", "60"],
                                         cwd=ROOT, env=ENV, stdout=logs, stderr=subprocess.STDOUT)
        procs.append(workers[name])
    client = Client(scheduler_file=str(sf), timeout="60s")
    try:
        client.wait_for_workers(2, timeout=120)
        names = {w["name"]: addr for addr, w in client.scheduler_info()["workers"].items()}
        yield client.scheduler.address, workers, names, client
    finally:
        client.close()
        for p in procs:             # test processes, nothing to keep: no graceful shutdown
            if p.poll() is None:
                p.kill()
            p.wait()
        logs.close()


@pytest.mark.slow
def test_scheduler_campaign_gives_the_same_rows(local_campaign, dask_cluster, tmp_path):
    f, _, _, rows_local, _ = local_campaign
    address, _, names, _ = dask_cluster
    out = tmp_path / "remote"
    assert run_campaign(f, out, scheduler=address, figures=False, progress=False, echo=_quiet) == 0
    rows, _ = ResultStore(out).read()
    assert len(rows) == 12
    _assert_same_rows(rows_local, rows)
    assert {r["worker"] for r in rows if r["status"] != "error"} <= set(names.values())


@pytest.mark.slow
def test_resume_after_the_campaign_is_killed(dask_cluster, tmp_path):
    """SIGKILL of the campaign process once a part file exists; started again, it flies the
    rest: every run once, the runs stored before the kill not flown again."""
    address = dask_cluster[0]
    f = _write(tmp_path / "long.yaml", _long(16, 6.0))
    out = tmp_path / "out"
    proc = _campaign_process([f, "--out", out, "--scheduler", address, "--flush-rows", 2])
    _wait_for_part(out, proc)
    proc.kill()
    proc.communicate()
    before, _ = ResultStore(out).read()
    assert 2 <= len(before) < 16
    assert len(_raw_ids(out)) == len(set(_raw_ids(out)))
    assert run_campaign(f, out, scheduler=address, figures=False, progress=False, echo=_quiet) == 0
    rows, _ = ResultStore(out).read()
    assert len(rows) == 16 and len({r["run_id"] for r in rows}) == 16
    assert sorted(_raw_ids(out)) == sorted(r["run_id"] for r in rows)
    assert all(r["status"] == "ok" for r in rows)
    kept = {r["run_id"]: r for r in rows}
    assert all(kept[r["run_id"]]["wall_s"] == r["wall_s"] for r in before)      # not flown again


def _as_from_a_terminal() -> None:
    """The child's SIGINT as a shell in a terminal starts a command: default and not blocked
    (whatever the test process's own state after the tests before: in the whole suite the child
    once flew on through the signal, alone it never did)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_resume_completes(dask_cluster, tmp_path):
    """SIGINT to the campaign's whole process group (a terminal's Ctrl-C reaches its local
    workers too): exit status 130 with a message, every finished run stored once. The runs are
    60 s flights (about 1 s each here): the signal comes at the first stored run, and the other
    eleven take seconds on a machine twice as fast (with 6 s flights an idle machine had flown
    all twelve before the signal was handled)."""
    f = _write(tmp_path / "long.yaml", _long(12, 60.0))
    out = tmp_path / "out"
    proc = _campaign_process([f, "--out", out, "--workers", 2, "--flush-rows", 1, "--chunk", 1], start_new_session=True,
                             preexec_fn=_as_from_a_terminal)
    _wait_for_part(out, proc)
    os.killpg(proc.pid, signal.SIGINT)
    text, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, text
    assert "sitl: campaign interrupted:" in text and "run the same command again" in text
    before, _ = ResultStore(out).read()
    assert 1 <= len(before) < 12 and not ResultStore(out).journals()
    assert len(_raw_ids(out)) == len(set(_raw_ids(out))) == len(before)
    assert run_campaign(f, out, scheduler=dask_cluster[0], figures=False, progress=False, echo=_quiet) == 0
    rows, _ = ResultStore(out).read()
    assert len(rows) == 12 == len(set(_raw_ids(out))) == len(_raw_ids(out))


@pytest.mark.slow
def test_a_worker_killed_mid_run_loses_no_run(dask_cluster, tmp_path):
    """SIGKILL of worker wA while it flies a run: Dask flies its runs on wB; every run stored
    once. (Last of the Dask tests: it leaves the cluster one worker short.)"""
    address, workers, names, client = dask_cluster
    f = _write(tmp_path / "long.yaml", _long(8, 20.0))
    out = tmp_path / "out"
    proc = _campaign_process([f, "--out", out, "--scheduler", address, "--flush-rows", 1, "--chunk", 1])
    _wait_for_part(out, proc)
    while True:                                 # until wA is flying a run (the scheduler's record)
        on_a = client.processing(workers=[names["wA"]]).get(names["wA"], [])
        if on_a:
            break
        if proc.poll() is not None:
            pytest.fail("the campaign ended before wA was seen flying a run")
        time.sleep(0.005)
    workers["wA"].kill()
    workers["wA"].wait()
    text, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, text
    rows, _ = ResultStore(out).read()
    assert len(rows) == 8 and len(_raw_ids(out)) == 8 and all(r["status"] == "ok" for r in rows), text
    by_key = {f"runs-{r['run_id']}-1": r for r in rows}          # one run per task (--chunk 1)
    assert any(by_key[str(k)]["worker"] == names["wB"] for k in on_a if str(k) in by_key), (on_a, text)


def test_store_recovers_a_killed_sessions_journal_and_never_keeps_a_run_twice(tmp_path):
    """The journal a killed campaign leaves (a line cut short at the end) becomes a part file;
    a run both in a part and in a journal, or added twice, is kept once."""
    store = ResultStore(tmp_path)
    meta = {"name": "t", "total_runs": 4}
    w = store.writer(meta, flush_rows=2)
    assert w.add({"run_id": "a", "index": 0, "x": 1.0}) and w.add({"run_id": "b", "index": 1, "x": None})
    assert not w.add({"run_id": "a", "index": 0, "x": 9.0})                  # stored already: skipped
    assert len(store.parts()) == 1 and not store.journals()                  # flushed at 2 rows
    w.add({"run_id": "c", "index": 2, "x": 3.0})                             # in the journal only...
    journal = store.journals()[0]
    with open(journal, "ab") as f:                                           # ... with a run also in a part
        f.write(json.dumps({"run_id": "a", "index": 0, "x": 7.0}).encode() + b"\n" + b'{"run_id": "d", "ind')
    rows, got = store.read()                                                 # read as it is: each run once
    assert [(r["run_id"], r["x"]) for r in rows] == [("a", 1.0), ("b", None), ("c", 3.0)] and got == meta
    assert store.recover(meta) == 1                                          # "c"; the cut line left out
    assert not store.journals() and len(store.parts()) == 2
    assert [(r["run_id"], r["x"]) for r in store.read()[0]] == [("a", 1.0), ("b", None), ("c", 3.0)]
    assert sorted(_raw_ids(tmp_path)) == ["a", "b", "c"]
    assert [r["run_id"] for r in store.rows_of({"c", "b"})] == ["b", "c"]


def test_the_worst_runs_are_found_by_a_flattened_metric():
    """A dict metric (``rms_error_post_fault_deg``) is stored flattened (``.phi``, ``.theta``,
    ``.psi``); a run where it was null adds a null column of the bare name to every row. The
    worst runs are ranked by the largest of the flattened values, nulls last."""
    from sitl.campaign.report import worst_rows
    rows = [{"run_id": "a", "status": "ok", "rms_error_post_fault_deg": None, "rms_error_post_fault_deg.phi": 1.0,
             "rms_error_post_fault_deg.theta": 4.0},
            {"run_id": "b", "status": "crashed", "rms_error_post_fault_deg": None,
             "rms_error_post_fault_deg.phi": 9.0},
            {"run_id": "c", "status": "crashed", "rms_error_post_fault_deg": None},
            {"run_id": "d", "status": "error", "rms_error_post_fault_deg.phi": 99.0}]
    assert [r["run_id"] for r in worst_rows(rows, "rms_error_post_fault_deg", 3)] == ["b", "a"]


# ------------------------------------------------------------------ damaged parts, one writer per folder
@pytest.mark.slow
def test_a_damaged_part_is_quarantined_its_runs_flown_again_and_report_works(dask_cluster, tmp_path, capsys):
    """A part file cut short (a disk that filled, a copy interrupted): reading the folder moves it
    aside (``.damaged``) with a warning naming it; the next session flies its runs again, so
    every run is stored once; ``sitl campaign report`` works on what is stored."""
    from sitl.campaign.report import write_report
    address = dask_cluster[0]
    f = _write(tmp_path / "long.yaml", _long(6, 1.0))
    out = tmp_path / "out"
    assert run_campaign(f, out, scheduler=address, figures=False, progress=False, flush_rows=2, echo=_quiet) == 0
    parts = ResultStore(out).parts()
    assert len(parts) >= 3
    victim = parts[1]
    lost = set(pq.read_table(victim, columns=["run_id"]).column("run_id").to_pylist())
    data = victim.read_bytes()
    victim.write_bytes(data[:len(data) // 2])                  # truncated: no footer
    capsys.readouterr()
    rows, _ = ResultStore(out).read(with_config=False)         # a reader quarantines it
    err = capsys.readouterr().err
    assert f"{victim}: damaged" in err and "flown again" in err and "Traceback" not in err
    assert not victim.exists() and victim.with_name(victim.name + ".damaged").exists()
    assert len(rows) == 6 - len(lost) and not lost & {r["run_id"] for r in rows}
    assert write_report(out, figures=False).exists()           # the report on the rest
    assert run_campaign(f, out, scheduler=address, figures=False, progress=False, echo=_quiet) == 0
    rows, _ = ResultStore(out).read(with_config=False)
    assert len(rows) == 6 and lost <= {r["run_id"] for r in rows}
    assert sorted(_raw_ids(out)) == sorted(r["run_id"] for r in rows)       # none twice


def test_one_writer_per_campaign_folder(tmp_path):
    """A second client on a folder in use is refused in one line naming the owner (host, pid);
    the lock file a dead client left (its lock released by the system) is taken over."""
    from sitl.campaign.results import FolderInUse, FolderLock
    import socket as _socket
    f = _write(tmp_path / "c.yaml", SMALL)
    out = tmp_path / "out"
    out.mkdir()
    with FolderLock(out) as lock:
        assert lock.path.read_text().split()[:2] == [_socket.gethostname(), str(os.getpid())]
        with pytest.raises(FolderInUse, match=f"in use by another campaign client .host {_socket.gethostname()}, "
                                              f"pid {os.getpid()}"):
            FolderLock(out).acquire()
        r = subprocess.run([PY, "-m", "sitl.cli", "campaign", str(f), "--out", str(out), "--no-progress"],
                           cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and r.stdout == ""
        assert r.stderr.count("\n") == 1 and r.stderr.startswith(f"sitl: error: {out}: in use by another")
        assert not (out / "results").exists()                 # refused before anything was written
    # a client killed while holding the lock leaves the file; the system has released its lock
    p = subprocess.Popen([PY, "-c", "import sys, time; from sitl.campaign.results import FolderLock; "
                          f"FolderLock({str(out)!r}).acquire(); print('locked', flush=True); time.sleep(60)"],
                         cwd=ROOT, env=ENV, stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "locked"
    with pytest.raises(FolderInUse, match=f"pid {p.pid}"):
        FolderLock(out).acquire()
    p.kill()
    p.wait()
    assert (out / "campaign.lock").read_text().split()[1] == str(p.pid)      # the stale file is there
    with FolderLock(out) as lock:                                           # and taken over
        assert lock.path.read_text().split()[1] == str(os.getpid())
