"""Benchmark: real-time factor of a 20 s in-process flight (plant RK4 + flight stack).

The flight is ``sim_nofault`` (gusts, doublets, model uncertainty) lengthened to 20 s.

Run: ``python benchmarks/bench_fly.py``. Prints the median of several runs for the Sec. 4
settings (500 Hz control, 2 kHz plant) and for the flight-test rate (512 Hz control, 2048 Hz
plant). The kernels are compiled (or loaded from numba's cache) before timing.
"""
from __future__ import annotations

import copy
import statistics
import time

from sitl.inprocess import fly, load_controller, load_scenario


def bench(control_hz: float, plant_hz: float, controller: str, repeats: int = 5) -> float:
    sc = load_scenario("sim_nofault")
    sc.data = copy.deepcopy(sc.data)
    sc.data["scenario"].update(duration_s=20.0, control_rate_hz=control_hz, plant_rate_hz=plant_hz)
    ctrl = load_controller(controller)
    fly(sc, ctrl)                                   # warm-up (compile / load cache)
    rtf = []
    for _ in range(repeats):
        h = fly(sc, ctrl)
        if h.meta["crashed"]:
            raise RuntimeError(f"benchmark flight crashed: {h.meta['crash_reason']}")
        rtf.append(h.meta["real_time_factor"])
    return statistics.median(rtf)


def main() -> None:
    t0 = time.perf_counter()
    for control_hz, plant_hz in ((500.0, 2000.0), (512.0, 2048.0)):
        for controller in ("indi_smc", "ndi_smc"):
            rtf = bench(control_hz, plant_hz, controller)
            print(f"20 s flight, {controller:8s} control {control_hz:.0f} Hz, plant RK4 {plant_hz:.0f} Hz: "
                  f"real-time factor {rtf:.0f}x (median of 5)")
    print(f"benchmark wall time {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
