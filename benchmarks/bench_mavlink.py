"""Benchmarks of the two-process flight-test mirror (plant and flight stack over MAVLink/UDP).

Run: ``python benchmarks/bench_mavlink.py [--realtime-s 60] [--gcs-full-rate]``. Prints:

1. the lockstep real-time factor of ``flight_nofault`` (12 s at 512 Hz, emulated sensors), the
   tick loop only (the plant's, start-up excluded), median of 3;
2. a real-time flight of ``--realtime-s`` seconds: the plant's tick-start lateness and the
   stack's period jitter (p50, p99, max), overruns and missed deadlines;
3. the controller step (estimation + control + allocation, no I/O) median and p99 time.

With ``--gcs-full-rate`` only the real-time flight, with a ground station that asks for every
stream (DEFAULT_RATES_HZ, the debug internals included) at the loop rate: the stack's period
jitter under full ground-station traffic.
"""
from __future__ import annotations

import argparse
import socket
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from flightstack.process import FlightStack
from flightstack.config import load_scenario
from flightstack.estimation.ins import fill_measurement
from flightstack.gcs.telemetry import DEFAULT_RATES_HZ
from flightstack.mavlink.protocol import mavlink
from sitl.launcher import fly_mavlink


def lockstep_rtf(repeats: int = 3) -> float:
    vals = []
    with tempfile.TemporaryDirectory() as d:
        for i in range(repeats):
            res = fly_mavlink("flight_nofault", Path(d) / str(i), timeout_s=300)
            vals.append(res["sitl"]["real_time_factor"])
    return statistics.median(vals)


def realtime(seconds: float, gcs_full_rate: bool = False) -> dict:
    """A real-time flight; with ``gcs_full_rate`` a ground station asks for every stream at the
    loop rate (SET_MESSAGE_INTERVAL) and drains them while the stack flies."""
    with tempfile.TemporaryDirectory() as d:
        data = yaml.safe_load(load_scenario("flight_nofault").path.read_text())
        data["scenario"]["duration_s"] = seconds
        p = Path(d) / "rt.yaml"
        p.write_text(yaml.safe_dump(data))
        if not gcs_full_rate:
            return fly_mavlink(str(p), Path(d) / "rt", realtime=True, timeout_s=seconds + 60)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        sock.bind(("127.0.0.1", 0))
        sock.setblocking(False)
        me = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        got = {"bytes": 0, "asked": False}

        def poll(elapsed, plant, stack):
            while True:
                try:
                    data, addr = sock.recvfrom(65536)
                except BlockingIOError:
                    break
                got["bytes"] += len(data)
                if not got["asked"]:
                    got["asked"] = True
                    for mid in DEFAULT_RATES_HZ:
                        sock.sendto(mavlink.MAVLink_command_long_message(
                            1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, mid, 1e6 / 512, 0, 0, 0, 0, 0).pack(me), addr)
        res = fly_mavlink(str(p), Path(d) / "rt", realtime=True, timeout_s=seconds + 60,
                          gcs=f"127.0.0.1:{sock.getsockname()[1]}", while_flying=poll)
        res["gcs_bytes_per_s"] = got["bytes"] / seconds
        return res


def controller_step() -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as d:
        fs = FlightStack("flight_nofault", None, None, ("127.0.0.1", 9), d)
        ins, plant, meas = fs.loop.ins, fs.plant, fs.loop.meas
        ins.mocap(0.0, np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]))
        sp = fs.modes.mission.grid[0]
        w = np.full(4, 695.0)
        times = []
        for _ in range(20000):
            t0 = time.perf_counter()
            ins.propagate(0.0, plant.gyro, plant.accel)                   # estimation
            fill_measurement(ins.q, ins.p, ins.v, plant.gyro, ins.gyro_bias, plant.accel, w, meas)
            fs.controller.step(meas, sp)                                  # control + allocation
            times.append(time.perf_counter() - t0)
        fs.close()
    a = np.array(times[1000:]) * 1e6
    return float(np.median(a)), float(np.percentile(a, 99))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--realtime-s", type=float, default=60.0)
    ap.add_argument("--gcs-full-rate", action="store_true",
                    help="only the real-time run, with a ground station streaming every message at the loop rate")
    a = ap.parse_args()
    if a.gcs_full_rate:
        res = realtime(a.realtime_s, gcs_full_rate=True)
        st = res["flightstack"]
        sj = st["jitter_us"]
        print(f"real time {a.realtime_s:g} s at 512 Hz, ground station streaming every message at 512 Hz "
              f"({res['gcs_bytes_per_s'] / 1e3:.0f} kB/s): stack period jitter p50 {sj['p50']:.1f} us, "
              f"p99 {sj['p99']:.1f} us, max {sj['max']:.0f} us, overruns {st['overruns']}, "
              f"late ticks {st['late_ticks']}, IMU samples skipped {st['missed_deadlines']}")
        return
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
