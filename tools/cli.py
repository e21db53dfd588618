"""``fsa``: flight-stack analysis of telemetry logs.

Commands::

    fsa analyze FLIGHT.tlog [--out DIR]            figures, metrics.json, summary.md
    fsa compare A.tlog B.tlog ... [--out DIR] [--labels A,B,...]
                                                   the figures overlaid, compare.md, metrics.json
    fsa gains FLIGHT.tlog [--margin F | --eta E]   smallest K_s the flight shows was needed
    fsa export FLIGHT.tlog --csv DIR               time histories as CSV
    fsa identify FLIGHT.tlog [--from S] [--out F]  control effectiveness G1, G2 from the log
    fsa report LOG|RUN_DIR [--out DIR]             one interactive, self-contained HTML page per flight
    fsa compare ... --html                         also compare.html: the flights on one time axis

Common options: ``--ks KP,KQ,KR,KT`` (gains flown, when the log has no PARAM_VALUE for them),
``--fault-time S`` (start of the post-fault window), ``--scenario NAME|FILE`` (fault time,
sliding band factor and rotor limits of the flight's scenario), ``--rotor-limits-rpm LO,HI``,
``--quiet`` (no progress bar). Both the flight stack's own tlog and a ground station's tlog of
the stack's ground-station link are understood (see ``tools.tlog_flight``); what a log lacks is
listed, and the rest analysed.

Exit status: 0 done; 1 the analysis asked for is not possible with this log (for example
``gains`` on a ground-station log); 2 bad input: a missing file, a file that is not a tlog, a
malformed option (one line naming the file or option, no traceback). A damaged or truncated log
is analysed up to and beyond the damage, with a warning naming the byte offset and flight time.

Why this file is long: it is the whole command line of ``fsa`` (six commands, their options and
their one-line error handling) in one place, as ``sitl/cli.py`` is for ``sitl``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from flightstack.mavlink.tlog import TlogError, read_tlog
from flightstack.schema import ParamError, parse_ks
from flightstack.runtime import write_text_atomic
from tools.analysis import analysis_metrics
from tools.export import export_csv
from tools.flight import Flight, gains, with_gain_advice
from tools.gains import gains_text
from tools.report import compare_markdown, fault_text, summary_markdown
from tools.text import format_values
from tools.tlog_flight import flight_from_tlog

__all__ = ["main", "ProgressBar"]


class ProgressBar:
    """Textual progress of reading a file, on ``stream`` (stderr): a bar redrawn in place on a
    terminal, a line every 10 % otherwise (only for files above 32 MB)."""

    def __init__(self, label: str, stream=None, width: int = 30):
        self.label, self.stream, self.width = label, stream or sys.stderr, width
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last = -1
        self._t0 = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        frac = done / total if total else 1.0
        if self.tty:
            n = int(frac * self.width)
            self.stream.write(f"\rfsa: reading {self.label} [{'#' * n}{'.' * (self.width - n)}] {frac * 100:5.1f} % "
                              f"{done / 1e6:.0f}/{total / 1e6:.0f} MB")
            if done >= total:
                self.stream.write(f" {time.perf_counter() - self._t0:.1f} s\n")
            self.stream.flush()
        elif total > 32e6:
            step = int(frac * 10)
            if step != self._last:
                self._last = step
                self.stream.write(f"fsa: reading {self.label}: {frac * 100:.0f} % ({done / 1e6:.0f}/{total / 1e6:.0f} MB, "
                                  f"{time.perf_counter() - self._t0:.1f} s)\n")
                self.stream.flush()


class _Parser(argparse.ArgumentParser):
    def error(self, message):          # one line, exit status 2
        self.exit(2, f"fsa: error: {message}\n")


def _ks(text: str):
    try:
        return parse_ks(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _limits(text: str):
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO,HI in rpm, got {text!r}") from None
    if not 0 <= lo < hi:
        raise argparse.ArgumentTypeError(f"expected 0 <= LO < HI, got {text!r}")
    return lo, hi


def _eta(text: str):
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 4 comma-separated numbers, got {text!r}") from None
    if len(v) not in (1, 4) or any(not (0 <= x < float("inf")) for x in v):
        raise argparse.ArgumentTypeError(f"expected 1 or 4 finite non-negative numbers, got {text!r}")
    return v[0] if len(v) == 1 else v


def _nonneg(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0 <= v < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite non-negative number, got {text!r}")
    return v


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="fsa", description="Flight-stack analysis of MAVLink telemetry logs (.tlog).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def common(sp):
        sp.add_argument("--ks", type=_ks, help="switching gains flown KP,KQ,KR,KT (if the log has no PARAM_VALUE)")
        sp.add_argument("--fault-time", type=_nonneg, metavar="S", help="fault time / start of the post-fault window, s")
        sp.add_argument("--scenario", help="the flight's scenario (name in params/scenarios or YAML path)")
        sp.add_argument("--rotor-limits-rpm", type=_limits, metavar="LO,HI", help="rotor speed limits, rpm")
        sp.add_argument("--quiet", action="store_true", help="no progress bar")

    a = sub.add_parser("analyze", help="figures, metrics.json and summary.md of one flight")
    a.add_argument("tlog")
    a.add_argument("--out", help="output folder (default: analysis_<name> next to the tlog)")
    a.add_argument("--label", help="name of the flight in figures (default: the file name)")
    a.add_argument("--no-figures", action="store_true")
    common(a)
    c = sub.add_parser("compare", help="several flights overlaid, metrics side by side")
    c.add_argument("tlogs", nargs="+")
    c.add_argument("--out", default="runs/compare", help="output folder (default runs/compare)")
    c.add_argument("--labels", help="comma-separated names, one per tlog (default: file names)")
    c.add_argument("--html", action="store_true", help="also compare.html, the flights overlaid interactively")
    common(c)
    r = sub.add_parser("report", help="one interactive HTML page per flight (a tlog, or a sitl fly run folder)")
    r.add_argument("logs", nargs="+", metavar="LOG|RUN_DIR",
                   help="a tlog, or a run folder (history.npz of sitl fly, or flightstack.tlog of sitl fly --mavlink)")
    r.add_argument("--out", help="output folder (default: next to each log: report_<name>.html)")
    common(r)
    g = sub.add_parser("gains", help="the smallest switching gains the flight shows were needed")
    g.add_argument("tlog")
    g.add_argument("--margin", type=_nonneg, default=None,
                   help="eta as a fraction of the estimated max|eps| (default 0.1)")
    g.add_argument("--eta", type=_eta, help="absolute eta, one number or one per channel (overrides --margin)")
    g.add_argument("--max-lost-s", type=_nonneg, default=None,
                   help="sliding counts as held if off the band no longer than this (default 0.1 s)")
    g.add_argument("--json", metavar="FILE", help="also write the advice as JSON")
    common(g)
    i = sub.add_parser("identify", help="the INDI control effectiveness G1, G2 from a flight stack's tlog "
                                        "(least squares on the increments)")
    i.add_argument("tlog")
    i.add_argument("--from", dest="from_s", type=_nonneg, default=1.0, metavar="S",
                   help="fit from this flight time, s (default 1: after the filter's start; after a fault: its time)")
    i.add_argument("--to", dest="to_s", type=_nonneg, default=None, metavar="S", help="fit up to this time, s")
    i.add_argument("--cutoff-hz", type=_nonneg, default=None,
                   help="wash-out cut-off, Hz (default: the flight's controller file's washout_cutoff_hz)")
    i.add_argument("--scenario", help="the flight's scenario (default: flightstack_stats.json beside the tlog)")
    i.add_argument("--airframe", help="the airframe to compare with and to write (default: the scenario's)")
    i.add_argument("--out", metavar="FILE", help="write the airframe with the identified k, lambda, Ixx, Iyy here")
    e = sub.add_parser("export", help="time histories as CSV files")
    e.add_argument("tlog")
    e.add_argument("--csv", required=True, metavar="DIR", help="output folder")
    e.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _warn_damage(tl) -> None:
    for d in tl.damage:
        when = "before the first record" if d.t_s is None else f"after t = {d.t_s:.3f} s"
        if d.kind == "truncated":
            print(f"fsa: warning: {tl.path}: truncated: the last {d.length} bytes (from byte {d.offset}, {when}) "
                  f"are an incomplete record; analysed up to it", file=sys.stderr)
        else:
            print(f"fsa: warning: {tl.path}: damaged data at byte {d.offset} ({when}): {d.length} bytes skipped, "
                  f"reading resumed at the next valid record", file=sys.stderr)


def _load(path, args, label=None):
    prog = None if args.quiet else ProgressBar(Path(path).name)
    fd = flight_from_tlog(path, ks=args.ks, fault_time_s=args.fault_time, scenario=args.scenario,
                          rotor_limits_rpm=args.rotor_limits_rpm, label=label, progress=prog)
    _warn_damage(fd.tlog)
    return fd


_fmt = format_values


def _advice(fd, margin=None, eta=None, max_lost_s=None):
    return gains(Flight(fd), margin=margin, eta=eta, max_lost_s=max_lost_s)


def _write_json(path: Path, data) -> None:
    write_text_atomic(path, json.dumps(data, indent=2, default=float))


def _figures(flights, out, title=""):
    """The figures (``tools.figures``; matplotlib imported only when drawing)."""
    from tools.figures import write_figures
    return write_figures(flights, out, title)


def _tlog_metrics(fd):
    """(``metrics.json`` of a tlog's flight with the gain advice, the advice or None)."""
    return with_gain_advice(analysis_metrics(fd), Flight(fd))


def _cmd_analyze(args) -> int:
    fd = _load(args.tlog, args, args.label)
    out = Path(args.out) if args.out else Path(args.tlog).parent / f"analysis_{Path(args.tlog).stem}"
    out.mkdir(parents=True, exist_ok=True)
    m, adv = _tlog_metrics(fd)
    if args.no_figures:
        figs, skipped = [], {"figures": "--no-figures"}
    else:
        figs, skipped = _figures([fd], out, f"{fd.label}: {m['controller']}")
    _write_json(out / "metrics.json", m)
    write_text_atomic(out / "summary.md", summary_markdown(m, figs, skipped, adv))
    print(f"fsa: {fd.path}: {fd.kind} log, {m['flight_s']:.2f} s, controller {m['controller']}, "
          f"K_s {_fmt(m['ks'])} ({m['ks_source'] or 'unknown'}), {fault_text(m)}")
    after = ("the fault" if m["fault_time_s"] is not None and m["fault_time_s"] == m["post_fault_from_s"]
             else f"{m['post_fault_from_s']:g} s" + (" (no fault)" if m["fault_time_s"] is None else "")
             if m["post_fault_from_s"] is not None else "t_f (no post-fault window)")
    print(f"  RMS attitude error from 1 s [deg] (phi, theta, psi): {_fmt(m['rms_error_deg'])}; "
          f"after {after}: "
          f"{_fmt(m['rms_error_post_fault_deg'])}; height from 3 s [m]: {_fmt(m['height_rms_error_m'])}")
    print(f"  time off the sliding band [s] (p, q, r, T): {_fmt(m['sliding_lost_s'])}; "
          f"rotor saturated [s]: {_fmt(m['rotor_saturated_s'])}")
    print(f"  chattering (RMS first difference per tick) nu_eq: {_fmt(m['chattering']['nu_eq'])}; "
          f"w_cmd [rad/s]: {_fmt(m['chattering']['w_cmd_rad_s'])}")
    if adv is not None:
        print("  switching gains: " + ", ".join(f"{c['channel']} {c['verdict']}" for c in adv["channels"]))
    if m["missing_signals"]:
        print("  the log lacks: " + ", ".join(sorted(m["missing_signals"])) + " (reasons in summary.md)")
    for k, v in skipped.items():
        print(f"  {k} not written: {v}")
    print(f"wrote {out}/: metrics.json, summary.md" + "".join(f", {p.name}" for p in figs))
    return 0


def _cmd_compare(args) -> int:
    labels = args.labels.split(",") if args.labels else None
    if labels is not None and len(labels) != len(args.tlogs):
        print(f"fsa: error: --labels: {len(labels)} labels for {len(args.tlogs)} tlogs", file=sys.stderr)
        return 2
    flights = [_load(p, args, labels[i] if labels else None) for i, p in enumerate(args.tlogs)]
    if labels is None:                          # file names, made unique with their folder
        names = [f.path.name for f in flights]
        if len(set(names)) < len(names):
            for f in flights:
                f.meta["label"] = f"{f.path.parent.name}/{f.path.name}"
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ms = [analysis_metrics(f) for f in flights]
    figs, skipped = _figures(flights, out)
    table = compare_markdown(ms, [f.label for f in flights])
    notes = [f"- `{f.label}`: `{f.path}`, {f.kind} log; lacks: " + (", ".join(sorted(f.missing)) or "nothing")
             for f in flights]
    write_text_atomic(out / "compare.md", "# Flights compared\n\n" + table + "\n" + "\n".join(notes) + "\n\n"
                      + "Chattering: " + ms[0]["chattering"]["definition"] + ".\n")
    _write_json(out / "metrics.json", ms)
    print(table)
    for k, v in skipped.items():
        print(f"  {k} not written: {v}")
    extra = []
    if args.html:
        from tools.html_report import compare_page, write_page
        write_page(compare_page(flights, ms, [f.label for f in flights]), out / "compare.html", "flights compared",
                   {"metrics": ms})
        extra.append("compare.html")
    print(f"wrote {out}/: compare.md, metrics.json" + "".join(f", {p.name}" for p in figs)
          + "".join(f", {n}" for n in extra))
    return 0


def _report_source(path: Path):
    """(kind, file) of what ``fsa report`` reads at ``path``: a tlog, or a run folder's history or tlog."""
    if path.is_dir():
        for name, kind in (("history.npz", "history"), ("flightstack.tlog", "tlog")):
            if (path / name).is_file():
                return kind, path / name
        raise FileNotFoundError(f"{path}: a run folder holds history.npz (sitl fly) or flightstack.tlog "
                                f"(sitl fly --mavlink); found neither")
    if path.suffix == ".npz":
        return "history", path
    return "tlog", path


def _cmd_report(args) -> int:
    from tools.flightdata import load_flight_data
    from tools.html_report import flight_page, write_page
    from tools.metrics import flight_metrics
    for given in args.logs:
        kind, f = _report_source(Path(given))
        if kind == "history":
            try:
                fd = load_flight_data(f)
            except (OSError, ValueError, KeyError) as exc:
                print(f"fsa: error: {f}: not a flight history written by sitl fly ({exc})", file=sys.stderr)
                return 2
            fd.meta.setdefault("label", f.parent.name)
            m = flight_metrics(fd)
            name = f.parent.name
        else:
            fd = _load(f, args)
            m = _tlog_metrics(fd)[0]
            name = f.parent.name if Path(given).is_dir() else f.stem
        if args.out:
            page = Path(args.out) / ("report.html" if len(args.logs) == 1 else f"report_{name}.html")
        else:
            page = f.parent / ("report.html" if Path(given).is_dir() else f"report_{f.stem}.html")
        write_page(flight_page(fd, m), page, f"flight report: {fd.label}", {"metrics": m})
        print(f"fsa: {f}: {fd.kind} record, {m.get('flight_s', m.get('simulated_s', 0.0)):.2f} s, controller "
              f"{m['controller']}" + (", CRASHED: " + str(m.get("crash_reason")) if m.get("crashed") else ""))
        print(f"wrote {page}")
    return 0


def _cmd_gains(args) -> int:
    fd = _load(args.tlog, args)
    try:
        adv = _advice(fd, args.margin, args.eta, args.max_lost_s)
    except ValueError as exc:
        print(f"fsa: gains: {fd.path}: cannot advise: {exc}", file=sys.stderr)
        if fd.missing:
            print("fsa: gains: the log lacks: " + ", ".join(sorted(fd.missing)), file=sys.stderr)
        return 1
    print(gains_text(adv))
    if args.json:
        _write_json(Path(args.json), adv)
    return 0


def _cmd_export(args) -> int:
    tl = read_tlog(args.tlog, None, None if args.quiet else ProgressBar(Path(args.tlog).name))
    _warn_damage(tl)
    rows = export_csv(tl, args.csv)
    for name, n in rows.items():
        print(f"  {name}: {n} rows")
    print(f"wrote {len(rows)} CSV files to {args.csv}/")
    return 0


def _cmd_identify(args) -> int:
    from flightstack.config import load_airframe, load_controller, load_scenario
    from tools.flight_settings import stats_next_to
    from tools.identify import format_identification, identify, log_signals, nominal_effectiveness, write_identified
    path = Path(args.tlog)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    stats = stats_next_to(path, "flightstack_stats.json") or {}
    name = args.scenario or stats.get("scenario")
    sc = load_scenario(name) if name else None         # a bad --scenario: ParamError, one line
    airframe_name = args.airframe or (sc.data["airframe"] if sc is not None else "bebop2")
    airframe = load_airframe(airframe_name)
    cutoff = args.cutoff_hz
    if cutoff is None:
        cutoff = load_controller(sc.data["controller"] if sc is not None else "indi_smc")["estimation"]["washout_cutoff_hz"]
    try:
        r = identify(log_signals(path), cutoff, args.from_s, args.to_s)
    except ValueError as exc:
        print(f"fsa: error: {exc}", file=sys.stderr)
        return 2
    print(f"{path}: airframe {airframe_name}")
    print(format_identification(r, nominal_effectiveness(airframe)))
    print("(row error: against the airframe file's G_bar = blockdiag(I^-1, 1/m) G_m with its own inertia)")
    if args.out:
        print(f"wrote {write_identified(args.out, airframe, r, str(path))}")
    return 0


def main(argv=None) -> int:
    """Entry point of the ``fsa`` console command; returns the exit status."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:          # a malformed command line (one line, status 2) or --help (0)
        return int(exc.code or 0)
    target = getattr(args, "tlog", None) or ", ".join(getattr(args, "tlogs", None) or getattr(args, "logs", None)
                                                      or [])
    try:
        return {"analyze": _cmd_analyze, "compare": _cmd_compare, "gains": _cmd_gains, "identify": _cmd_identify,
                "export": _cmd_export, "report": _cmd_report}[args.command](args)
    except (TlogError, ParamError) as exc:
        print(f"fsa: error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"fsa: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fsa: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        print(f"fsa: error: {getattr(exc, 'filename', None) or target}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:            # noqa: BLE001 - one line, not a traceback, for users
        if os.environ.get("FSA_TRACEBACK"):
            raise
        print(f"fsa: error: {target}: internal error ({type(exc).__name__}: {exc}); "
              f"set FSA_TRACEBACK=1 for the traceback", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
