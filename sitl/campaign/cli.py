"""The ``sitl campaign`` and ``sitl tune`` commands (registered by ``sitl.cli``).

::

    sitl campaign FILE [--out DIR] [--workers N] [--scheduler ADDRESS] [--no-figures] [--limit N]
                       [--flush-rows N] [--window N] [--chunk N] [--no-progress]
    sitl campaign report DIR [--no-figures] [--html]
    sitl campaign claims DIR          # the paper's Sec. 4 claims per variant, judged with several bands
    sitl campaign bound DIR [--variant LABEL ...]   # the structural bound of its Sec. 4 runs
    sitl campaign rerun DIR RUN_ID [--out DIR] [--no-figures]
    sitl campaign rate DIR [--gains DIR ...] [--out DIR] [--variant LABEL] [--no-bounds] [--no-figures]
    sitl tune SCENARIO [--controller C] [--ks KP,KQ,KR,KT] [--channels p,q,r,T] [--max-lost-s 0.1]
                       [--tolerance 0.05] [--margin 0.1] [--max-flights 200] [--out DIR]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from flightstack.control.laws import law_of
from flightstack.config import load_controller
from flightstack.schema import ParamError, parse_ks, validate
from sitl.campaign.bound import write_bound
from sitl.campaign.claims import write_claims
from sitl.campaign.engine import run_campaign
from sitl.campaign.results import FolderInUse
from sitl.campaign.rate import write_rate
from sitl.campaign.report import write_report
from sitl.campaign.rerun import rerun
from sitl.campaign.schema import TUNE_SCHEMA, parse_channels
from sitl.campaign.tune import tune_gains, tune_markdown
from tools.text import format_values
from sitl.config import load_scenario

__all__ = ["add_parsers", "COMMANDS"]


def _ks(text: str):
    try:
        return parse_ks(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _positive(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return v


def add_parsers(sub) -> None:
    """Add ``campaign`` and ``tune`` to the ``sitl`` subcommands."""
    c = sub.add_parser("campaign", help="fly a campaign (thousands of runs) on a Dask cluster; "
                                        "'campaign report DIR', 'campaign claims DIR', 'campaign bound DIR', "
                                        "'campaign rerun DIR RUN_ID', 'campaign rate DIR'",
                       description="sitl campaign FILE | sitl campaign report DIR | sitl campaign claims DIR | "
                                   "sitl campaign bound DIR | sitl campaign rerun DIR RUN_ID | "
                                   "sitl campaign rate DIR [--gains DIR]")
    c.add_argument("target", help="campaign name in params/campaigns or a YAML path; or 'report' / 'claims' / "
                                  "'bound' / 'rerun' / 'rate'")
    c.add_argument("more", nargs="*", help="report, claims, bound, rate: DIR; rerun: DIR RUN_ID")
    c.add_argument("--out", help="output folder (campaign: default runs/campaigns/NAME; rerun: default "
                                 "DIR/rerun/RUN_ID)")
    c.add_argument("--workers", type=_positive, help="local worker processes (default: one per core)")
    c.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://HOST:PORT")
    c.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    c.add_argument("--html", action="store_true", help="report: also DIR/report.html, the envelope and survival "
                                                       "interactive (runs and their rerun command on hover)")
    c.add_argument("--limit", type=_positive, help="fly only the first N runs of the campaign")
    c.add_argument("--flush-rows", type=_positive, default=64, help="rows per Parquet part file (default 64)")
    c.add_argument("--window", type=_positive, help="runs in flight at most (default two tasks per worker, at least 8)")
    c.add_argument("--chunk", type=_positive,
                   help="runs per Dask task (default 8 in-process flights, 1 gains search or MAVLink run): "
                        "a task's overhead is shared")
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.add_argument("--variant", action="append", metavar="LABEL",
                   help="bound, rate: only this variant's runs (repeatable; default every variant)")
    c.add_argument("--no-bounds", action="store_true", help="rate: the stored maxima only, no run flown again")
    c.add_argument("--gains", metavar="DIR", action="append",
                   help="rate: a gains search (mode: tune) folder of the rate campaign (repeatable: "
                        "sec4_rate_gains and sec4_rate_gains_washout)")
    t = sub.add_parser("tune", help="search the smallest switching gains K_s that keep sliding held")
    t.add_argument("scenario", help="scenario name in params/scenarios or a YAML path")
    t.add_argument("--controller", help="indi-smc | ndi-smc, or a controller YAML path (default: the scenario's)")
    t.add_argument("--ks", type=_ks, help="starting gains KP,KQ,KR,KT (default: the controller file's)")
    t.add_argument("--channels", default="p,q,r,T", help="channels to search (default p,q,r,T)")
    t.add_argument("--max-lost-s", type=float, default=None, help="sliding held: each searched channel off its "
                                                                 "band at most this long, s (default 0.1)")
    t.add_argument("--tolerance", type=float, default=None, help="stop within this fraction (default 0.05)")
    t.add_argument("--margin", type=float, default=None, help="eta of the start estimate, fraction of max|eps| "
                                                              "(default 0.1)")
    t.add_argument("--max-flights", type=_positive, default=None, help="flights at most (default 200)")
    t.add_argument("--out", help="output folder (default runs/tune_SCENARIO_CONTROLLER)")


def _cmd_campaign(args, parser) -> int:
    if args.variant and args.target not in ("bound", "rate"):
        parser.error("--variant: only with 'campaign bound DIR' or 'campaign rate DIR'")
    if args.gains and args.target != "rate":
        parser.error("--gains: only with 'campaign rate DIR'")
    if args.target in ("report", "claims", "bound", "rerun", "rate"):
        want = 2 if args.target == "rerun" else 1
        if len(args.more) != want:
            parser.error(f"campaign {args.target}: expected {'DIR' if want == 1 else 'DIR RUN_ID'}")
        if not (Path(args.more[0]) / "results").is_dir():
            raise ParamError(args.more[0], "<folder>", "a campaign folder (with results/)", "no results folder")
        if args.target == "report":
            print(f"wrote {write_report(args.more[0], figures=not args.no_figures)}")
            if args.html:
                from sitl.campaign.report_html import write_report_html
                print(f"wrote {write_report_html(args.more[0])}")
            return 0
        if args.target == "claims":
            print(f"wrote {write_claims(args.more[0])}")
            return 0
        if args.target == "bound":
            print(f"wrote {write_bound(args.more[0], args.variant)}")
            return 0
        if args.target == "rate":
            for g in args.gains or []:
                if not (Path(g) / "results").is_dir():
                    raise ParamError(g, "--gains", "a campaign folder (with results/)", "no results folder")
            path = write_rate(args.more[0], args.gains, args.out, figures=not args.no_figures, variants=args.variant,
                              bounds=not args.no_bounds)
            print(f"wrote {path}")
            return 0
        rerun(args.more[0], args.more[1], args.out, figures=not args.no_figures)
        return 0
    if args.more:
        parser.error(f"campaign FILE: unexpected {' '.join(args.more)}")
    if args.workers and args.scheduler:
        parser.error("--workers: only for the local cluster, not with --scheduler")
    try:
        return run_campaign(args.target, args.out, workers=args.workers, scheduler=args.scheduler,
                            figures=not args.no_figures, limit=args.limit, flush_rows=args.flush_rows,
                            window=args.window, progress=not args.no_progress, chunk=args.chunk)
    except FolderInUse as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return 2


def _cmd_tune(args, parser) -> int:
    sc = load_scenario(args.scenario)
    ctrl = load_controller(args.controller or sc.data["controller"])
    channels = parse_channels(args.channels)
    for name in ("max_lost_s", "tolerance", "margin", "max_flights"):      # the campaign file's bounds
        if getattr(args, name) is not None:
            opt = "--" + name.replace("_", "-")
            validate({opt: getattr(args, name)}, {opt: TUNE_SCHEMA[name]}, "sitl tune")
    typ = ctrl["controller"]["type"]
    if not law_of(ctrl).smc:
        raise ParamError(ctrl["_path"], "controller.type", "an SMC/SMDO controller (indi-smc or ndi-smc) for the "
                                                           "gains search", typ)
    out = Path(args.out or f"runs/tune_{sc.name}_{typ}")
    print(f"gains search: {sc.name}, {typ}, channels {args.channels}")
    res = tune_gains(sc, ctrl, args.ks, channels=channels, max_lost_s=args.max_lost_s, tolerance=args.tolerance,
                     margin=args.margin, max_flights=args.max_flights, echo=print)
    out.mkdir(parents=True, exist_ok=True)
    res.update(scenario=sc.name, controller=typ, controller_file=ctrl["_path"])
    (out / "tune.json").write_text(json.dumps(res, indent=2))
    (out / "tune.md").write_text(tune_markdown(res, f"{sc.name}, {typ}"))
    if res["held"]:
        print(f"K_s = {format_values(res['ks'], 4)} in {res['flights']} flights"
              + (f"; {res['note']}" if res["note"] else ""))
    else:
        print(f"no holding gains found in {res['flights']} flights: {res['note']}")
    print(f"wrote {out}/tune.json, tune.md")
    return 0 if res["held"] else 1


COMMANDS = {"campaign": _cmd_campaign, "tune": _cmd_tune}
