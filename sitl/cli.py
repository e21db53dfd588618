"""Command line: ``sitl fly SCENARIO ...`` (one in-process run) and ``sitl study`` (Sec. 4).

User mistakes (a bad parameter file, an unknown scenario, a malformed ``--ks``) end with one
line naming the file, key or option and what was expected, and exit status 2.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from flightstack.params import ParamError, parse_ks

__all__ = ["main"]


def _ks(text: str):
    """``--ks`` option parser (see ``flightstack.params.parse_ks``)."""
    try:
        return parse_ks(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _summary(m: dict) -> str:
    def f(v):
        return "-" if v is None else ("(" + ", ".join(f"{x:.3g}" for x in v) + ")" if isinstance(v, list) else f"{v:.3g}")
    e = m["rms_error_deg"] or {}
    pf = m["rms_error_post_fault_deg"] or {}
    lines = [
        f"scenario {m['scenario']}  controller {m['controller']}  K_s {f(m['ks'])}",
        f"crashed: {m['crashed']}" + (f" ({m['crash_reason']})" if m["crashed"] else "")
        + f"   simulated {m['simulated_s']:.2f} s at {m['real_time_factor']:.0f}x real time",
        "RMS attitude error from 1 s [deg]: phi {0} theta {1} psi {2}".format(
            f(e.get("phi")), f(e.get("theta")), f(e.get("psi"))),
        "RMS attitude error after t_f [deg]: phi {0} theta {1} psi {2}".format(
            f(pf.get("phi")), f(pf.get("theta")), f(pf.get("psi"))),
        f"height RMS error from 3 s: {f(m['height_rms_error_m'])} m",
        f"max |nu_eq| (p, q, r, T/m): {f(m['max_abs_nu_eq'])}",
        f"max |sigma| (p, q, r, T/m): {f(m['max_abs_sigma'])}",
        f"time off the sliding band [s]: {f(m['sliding_lost_s'])}",
        f"rotor saturated [s]: {f(m['rotor_saturated_s'])}",
    ]
    return "\n".join(lines)


def _cmd_fly(args) -> int:
    from tools.figures import write_figures
    from tools.history import save_history
    from tools.metrics import flight_metrics

    from .fly import fly, load_controller, load_scenario

    sc = load_scenario(args.scenario)
    ctrl = load_controller(args.controller or sc.data["controller"])
    hist = fly(sc, ctrl, args.ks)
    m = flight_metrics(hist)
    out = Path(args.out or f"runs/{sc.name}_{m['controller']}")
    out.mkdir(parents=True, exist_ok=True)
    save_history(out / "history.npz", hist)
    (out / "metrics.json").write_text(json.dumps(m, indent=2))
    if not args.no_figures:
        write_figures([hist], [m["controller"]], out, f"{sc.name}: {m['controller']} K_s {m['ks']}")
    print(_summary(m))
    print(f"wrote {out}/ (history.npz, metrics.json{'' if args.no_figures else ', figures'})")
    return 0


def _cmd_study(args) -> int:
    from .study import format_table, run_study

    res = run_study(args.study, args.out, figures=not args.no_figures)
    print()
    print(format_table(res["runs"]))
    print()
    for c in res["claims"]:
        print(f"[reproduced: {c['reproduced']}] {c['paper']}\n    measured: {c['measured']}")
    print(f"\nwrote {args.out}/study.md, study.json and one folder per run")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="sitl", description="Bebop 2 SITL: fly the INDI-/NDI-SMC/SMDO flight stack.")
    sub = p.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fly", help="fly one scenario in-process")
    f.add_argument("scenario", help="scenario name in params/scenarios or a YAML path")
    f.add_argument("--controller", help="indi-smc | ndi-smc | indi, or a controller YAML path "
                                        "(default: the scenario's)")
    f.add_argument("--ks", type=_ks, help="SMDO switching gains KP,KQ,KR,KT (replace the file's)")
    f.add_argument("--out", help="output folder (default runs/SCENARIO_CONTROLLER)")
    f.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    s = sub.add_parser("study", help="fly the Sec. 4 study and print the comparison table")
    s.add_argument("--study", default="sec4", help="study name in params/studies or a YAML path")
    s.add_argument("--out", default="runs/sec4", help="output folder")
    s.add_argument("--no-figures", action="store_true")
    from .bridge import add_run_parser, main_run
    from .launch import add_flight_parser, main_flight
    add_run_parser(sub)
    add_flight_parser(sub)
    args = p.parse_args(argv)
    try:
        if args.command == "run":
            return main_run(args)
        if args.command == "flight":
            return main_flight(args, _ks(args.ks) if args.ks else None)
        return {"fly": _cmd_fly, "study": _cmd_study}[args.command](args)
    except ParamError as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return 2
    except argparse.ArgumentTypeError as exc:
        print(f"sitl: error: --ks: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sitl: interrupted; outputs written so far are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
