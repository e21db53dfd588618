"""Command line ``sitl``: ``fly`` (one flight: in process, or ``--mavlink`` as the plant and the
flight stack in two processes), ``study`` (a list of flights and the paper's claims), ``run``
(the plant process alone), ``campaign`` and ``tune`` (``sitl.campaign.cli``).

User mistakes (a bad parameter file, an unknown scenario, a malformed ``--ks``) end with one
line naming the file, key or option and what was expected, and exit status 2.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from flightstack.schema import ParamError, parse_ks
from flightstack.process import add_link_options, gcs_peers
from sitl import airframe_check, api
from sitl.campaign import cli as campaign_cli
from sitl.config import load_scenario
from sitl.launcher import child_reasons, fly_mavlink, mavlink_history
from sitl.plant_process import add_run_parser, main_run
from sitl.px4_api import add_api_options, main_run as main_run_px4
from sitl.study import format_table, run_study
from tools.figures import write_figures
from tools.flightdata import save_flight_data
from tools.metrics import flight_metrics, flight_warnings, summary_text

__all__ = ["main"]


def _ks(text: str):
    """``--ks`` option parser (see ``flightstack.schema.parse_ks``)."""
    try:
        return parse_ks(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _cmd_fly(args) -> int:
    sc = load_scenario(args.scenario)           # refuse a bad scenario before starting anything
    if args.mavlink:
        return _fly_mavlink(args, sc)
    hist = api.fly(sc, args.controller, args.ks).data
    m = _with_warnings(hist, flight_metrics(hist))
    out = Path(args.out or f"runs/{sc.name}_{m['controller']}")
    out.mkdir(parents=True, exist_ok=True)
    save_flight_data(out / "history.npz", hist)
    (out / "metrics.json").write_text(json.dumps(m, indent=2))
    if not args.no_figures:
        write_figures([hist], out, f"{sc.name}: {m['controller']} K_s {m['ks']}", [m["controller"]])
    print(summary_text(m))
    print(f"wrote {out}/ (history.npz, metrics.json{'' if args.no_figures else ', figures'})")
    return 0


def _with_warnings(hist, m: dict) -> dict:
    """``m`` with the flight's warnings (``tools.metrics.flight_warnings``) when it has any."""
    w = flight_warnings(hist, m)
    return dict(m, warnings=w) if w else m


def _fly_mavlink(args, sc) -> int:
    out = Path(args.out or f"runs/flight_{sc.name}")
    res = fly_mavlink(str(sc.path), out, args.controller, args.ks, args.sensors, args.params, args.realtime,
                      gcs=args.gcs, signing_key_file=args.signing_key,
                      gcs_signing_key_file=args.gcs_signing_key, gcs_bind=args.gcs_bind)
    fs, pl = res.get("flightstack"), res.get("sitl")
    rate = sc.data["scenario"]["control_rate_hz"]
    print(f"plant: {pl['stop_reason'] if pl else 'no stats'}; stack: {fs['stop_reason'] if fs else 'no stats'}")
    for path, line in child_reasons(out):     # each child's refusals, errors and warnings, with their file
        print(f"  {path}: {line}", file=sys.stderr)
    if fs:
        for e in fs["events"]:
            print(f"  t = {e['t_s']:.3f} s: {e['text']}")
        print(f"  stack refused input: {fs['link']['refused']}, ticks {fs['ticks']}")
        if fs.get("stalls"):
            print(f"  not a clean flight: the stack's loop stalled {len(fs['stalls'])} time(s), longest "
                  f"{max(e['length_s'] for e in fs['stalls']):.3f} s")
    if pl:
        loop = "real-time loop" if pl.get("realtime") else "lockstep loop"
        print(f"simulated {pl['ticks'] / rate:.2f} s; {loop} at {pl.get('real_time_factor') or 0:.1f}x real time")
        for e in pl.get("events", []):
            print(f"  plant, t = {e['t_s']:.3f} s: {e['text']}")
    if fs and (out / "flightstack.tlog").exists() and (out / "plant_history.npz").exists():
        h = mavlink_history(res, sc)
        m = _with_warnings(h, flight_metrics(h))
        (out / "metrics.json").write_text(json.dumps(m, indent=2))
        if not args.no_figures:
            write_figures([h], out, f"{sc.name} over MAVLink: {m['controller']} K_s {m['ks']}", [m["controller"]])
        print(summary_text(m))
    kept = sorted(p.name for p in out.iterdir() if p.suffix in (".tlog", ".npz", ".json", ".png"))
    print(f"logs in {out}/: {', '.join(kept) if kept else 'none'}")
    return 0 if res["plant_rc"] == 0 and res["stack_rc"] == 0 else 1


def _cmd_study(args) -> int:
    res = run_study(args.study, args.out, figures=not args.no_figures)
    print()
    print(format_table(res["runs"]))
    print()
    for c in res["claims"]:
        print(f"[reproduced: {c['reproduced']}] {c['paper']}\n    measured: {c['measured']}")
    print(f"\nwrote {args.out}/study.md, study.json and one folder per run")
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sitl", description="Bebop 2 SITL: fly the INDI-/NDI-SMC/SMDO flight stack.")
    sub = p.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fly", help="fly one scenario: in process, or with --mavlink as two MAVLink processes")
    f.add_argument("scenario", help="scenario name in params/scenarios or a YAML path")
    f.add_argument("--controller", help="indi-smc | ndi-smc | indi, or a controller YAML path "
                                        "(default: the scenario's)")
    f.add_argument("--ks", type=_ks, help="SMDO switching gains KP,KQ,KR,KT (replace the file's)")
    f.add_argument("--out", help="output folder (default runs/SCENARIO_CONTROLLER; with --mavlink runs/flight_SCENARIO)")
    f.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    m = f.add_argument_group("two processes over MAVLink (paper Sec. 5)")
    m.add_argument("--mavlink", action="store_true",
                   help="the plant (sitl run) and the flight stack (flightstack run) as two processes over UDP")
    m.add_argument("--sensors", help="sensors name or path (default: the scenario's)")
    m.add_argument("--params", help="flight-stack settings name or path (default: the scenario's)")
    m.add_argument("--realtime", action="store_true", help="on the wall clock instead of lockstep")
    add_link_options(m)
    s = sub.add_parser("study", help="fly the Sec. 4 study and print the comparison table")
    s.add_argument("--study", default="sec4", help="study name in params/studies or a YAML path")
    s.add_argument("--out", default="runs/sec4", help="output folder")
    s.add_argument("--no-figures", action="store_true")
    add_api_options(add_run_parser(sub))                   # --api px4: sitl.px4_api
    campaign_cli.add_parsers(sub)
    airframe_check.add_parsers(sub)
    return p


def main(argv=None) -> int:
    p = _parser()
    args = p.parse_args(argv)
    if args.command == "fly" and not args.mavlink:
        given = [o for o in ("sensors", "params", "realtime", "signing_key", "gcs_signing_key", "gcs_bind") if getattr(args, o)]
        if given:
            p.error(f"--{given[0].replace('_', '-')}: only with --mavlink")
    if args.command == "fly":
        try:
            args.gcs = [f"{h}:{port}" for h, port in gcs_peers(args.gcs)]
        except ValueError as exc:
            p.error(str(exc))
    try:
        if args.command == "run" and args.api == "px4":
            return main_run_px4(args)                            # PX4's simulator API (docs/px4_api.md)
        if args.command == "run":
            return main_run(args)
        if args.command == "airframe":
            return args.func(args)
        if args.command in campaign_cli.COMMANDS:
            return campaign_cli.COMMANDS[args.command](args, p)
        return {"fly": _cmd_fly, "study": _cmd_study}[args.command](args)
    except ParamError as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sitl: interrupted; outputs written so far are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
