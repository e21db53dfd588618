"""A real-time hover with a flooding ground station against the same hover without it.

Run: ``python benchmarks/bench_flood.py [--seconds 20] [--rate-hz R] [--repeats 1]``. Flies
``flight_nofault`` without its doublet (a hover at 1 m) on the wall clock, once with a silent
ground station and once with ``tests/flood.py``'s flood on the ground-station port (broken CRCs
with NaN/inf payloads, garbage up to 64 KB, 60 KB datagrams of wrongly signed HEARTBEATs; as fast
as a thread of this process can send, or ``--rate-hz`` datagrams per second; the sender shares
the machine's cores with the plant and the stack), and prints for each: the attitude RMS error
(truth, phi, theta, psi and their norm, from t = 1 s), the stack's period jitter, overruns and
missed deadlines, and the ground-station link's input per tick (CPU and wall time, the most
packets in one tick, what it refused, what its budget and the kernel dropped).
"""
from __future__ import annotations

import argparse
import socket
import sys
import tempfile
from pathlib import Path

import numpy as np

_ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(_ROOT), str(_ROOT / "tests")]      # this tree's packages, and the test helpers
from flood import Flood  # noqa: E402  (a test helper: the flood generator)
from support import scenario_copy  # noqa: E402

from flightstack.config import load_stack  # noqa: E402
from sitl.config import load_scenario  # noqa: E402
from sitl.launcher import fly_mavlink, mavlink_history  # noqa: E402
from tools.metrics import flight_metrics  # noqa: E402


def hover(out: Path, seconds: float, flood: Flood | None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    sc = scenario_copy(out, "flight_nofault", seconds, commands={"doublets": []})
    quiet = None
    if flood is None:
        quiet = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        quiet.bind(("127.0.0.1", 0))
        gcs = f"127.0.0.1:{quiet.getsockname()[1]}"
    else:
        gcs = flood.address
    try:
        res = fly_mavlink(str(sc), out / "rt", realtime=True, timeout_s=seconds + 120, gcs=gcs)
    finally:
        if quiet is not None:
            quiet.close()
    m = flight_metrics(mavlink_history(res, load_scenario(sc)))
    rms = m["rms_error_deg"]
    return {"rms_deg": rms, "rms_norm_deg": float(np.sqrt(sum(v * v for v in rms.values()))), "res": res}


def report(label: str, r: dict, budget: dict) -> None:
    st, pl = r["res"]["flightstack"], r["res"]["sitl"]
    silences = sum(1 for e in st["events"] if e["text"].startswith("IMU silent"))
    sj, g = st["jitter_us"], st["gcs"]["link"]
    rms = r["rms_deg"]
    print(f"{label}: attitude RMS phi {rms['phi']:.4f}, theta {rms['theta']:.4f}, psi {rms['psi']:.4f} deg "
          f"(norm {r['rms_norm_deg']:.4f}); stack jitter p50 {sj['p50']:.1f} us, p99 {sj['p99']:.1f} us, "
          f"max {sj['max']:.0f} us, overruns {st['overruns']}, late ticks {st['late_ticks']}, "
          f"skipped samples {st['missed_deadlines']}, IMU silences {silences}; plant: late answers "
          f"{pl.get('late_answers')}, ticks integrated without sensor output {pl.get('skipped_ticks')}")
    gi, gc = g["input"], g["input_cpu"]
    if gi["calls"]:
        print(f"  ground-station input per tick (budget {budget['gcs_max_packets']} packets, "
              f"{budget['gcs_max_s'] * 1e6:.0f} us): CPU p50 {gc['p50_us']:.0f} us, p99 {gc['p99_us']:.0f} us, "
              f"max {gc['max_us']:.0f} us; wall p99 {gi['p99_us']:.0f} us, max {gi['max_us']:.0f} us; "
              f"most packets in a tick {g['most_packets']}; {g['datagrams']} datagrams read, {g['refused']} "
              f"packets refused, {g['cut_after_refusal']} datagrams cut after a refusal, {g['over_budget']} "
              f"over budget, kernel drops {st['gcs']['kernel_drops']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate-hz", type=float, default=None, help="flood datagrams per second (default: as fast as possible)")
    ap.add_argument("--repeats", type=int, default=1)
    a = ap.parse_args()
    budget = load_stack("default")["input"]
    with tempfile.TemporaryDirectory() as d:
        for i in range(a.repeats):
            clean = hover(Path(d) / f"clean{i}", a.seconds, None)
            with Flood(seed=i, rate_hz=a.rate_hz) as flood:
                flooded = hover(Path(d) / f"flood{i}", a.seconds, flood)
            report(f"real-time hover {a.seconds:g} s, silent ground station", clean, budget)
            report(f"real-time hover {a.seconds:g} s, flooded ground station", flooded, budget)
            sent = sum(flood.sent.values())
            print(f"  flood: {sent} datagrams ({flood.bytes_sent / 1e6:.0f} MB) sent {flood.sent}; attitude RMS "
                  f"flooded / silent: {flooded['rms_norm_deg'] / clean['rms_norm_deg']:.3f}")


if __name__ == "__main__":
    main()
