"""``sitl flight``: start the plant and the flight stack for one scenario, wait, stop both, keep logs."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["free_udp_port", "fly_mavlink", "add_flight_parser", "main_flight"]


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def fly_mavlink(scenario: str, out_dir, controller=None, ks=None, sensors=None, stack=None,
                realtime=False, timeout_s=None, port=None, extra_env=None) -> dict:
    """Run plant and stack as two processes; return both stats dicts and the exit codes.

    Both processes are stopped (SIGTERM, then SIGKILL) on a timeout or on Ctrl-C; their logs
    stay in ``out_dir``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    port = port or free_udp_port()
    py = sys.executable
    env = dict(os.environ, **(extra_env or {}))
    plant_cmd = [py, "-m", "sitl.bridge", "run", str(scenario), "--bind", f"127.0.0.1:{port}", "--log", str(out)]
    stack_cmd = [py, "-m", "flightstack.app", "run", str(scenario), "--plant", f"127.0.0.1:{port}", "--log", str(out)]
    if sensors:
        plant_cmd += ["--sensors", str(sensors)]
    if controller:
        stack_cmd += ["--controller", str(controller)]
    if ks is not None:
        stack_cmd += ["--ks", ",".join(f"{v:g}" for v in ks)]
    if stack:
        stack_cmd += ["--params", str(stack)]
    if realtime:
        plant_cmd.append("--realtime")
        stack_cmd.append("--realtime")
    with open(out / "sitl.out", "w") as po, open(out / "flightstack.out", "w") as so:
        plant = subprocess.Popen(plant_cmd, stdout=po, stderr=subprocess.STDOUT, env=env)
        t_ready = time.monotonic()
        while "listening on" not in (out / "sitl.out").read_text():   # the plant owns time: let it bind first
            if plant.poll() is not None or time.monotonic() - t_ready > 120.0:
                break
            time.sleep(0.01)
        stack = subprocess.Popen(stack_cmd, stdout=so, stderr=subprocess.STDOUT, env=env)
        t0 = time.monotonic()
        try:
            while plant.poll() is None or stack.poll() is None:
                if timeout_s is not None and time.monotonic() - t0 > timeout_s:
                    raise TimeoutError
                time.sleep(0.02)
        except (KeyboardInterrupt, TimeoutError):
            for p in (stack, plant):
                if p.poll() is None:
                    p.send_signal(signal.SIGTERM)
            for p in (stack, plant):
                try:
                    p.wait(5)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        wall = time.monotonic() - t0
    res = {"plant_rc": plant.returncode, "stack_rc": stack.returncode, "wall_s": wall, "out": str(out)}
    for name in ("sitl_stats.json", "flightstack_stats.json"):
        f = out / name
        res[name.split("_")[0]] = json.loads(f.read_text()) if f.exists() else None
    return res


def add_flight_parser(sub) -> None:
    f = sub.add_parser("flight", help="fly a scenario with the plant and the flight stack as two MAVLink processes")
    f.add_argument("scenario")
    f.add_argument("--controller", help="controller name or path (default: the scenario's)")
    f.add_argument("--ks", help="K_s override KP,KQ,KR,KT")
    f.add_argument("--sensors", help="sensors name or path (default: the scenario's)")
    f.add_argument("--params", help="flight-stack settings name or path")
    f.add_argument("--out", help="log folder (default runs/flight_SCENARIO)")
    f.add_argument("--realtime", action="store_true")


def main_flight(args, ks) -> int:
    from flightstack.config import load_scenario
    sc = load_scenario(args.scenario)           # refuse a bad scenario before starting anything
    out = args.out or f"runs/flight_{sc.name}"
    res = fly_mavlink(str(sc.path), out, args.controller, ks, args.sensors, args.params, args.realtime)
    fs, pl = res.get("flightstack"), res.get("sitl")
    ticks = pl["ticks"] if pl else 0
    rate = sc.data["scenario"]["control_rate_hz"]
    print(f"plant: {pl['stop_reason'] if pl else 'no stats'}; stack: {fs['stop_reason'] if fs else 'no stats'}")
    if fs:
        for e in fs["events"]:
            print(f"  t = {e['t_s']:.3f} s: {e['text']}")
        print(f"  stack refused input: {fs['link']['refused']}, ticks {fs['ticks']}")
    print(f"simulated {ticks / rate:.2f} s in {res['wall_s']:.2f} s wall ({ticks / rate / res['wall_s']:.1f}x real time)")
    print(f"logs in {out}/: flightstack.tlog, sitl.tlog, plant_history.npz, *_stats.json")
    return 0 if res["plant_rc"] == 0 and res["stack_rc"] == 0 else 1
