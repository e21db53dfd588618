"""Benchmarks of the two-process flight-test mirror (plant and flight stack over MAVLink/UDP).

Run: ``python benchmarks/bench_mavlink.py [--realtime-s 60]``. Prints:

1. the lockstep real-time factor of ``flight_nofault`` (12 s at 512 Hz, emulated sensors), the
   tick loop only (the plant's, start-up excluded), median of 3;
2. a real-time flight of ``--realtime-s`` seconds: the plant's tick-start lateness and the
   stack's period jitter (p50, p99, max), overruns and missed deadlines;
3. the controller step (estimation + control + allocation, no I/O) median and p99 time.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from flightstack.app import FlightStack
from flightstack.config import load_scenario
from sitl.launch import fly_mavlink


def lockstep_rtf(repeats: int = 3) -> float:
    vals = []
    with tempfile.TemporaryDirectory() as d:
        for i in range(repeats):
            res = fly_mavlink("flight_nofault", Path(d) / str(i), timeout_s=300)
            vals.append(res["sitl"]["real_time_factor"])
    return statistics.median(vals)


def realtime(seconds: float) -> dict:
    with tempfile.TemporaryDirectory() as d:
        data = yaml.safe_load(load_scenario("flight_nofault").path.read_text())
        data["scenario"]["duration_s"] = seconds
        p = Path(d) / "rt.yaml"
        p.write_text(yaml.safe_dump(data))
        res = fly_mavlink(str(p), Path(d) / "rt", realtime=True, timeout_s=seconds + 60)
    return res


def controller_step() -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as d:
        fs = FlightStack("flight_nofault", None, None, ("127.0.0.1", 9), d)
        fs.ins.mocap(0.0, np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]))
        sp = fs._mission[0]
        w = np.full(4, 695.0)
        times = []
        for _ in range(20000):
            t0 = time.perf_counter()
            fs.ins.propagate(0.0, fs.gyro, fs.accel)                      # estimation
            from flightstack.estimation.ins import fill_measurement
            fill_measurement(fs.ins.q, fs.ins.p, fs.ins.v, fs.gyro, fs.ins.gyro_bias, fs.accel, w, fs.meas)
            fs.controller.step(fs.meas, sp)                               # control + allocation
            times.append(time.perf_counter() - t0)
        fs.link.close()
        fs.tlog.close()
    a = np.array(times[1000:]) * 1e6
    return float(np.median(a)), float(np.percentile(a, 99))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--realtime-s", type=float, default=60.0)
    a = ap.parse_args()
    med, p99 = controller_step()
    print(f"controller step (INS + control + allocation): median {med:.1f} us, p99 {p99:.1f} us")
    print(f"lockstep two-process flight_nofault (512 Hz, emulated sensors): real-time factor {lockstep_rtf():.1f}x (median of 3)")
    res = realtime(a.realtime_s)
    pl, st = res["sitl"], res["flightstack"]
    pj, sj = pl["jitter_us"], st["jitter_us"]
    print(f"real time {a.realtime_s:g} s at 512 Hz: plant tick lateness p50 {pj['p50']:.1f} us, p99 {pj['p99']:.1f} us, "
          f"max {pj['max']:.0f} us, missed deadlines {pl['missed_deadlines']}, late answers {pl['late_answers']}")
    print(f"  stack period jitter p50 {sj['p50']:.1f} us, p99 {sj['p99']:.1f} us, max {sj['max']:.0f} us, "
          f"overruns {st['overruns']}, late ticks (interval > 1.5 periods) {st['late_ticks']}, "
          f"missed deadlines (IMU samples skipped) {st['missed_deadlines']}, ticks {sj['ticks']}")


if __name__ == "__main__":
    main()
