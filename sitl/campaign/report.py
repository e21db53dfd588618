"""``sitl campaign report DIR``: the summary and figures of a campaign from its stored results alone.

``DIR/summary.md`` (and ``summary.json``):

- per controller label: runs, crashed, errors, survival (not crashed, of the runs that flew) with
  its Wilson 95 % interval, sliding held (``sliding_held``: no crash, no channel off its band
  longer than ``campaign.sliding_held_max_lost_s``), the post-fault RMS attitude error (the
  largest of phi, theta, psi; median and 95th percentile of the surviving runs), rotor saturation;
- the worst runs by ``campaign.worst_metric`` with their factors (flown again, with history and
  figures, in ``DIR/worst/<run id>/`` by ``sitl campaign``);
- the errors (first of each message);
- a gains search (``mode: tune``): the gains found per case beside the paper's (Sec. 4:
  ``diag(2, 2, 0.5, 1)`` for INDI-SMC/SMDO in all cases; ``diag(4, 5, 3, 8)``, ``diag(50, 40, 4,
  10)``, ``diag(150, 90, 5, 12)`` for NDI-SMC/SMDO), the flights each took, and the ratio NDI/INDI
  per channel, found and in the paper.

Figures: ``envelope_<label>.png`` when the runs vary ``fault_rotor`` and ``fault_mu``: rotor x
severity heatmaps of survival, sliding held and post-fault RMS error (mean over the other
factors); ``survival.png``: survival per label with its Wilson 95 % interval, and, when
``fault_mu`` is drawn at random, survival against mu in bins of 0.1 with their intervals.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from flightstack.schema import ParamError
from flightstack.control.laws import LAW_NAMES, Law

from sitl.campaign.results import ResultStore, column_max
from sitl.study import paper_ks
from tools.text import MISSING, format_values

_INDI_SMC, _NDI_SMC = LAW_NAMES[Law.INDI_SMC], LAW_NAMES[Law.NDI_SMC]

__all__ = ["write_report", "worst_rows", "wilson_interval", "summary_rows"]

Z95 = 1.959963984540054          #: standard normal quantile of 97.5 %
_CH = ("p", "q", "r", "T")


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple:
    """Wilson score interval of a proportion ``k / n`` (``(nan, nan)`` for ``n = 0``)."""
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def _post_fault_error(r: dict):
    v = column_max(r, "rms_error_post_fault_deg")
    return v if v is not None else column_max(r, "rms_error_deg")


def worst_rows(rows: list, metric: str, count: int, largest: bool = True) -> list:
    """The ``count`` flown runs (not errors) with the largest (or smallest) ``metric`` (a column,
    or a prefix: the largest of its columns); runs without a value last."""
    flown = [r for r in rows if r.get("status") in ("ok", "crashed") and r.get("mode", "fly") == "fly"]
    vals = [(column_max(r, metric), r) for r in flown]
    have = [(v, r) for v, r in vals if v is not None and v == v]
    have.sort(key=lambda vr: vr[0], reverse=largest)
    return [r for _, r in have[:count]]


def _labels(rows: list) -> list:
    out = []
    for r in sorted(rows, key=lambda r: r["index"]):
        if r["label"] not in out:
            out.append(r["label"])
    return out


def summary_rows(rows: list) -> list:
    """One aggregate per controller label (module docstring)."""
    out = []
    for lab in _labels(rows):
        rs = [r for r in rows if r["label"] == lab]
        flew = [r for r in rs if r["status"] in ("ok", "crashed")]
        ok = [r for r in flew if r["status"] == "ok"]
        held = [r.get("sliding_held") for r in flew if r.get("sliding_held") is not None]
        err = np.array([e for e in (_post_fault_error(r) for r in ok) if e is not None], dtype=float)
        sat = [sum(r.get(f"rotor_saturated_s.r{i}") or 0.0 for i in range(1, 5)) for r in flew]
        lo, hi = wilson_interval(len(ok), len(flew))
        out.append({"label": lab, "runs": len(rs), "flown": len(flew), "crashed": len(flew) - len(ok),
                    "errors": len(rs) - len(flew), "survival": len(ok) / len(flew) if flew else None,
                    "survival_ci95": [lo, hi], "sliding_held": (sum(held) / len(held)) if held else None,
                    "post_fault_rms_deg_median": float(np.median(err)) if err.size else None,
                    "post_fault_rms_deg_p95": float(np.percentile(err, 95)) if err.size else None,
                    "rotor_saturated_s_mean": float(np.mean(sat)) if sat else None})
    return out


def _f(v, spec=".3g"):
    return format_values(v, spec=spec)


def _cell(v, spec=".3g"):
    """A factor's value in a table: a float in format ``spec``, anything else as itself."""
    return _f(v, spec) if isinstance(v, float) else (MISSING if v is None else str(v))


def _pct(v):
    return MISSING if v is None else format_values(100 * v, spec=".1f") + " %"


def _factor_cols(rows: list) -> list:
    cols = []
    for r in rows:
        for k in r:
            if k.startswith("factor.") and k not in cols:
                cols.append(k)
    return cols


def _fly_markdown(rows, meta, out) -> tuple:
    c = meta["campaign"] if meta else {}
    agg = summary_rows(rows)
    lines = ["| controller | runs | crashed | errors | survival [95 % CI] | sliding held | "
             "post-fault RMS error, median / p95 [deg] | rotor sat. mean [s] |", "|---|" + "---|" * 7]
    for a in agg:
        lo, hi = a["survival_ci95"]
        lines.append(f"| {a['label']} | {a['runs']} | {a['crashed']} | {a['errors']} | {_pct(a['survival'])} "
                     f"[{_pct(lo)}, {_pct(hi)}] | {_pct(a['sliding_held'])} | {_f(a['post_fault_rms_deg_median'])} / "
                     f"{_f(a['post_fault_rms_deg_p95'])} | {_f(a['rotor_saturated_s_mean'])} |")
    metric = c.get("worst_metric", "rms_error_post_fault_deg")
    worst = worst_rows(rows, metric, c.get("worst_count", 5) or 5, c.get("worst_largest", True))
    fcols = [k for k in _factor_cols(rows) if k != "factor.controller"]      # the label says it
    lines += ["", f"Worst runs by `{metric}` (history and figures: `worst/<run id>/`; any run: "
                  f"`sitl campaign rerun {out} RUN_ID`):", "",
              "| run id | controller | " + " | ".join(k[7:] for k in fcols) + f" | {metric} | status |",
              "|---|---|" + "---|" * (len(fcols) + 2)]
    for r in worst:
        lines.append(f"| {r['run_id']} | {r['label']} | " + " | ".join(_cell(r.get(k)) for k in fcols)
                     + f" | {_f(column_max(r, metric))} | {r['status']}" + (f" ({r.get('crash_reason')})" if r['status'] == 'crashed' else "") + " |")
    return lines, agg


def _tune_markdown(rows) -> tuple:
    """The gains-search table and the NDI/INDI ratios: one row per search, its variant and any
    other factor that varies (a control rate, ...) beside the case, a ratio per such group."""
    variants = any(r.get("factor.variant") is not None for r in rows)
    others = [k for k in _factor_cols(rows) if k not in ("factor.variant", "factor.scenario", "factor.controller")
              and len({json.dumps(r.get(k), sort_keys=True, default=str) for r in rows}) > 1]
    group = lambda r: (r.get("factor.variant"),) + tuple(r.get(k) for k in others)
    gcells = lambda g: (f"| {g[0]} " if variants else "") + "".join(f"| {_cell(x, 'g')} " for x in g[1:])
    gcols = ("| variant " if variants else "") + "".join(f"| {k[7:]} " for k in others)
    gsep = "---|" * ((1 if variants else 0) + len(others))
    lines = [gcols + "| scenario | controller | K_s found (p, q, r, T) | largest failing | flights | paper's K_s |",
             "|---|---|---|---|---|---|" + gsep]
    found = {}
    for r in sorted(rows, key=lambda r: r["index"]):
        g = group(r)
        if r["status"] == "error":
            lines.append(gcells(g) + f"| {r['scenario']} | {r['label']} | error: {r['error']} | | | |")
            continue
        ks = [r.get(f"tune.ks.{c}") for c in _CH]
        lo = [r.get(f"tune.fails_below.{c}") for c in _CH]
        typ = r["controller_type"]
        paper = paper_ks(r["scenario"], typ)
        lines.append(gcells(g) + f"| {r['scenario']} | {r['label']} | " + (format_values(ks)
                                                                          if r.get("tune.held") else "not found") + " | "
                     + format_values(lo) + f" | {r.get('tune.flights')} | "
                     + (MISSING if paper is None else "diag" + format_values(paper, spec="g")) + " |")
        if r.get("tune.held"):
            found.setdefault((g, r["scenario"], typ), ks)
    ratios = []
    lines += ["", "Ratio NDI-SMC/SMDO / INDI-SMC/SMDO of the smallest holding gains (the paper's central claim: "
                  "INDI needs far smaller gains):", "",
              gcols + "| scenario | found (p, q, r, T) | paper (p, q, r, T) |", "|---|---|---|" + gsep]
    for g, s in dict.fromkeys((group(r), r["scenario"]) for r in sorted(rows, key=lambda r: r["index"])):
        a, b = found.get((g, s, _NDI_SMC)), found.get((g, s, _INDI_SMC))
        if a is None or b is None:
            continue
        rat = [x / y if y else None for x, y in zip(a, b)]
        p_ndi, p_indi = paper_ks(s, _NDI_SMC), paper_ks(s, _INDI_SMC)
        pap = (np.array(p_ndi) / np.array(p_indi)).tolist() if p_ndi is not None else None
        ratio = {"variant": g[0]} if variants else {}
        ratio.update({k[7:]: x for k, x in zip(others, g[1:])})
        ratios.append({**ratio, "scenario": s, "found": rat, "paper": pap})
        lines.append(gcells(g) + f"| {s} | {format_values(rat)} | {format_values(pap)} |")
    return lines, ratios


def write_report(out_dir, figures: bool = True) -> Path:
    """Write ``DIR/summary.md``, ``summary.json`` and (``figures``) the figures; returns the
    summary's path."""
    out = Path(out_dir)
    rows, meta = ResultStore(out).read(with_config=False)
    if not rows:
        raise ParamError(str(out / "results"), "<folder>", "a campaign folder with stored runs", "no results")
    name = meta["name"] if meta else out.name
    total = meta.get("total_runs") if meta else None
    n = {s: sum(r["status"] == s for r in rows) for s in ("ok", "crashed", "error")}
    head = [f"# Campaign {name}", "",
            (meta["campaign"].get("description", "") + "\n\n" if meta and meta["campaign"].get("description") else "")
            + f"{len(rows)} runs stored" + (f" of {total}" if total else "") + f" (ok {n['ok']}, crashed {n['crashed']}, "
            f"errors {n['error']}); campaign file `{meta['file'] if meta else '?'}`; results `{out}/results/`.", ""]
    tune = any(r.get("mode") == "tune" for r in rows)
    body, extra = (_tune_markdown(rows) if tune else _fly_markdown(rows, meta, out))
    errs = {}
    for r in rows:
        if r["status"] == "error":
            errs.setdefault(r["error"], r["run_id"])
    if errs:
        body += ["", "Errors (first run of each message):", ""] + [f"- `{rid}`: {msg}" for msg, rid in list(errs.items())[:20]]
    figs = _figures(rows, meta, out) if figures and not tune else []
    if figs:
        body += ["", "Figures: " + ", ".join(f"[{p.name}]({p.name})" for p in figs)]
    path = out / "summary.md"
    path.write_text("\n".join(head + body) + "\n")
    (out / "summary.json").write_text(json.dumps({"name": name, "stored": len(rows), "total_runs": total,
                                                  "status": n, ("ratios" if tune else "controllers"): extra},
                                                 indent=2))
    return path


def _slug(s: str) -> str:
    return "_".join("".join(ch if ch.isalnum() else " " for ch in s).lower().split())


def _figures(rows, meta, out: Path) -> list:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    paths = []
    for old in out.glob("envelope_*.png"):            # of an earlier report: redrawn below if they apply
        old.unlink()
    flew = [r for r in rows if r["status"] in ("ok", "crashed")]
    labels = _labels(flew)
    if not flew:
        return paths
    rotors = sorted({r.get("factor.fault_rotor") for r in flew if r.get("factor.fault_rotor") is not None})
    mus = sorted({r.get("factor.fault_mu") for r in flew if r.get("factor.fault_mu") is not None})
    kinds = {n: f.get("kind") for n, f in (meta or {}).get("factors", {}).items()}
    grid = (kinds.get("fault_rotor") == "grid" and kinds.get("fault_mu") == "grid") if meta else len(mus) <= 41
    if grid and len(rotors) > 1 and len(mus) > 1:
        for lab in labels:
            rs = [r for r in flew if r["label"] == lab]
            grids = {k: np.full((len(rotors), len(mus)), np.nan) for k in ("survival", "held", "rms")}
            for a, rot in enumerate(rotors):
                for b, mu in enumerate(mus):
                    cell = [r for r in rs if r.get("factor.fault_rotor") == rot and r.get("factor.fault_mu") == mu]
                    if not cell:
                        continue
                    grids["survival"][a, b] = np.mean([r["status"] == "ok" for r in cell])
                    held = [r["sliding_held"] for r in cell if r.get("sliding_held") is not None]
                    grids["held"][a, b] = np.mean(held) if held else np.nan
                    e = [_post_fault_error(r) for r in cell if r["status"] == "ok"]
                    e = [v for v in e if v is not None]
                    grids["rms"][a, b] = np.mean(e) if e else np.nan
            fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
            for ax, (key, title, cmap, vmax) in zip(axes, (
                    ("survival", "survival (fraction)", "RdYlGn", 1.0), ("held", "sliding held (fraction)", "RdYlGn", 1.0),
                    ("rms", "post-fault RMS attitude error, max of phi, theta, psi [deg]", "viridis", None))):
                im = ax.imshow(grids[key], aspect="auto", origin="lower", cmap=cmap, vmin=0.0, vmax=vmax,
                               interpolation="nearest")
                ax.set_ylabel("rotor")
                ax.set_yticks(range(len(rotors)), [str(r) for r in rotors])
                step = max(1, math.ceil(len(mus) / 11))
                ax.set_xticks(range(0, len(mus), step), [f"{m:g}" for m in mus[::step]])
                ax.set_title(title, fontsize=9)
                fig.colorbar(im, ax=ax)
            axes[-1].set_xlabel("effectiveness mu of the faulty rotor")
            fig.suptitle(f"{meta['name'] if meta else out.name}: {lab}", fontsize=10)
            fig.tight_layout()
            p = out / f"envelope_{_slug(lab)}.png"
            fig.savefig(p, dpi=110)
            plt.close(fig)
            paths.append(p)
    random_mu = bool(meta and meta.get("factors", {}).get("fault_mu", {}).get("kind") == "random")
    fig, axes = plt.subplots(1, 2 if random_mu else 1, figsize=(11 if random_mu else 6, 4), squeeze=False)
    ax = axes[0, 0]
    for j, a in enumerate(summary_rows(flew)):
        lo, hi = a["survival_ci95"]
        ax.bar(j, a["survival"], color=f"C{j}")
        ax.errorbar(j, a["survival"], yerr=[[a["survival"] - lo], [hi - a["survival"]]], color="k", capsize=4)
    ax.set_xticks(range(len(labels)))
    ax.set_xticklabels(labels, fontsize=7, rotation=15)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("survival (Wilson 95 % interval)")
    if random_mu:
        ax = axes[0, 1]
        edges = np.linspace(0.0, 1.0, 11)
        for j, lab in enumerate(labels):
            rs = [r for r in flew if r["label"] == lab and r.get("factor.fault_mu") is not None]
            mids, p, lo, hi = [], [], [], []
            for a, b in zip(edges[:-1], edges[1:]):
                cell = [r for r in rs if a <= r["factor.fault_mu"] < b or (b == 1.0 and r["factor.fault_mu"] == 1.0)]
                if not cell:
                    continue
                k = sum(r["status"] == "ok" for r in cell)
                ci = wilson_interval(k, len(cell))
                mids.append(0.5 * (a + b))
                p.append(k / len(cell))
                lo.append(ci[0])
                hi.append(ci[1])
            ax.plot(mids, p, "o-", color=f"C{j}", label=lab)
            ax.fill_between(mids, lo, hi, color=f"C{j}", alpha=0.2)
        ax.set_xlabel("effectiveness mu of the faulty rotor")
        ax.set_ylabel("survival (Wilson 95 % band)")
        ax.set_ylim(0, 1.05)
        ax.legend(fontsize=7)
    for a in axes.ravel():
        a.grid(True, lw=0.3)
    fig.tight_layout()
    p = out / "survival.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    return paths

