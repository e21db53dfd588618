"""``sitl fly --mavlink``: start the plant and the flight stack for one scenario, wait, stop both, keep logs."""
from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from flightstack.mavlink.messages import is_crash_reason
from sitl.progress import ProgressFile
from sitl.vehicle import build_plant_params
from tools.flight_settings import scenario_fault_window
from tools.flightdata import FlightData, Signal, load_flight_data
from tools.tlog_flight import flight_from_tlog

__all__ = ["POLL_S", "Flight", "fly_mavlink", "mavlink_history", "child_reasons"]


POLL_S = 0.02
"""How often ``while_flying`` is called, s of wall time (``tests/conftest.py --poll-speed``
scales it, to show that no test depends on it)."""


class Flight:
    """A running two-process flight, as a ``while_flying`` callback sees it.

    Attributes
    ----------
    plant, stack : subprocess.Popen of the two processes
    out : Path of the log folder
    plant_port : int, the plant's UDP port
    """

    def __init__(self, out: Path, plant, stack, progress, plant_port: int):
        self.out, self.plant, self.stack, self.plant_port = out, plant, stack, plant_port
        self._progress = progress
        self._stack_port = None

    @property
    def sim_s(self) -> float:
        """Simulated time of the tick the plant is flying, s (< 0 before the first tick)."""
        return self._progress.sim_s if self._progress.values is not None else float("nan")

    @property
    def stack_port(self) -> int | None:
        """The stack's plant-link UDP port once it has said it (``flightstack: listening on``), else None."""
        if self._stack_port is None:
            self._stack_port = _listening_port(self.out / "flightstack.out", "flightstack")
        return self._stack_port


class _PlantNotUp(Exception):
    """The plant exited before it said its port: no flight stack is started."""


def _listening_port(path: Path, prog: str) -> int | None:
    """The port of the ``PROG: listening on HOST:PORT`` line a process printed, or None yet."""
    try:
        for line in path.read_text().splitlines():
            if line.startswith(f"{prog}: listening on "):
                return int(line.rsplit(":", 1)[1])
    except (OSError, ValueError):
        pass
    return None


def _plant_command(scenario, out, progress_path) -> list:
    """The plant process's command line: any free port, the progress file, no start-up limit
    (the launcher stops the plant if the stack never comes or exits)."""
    return [sys.executable, "-m", "sitl.plant_process", "run", str(scenario), "--bind", "127.0.0.1:0", "--log",
            str(out), "--progress", str(progress_path), "--startup-timeout", "0"]


def fly_mavlink(scenario: str, out_dir, controller=None, ks=None, sensors=None, stack=None,
                realtime=False, timeout_s=None, extra_env=None, while_flying=None, pace_s=None, via=None,
                gcs=None, signing_key_file=None, gcs_signing_key_file=None, gcs_bind=None) -> dict:
    """Run plant and stack as two processes; return both stats dicts and the exit codes.

    Both processes are stopped (SIGTERM, then SIGKILL) on a timeout or on Ctrl-C; their logs
    stay in ``out_dir``.

    Parameters
    ----------
    while_flying : callable(Flight) or None, called every :data:`POLL_S` while they run (tests
        use it to talk to the vehicle, inject traffic or send signals)
    pace_s : float or None, lockstep with ``while_flying`` only: the plant flies at most this much
        simulated time past where it was when ``while_flying`` last returned
        (:class:`sitl.progress.ProgressFile`), so what the callback does lands at a known moment
        of the flight whatever the machine's speed
    via : callable(plant_port) -> (host, port) or None: the address the stack is given for the
        plant (a relay in between)
    gcs : "HOST:PORT" of a ground station, a list of them (a ground-station link each), or None
        (no ground-station link)
    signing_key_file : the plant link's signing key file (and the ground-station links', unless
        ``gcs_signing_key_file``), or None: unsigned
    gcs_signing_key_file : the ground-station links' key file, or "none": unsigned
    gcs_bind : the address the stack's ground-station endpoints listen on (``--gcs-bind``), or
        None (the interface that reaches each ground station)
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if pace_s is not None and (realtime or while_flying is None):
        raise ValueError("pace_s: only for a lockstep flight driven by while_flying")
    progress = ProgressFile(out / "sitl.progress", create=True)
    if pace_s is not None:
        progress.allow(pace_s)
    py = sys.executable
    env = dict(os.environ, **(extra_env or {}))
    plant_cmd = _plant_command(scenario, out, progress.path) + (["--paced"] if pace_s is not None else [])
    stack_cmd = [py, "-m", "flightstack.process", "run", str(scenario), "--log", str(out), "--bind", "127.0.0.1:0"]
    if sensors:
        plant_cmd += ["--sensors", str(sensors)]
    if controller:
        stack_cmd += ["--controller", str(controller)]
    if ks is not None:
        stack_cmd += ["--ks", ",".join(f"{v:g}" for v in ks)]
    if stack:
        stack_cmd += ["--params", str(stack)]
    for peer in ([gcs] if isinstance(gcs, str) else gcs) or ["none"]:     # batch runs: no ground-station
        stack_cmd += ["--gcs", str(peer)]                                 # traffic
    if gcs_bind:
        stack_cmd += ["--gcs-bind", str(gcs_bind)]
    if realtime:
        plant_cmd.append("--realtime")
        stack_cmd.append("--realtime")
        cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        if len(cpus) >= 2:        # each polling loop on a core of its own (flightstack.loop.pin_to_cpu)
            plant_cmd += ["--cpu", str(cpus[0])]
            stack_cmd += ["--cpu", str(cpus[1])]
    if signing_key_file:
        plant_cmd += ["--signing-key", str(signing_key_file)]
        stack_cmd += ["--signing-key", str(signing_key_file)]
    if gcs_signing_key_file:
        stack_cmd += ["--gcs-signing-key", str(gcs_signing_key_file)]
    # SIGTERM to us: stop both, as Ctrl-C (only the main thread may set a handler; in another
    # thread, such as a campaign worker's, stopping is the caller's business)
    main = threading.current_thread() is threading.main_thread()
    old_term = signal.signal(signal.SIGTERM, _raise_interrupt) if main else None
    procs, exits, plant_port, flight, plant, stack = [], None, None, None, None, None
    t0 = time.monotonic()
    with open(out / "sitl.out", "w") as po, open(out / "flightstack.out", "w") as so:
        try:
            plant = subprocess.Popen(plant_cmd, stdout=po, stderr=subprocess.STDOUT, env=env)
            procs.append(plant)
            # the plant owns time: let it bind first, however long its start-up (the compiled
            # kernels are built on a first run or after a change, minutes on a loaded machine)
            # takes; only its exit or the caller's timeout ends the wait
            while plant_port is None:
                plant_port = _listening_port(out / "sitl.out", "sitl")
                if plant_port is None:
                    if plant.poll() is not None:
                        raise _PlantNotUp
                    if timeout_s is not None and time.monotonic() - t0 > timeout_s:
                        raise TimeoutError
                    time.sleep(0.01)
            host, port = via(plant_port) if via is not None else ("127.0.0.1", plant_port)
            stack_cmd += ["--plant", f"{host}:{port}"]
            stack = subprocess.Popen(stack_cmd, stdout=so, stderr=subprocess.STDOUT, env=env)
            procs.append(stack)
            flight = Flight(out, plant, stack, progress, plant_port)
            t0 = time.monotonic()
            first_exit, writing = None, _LogsWritten(out)
            exits = _ExitWatch(plant, stack)
            while plant.poll() is None or stack.poll() is None:
                now = time.monotonic()
                if timeout_s is not None and now - t0 > timeout_s:
                    raise TimeoutError
                if first_exit is None and (plant.poll() is not None or stack.poll() is not None):
                    first_exit = now
                if first_exit is not None and writing.grew():
                    first_exit = now     # the other is still writing its logs (an hour's history
                                         # takes a while): let it finish
                if first_exit is not None and now - first_exit > OUTLIVE_S:   # it outlived its own timeout
                    raise TimeoutError
                if while_flying is not None:
                    while_flying(flight)
                    if pace_s is not None:
                        progress.allow(max(flight.sim_s, 0.0) + pace_s)
                    time.sleep(POLL_S)
                else:                    # sleep until one of them exits (no periodic wake-up that
                    exits(0.5)           # would take a core from a real-time pair), or 0.5 s
        except (KeyboardInterrupt, TimeoutError, _PlantNotUp):
            pass                         # stopped below; the logs stay (the plant's reason in sitl.out)
        finally:                         # whatever ended the wait (an error in while_flying too):
            _stop(procs, out)            # no process outlives the launcher
            if main:
                signal.signal(signal.SIGTERM, old_term)
            if exits is not None:
                exits.close()
            progress.close()
            os.unlink(progress.path)
        wall = time.monotonic() - t0
    res = {"plant_rc": plant.returncode if plant else None, "stack_rc": stack.returncode if stack else None,
           "wall_s": wall, "out": str(out), "plant_port": plant_port,
           "stack_port": flight.stack_port if flight else None}
    for name in ("sitl_stats.json", "flightstack_stats.json"):
        f = out / name
        try:
            res[name.split("_")[0]] = json.loads(f.read_text()) if f.exists() else None
        except ValueError:
            res[name.split("_")[0]] = None
    return res


_REASON_WORDS = ("error", "warning", "cannot", "stopping", "logging off", "stalled", "motors to idle",
                 "silent", "not a clean flight", "Error:")
_MAX_REASONS = 8


def child_reasons(out_dir) -> list[tuple[str, str]]:
    """What each child said that its console should show, as (file, line): its refusals,
    errors and warnings (lines naming an error, a warning, a stop, logging off, a stall...),
    and for a child that died with a traceback, the traceback's last line; at most
    :data:`_MAX_REASONS` per child, each line cut to 300 characters."""
    found = []
    for name in ("sitl.out", "flightstack.out"):
        path = Path(out_dir) / name
        try:
            with open(path, errors="replace") as f:
                lines = [ln.rstrip() for ln in f.read(1 << 20).splitlines()]
        except OSError:
            continue
        picked = [ln for ln in lines if ln and not ln.startswith((" ", "Traceback"))
                  and any(w in ln for w in _REASON_WORDS) and "listening on" not in ln]
        if any(ln.startswith("Traceback") for ln in lines):
            last = next((ln for ln in reversed(lines) if ln and not ln.startswith(" ")), "")
            if last and last not in picked:
                picked.append(last)
        found += [(str(path), ln[:300]) for ln in picked[:_MAX_REASONS]]
    return found


class _ExitWatch:
    """``watch(timeout_s)`` sleeps until one of ``procs`` exits or the timeout passes: on process
    file descriptors where the system has them (Linux), else in 20 ms polls."""

    def __init__(self, *procs):
        self.fds = {}                  # process -> its descriptor, while it runs
        try:
            for p in procs:
                self.fds[p] = os.pidfd_open(p.pid)
            self.ok = True
        except (AttributeError, OSError):
            self.close()
            self.ok = False

    def __call__(self, timeout_s: float) -> None:
        for p in [p for p in self.fds if p.poll() is not None]:    # an exited one stays readable:
            os.close(self.fds.pop(p))                               # watch only those still running
        if self.ok and self.fds:
            select.select(list(self.fds.values()), [], [], timeout_s)
        else:
            time.sleep(0.02)

    def close(self) -> None:
        for fd in self.fds.values():
            os.close(fd)
        self.fds = {}


#: wall time a process is given, once the other has exited, without writing to its logs, s
OUTLIVE_S = 8.0
#: wall time a process is given after SIGTERM without writing to its logs, s
TERM_QUIET_S = 5.0


class _LogsWritten:
    """Whether the processes' files in ``out`` (the logs, their ``*.tmp`` while being written)
    changed since the last call: the sizes and modification times, no reading."""

    def __init__(self, out: Path):
        self.out, self._last = Path(out), None

    def grew(self) -> bool:
        try:
            now = sorted((e.name, e.stat().st_size, e.stat().st_mtime_ns) for e in os.scandir(self.out)
                         if e.is_file() and not e.name.endswith(".progress"))
        except OSError:
            return False
        changed = self._last is not None and now != self._last
        self._last = now
        return changed


def _stop(procs, out=None) -> None:
    """SIGTERM to each process still running (each writes its logs on it), then SIGKILL to any
    that has not exited after ``TERM_QUIET_S`` without writing to ``out``."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    writing = _LogsWritten(out) if out is not None else None
    if writing is not None:
        writing.grew()
    for p in procs:
        while True:
            try:
                p.wait(TERM_QUIET_S)
                break
            except subprocess.TimeoutExpired:
                if writing is None or not writing.grew():
                    p.kill()
                    p.wait()
                    break


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def mavlink_history(res: dict, scenario) -> FlightData:
    """The flight of a two-process run: the stack's tlog (``tools.tlog_flight``) with the plant's
    truth (``plant_history.npz``: attitude, rates, position, velocity, rotor speeds) in place of
    the logged one, matched by tick, and the runner's metadata (``tools.metrics.flight_metrics``):
    the gains and controller of ``flightstack_stats.json``, the scenario's post-fault window, the
    plant's stop reason."""
    out = Path(res["out"])
    fs, pl = res.get("flightstack") or {}, res.get("sitl") or {}
    sc = scenario.data
    fd = flight_from_tlog(out / "flightstack.tlog", scenario=scenario, empty_ok=True)
    fd.meta.update({
        "scenario": scenario.name, "controller": fs.get("controller", "?"), "ks": fs.get("ks", [0.0] * 4),
        "control_rate_hz": sc["scenario"]["control_rate_hz"], **scenario_fault_window(scenario),
        "faults": sc["faults"], "sliding_band_factor": sc["metrics"]["sliding_band_factor"],
        "sliding_band_sensitivity": [float(v) for v in sc["metrics"]["sliding_band_sensitivity"]],
        "crashed": is_crash_reason(pl.get("stop_reason")),
        "crash_reason": pl.get("stop_reason", ""), "simulated_s": pl.get("simulated_s", 0.0),
        "real_time_factor": pl.get("real_time_factor") or float("nan"), "transport": "mavlink",
        "stack_events": fs.get("events", []), "mocap_sent": pl.get("wifi_sent"), "mocap_lost": pl.get("wifi_lost"),
    })
    fd.set_constant_ks(fd.meta["ks"], "flightstack_stats.json ks")
    ph = out / "plant_history.npz"
    if ph.exists():
        p = load_flight_data(ph)
        idx = {int(round(t * 1e6)): i for i, t in enumerate(p.t)}
        rows = np.array([idx.get(int(round(t * 1e6)), -1) for t in fd.t], dtype=int)
        ok = rows >= 0
        for key in ("rotor_speed_rad_s", "position_ned_m", "euler_rad", "rates_rad_s", "velocity_ned_m_s"):
            v = np.full((len(fd.t),) + p[key].shape[1:], np.nan)
            v[ok] = p[key][rows[ok]]
            fd.signals[key] = Signal(fd.t, v, f"plant_history.npz {key} (truth)", fd.signals["s"].rate_hz)
        fd.signals.pop("height_m", None)
        fd.add_tick_derived("plant_history.npz")
    pp = build_plant_params(scenario.airframe, scenario.data.get("plant"))
    fd.meta["rotor_limits_rad_s"] = [pp.w_min, pp.w_max]
    return fd
