"""``sitl campaign report DIR --html``: ``DIR/report.html``, the campaign's envelope and survival
interactive, from its stored results alone (the same rows and aggregates as ``summary.md``:
:mod:`sitl.campaign.report`), Bokeh with its resources inlined (opens offline from the file).

- per controller label, when the runs vary ``fault_rotor`` and ``fault_mu`` on a grid: rotor x
  severity heatmaps of survival, sliding held and post-fault RMS attitude error (mean over the
  other factors, as ``envelope_<label>.png``); hovering a cell lists its runs (ids, status) and
  the command that flies one again, ``sitl campaign rerun DIR RUN_ID``;
- survival per label with its Wilson 95 % interval; with ``fault_mu`` drawn at random, survival
  against mu in bins of 0.1 with the interval as a band, each bin's runs on hover;
- the summary table (``summary_rows``).

Page models the tests read: ``cell_<label>`` (heatmap cells: ``survival``, ``runs``, ``n``),
``survival`` (bars), ``summary`` (the table).
"""
from __future__ import annotations

import html
from pathlib import Path

import numpy as np
from bokeh.layouts import column
from bokeh.models import ColorBar, ColumnDataSource, DataTable, Div, HoverTool, LinearColorMapper, TableColumn, Whisker
from bokeh.palettes import RdYlGn11, Viridis256
from bokeh.plotting import figure

from flightstack.schema import ParamError
from sitl.campaign.report import _labels, _post_fault_error, _slug, summary_rows, wilson_interval
from sitl.campaign.results import ResultStore
from tools.html_report import write_page

__all__ = ["write_report_html", "MAX_IDS"]

MAX_IDS = 12                          #: run ids listed per cell on hover (then "and N more")


def _ids(cell: list, folder: Path) -> tuple:
    ids = [f"{r['run_id']} ({r['status']})" for r in cell[:MAX_IDS]]
    more = f" ... and {len(cell) - MAX_IDS} more" if len(cell) > MAX_IDS else ""
    cmd = f"sitl campaign rerun {folder} {cell[0]['run_id']}" if cell else ""
    return ", ".join(ids) + more, cmd


def _heatmaps(flew, meta, folder: Path) -> list:
    rotors = sorted({r.get("factor.fault_rotor") for r in flew if r.get("factor.fault_rotor") is not None})
    mus = sorted({r.get("factor.fault_mu") for r in flew if r.get("factor.fault_mu") is not None})
    kinds = {n: f.get("kind") for n, f in (meta or {}).get("factors", {}).items()}
    grid = (kinds.get("fault_rotor") == "grid" and kinds.get("fault_mu") == "grid") if meta else len(mus) <= 41
    if not (grid and len(rotors) > 1 and len(mus) > 1):
        return []
    out = []
    width = (mus[-1] - mus[0]) / max(len(mus) - 1, 1)
    for lab in _labels(flew):
        rs = [r for r in flew if r["label"] == lab]
        d = {k: [] for k in ("mu", "rotor", "survival", "held", "rms", "n", "runs", "rerun")}
        for rot in rotors:
            for mu in mus:
                cell = [r for r in rs if r.get("factor.fault_rotor") == rot and r.get("factor.fault_mu") == mu]
                if not cell:
                    continue
                held = [r["sliding_held"] for r in cell if r.get("sliding_held") is not None]
                e = [v for v in (_post_fault_error(r) for r in cell if r["status"] == "ok") if v is not None]
                ids, cmd = _ids(cell, folder)
                d["mu"].append(float(mu))
                d["rotor"].append(float(rot))
                d["survival"].append(float(np.mean([r["status"] == "ok" for r in cell])))
                d["held"].append(float(np.mean(held)) if held else float("nan"))
                d["rms"].append(float(np.mean(e)) if e else float("nan"))
                d["n"].append(len(cell))
                d["runs"].append(ids)
                d["rerun"].append(cmd)
        src = ColumnDataSource(d, name=f"cell_{_slug(lab)}")
        figs = []
        for key, title, palette, hi in (("survival", "survival (fraction)", RdYlGn11[::-1], 1.0),
                                        ("held", "sliding held (fraction)", RdYlGn11[::-1], 1.0),
                                        ("rms", "post-fault RMS attitude error, max of phi, theta, psi [deg]",
                                         Viridis256, None)):
            vals = [v for v in d[key] if v == v]
            mapper = LinearColorMapper(palette=palette, low=0.0, high=hi if hi is not None else (max(vals) if vals
                                                                                               else 1.0),
                                       nan_color="#eeeeee")
            p = figure(title=f"{lab}: {title}", height=230, sizing_mode="stretch_width",
                       tools="pan,wheel_zoom,box_zoom,reset,save", x_axis_label="effectiveness mu of the faulty rotor",
                       y_axis_label="faulty rotor")
            p.toolbar.logo = None
            r = p.rect("mu", "rotor", width=width, height=1.0, source=src, line_color=None,
                       fill_color={"field": key, "transform": mapper})
            p.yaxis.ticker = [float(v) for v in rotors]
            p.add_layout(ColorBar(color_mapper=mapper, width=10), "right")
            p.add_tools(HoverTool(renderers=[r], tooltips=[
                ("rotor, mu", "@rotor{0}, @mu{0.00}"), ("survival", "@survival{0.00}"), ("sliding held", "@held{0.00}"),
                ("post-fault RMS", "@rms{0.00} deg"), ("runs", "@n: @runs"), ("fly one again", "@rerun")]))
            figs.append(p)
        out.append(column(Div(text=f"<h3>Envelope: {html.escape(lab)}</h3>"), *figs, sizing_mode="stretch_width"))
    return out


def _survival(flew, meta, folder: Path) -> list:
    agg = summary_rows(flew)
    labs = [a["label"] for a in agg]
    d = {"label": labs, "survival": [a["survival"] for a in agg], "lo": [a["survival_ci95"][0] for a in agg],
         "hi": [a["survival_ci95"][1] for a in agg], "n": [a["flown"] for a in agg],
         "crashed": [a["crashed"] for a in agg]}
    src = ColumnDataSource(d, name="survival")
    p = figure(x_range=labs, title="survival per controller (Wilson 95 % interval)", height=300,
               sizing_mode="stretch_width", y_range=(0, 1.05), y_axis_label="survival", tools="save,reset")
    p.toolbar.logo = None
    r = p.vbar("label", top="survival", width=0.6, source=src, color="#1f77b4")
    p.add_layout(Whisker(source=src, base="label", upper="hi", lower="lo"))
    p.add_tools(HoverTool(renderers=[r], tooltips=[("", "@label"), ("survival", "@survival{0.000}"),
                                                   ("95 %", "@lo{0.000} - @hi{0.000}"), ("flown", "@n"),
                                                   ("crashed", "@crashed")]))
    out = [p]
    if (meta or {}).get("factors", {}).get("fault_mu", {}).get("kind") == "random":
        q = figure(title="survival against the faulty rotor's effectiveness mu (bins of 0.1, Wilson 95 % band)",
                   height=320, sizing_mode="stretch_width", y_range=(0, 1.05), x_axis_label="mu",
                   y_axis_label="survival", tools="pan,wheel_zoom,box_zoom,reset,save")
        q.toolbar.logo = None
        edges = np.linspace(0.0, 1.0, 11)
        for j, lab in enumerate(labs):
            rs = [r for r in flew if r["label"] == lab and r.get("factor.fault_mu") is not None]
            b = {k: [] for k in ("mid", "p", "lo", "hi", "n", "runs", "rerun")}
            for a, c in zip(edges[:-1], edges[1:]):
                cell = [r for r in rs if a <= r["factor.fault_mu"] < c or (c == 1.0 and r["factor.fault_mu"] == 1.0)]
                if not cell:
                    continue
                k = sum(r["status"] == "ok" for r in cell)
                lo, hi = wilson_interval(k, len(cell))
                ids, cmd = _ids(cell, folder)
                for key, v in (("mid", 0.5 * (a + c)), ("p", k / len(cell)), ("lo", lo), ("hi", hi), ("n", len(cell)),
                               ("runs", ids), ("rerun", cmd)):
                    b[key].append(v)
            color = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")[j % 6]
            s = ColumnDataSource(b, name=f"curve_{_slug(lab)}")
            q.varea("mid", "lo", "hi", source=s, fill_color=color, fill_alpha=0.2)
            r = q.line("mid", "p", source=s, color=color, legend_label=lab)
            c = q.scatter("mid", "p", source=s, color=color, size=7)
            q.add_tools(HoverTool(renderers=[c], tooltips=[("", lab), ("mu bin", "@mid{0.00}"), ("survival", "@p{0.00}"),
                                                           ("95 %", "@lo{0.00} - @hi{0.00}"), ("runs", "@n: @runs"),
                                                           ("fly one again", "@rerun")]))
        q.legend.click_policy = "hide"
        out.append(q)
    return out


def write_report_html(out_dir) -> Path:
    """Write ``DIR/report.html`` (module docstring); returns its path."""
    folder = Path(out_dir)
    rows, meta = ResultStore(folder).read(with_config=False)
    if not rows:
        raise ParamError(str(folder / "results"), "<folder>", "a campaign folder with stored runs", "no results")
    flew = [r for r in rows if r["status"] in ("ok", "crashed")]
    name = meta["name"] if meta else folder.name
    agg = summary_rows(flew)
    cols = ["label", "runs", "flown", "crashed", "errors", "survival", "sliding_held", "post_fault_rms_deg_median",
            "post_fault_rms_deg_p95", "rotor_saturated_s_mean"]
    table = DataTable(source=ColumnDataSource({c: [a[c] if a[c] is not None else float("nan") for a in agg]
                                               for c in cols}, name="summary"),
                      columns=[TableColumn(field=c, title=c.replace("_", " ")) for c in cols], name="summary_table",
                      sizing_mode="stretch_width", height=60 + 28 * len(agg), index_position=None, reorderable=False)
    parts = [Div(text=f"<h2>Campaign {html.escape(name)}</h2><div style='font-size:10pt'>{len(rows)} runs stored "
                      f"({len(flew)} flown, {len(rows) - len(flew)} errors); results in <code>{html.escape(str(folder))}"
                      "/results/</code>. Hover a cell or a point for its runs and the command that flies one again."
                      "</div>", sizing_mode="stretch_width"), table]
    parts += _survival(flew, meta, folder) if flew else []
    parts += _heatmaps(flew, meta, folder) if flew else []
    return write_page(column(*parts, sizing_mode="stretch_width"), folder / "report.html", f"campaign {name}",
                      {"summary": agg})


