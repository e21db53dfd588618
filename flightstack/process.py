"""The flight-stack process: ``flightstack run``.

Talks MAVLink to the plant (``sitl run``) over UDP and sees only what a Bebop 2 would give it:
the IMU (HIL_SENSOR), mocap poses over Wi-Fi (ATT_POS_MOCAP) and ESC rotor speeds. Here the
parts are built from the parameter files and wired together, and the run's statistics written
at the end:

- ``flightstack.plant_link``: the HIL messages in and out (the plant link);
- ``flightstack.flight_loop``: the work of every tick and the lockstep and real-time loops;
- ``flightstack.modes``: modes, arming, take-off and landing, offboard setpoints, failsafes;
- ``flightstack.gcs``: the ground-station links (one per ``--gcs``) and the parameter service,
  over the values in force (``flightstack.parameter_store``) and a read-only view of the vehicle
  (``flightstack.vehicle``).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from flightstack.config import load_controller, load_scenario, load_stack
from flightstack.control.controller import FlightController
from flightstack.control.controller_params import build_controller_params
from flightstack.control.setpoints import setpoints_on_grid
from flightstack.estimation.ins import Ins
from flightstack.flight_loop import FlightLoop
from flightstack.frames import RPM_TO_RAD_S
from flightstack.gcs.link import GroundStations
from flightstack.gcs.param_protocol import ParameterTable
from flightstack.mavlink.signing import load_signing_key
from flightstack.mavlink.tlog import TlogWriter
from flightstack.modes import Modes
from flightstack.parameter_store import ParameterStore
from flightstack.schema import ParamError, parse_ks
from flightstack.plant_link import PlantLink
from flightstack.px4_sim_link import Px4SimLink, parse_simulator_url, px4_motor_map
from flightstack.runtime import loop_process, parse_address, pin_to_cpu, start_or_report, write_or_say, write_text_atomic, console
from flightstack.vehicle import FlightEvents, VehicleView, heartbeat_message

__all__ = ["FlightStack", "add_link_options", "gcs_peers", "main"]


class FlightStack:
    """One flight-stack instance bound to a plant link.

    Parameters
    ----------
    scenario, controller, stack : names or paths (see ``flightstack.config``)
    plant : (host, port) of the plant process
    log_dir : folder for ``flightstack.tlog`` and ``flightstack_stats.json``
    realtime : bool
    ks : optional K_s override
    bind : (host, port) of the plant-link socket, or None (any free port)
    gcs : list of (host, port), the ground stations (one link each), or None (no ground-station link)
    signing_key : 32-byte MAVLink 2 signing key of the plant link, or None (unsigned)
    gcs_signing_key : 32-byte key of the ground-station links, or None (unsigned)
    gcs_bind : the address the ground-station endpoints bind (``--gcs-bind``), or None: the
        interface that reaches each ground station
    simulator : None (the own protocol: ``plant``), or the text ``px4://HOST:PORT``: fly a
        simulator of PX4's simulator MAVLink API (``flightstack.px4_sim_link``) instead

    Attributes
    ----------
    plant : PlantLink; loop : FlightLoop; modes : Modes; controller : FlightController
    store : ParameterStore; parameters : ParameterTable; events : FlightEvents
    gcs : GroundStations or None; tlog : the flight log
    """

    def __init__(self, scenario, controller, stack, plant, log_dir, realtime=False, ks=None, bind=None, gcs=None,
                 signing_key=None, gcs_signing_key=None, gcs_bind=None, simulator=None):
        self.scenario = load_scenario(scenario)
        ctrl_cfg = load_controller(controller or self.scenario.data["controller"])
        cfg = load_stack(stack or self.scenario.data["stack"])
        if ctrl_cfg["estimation"]["angular_acceleration"] == "ideal":
            raise ParamError(ctrl_cfg["_path"], "estimation.angular_acceleration",
                             "'washout' (an ideal angular acceleration is not measurable over MAVLink)",
                             "ideal")
        rate = cfg["stack"]["loop_rate_hz"]
        dt = 1.0 / rate
        sc = self.scenario.data["scenario"]
        if abs(sc["control_rate_hz"] - rate) > 1e-9:
            raise ParamError(str(self.scenario.path), "scenario.control_rate_hz",
                             f"the flight stack's loop rate ({rate:g} Hz)", sc["control_rate_hz"])
        af = self.scenario.airframe
        self.controller = FlightController(build_controller_params(
            ctrl_cfg, af, rate, self.scenario.data["model_uncertainty"]["inertia_scale"], ks))
        if ks is not None:                     # the file dict holds the values in force
            ctrl_cfg["inner_loop"]["k_s"] = np.array(ks, dtype=float)
        g = af["environment"]["gravity_m_s2"]
        log_dir = Path(log_dir)
        log_dir.mkdir(parents=True, exist_ok=True)
        self.log_dir = log_dir
        self.tlog = TlogWriter(log_dir / "flightstack.tlog")
        self.events = FlightEvents()
        w_min, w_max = af["actuator"]["min_speed_rpm"] * RPM_TO_RAD_S, af["actuator"]["max_speed_rpm"] * RPM_TO_RAD_S
        if simulator is None:
            self.plant = PlantLink(bind, plant, cfg, self.tlog, w_min, w_max, g, realtime, self.events, signing_key)
        else:
            self.plant = Px4SimLink(parse_simulator_url(simulator), px4_motor_map(af, f"{self.scenario.path} (airframe)"),
                                    cfg, self.tlog, w_min, w_max, g, realtime, self.events, signing_key)
        self.events.attach(self.plant, flight_log=True)
        # the mission's setpoints on the tick grid (the plant's ticks are multiples of dt)
        commands = self.scenario.data["commands"]
        mission = setpoints_on_grid(np.arange(int(round(sc["duration_s"] * rate)) + 1) * dt, commands)
        self.modes = Modes(cfg, commands, mission, dt, g)
        self.loop = FlightLoop(self.plant, self.controller, Ins(cfg["estimator"], dt, g), self.modes, cfg,
                               self.events, g)
        self.store = ParameterStore(self.controller, ctrl_cfg, cfg, log_dir)
        self.parameters = ParameterTable(self.store)     # every tunable value as a MAVLink parameter
        self.gcs = None
        if gcs:
            self.gcs = GroundStations(gcs, gcs_bind, vehicle=VehicleView(self.loop), modes=self.modes,
                                      parameters=self.parameters, store=self.store, events=self.events,
                                      relay_fault=self.plant.relay_fault, signing_key=gcs_signing_key)
            for station in self.gcs.stations:
                self.events.attach(station.link)
            self.loop.add_ground_station(self.gcs)
        self.stats = None

    def run(self) -> int:
        """Fly until the plant ends the flight, goes silent, or a signal arrives. Returns 0/1."""
        loop = self.loop
        with loop_process(lambda name: loop.stop(f"signal {name}")):
            try:
                for i in range(len(self.parameters)):    # the parameters in force open the log
                    self.plant.log_only(self.parameters.value_message(i))
                self.plant.send(heartbeat_message(self.modes))     # the stack speaks first
                loop.run()
            finally:
                self._finish()                             # logs first, then the default handlers
        if loop.watch.stalls:                              # not a clean flight, whatever ended it
            return 1
        reason = loop.watch.stop_reason
        return 0 if reason == "end of flight" or reason.startswith("signal") else 1

    def _finish(self):
        loop, plant = self.loop, self.plant
        stats = {"ticks": loop.ticks, "stop_reason": loop.watch.stop_reason, "mode": self.modes.mode,
                 "rejected_values": plant.counts.rejected_values, "duplicate_samples": plant.counts.duplicate_samples,
                 "events": list(self.events.events), "events_dropped": self.events.dropped,
                 "refusals_unsaid": self.events.refusals_unsaid, "link": plant.udp.stats.as_dict(),
                 "kernel_drops": plant.udp.kernel_drops(),
                 "mocap_rejected_old": loop.ins.rejected_old,
                 "controller": self.store.controller_file["controller"]["type"],
                 "ks": [float(v) for v in self.controller.params.k_s], "scenario": self.scenario.name}
        if not plant.lockstep:
            st = loop.watch.meter.stats()
            stats["jitter_us"] = {k: st[k] for k in ("p50", "p99", "max", "ticks")}
            stats["overruns"] = loop.watch.meter.overruns
            stats["late_ticks"] = st["missed_deadlines"]       # interval > 1.5 periods
            stats["missed_deadlines"] = plant.counts.samples_skipped  # IMU samples never given their own tick
            stats["clock_offset_us"] = plant.sync.offset_us
            stats["stalls"] = list(loop.watch.stalls)
        if self.gcs is not None:
            stats["gcs"] = self.gcs.stats()
        if hasattr(plant, "protocol_stats"):
            stats["simulator_api"] = plant.protocol_stats()
        self.tlog.close()                     # the rest of the log first: its fate goes in the stats
        stats["log_error"] = self.tlog.error
        stats["log_dropped_records"] = self.tlog.dropped_records
        write_or_say("flightstack", self.log_dir / "flightstack_stats.json",
                     lambda: write_text_atomic(self.log_dir / "flightstack_stats.json", json.dumps(stats, indent=2)))
        self.close()
        self.stats = stats

    def close(self) -> None:
        """Close both links and the flight log."""
        if self.gcs is not None:
            self.gcs.close()
        self.store.close()
        self.tlog.close()
        self.plant.close()


def gcs_peers(given) -> list:
    """The ground stations of the ``--gcs`` options given (a list of texts, or None: the default
    127.0.0.1:14550) as (host, port), [] for 'none'; ValueError for a malformed or repeated one."""
    given = given or ["127.0.0.1:14550"]
    if "none" in given:
        if len(given) > 1:
            raise ValueError("--gcs: 'none' with other ground stations")
        return []
    peers = [parse_address(g, "--gcs") for g in given]
    if len(set(peers)) < len(peers):
        raise ValueError(f"--gcs: a ground station given twice: {', '.join(given)}")
    return peers


def add_link_options(parser) -> None:
    """The ground-station and signing options of ``flightstack run`` (also taken by ``sitl fly
    --mavlink``, which passes them on): ``--gcs``, ``--gcs-bind``, ``--signing-key``,
    ``--gcs-signing-key``."""
    parser.add_argument("--gcs", action="append", metavar="HOST:PORT|none",
                        help="a ground station's HOST:PORT, one link each (give it again for more; default "
                             "127.0.0.1:14550, the usual; 'none': no ground-station link)")
    parser.add_argument("--gcs-bind", metavar="HOST",
                        help="the address the ground-station endpoints listen on (default: the interface that "
                             "reaches each ground station, 127.0.0.1 for one on this host; 0.0.0.0: every "
                             "interface)")
    parser.add_argument("--signing-key", metavar="FILE",
                        help="MAVLink 2 signing key file (64 hex characters or a passphrase) of the plant link, "
                             "and of the ground-station links unless --gcs-signing-key: sign everything sent, "
                             "refuse unsigned, wrongly signed and replayed input")
    parser.add_argument("--gcs-signing-key", metavar="FILE|none",
                        help="the ground-station links' own signing key file ('none': unsigned)")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="flightstack", description="The INDI-/NDI-SMC/SMDO flight stack (MAVLink).")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="fly against a plant process (sitl run)")
    r.add_argument("scenario", help="scenario name or path (commands, model uncertainty)")
    r.add_argument("--controller", help="controller name or path (default: the scenario's)")
    r.add_argument("--params", help="flight-stack settings name or path (default: the scenario's)")
    r.add_argument("--ks", help="K_s override KP,KQ,KR,KT")
    r.add_argument("--plant", default="127.0.0.1:14560", help="plant address HOST:PORT")
    r.add_argument("--bind", help="HOST:PORT of the stack's plant-link socket (default: any free port)")
    r.add_argument("--simulator", metavar="px4://HOST:PORT",
                   help="fly a simulator of PX4's simulator MAVLink API (TCP client, as PX4 SITL; usually "
                        "px4://127.0.0.1:4560) instead of the plant of --plant; docs/px4_api.md")
    r.add_argument("--log", default="runs/flight", help="log folder")
    r.add_argument("--realtime", action="store_true")
    r.add_argument("--cpu", type=int, help="run on this CPU only (real time: not on the plant's)")
    add_link_options(r)
    a = p.parse_args(argv)

    def make():
        if a.cpu is not None:
            pin_to_cpu(a.cpu, "--cpu")
        try:
            ks = parse_ks(a.ks) if a.ks else None
        except ValueError as exc:
            raise ValueError(f"--ks: {exc}") from None
        key = load_signing_key(a.signing_key) if a.signing_key else None
        return FlightStack(a.scenario, a.controller, a.params, parse_address(a.plant, "--plant"), a.log,
                           a.realtime, ks, parse_address(a.bind, "--bind", allow_any_port=True) if a.bind else None,
                           gcs_peers(a.gcs), key,
                           key if a.gcs_signing_key is None else
                           None if a.gcs_signing_key == "none" else load_signing_key(a.gcs_signing_key),
                           a.gcs_bind, a.simulator)
    fs = start_or_report("flightstack", a.bind, make)
    if fs is None:
        return 2
    host, port = fs.plant.address
    if a.simulator:
        print(f"flightstack: connecting to px4://{host}:{port}", flush=True)
    else:
        print(f"flightstack: listening on {host}:{port}", flush=True)     # the plant link (--bind port 0: any)
    rc = fs.run()
    s = fs.stats
    gcs_in = s["gcs"]["link"]["input_cpu"] if "gcs" in s else None
    stalls = s.get("stalls") or []
    console(f"flightstack: {s['ticks']} ticks, stopped: {s['stop_reason']}"
          + (f" after {len(stalls)} stall(s), longest {max(e['length_s'] for e in stalls):.3f} s: not a clean flight"
             if stalls else "")
          + f"; refused input: {s['link']['refused']}"
          + (f"; jitter p99 {s['jitter_us']['p99']:.0f} us" if "jitter_us" in s and s["jitter_us"]["p99"] else "")
          + (f"; ground-station input (CPU) p99 {gcs_in['p99_us']:.0f} us, max {gcs_in['max_us']:.0f} us per tick"
             if gcs_in and gcs_in["calls"] else ""), stdout=True)
    return rc


if __name__ == "__main__":
    sys.exit(main())
