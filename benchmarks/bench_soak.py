"""Soak: the resident memory of both processes over a long real-time flight with a ground station.

Run: ``python benchmarks/bench_soak.py [--seconds 600] [--sample-s 10] [--warm-up-s 60] [--ground]``. Flies
``flight_nofault`` without its doublet (a hover at 1 m) on the wall clock for ``--seconds``, with
a pymavlink ground station on the stack's ``--gcs`` port that reads everything the vehicle
streams and, every 30 s, asks for the whole parameter list and sets a parameter to the value it
has. Every ``--sample-s`` it reads the resident set (``VmRSS`` of ``/proc/PID/status``) of the
plant and of the flight stack, and prints at the end, per process, the RSS after warm-up and at
the end and the least-squares slope after ``--warm-up-s`` in MB per hour, with the parameter lists
and sets served and the stack's jitter.

The plant's per-tick history (``plant_history.npz``, 23 float64 per tick: 94 kB per second of
flight at 512 Hz) is allocated whole for the scenario's duration at the start, so it is part of
the RSS from the first sample on and does not make the slope.
"""
from __future__ import annotations

import argparse
import socket
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from pymavlink import mavutil

_ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(_ROOT), str(_ROOT / "tests")]      # this tree's packages, and the test helpers
from support import scenario_copy  # noqa: E402

from sitl.launcher import fly_mavlink  # noqa: E402


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def soak(out: Path, seconds: float, sample_s: float, ground: bool = False) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    extra = {"scenario": {"initial_height_m": 0.0}} if ground else {}
    sc = scenario_copy(out, "flight_nofault", seconds, commands={"doublets": []}, **extra)
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, dialect="ardupilotmega")
    st = {"samples": [], "next": 0.0, "next_ask": 5.0, "t0": None, "asked": 0, "set": 0, "params": 0,
          "acks": 0, "messages": 0}

    def poll(flight):
        while (m := gcs.recv_match(blocking=False)) is not None:
            st["messages"] += 1
            t = m.get_type()
            if t == "PARAM_VALUE":
                st["params"] += 1
                st.setdefault("values", {})[m.param_id] = m.param_value
            elif t == "COMMAND_ACK":
                st["acks"] += 1
        now = time.monotonic()
        if st["t0"] is None:
            st["t0"] = now
        t = now - st["t0"]
        if t >= st["next"]:
            st["next"] += sample_s
            st["samples"].append((t, rss_mb(flight.plant.pid), rss_mb(flight.stack.pid)))
        if t >= st["next_ask"] and gcs.target_system:
            st["next_ask"] += 30.0
            gcs.mav.param_request_list_send(1, 1)
            st["asked"] += 1
            value = st.get("values", {}).get("POS_KP_XY")
            if value is not None:               # set a parameter to the value it has (served, no change)
                gcs.mav.param_set_send(1, 1, b"POS_KP_XY", value, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
                st["set"] += 1
        if gcs.target_system == 0:
            gcs.target_system = 1

    res = fly_mavlink(str(sc), out / "flight", realtime=True, timeout_s=seconds + 120, while_flying=poll,
                      gcs=f"127.0.0.1:{port}")
    gcs.close()
    st["res"] = res
    return st


def slope_mb_per_h(samples, warm_up_s: float, col: int):
    pts = [(t, s[col]) for t, *rest in samples for s in [(t, *rest)] if t >= warm_up_s and s[col] is not None]
    if len(pts) < 3:
        return None, None, None
    t, v = np.array(pts).T
    a, _ = np.polyfit(t / 3600.0, v, 1)
    return float(a), float(v[0]), float(v[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--sample-s", type=float, default=10.0)
    ap.add_argument("--warm-up-s", type=float, default=60.0)
    ap.add_argument("--out", help="keep the flight here (default: a temporary folder)")
    ap.add_argument("--ground", action="store_true",
                    help="start on the ground (initial_height_m 0): the same loops and links, no flight to lose "
                         "on a machine too loaded to fly in real time")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        st = soak(Path(a.out or tmp), a.seconds, a.sample_s, a.ground)
        res = st["res"]
        fs, pl = res.get("flightstack") or {}, res.get("sitl") or {}
        print(f"soak: {a.seconds:g} s real-time {'on the ground' if a.ground else 'hover'}, RSS sampled every {a.sample_s:g} s "
              f"({len(st['samples'])} samples), slope after {a.warm_up_s:g} s")
        print(f"flight: plant {pl.get('stop_reason')}, stack {fs.get('stop_reason')}, "
              f"simulated {pl.get('simulated_s', 0):.1f} s, stack jitter {fs.get('jitter_us')}, "
              f"stalls {len(fs.get('stalls') or [])}")
        print(f"ground station: {st['messages']} messages read, {st['asked']} parameter lists asked, "
              f"{st['params']} PARAM_VALUE received, {st['set']} sets sent")
        print("| process | RSS after warm-up [MB] | RSS at the end [MB] | slope [MB/h] |")
        print("|---|---|---|---|")
        for name, col in (("plant (sitl run)", 1), ("flight stack", 2)):
            s, first, last = slope_mb_per_h(st["samples"], a.warm_up_s, col)
            if s is None:
                print(f"| {name} | - | - | too few samples |")
            else:
                print(f"| {name} | {first:.1f} | {last:.1f} | {s:+.2f} |")
        print("samples (t s, plant MB, stack MB):",
              " ".join(f"{t:.0f}:{p or 0:.1f}/{q or 0:.1f}" for t, p, q in st["samples"]))


if __name__ == "__main__":
    main()
