"""The plant process: ``sitl run SCENARIO``, the plant's MAVLink side.

Owns time. Per tick (the scenario's ``control_rate_hz``, 512 Hz for the flight tests) it sends
one datagram, built by ``sitl.plant_messages`` from what the sensor models (``sitl.sensors``)
deliver and from the truth (mocap poses that arrived over the emulated Wi-Fi, ESC telemetry,
ground truth, and HIL_SENSOR last), and then:

- lockstep (default, as PX4's simulator_mavlink): waits for the HIL_ACTUATOR_CONTROLS that
  answers this HIL_SENSOR (same ``time_usec``) and only then integrates the plant over the tick;
- real time (``--realtime``): integrates on the wall clock with the newest rotor command. A
  command stream that stops (the stack killed, frozen or stalled) is what an ESC sees when its
  PWM/DShot input goes quiet: after ``esc.command_timeout_s`` of the sensors file without a
  HIL_ACTUATOR_CONTROLS (once the stream has begun) every rotor goes to idle (``w_min``); the
  plant says so (stderr, a STATUSTEXT in ``sitl.tlog``, an event in ``sitl_stats.json``; the
  rotor command column of ``plant_history.npz`` shows it) and stops after ``esc.stop_after_s``
  of silence (docs/reliability.md).

The plant, wind and faults are exactly those of the in-process runner (``sitl.world``). Message
contents and the control mapping: ``flightstack.mavlink.messages``. Writes ``sitl.tlog`` (both directions) and
``plant_history.npz`` (truth, one row per tick).

The parts of the process: the simulation (``sitl.plant_simulation.PlantSimulation``: the world,
the compiled tick, the crash limits, the truth history), the stack's answers
(``sitl.plant_input``: ``ActuatorInput``, the rotor command; ``FaultInjection``,
MAV_CMD_INJECT_FAILURE), the real-time ESC watch (:class:`EscWatch`) and the counters and events of
``sitl_stats.json`` (:class:`PlantStats`); ``sitl.px4_api`` is the same process on PX4's simulator API.

Why this file is long: it is the plant's whole process (the lockstep and real-time loops with
their peer checks, the logs it writes, the command line), which share the state of one flight;
the parts above, the sensors, the messages and the world are modules of their own.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import deque
from pathlib import Path

from flightstack.loop import LockstepClock, WallClock
from flightstack.mavlink.signing import Signing, load_signing_key
from flightstack.mavlink.messages import END_OF_FLIGHT
from flightstack.mavlink.tlog import TlogWriter
from flightstack.mavlink.protocol import mavlink
from flightstack.mavlink.udp import MavUdp
from flightstack.runtime import LOG_EPOCH_UNIX_S, loop_process, parse_address, pin_to_cpu, start_or_report, write_or_say, write_text_atomic, console
from flightstack.vehicle import MAX_EVENTS
from tools.flightdata import FlightData, save_flight_data

from sitl.config import load_scenario, load_sensors
from sitl.plant_history import HISTORY_LAYOUT
from sitl.plant_input import C_TIME, CONTROLS_LAYOUT, ActuatorInput, FaultInjection
from sitl.plant_messages import TickMessages
from sitl.plant_simulation import PlantSimulation
from sitl.progress import ALLOWED_US, SIM_US, ProgressFile
from sitl.sensors.suite import Sensors

__all__ = ["EscWatch", "PlantProcess", "PlantStats", "main"]

class EscWatch:
    """Real time: the ESCs' view of the command stream (the sensors file's ``esc`` section).

    Quiet for ``command_timeout_s`` after it began: every rotor to idle (an ESC's lost-input
    behaviour), said once; a command again: said, and the plant obeys it (it was applied when it
    came); quiet for ``stop_after_s``: the flight stops.

    Parameters
    ----------
    esc : the sensors file's ``esc`` section (``command_timeout_s``, ``stop_after_s``)
    say : ``(text, t_s)``, an event of the plant
    w_cmd : the rotor command in force, rad/s (set to ``w_min`` in place while the stream is lost)
    w_min : the idle rotor speed, rad/s

    Attributes
    ----------
    lost : the stream is lost (the rotors at idle)
    """

    def __init__(self, esc: dict, say, w_cmd, w_min: float):
        self.command_timeout_s, self.stop_after_s = esc["command_timeout_s"], esc["stop_after_s"]
        self.say, self.w_cmd, self.w_min = say, w_cmd, w_min
        self.lost = False
        self._commands_before = 0
        self._last_command_s = None            # wall time of the last command (None: none yet)

    def start(self) -> None:
        """The flight's loop begins: no command seen yet."""
        self._last_command_s = None

    def tick(self, now: float, t_s: float, commands: int) -> str:
        """The tick at flight time ``t_s`` (wall time ``now``, s) after its answer was awaited,
        ``commands`` the HIL_ACTUATOR_CONTROLS applied or refused so far
        (``sitl.plant_input.ActuatorInput.commands``): the stream's state updated from the
        commands since the last tick; the reason to stop the flight, or ''."""
        answered = commands != self._commands_before
        self._commands_before = commands
        if answered or self._last_command_s is None:
            if answered:
                self._last_command_s = now
                if self.lost:
                    self.lost = False
                    self.say("ESC: commands back", t_s)
            return ""
        quiet = now - self._last_command_s
        if quiet >= self.command_timeout_s and not self.lost:
            self.lost = True
            self.say(f"ESC: no command for {self.command_timeout_s * 1e3:.0f} ms: motors to idle", t_s)
        if self.lost:
            self.w_cmd[:] = self.w_min
        if quiet >= self.stop_after_s:
            return f"flight stack silent for {self.stop_after_s:g} s"
        return ""


class PlantStats:
    """The counters and events of one flight that go into ``sitl_stats.json`` (beside the
    link's, the simulation's and the parts' own).

    Attributes
    ----------
    events : what the plant said, ``{"t_s", "text"}``, the newest ``MAX_EVENTS``
    retries : lockstep: samples sent again (no answer within 20 ms)
    repeated_answers : lockstep: answers to an earlier sample (after a retry), dropped
    late_answers : real time: ticks integrated without this tick's answer
    skipped_ticks : real time: ticks integrated without sensor output (a late process)
    logging_off : ``sitl.tlog``'s disk failed (said once)
    loop_wall_s : wall time of the flight's loop, s (None until it ended)
    """

    def __init__(self):
        self.events: deque = deque(maxlen=MAX_EVENTS)
        self.retries = 0
        self.repeated_answers = 0
        self.late_answers = 0
        self.skipped_ticks = 0
        self.logging_off = False
        self.loop_wall_s = None
        self._loop_start_s = None

    def event(self, text: str, t_s: float) -> None:
        """Record an event at flight time ``t_s``, s (kept to 1 us)."""
        self.events.append({"t_s": round(t_s, 6), "text": text})

    def start_loop(self) -> None:
        """The flight's loop begins (wall clock)."""
        self._loop_start_s = time.perf_counter()

    def end_loop(self) -> None:
        """The flight's loop ended: ``loop_wall_s``."""
        self.loop_wall_s = time.perf_counter() - self._loop_start_s

    def real_time_factor(self, simulated_s: float):
        """Simulated over wall time of the loop, or None (no loop ended, or in no time)."""
        return (simulated_s / self.loop_wall_s) if self.loop_wall_s else None


class PlantProcess:
    """The SITL plant behind a MAVLink UDP port.

    Parameters
    ----------
    scenario : name or path; sensors : name or path (default: the scenario's)
    bind : (host, port) to listen on; log_dir : folder for the plant's logs
    realtime : bool; stack_system_id : the flight stack's system id
    signing_key : 32-byte MAVLink 2 signing key or None (then the link is unsigned)
    progress : path of a :class:`sitl.progress.ProgressFile` or None: the simulated time of
        every tick is written there
    paced : lockstep only: start no tick past the time the progress file allows

    Attributes
    ----------
    sim : :class:`sitl.plant_simulation.PlantSimulation`, the world stepped a tick at a time
        (the state, the rotor command ``sim.w_cmd``, the effectiveness grid ``sim.mu_grid``,
        the truth history)
    actuators : :class:`sitl.plant_input.ActuatorInput`, the stack's HIL_ACTUATOR_CONTROLS to
        ``sim.w_cmd`` (the hook :meth:`_actuator_input` makes it)
    fault_injection : :class:`sitl.plant_input.FaultInjection`, MAV_CMD_INJECT_FAILURE to
        ``sim.mu_grid``
    esc : :class:`EscWatch`, real time: the ESCs' view of the command stream
    stats : :class:`PlantStats`, the counters and events of ``sitl_stats.json``
    link, tlog, clock, sensors, messages : the MAVLink endpoint, ``sitl.tlog``, the clock that
        stamps it, the sensor models and the tick's packets
    k : the tick; running, stop_reason : the loop goes on; why it stopped ('' yet)
    """

    SYSTEM_ID = 100

    def __init__(self, scenario, sensors, bind, log_dir, realtime=False, stack_system_id=1, signing_key=None,
                 progress=None, paced=False):
        if paced and (realtime or progress is None):
            raise ValueError("--paced: needs --progress FILE and lockstep (not --realtime)")
        self.sc = load_scenario(scenario)
        self.sensors_cfg = load_sensors(sensors or self.sc.data["sensors"])
        self.sim = sim = PlantSimulation(self.sc)
        self.realtime = realtime
        self.clock = WallClock(sim.rate_hz) if realtime else LockstepClock(LOG_EPOCH_UNIX_S)
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.tlog = TlogWriter(self.log_dir / "sitl.tlog")
        self.link = self._open_link(bind, stack_system_id, signing_key)
        # what the plant tells the stack every tick: the sensors' deliveries and the truth
        self.sensors = Sensors(self.sensors_cfg, sim.dt_s, self.sc.data["scenario"]["seed"])
        self.messages = self._tick_messages()
        # what the stack's answers do to the plant
        self.actuators = self._actuator_input()
        self.fault_injection = FaultInjection(sim.mu_grid, sim.dt_s)
        self.running = True
        self.stop_reason = ""
        self.k = 0
        self.stats = PlantStats()
        self.esc = EscWatch(self.sensors_cfg["esc"], self._say, sim.w_cmd, sim.plant.w_min)   # real time
        try:
            self.progress = ProgressFile(progress) if progress is not None else None
        except OSError as exc:
            raise ValueError(f"--progress {progress}: {exc.strerror}") from None
        self.paced = paced

    def _open_link(self, bind, stack_system_id: int, signing_key):
        """The plant's MAVLink endpoint: UDP, the own protocol (``sitl.px4_api``: PX4's, TCP)."""
        return MavUdp(bind, None, self.SYSTEM_ID, mavlink.MAV_COMP_ID_AUTOPILOT1,
                      accept_system=stack_system_id, tlog=self.tlog, clock_us=self.clock.stamp_us,
                      signing=Signing(signing_key, link_id=1) if signing_key else None,
                      hot_types=("HIL_ACTUATOR_CONTROLS",))

    def _tick_messages(self):
        """What the plant sends every tick (``sitl.plant_messages.TickMessages``)."""
        return TickMessages(self.link.codec, self.sim.x, self.sim.out, self.sensors)

    def _actuator_input(self):
        """The stack's HIL_ACTUATOR_CONTROLS to the rotor command (``sitl.plant_input.ActuatorInput``:
        the own protocol's mapping; ``sitl.px4_api``: PX4's)."""
        plant = self.sim.plant
        return ActuatorInput(self.sim.w_cmd, plant.w_min, plant.w_max)

    def _receive_answer(self, t_us: int) -> bool:
        """Lockstep: read one datagram from the stack and apply it; True if it answered sample
        ``t_us``. The usual datagram, a lone HIL_ACTUATOR_CONTROLS, takes the link's
        single-packet lane. A repeat of an answer to an earlier sample (the stack answering our
        retry after its first answer had come, only late) is counted and neither applied nor
        logged, so the log does not depend on retries."""
        mark = self.tlog.mark()
        actuators = self.actuators
        values = actuators.values
        msgs = self.link.receive_single(CONTROLS_LAYOUT, values)
        if msgs is None:
            stale = values[C_TIME] < t_us
        else:
            stale = bool(msgs) and all(m.get_type() == "HIL_ACTUATOR_CONTROLS" and m.values[C_TIME] < t_us
                                       for m in msgs)
        if stale:
            self.tlog.discard_from(mark)
            self.stats.repeated_answers += 1
            return False
        return actuators.apply(values, t_us) if msgs is None else self._handle(msgs, t_us)

    def _handle(self, msgs, t_us: int) -> bool:
        """Apply messages from the stack; True if the actuator answer for ``t_us`` arrived."""
        answered = False
        for m in msgs:
            t = m.get_type()
            if t == "HIL_ACTUATOR_CONTROLS":                 # hot lane: codec.Fields
                answered = self.actuators.apply(m.values, t_us) or answered
            elif t == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_INJECT_FAILURE:
                self.link.send(mavlink.MAVLink_command_ack_message(m.command, self.fault_injection.inject(m, self.k),
                                                                  0, 0, m.get_srcSystem(), m.get_srcComponent()))
            elif t == "TIMESYNC" and m.tc1 == 0:     # answer with this process's clock, ns
                self.link.send(mavlink.MAVLink_timesync_message(time.perf_counter_ns(), m.ts1))
        return answered

    # ---------------------------------------------------------------- run
    def run(self, startup_timeout_s: float = 60.0, stack_timeout_s: float | None = None) -> int:
        """Serve the flight until its end, a crash, a signal or a silent stack (for
        ``stack_timeout_s``, default the sensors file's ``esc.stop_after_s``); the logs are
        written whatever ends it. Returns 0, or 1 when no flight stack came."""
        if stack_timeout_s is None:
            stack_timeout_s = self.esc.stop_after_s
        with loop_process(self._stop):
            try:
                return self._fly(startup_timeout_s, stack_timeout_s)
            finally:
                self._save()                               # logs first, then the default handlers

    def _say(self, text: str, t_s: float) -> None:
        """An event of the plant: on stderr, in ``sitl.tlog`` (STATUSTEXT) and in the stats."""
        self.stats.event(text, t_s)
        console(f"sitl: {text} (t = {t_s:.3f} s)")
        self.link.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_CRITICAL, text.encode()[:50]))

    def _stop(self, signal_name: str) -> None:
        self.running = False
        self.stop_reason = f"signal {signal_name}"

    def _fly(self, startup_timeout_s: float, stack_timeout_s: float) -> int:
        link, stats, actuators = self.link, self.stats, self.actuators
        integrate, dt, n_ticks = self.sim.integrate, self.sim.dt_s, self.sim.n_ticks
        print(f"sitl: listening on {link.address[0]}:{link.address[1]}", flush=True)
        waited = 0.0
        while self.running and link.peer is None:       # the stack speaks first
            if link.wait(0.2):
                self._handle(link.receive(), -1)
            else:
                waited += 0.2
                if waited > startup_timeout_s:
                    self.stop_reason = "no flight stack"
                    print("sitl: no HEARTBEAT from a flight stack; stopping", file=sys.stderr)
                    return 1
        stats.start_loop()
        self.esc.start()
        k = 0
        self.k = 0
        while k < n_ticks and self.running:
            self.k = k
            if self.realtime:
                self.clock.wait_next()
                # ticks the wall clock skipped (the process was late): the world went on with
                # the command in force, so integrate them, without sensor output
                while k < min(self.clock.k, n_ticks - 1) and not self.stop_reason:
                    crash = integrate(k)
                    if crash:
                        self.stop_reason = crash
                    stats.skipped_ticks += 1
                    k += 1
                    self.k = k
                if self.stop_reason:
                    break
            t_s = k * dt
            t_us = int(round(t_s * 1e6))
            if self.progress is not None:
                self.progress.values[SIM_US] = t_us
                if self.paced:
                    self._wait_for_allowance(t_us)
            if not self.realtime:
                self.clock.set(t_us)
            link.send_packets(self.messages.packets(t_s, t_us))
            sensor_datagram = link.last_datagram
            self.sensors.prepare()              # off the critical path: the stack has the sample
            if self.realtime:
                # the answer to this sample usually comes within a fraction of a tick: wait
                # for it up to half a period, then integrate with the newest command
                deadline = time.perf_counter() + 0.5 * dt
                answered = self._handle(link.receive(), t_us)
                while not answered and self.running:
                    rest = deadline - time.perf_counter()
                    if rest <= 0 or not link.wait(rest):
                        break
                    answered = self._handle(link.receive(), t_us)
                stats.late_answers += 0 if answered else 1
                why = self.esc.tick(time.perf_counter(), t_s, actuators.commands)
                if why:
                    self.stop_reason = why
                    console(f"sitl: {self.stop_reason}; stopping")
            else:
                # wait for this sample's answer; other traffic does not count; after 20 ms
                # without it, send the sample again (a datagram may have been lost)
                sent_at = last_try = time.perf_counter()
                while self.running:
                    if link.wait(0.02, spin_s=0.005) and self._receive_answer(t_us):
                        break
                    now = time.perf_counter()
                    if now - sent_at >= stack_timeout_s:
                        self.running = False
                        self.stop_reason = f"flight stack silent for {stack_timeout_s:g} s"
                        console(f"sitl: {self.stop_reason}; stopping")
                    elif now - last_try >= 0.02:
                        link.resend(sensor_datagram)
                        stats.retries += 1
                        last_try = now
                if not self.running:
                    break
            crash = integrate(k)
            if crash:
                self.stop_reason = crash
            k += 1
            self.k = k
            if self.tlog.error and not stats.logging_off:        # the disk failed: say it once
                stats.logging_off = True
                console(f"sitl: {self.tlog.error}; the flight goes on")
                stats.event("logging off: sitl.tlog write failed", t_s)
            if self.stop_reason:
                break
        stats.end_loop()
        if not self.stop_reason:
            self.stop_reason = "end of flight"
        link.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_NOTICE,
                                                     f"{END_OF_FLIGHT} ({self.stop_reason})".encode()[:50]))
        return 0

    def _wait_for_allowance(self, t_us: int) -> None:
        """Paced lockstep: hold tick ``t_us`` until the progress file allows it (or a signal)."""
        allowed = self.progress.values
        while t_us > allowed[ALLOWED_US] and self.running:
            time.sleep(0.001)

    def _save(self):
        sim, stats = self.sim, self.stats
        h = sim.flown()
        n = len(h)
        data = {name: h[:, cols] for name, cols in HISTORY_LAYOUT.items()}
        wifi = self.sensors.mocap_link
        meta = {"scenario": self.sc.name, "sensors": self.sensors_cfg["sensors"]["description"],
                "stop_reason": self.stop_reason, "ticks": n, "link": self.link.stats.as_dict(),
                "wifi_sent": wifi.sent, "wifi_lost": wifi.lost, "realtime": self.realtime,
                "simulated_s": n * sim.dt_s, "max_touchdown_speed_m_s": sim.max_touchdown_speed_m_s,
                "events": list(stats.events), "rejected_values": self.actuators.rejected_values,
                "retries": stats.retries, "repeated_answers": stats.repeated_answers,
                "injected_faults": self.fault_injection.injected,
                "landed": sim.landed, "loop_wall_s": stats.loop_wall_s,
                "real_time_factor": stats.real_time_factor(n * sim.dt_s)}
        if self.realtime:
            meta["jitter_us"] = self.clock.jitter_us()
            meta["missed_deadlines"] = self.clock.missed
            meta["late_answers"] = stats.late_answers
            meta["skipped_ticks"] = stats.skipped_ticks
        self.tlog.close()                     # the rest of the log first: its fate goes in the stats
        meta["log_error"] = self.tlog.error
        meta["log_dropped_records"] = self.tlog.dropped_records
        write_or_say("sitl", self.log_dir / "plant_history.npz",
                     lambda: save_flight_data(self.log_dir / "plant_history.npz",
                                              FlightData.from_ticks(data, meta, "plant")))
        write_or_say("sitl", self.log_dir / "sitl_stats.json",
                     lambda: write_text_atomic(self.log_dir / "sitl_stats.json", json.dumps(meta, indent=2)))
        self.link.close()
        if self.progress is not None:
            self.progress.close()


def main_run(args, plant_class=None, default_bind: str = "127.0.0.1:14560", **plant_options) -> int:
    """``sitl run``: pin, start ``plant_class`` (default :class:`PlantProcess`; ``plant_options``
    go to its constructor) on ``--bind`` (default ``default_bind``), serve the flight, say how it
    ended. Returns the exit status (2: a refused option or start)."""
    if args.cpu is not None:
        try:
            pin_to_cpu(args.cpu, "--cpu")
        except ValueError as exc:
            print(f"sitl: error: {exc}", file=sys.stderr)
            return 2
    if not args.startup_timeout >= 0:
        print(f"sitl: error: --startup-timeout {args.startup_timeout:g}: expected seconds >= 0 (0: no limit)",
              file=sys.stderr)
        return 2
    bind_text = args.bind or default_bind
    p = start_or_report("sitl", bind_text, lambda: (plant_class or PlantProcess)(
        args.scenario, args.sensors, parse_address(bind_text, "--bind", allow_any_port=True), args.log,
        args.realtime, signing_key=load_signing_key(args.signing_key) if args.signing_key else None,
        progress=args.progress, paced=args.paced, **plant_options))
    if p is None:
        return 2
    rc = p.run(startup_timeout_s=args.startup_timeout or math.inf)
    wifi = p.sensors.mocap_link
    console(f"sitl: {p.k} ticks, stopped: {p.stop_reason}; refused input: {p.link.stats.refused()}; "
            f"mocap sent {wifi.sent}, lost {wifi.lost}", stdout=True)
    return rc


def add_run_parser(sub):
    r = sub.add_parser("run", help="the plant process: serve a flight stack over MAVLink/UDP")
    r.add_argument("scenario")
    r.add_argument("--sensors", help="sensors name or path (default: the scenario's)")
    r.add_argument("--bind", help="HOST:PORT to listen on (port 0: any free port; default 127.0.0.1:14560, "
                                  "with --api px4 127.0.0.1:4560)")
    r.add_argument("--log", default="runs/flight", help="log folder")
    r.add_argument("--realtime", action="store_true")
    r.add_argument("--cpu", type=int, help="run on this CPU only (real time: not on the flight stack's)")
    r.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing key file (64 hex characters or a passphrase): sign and require signatures")
    r.add_argument("--progress", metavar="FILE",
                   help="write the simulated time of every tick to FILE (sitl.progress.ProgressFile, 16 bytes)")
    r.add_argument("--startup-timeout", type=float, default=60.0, metavar="SECONDS",
                   help="stop when no flight stack has spoken after this long (default 60; 0: wait for it, as "
                        "the launcher of sitl fly --mavlink does: it stops the plant if the stack never comes)")
    r.add_argument("--paced", action="store_true",
                   help="lockstep: fly no further than the simulated time another process allows in --progress FILE")
    return r


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="sitl-run")
    sub = p.add_subparsers(dest="command", required=True)
    add_run_parser(sub)
    return main_run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
