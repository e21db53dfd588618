"""Interactive flight reports: one self-contained HTML page per flight (``fsa report``), flights
overlaid (``fsa compare --html``), drawn with Bokeh, its JavaScript and CSS inlined (the page
opens from a file, offline).

A flight page has, on one linked time axis (pan or zoom one panel, all follow): the modes as
coloured bands and the events (STATUSTEXT, mode changes, faults, failsafes) as markers on a
timeline; attitude with its command; body rates with the rate command; ``sigma`` and ``s`` per
channel with the sliding band ``+-F K_s dt`` shaded on ``s``; ``nu_eq`` with ``+-K_s`` and, for
a simulated flight, the true ``-eps`` of the law flown; rotor speeds with their commands and
limits; height with its command; link quality (mocap pose age, gaps between received poses, ESC
telemetry freshness); loop timing (tick intervals, by flight clock and, in real time, by wall
clock). Beside them: the x-y track with the position controller's target where one is flown
(POSITION_TARGET_LOCAL_NED: POSITION, OFFBOARD, LAND; a MISSION flies attitudes and has none), the parameters with their changes in flight, the metrics
table (the very numbers of ``metrics.json``), the signals the log lacks.

Long flights are drawn through :func:`tools.figures.envelope` (min/max per bucket, at most
``MAX_POINTS`` points a line), so an hour-long log gives a page of a few MB that keeps its
chattering envelope; zooming shows that envelope, not every tick.

The page's models carry names the tests read in the browser (``Bokeh.documents[0]``):
``metrics`` (the metrics table: ``key``, ``value``), ``band_<ch>`` (the sliding band),
``ks_<ch>`` (+-K_s), ``fault_<k>`` (fault spans).

Why this file is long: it is one page of a dozen panels, each a short function beside the others
that share its time axis, mode bands and fault marks; split, a panel and its helpers would part.
"""
from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np
from bokeh.embed import file_html
from bokeh.layouts import column, row
from bokeh.models import (BoxAnnotation, ColumnDataSource, DataTable, Div, HoverTool, Label, Range1d, Span,
                          TableColumn, TabPanel, Tabs)
from bokeh.palettes import Category10_10
from bokeh.plotting import figure
from bokeh.resources import INLINE

from flightstack.frames import RAD_S_TO_RPM
from flightstack.runtime import write_text_atomic
from tools.events import fault_marks
from tools.figures import envelope
from tools.flightdata import CHANNELS, FlightData
from tools.metrics import control_timing, sliding_band
from tools.text import MISSING

__all__ = ["flight_page", "compare_page", "flat_metrics", "write_page", "MAX_POINTS"]

MAX_POINTS = 8000                   #: points per line at most (min/max envelope beyond)
_COLORS = Category10_10
_CMD = "#222222"
_ANGLE = ("phi", "theta", "psi")
_CH_UNITS = ("rad/s", "rad/s", "rad/s", "m/s")          # sigma, s: channels p, q, r, T/m
_NU_UNITS = ("rad/s²", "rad/s²", "rad/s²", "m/s²")
_MODE_COLORS = {"MANUAL": "#dddddd", "ATTITUDE": "#c6dbef", "POSITION": "#c7e9c0", "OFFBOARD": "#fdd0a2",
                "TAKEOFF": "#dadaeb", "LAND": "#fcbba1", "LANDED": "#bdbdbd", "FAILSAFE": "#fb6a4a"}
_TOOLS = "xpan,xwheel_zoom,box_zoom,reset,save"


# --------------------------------------------------------------------------- helpers
def _num(v):
    return v if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def flat_metrics(m, prefix: str = "") -> list:
    """(key, number) of every finite number in a metrics dict, nested keys joined with ``.``
    and list items as ``[i]``, in the dict's order (the rows of the page's metrics table)."""
    out = []
    if isinstance(m, dict):
        for k, v in m.items():
            if k in ("message_counts", "sources", "missing_signals"):
                continue
            out += flat_metrics(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(m, (list, tuple)):
        for i, v in enumerate(m):
            out += flat_metrics(v, f"{prefix}[{i}]")
    elif _num(m) is not None:
        out.append((prefix, float(m)))
    return out


def _fig(title, ylabel, x_range=None, height=190, **kw):
    p = figure(title=title, height=height, sizing_mode="stretch_width", tools=_TOOLS, active_drag="xpan",
               active_scroll="xwheel_zoom", x_axis_label="t [s]", y_axis_label=ylabel,
               **({"x_range": x_range} if x_range is not None else {}), **kw)
    p.toolbar.logo = None
    p.title.text_font_size = "10pt"
    return p


def _line(p, t, y, name=None, **kw):
    """One line through the envelope; hover shows t and the value."""
    tt, yy = envelope(np.asarray(t, dtype=float), np.asarray(y, dtype=float), MAX_POINTS)
    src = ColumnDataSource({"t": tt, "y": yy}, name=name)
    r = p.line("t", "y", source=src, **kw)
    return r


def _hover(p, renderers, unit=""):
    p.add_tools(HoverTool(renderers=renderers, mode="vline", tooltips=[("", "$name"), ("t", "@t{0.000} s"),
                                                                         ("value", "@y{0.0000}" + unit)]))


def _legend(p):
    if p.legend:
        p.legend.click_policy = "hide"          # click a legend entry: show or hide that signal
        p.legend.label_text_font_size = "8pt"
        p.legend.location = "top_right"
        p.legend.background_fill_alpha = 0.6


def _marks(p, fd, color="#555555", spans=None, notes=False):
    """Each fault at its own time (dashed); a fault from the start written as a note (``notes``)."""
    for k, mk in enumerate(fault_marks(fd) if fd.meta.get("fault") else []):
        if mk["from_start"]:
            if not notes:
                continue
            p.add_layout(Label(x=5, y=5, x_units="screen", y_units="screen", text=mk["text"], text_font_size="8pt",
                               text_color=color))
        else:
            s = Span(location=mk["t_s"], dimension="height", line_dash="dashed", line_color=color, line_width=1.2,
                     name=f"fault_{k}")
            p.add_layout(s)
            if spans is not None:
                spans.append(s)


def _mode_bands(fd):
    """(t0, t1, mode) intervals of the flight mode."""
    if not fd.has("mode"):
        return []
    from flightstack.modes import MODE_NAMES
    m = fd.signals["mode"]
    if not m.t_s.size:
        return []
    v = np.nan_to_num(m.values.astype(float), nan=-1).astype(int)
    ch = np.concatenate([[0], np.flatnonzero(np.diff(v)) + 1, [v.size]])
    out = []
    for a, b in zip(ch[:-1], ch[1:]):
        t1 = float(m.t_s[b]) if b < v.size else float(m.t_s[-1])
        out.append((float(m.t_s[a]), t1, MODE_NAMES.get(int(v[a]), str(int(v[a])))))
    return out


def _add_mode_bands(p, bands):
    for t0, t1, name in bands:
        p.add_layout(BoxAnnotation(left=t0, right=t1, fill_color=_MODE_COLORS.get(name, "#eeeeee"), fill_alpha=0.25,
                                   level="underlay"))


def _t_end(fd) -> float:
    ends = [float(s.t_s[-1]) for s in fd.signals.values() if s.t_s.size]
    return max(ends) if ends else 1.0


def _note(text: str) -> Div:
    return Div(text=f"<p style='color:#666;font-size:9pt;margin:2px 0 10px 0'>{text}</p>", sizing_mode="stretch_width")


def _h(text: str) -> Div:
    return Div(text=f"<h3 style='margin:14px 0 2px 0'>{html.escape(text)}</h3>", sizing_mode="stretch_width")


# --------------------------------------------------------------------------- panels
def _timeline(fd, xr, bands):
    p = _fig("modes (coloured bands) and events (markers: hover for the text)", "", xr, height=150)
    p.yaxis.visible = False
    p.y_range = Range1d(0, 3)
    for t0, t1, name in bands:
        p.quad(left=[t0], right=[t1], bottom=[2], top=[3], color=_MODE_COLORS.get(name, "#eeeeee"),
               legend_label=name, line_color=None)
    rows = {"t": [], "y": [], "text": [], "kind": [], "color": []}

    def add(t, y, text, kind, color):
        rows["t"].append(float(t))
        rows["y"].append(y)
        rows["text"].append(text)
        rows["kind"].append(kind)
        rows["color"].append(color)
    for e in fd.events:
        add(e["t_s"], 1.5, e["text"], f"STATUSTEXT (severity {e.get('severity', '-')})",
            "#d62728" if e.get("severity", 6) <= 3 else "#1f77b4")
    for c in fd.meta.get("mode_changes", []):
        add(c["t_s"], 2.5, f"mode {c['mode']}", "mode change", "#2ca02c")
    for mk in (fault_marks(fd) if fd.meta.get("fault") else []):
        add(mk["t_s"], 0.5, mk["text"] + f" ({mk['source']})", "fault", "#9467bd")
    _marks(p, fd, notes=True)
    src = ColumnDataSource(rows, name="events")
    r = p.scatter("t", "y", source=src, size=9, color="color", marker="triangle")
    p.add_tools(HoverTool(renderers=[r], tooltips=[("t", "@t{0.000} s"), ("", "@kind"), ("", "@text")]))
    for y, txt in ((2.5, "modes"), (1.5, "STATUSTEXT"), (0.5, "faults")):
        p.add_layout(Label(x=2, y=y, x_units="screen", text=txt, text_font_size="7pt", text_color="#666",
                           text_baseline="middle"))
    if p.legend:
        p.legend.location = "top_left"
        p.legend.orientation = "horizontal"
        p.legend.label_text_font_size = "7pt"
    return p


def _attitude(fd, xr, bands, color):
    figs = []
    for i, a in enumerate(_ANGLE):
        p = _fig(f"{a}: response and command", f"{a} [deg]", xr)
        _add_mode_bands(p, bands)
        rs = []
        if fd.has("euler_c_rad"):
            s = fd.signals["euler_c_rad"]
            rs.append(_line(p, s.t_s, np.rad2deg(s.values[:, i]), color=_CMD, line_dash="dashed",
                            legend_label="command", name=f"{a} command"))
        if fd.has("euler_rad"):
            s = fd.signals["euler_rad"]
            rs.append(_line(p, s.t_s, np.rad2deg(s.values[:, i]), color=color, legend_label=f"{a} ({_src(s)})",
                            name=a))
        _hover(p, rs, " deg")
        _marks(p, fd)
        _legend(p)
        figs.append(p)
    return figs


def _src(sig) -> str:
    s = sig.source
    return "truth" if "truth" in s else ("estimate" if "estimate" in s else s.split(" ")[0])


def _rates(fd, xr, bands):
    p = _fig("body rates p, q, r (body FRD) and the attitude loop's rate command (dashed)", "rate [deg/s]", xr,
             height=220)
    _add_mode_bands(p, bands)
    rs = []
    for i, n in enumerate("pqr"):
        if fd.has("rates_rad_s"):
            s = fd.signals["rates_rad_s"]
            rs.append(_line(p, s.t_s, np.rad2deg(s.values[:, i]), color=_COLORS[i], legend_label=n, name=n))
        if fd.has("omega_c"):
            s = fd.signals["omega_c"]
            rs.append(_line(p, s.t_s, np.rad2deg(s.values[:, i]), color=_COLORS[i], line_dash="dashed", alpha=0.7,
                            legend_label=f"{n} command", name=f"{n} command"))
    _hover(p, rs, " deg/s")
    _marks(p, fd)
    _legend(p)
    return p


def _sliding(fd, xr, bands, color):
    if not (fd.has("sigma") and fd.has("s")):
        return []
    timing = control_timing(fd)
    band = None
    if fd.has("ks") and timing["band_dt"]:
        band = sliding_band(fd["ks"], fd.meta["sliding_band_factor"], timing["band_dt"])
    F = fd.meta.get("sliding_band_factor")
    figs = []
    for i, ch in enumerate(CHANNELS):
        u = _CH_UNITS[i]
        p1 = _fig(f"sigma, channel {ch} (sliding variable, Eq. 3)", f"sigma_{ch} [{u}]", xr, height=160)
        _add_mode_bands(p1, bands)
        sg = fd.signals["sigma"]
        _hover(p1, [_line(p1, sg.t_s, sg.values[:, i], color=color, name=f"sigma_{ch}")], f" {u}")
        _marks(p1, fd)
        title = f"s, channel {ch} (SMDO sliding variable, Eq. 5/14)"
        p2 = _fig(title, f"s_{ch} [{u}]", xr, height=160)
        _add_mode_bands(p2, bands)
        s = fd.signals["s"]
        if band is not None:
            tt, hi = envelope(fd.signals["ks"].t_s.astype(float), band[:, i], MAX_POINTS)
            src = ColumnDataSource({"t": tt, "y1": -hi, "y2": hi}, name=f"band_{ch}")
            p2.varea("t", "y1", "y2", source=src, fill_color="#d62728", fill_alpha=0.12,
                     legend_label=f"band ±F K_s dt (F = {F:g}, dt = {timing['band_dt'] * 1e3:.3g} ms)")
            p2.title.text = f"s, channel {ch} (Eq. 5/14); shaded: the sliding band ±{F:g} K_s dt"
        _hover(p2, [_line(p2, s.t_s, s.values[:, i], color=color, name=f"s_{ch}")], f" {u}")
        _marks(p2, fd)
        _legend(p2)
        figs.append(row(p1, p2, sizing_mode="stretch_width"))
    return figs


def _nu_eq(fd, xr, bands, color):
    if not fd.has("nu_eq") or not fd.has_smdo:
        return []
    eps_name = fd.perturbation_name
    figs = []
    for i, ch in enumerate(CHANNELS):
        u = _NU_UNITS[i]
        p = _fig(f"nu_eq, channel {ch} (SMDO equivalent control) within ±K_s" + (
            "; the true -eps of the simulated plant" if fd.has(eps_name) else ""), f"nu_eq_{ch} [{u}]", xr, height=170)
        _add_mode_bands(p, bands)
        rs = []
        if fd.has("ks"):
            k = fd.signals["ks"]
            tt, kk = envelope(k.t_s.astype(float), k.values[:, i], MAX_POINTS)
            src = ColumnDataSource({"t": tt, "y": kk, "m": -kk}, name=f"ks_{ch}")
            p.line("t", "y", source=src, color="#d62728", line_dash="dotted", legend_label="±K_s")
            p.line("t", "m", source=src, color="#d62728", line_dash="dotted")
        if fd.has(eps_name):
            e = fd.signals[eps_name]
            rs.append(_line(p, e.t_s, -e.values[:, i], color="#2ca02c", alpha=0.8, legend_label=f"-{eps_name} (true)",
                            name=f"-{eps_name}_{ch}"))
        nu = fd.signals["nu_eq"]
        rs.append(_line(p, nu.t_s, nu.values[:, i], color=color, legend_label="nu_eq", name=f"nu_eq_{ch}"))
        _hover(p, rs, f" {u}")
        _marks(p, fd)
        _legend(p)
        figs.append(p)
    return figs


def _rotors(fd, xr, bands, color):
    if not (fd.has("rotor_speed_rad_s") or fd.has("w_cmd")):
        return []
    lo, hi = np.asarray(fd.meta["rotor_limits_rad_s"]) * RAD_S_TO_RPM
    figs = []
    for i in range(4):
        p = _fig(f"rotor {i + 1}: speed (blue, wide) and command (orange, drawn on top); limits {lo:.0f} and "
                 f"{hi:.0f} rpm dashed red", f"w_{i + 1} [rpm]", xr, height=170)
        _add_mode_bands(p, bands)
        rs = []
        if fd.has("rotor_speed_rad_s"):
            w = fd.signals["rotor_speed_rad_s"]
            rs.append(_line(p, w.t_s, w.values[:, i] * RAD_S_TO_RPM, color=color, line_width=3.0, alpha=0.45,
                            legend_label=f"speed ({_src(w)})", name=f"w_{i + 1}"))
        if fd.has("w_cmd"):
            w = fd.signals["w_cmd"]
            rs.append(_line(p, w.t_s, w.values[:, i] * RAD_S_TO_RPM, color="#ff7f0e", line_width=1.0,
                            legend_label="command", name=f"w_cmd_{i + 1}"))
        for v, n in ((lo, "min"), (hi, "max")):
            p.add_layout(Span(location=float(v), dimension="width", line_color="#d62728", line_dash="dashed",
                              name=f"limit_{n}_{i + 1}"))
        _hover(p, rs, " rpm")
        _marks(p, fd)
        _legend(p)
        figs.append(p)
    return figs


def _height(fd, xr, bands, color):
    p = _fig("height (up) and its command", "h [m]", xr)
    _add_mode_bands(p, bands)
    rs = []
    if fd.has("height_c_m"):
        s = fd.signals["height_c_m"]
        rs.append(_line(p, s.t_s, s.values, color=_CMD, line_dash="dashed", legend_label="command", name="h command"))
    if fd.has("height_m"):
        s = fd.signals["height_m"]
        rs.append(_line(p, s.t_s, s.values, color=color, legend_label=f"h ({_src(s)})", name="h"))
    _hover(p, rs, " m")
    _marks(p, fd)
    _legend(p)
    return p


def _xy(fd, color):
    p = figure(title="track x-y (NED: north up, east right)", height=330, width=380, tools="pan,wheel_zoom,box_zoom,"
               "reset,save", match_aspect=True, x_axis_label="east y [m]", y_axis_label="north x [m]")
    p.toolbar.logo = None
    if fd.has("position_ned_m"):
        s = fd.signals["position_ned_m"]
        ok = np.all(np.isfinite(s.values[:, :2]), axis=1)
        idx = np.flatnonzero(ok)
        if idx.size > MAX_POINTS:
            idx = idx[np.linspace(0, idx.size - 1, MAX_POINTS).astype(int)]
        src = ColumnDataSource({"x": s.values[idx, 0], "y": s.values[idx, 1], "t": s.t_s[idx]}, name="track")
        r = p.line("y", "x", source=src, color=color, legend_label=f"track ({_src(s)})")
        if idx.size:
            p.scatter([src.data["y"][0]], [src.data["x"][0]], marker="circle", size=8, color="#2ca02c",
                      legend_label="start")
            p.scatter([src.data["y"][-1]], [src.data["x"][-1]], marker="square", size=8, color="#d62728",
                      legend_label="end")
        p.add_tools(HoverTool(renderers=[r], tooltips=[("t", "@t{0.00} s"), ("north", "@x{0.000} m"),
                                                       ("east", "@y{0.000} m")]))
    if fd.has("position_c_ned_m"):      # the position controller's target, where one is flown
        c = fd.signals["position_c_ned_m"]
        ok = np.flatnonzero(np.all(np.isfinite(c.values[:, :2]), axis=1))
        if ok.size > MAX_POINTS:
            ok = ok[np.linspace(0, ok.size - 1, MAX_POINTS).astype(int)]
        csrc = ColumnDataSource({"x": c.values[ok, 0], "y": c.values[ok, 1], "t": c.t_s[ok]}, name="track target")
        rc = p.scatter("y", "x", source=csrc, marker="x", size=9, color=_CMD, legend_label="target (setpoint)")
        p.line("y", "x", source=csrc, color=_CMD, line_dash="dashed")
        p.add_tools(HoverTool(renderers=[rc], tooltips=[("t", "@t{0.00} s"), ("target north", "@x{0.000} m"),
                                                        ("target east", "@y{0.000} m")]))
    if fd.has("position_ned_m") or fd.has("position_c_ned_m"):
        _legend(p)
    return p


def _link(fd, xr, bands):
    figs, notes = [], []
    if fd.has("mocap_age_s"):
        p = _fig("link quality: age of the newest mocap pose at each tick (Wi-Fi loss shows as a saw-tooth above "
                 "the frame period)", "mocap age [ms]", xr, height=170)
        _add_mode_bands(p, bands)
        a = fd.signals["mocap_age_s"]
        v = np.where(a.values < 1e5, a.values * 1e3, np.nan)
        _hover(p, [_line(p, a.t_s, v, color="#8c564b", name="mocap age")], " ms")
        _marks(p, fd)
        figs.append(p)
    if fd.has("mocap_capture"):
        c = np.unique(fd.signals["mocap_capture"].values)
        if c.size > 1:
            p = _fig("link quality: interval between mocap poses received (a lost pose doubles it)",
                     "pose interval [ms]", xr, height=160)
            _add_mode_bands(p, bands)
            _hover(p, [_line(p, c[1:], np.diff(c) * 1e3, color="#e377c2", name="pose interval")], " ms")
            figs.append(p)
    if fd.has("esc_fresh"):
        p = _fig("ESC telemetry freshness (1: measured speeds this tick, 0: the actuator model)", "fresh", xr,
                 height=120)
        e = fd.signals["esc_fresh"]
        _line(p, e.t_s, e.values, color="#7f7f7f", name="esc fresh")
        figs.append(p)
    if fd.has("mocap_healthy"):
        p = _fig("mocap health reported by the vehicle (SYS_STATUS)", "healthy", xr, height=120)
        h = fd.signals["mocap_healthy"]
        _line(p, h.t_s, h.values, color="#8c564b", name="mocap healthy")
        figs.append(p)
    if not figs:
        notes.append("no link in this flight's record (an in-process flight has ideal sensors and no link), "
                     "or the log carries no mocap or ESC record")
    return figs, notes


def _timing(fd, xr):
    figs, notes = [], []
    if fd.has("sigma") and fd.signals["sigma"].t_s.size > 1:
        t = fd.signals["sigma"].t_s
        p = _fig("loop timing: interval between control ticks (flight clock); a gap is a missed tick", "tick "
                 "interval [ms]", xr, height=160)
        rs = [_line(p, t[1:], np.diff(t) * 1e3, color="#17becf", legend_label="flight clock", name="tick interval")]
        tl = fd.tlog
        if tl is not None:
            from tools.tlog_messages import fcs_records
            fcs = fcs_records(tl)
            if fcs is not None and len(fcs) > 1:
                lag = fcs.stamp_us - fcs.data["time_usec"].astype(np.int64)
                if np.ptp(lag) != 0:
                    ds = np.diff(fcs.stamp_us) * 1e-3
                    rs.append(_line(p, fcs.t_s[1:], ds, color="#bcbd22", legend_label="wall clock (log stamps)",
                                    name="wall interval"))
                else:
                    notes.append("lockstep: the log stamps are the simulated clock, so the wall-clock jitter of the "
                                 "loop is not in the log")
        _hover(p, rs, " ms")
        _legend(p)
        figs.append(p)
    stats = fd.meta.get("stack_stats")
    if stats:
        notes.append("flight stack counters (flightstack_stats.json): " + ", ".join(
            f"{k} {html.escape(json.dumps(v))}" for k, v in stats.items()))
    if not figs:
        notes.append("no per-tick record: loop timing cannot be seen")
    return figs, notes


def _table(rows: list, columns: list, name: str, height: int = 260) -> DataTable:
    data = {c: [r[i] for r in rows] for i, (c, _) in enumerate(columns)}
    src = ColumnDataSource(data, name=f"{name}_source")
    return DataTable(source=src, columns=[TableColumn(field=c, title=t) for c, t in columns], name=name,
                     sizing_mode="stretch_width", height=height, index_position=None, reorderable=False)


def _params(fd):
    """(name, value at start, changes in flight) of the PARAM_VALUE records, else of the run's settings."""
    rows = []
    if fd.tlog is not None and fd.tlog.get("PARAM_VALUE") is not None:
        from tools.tlog_messages import param_values
        for name, vals in sorted(param_values(fd.tlog).items()):
            first = vals[0][1]
            ch, cur = [], first
            for t, v in vals[1:]:
                if v != cur:
                    ch.append(f"{v:g} at {t:.3f} s")
                    cur = v
            rows.append((name, f"{first:g}", "; ".join(ch) or MISSING))
    else:
        meta = fd.meta
        for k in ("scenario", "controller", "controller_file", "ks", "control_rate_hz", "plant_rate_hz",
                  "duration_s", "sliding_band_factor", "rotor_limits_rad_s", "post_fault_from_s", "faults"):
            if k in meta:
                rows.append((k, json.dumps(meta[k]), MISSING))
        for t, i, v in meta.get("ks_timeline", []):
            rows.append((f"KS_{CHANNELS[i]}", "", f"{v:g} at {t:.3f} s"))
    return rows


def _header(fd, m: dict, extra: str = "") -> Div:
    meta = fd.meta
    marks = fault_marks(fd) if meta.get("fault") else []
    fault = "; ".join(f"{html.escape(k['text'])} ({html.escape(k['source'])})" for k in marks) or "fault: none"
    tf = meta.get("post_fault_from_s")
    crash = m.get("crash_reason") or meta.get("crash_reason") or meta.get("stop_reason") or ""
    crashed = m.get("crashed", meta.get("crashed"))
    ks = meta.get("ks")
    lines = [
        f"<b>{html.escape(str(meta.get('scenario') or MISSING))}</b>, controller <b>{html.escape(str(meta.get('controller')))}"
        f"</b>, K_s {html.escape(json.dumps(ks))}" + (f" ({html.escape(str(meta['ks_source']))})"
                                                      if meta.get("ks_source") else ""),
        fault + (f"; post-fault window from {tf:.3f} s ({html.escape(str(meta.get('post_fault_source')))})"
                             if tf is not None else ""),
        ("<span style='color:#d62728'><b>CRASHED</b></span>: " if crashed else "stop: ")
        + html.escape(str(crash or MISSING)),
        f"source: {html.escape(str(fd.path) if fd.path else MISSING)} ({html.escape(fd.kind)})" + extra,
        "Drag to pan, wheel to zoom the time axis of every panel together; click a legend entry to hide that signal; "
        "hover for values.",
    ]
    return Div(text=f"<h2 style='margin:4px 0'>Flight report: {html.escape(fd.label)}</h2>"
                    + "".join(f"<div style='font-size:10pt'>{x}</div>" for x in lines), sizing_mode="stretch_width")


def _metrics_json_script(m: dict) -> str:
    return json.dumps(m, default=float).replace("</", "<\\/")


def flight_page(fd: FlightData, m: dict, title: str | None = None):
    """The Bokeh layout of one flight's report (module docstring); ``m`` its metrics
    (``tools.analysis.analysis_metrics`` of a tlog, ``tools.metrics.flight_metrics`` of a run)."""
    t_end = _t_end(fd)
    xr = Range1d(0.0, max(t_end, 1e-3), bounds=(min(0.0, -0.01 * t_end), t_end * 1.01 + 1e-3))
    color = _COLORS[0]
    bands = _mode_bands(fd)
    parts = [_header(fd, m)]
    parts += [_h("Modes and events"), _timeline(fd, xr, bands)]
    parts += [_h("Attitude")] + _attitude(fd, xr, bands, color) + [_rates(fd, xr, bands)]
    sl = _sliding(fd, xr, bands, color)
    if sl:
        parts += [_h("Sliding variables"),
                  _note("The band shaded on s is b = F K_s dt (F the scenario's sliding_band_factor, dt the control "
                        "period): while the SMDO holds sliding (|eps| < K_s, Eq. 8/18) one tick moves s by at most "
                        "2 K_s dt, so |s| stays inside it; s outside the band means sliding is lost (the metrics' "
                        "time off the band). sigma in rad/s for p, q, r and m/s for T.")] + sl
    else:
        parts += [_h("Sliding variables"), _note("sigma and s are not in this record (a ground station's log without "
                                                 "the FCS records)")]
    nu = _nu_eq(fd, xr, bands, color)
    parts += [_h("SMDO equivalent control")] + (nu or [_note("no nu_eq: plain INDI has no SMDO, or the record lacks "
                                                            "it")])
    ro = _rotors(fd, xr, bands, color)
    parts += [_h("Rotors")] + (ro or [_note("no rotor speeds or commands in this record")])
    parts += [_h("Position"), row(_xy(fd, color), _height(fd, xr, bands, color), sizing_mode="stretch_width")]
    lk, ln = _link(fd, xr, bands)
    parts += [_h("Link quality")] + lk + [_note(n) for n in ln]
    tk, tn = _timing(fd, xr)
    parts += [_h("Loop timing")] + tk + [_note(html.escape(n) if "counters" not in n else n) for n in tn]
    params = _params(fd)
    parts += [_h("Parameters and their changes in flight"),
              _table(params, [("name", "parameter"), ("start", "value at start"), ("changes", "changes in flight")],
                     "parameters", height=min(400, 40 + 25 * max(len(params), 1)))]
    fm = flat_metrics(m)
    parts += [_h("Metrics (the numbers of metrics.json)"),
              _table([(k, v, f"{v:.6g}") for k, v in fm], [("key", "metric"), ("value", "value"), ("text", "rounded")],
                     "metrics", height=420)]
    missing = m.get("missing_signals") or fd.missing
    if missing:
        parts += [_h("Signals this record lacks"),
                  Div(text="<ul style='font-size:9pt'>" + "".join(f"<li><code>{html.escape(k)}</code>: "
                                                                  f"{html.escape(str(v))}</li>"
                                                                  for k, v in missing.items()) + "</ul>",
                      sizing_mode="stretch_width")]
    return column(*parts, sizing_mode="stretch_width")


def compare_page(flights: list, ms: list, labels: list):
    """The Bokeh layout of flights overlaid on one shared time axis, their metrics side by side."""
    t_end = max(_t_end(fd) for fd in flights)
    xr = Range1d(0.0, max(t_end, 1e-3), bounds=(min(0.0, -0.01 * t_end), t_end * 1.01 + 1e-3))
    cols = [_COLORS[j % len(_COLORS)] for j in range(len(flights))]
    parts = [Div(text="<h2>Flights compared</h2><div style='font-size:10pt'>" + "<br>".join(
        f"<span style='color:{c}'>&#9632;</span> <b>{html.escape(lab)}</b>: {html.escape(str(fd.path or MISSING))}, "
        f"{html.escape(str(fd.meta.get('controller')))}, K_s {html.escape(json.dumps(fd.meta.get('ks')))}"
        for fd, lab, c in zip(flights, labels, cols)) + "<br>One time axis: pan or zoom any panel, all follow; click "
        "a legend entry to hide that flight.</div>", sizing_mode="stretch_width")]

    def overlay(title, ylabel, name, col, scale=1.0, unit="", height=180):
        p = _fig(title, ylabel, xr, height=height)
        rs = []
        for fd, lab, c in zip(flights, labels, cols):
            if fd.has(name):
                s = fd.signals[name]
                v = s.values if s.values.ndim == 1 else s.values[:, col]
                rs.append(_line(p, s.t_s, v * scale, color=c, legend_label=lab, name=lab))
            _marks(p, fd, c)
        _hover(p, rs, unit)
        _legend(p)
        return p if rs else None
    specs = [(f"{a} [deg]", f"{a}", "euler_rad", i, 180 / math.pi, " deg") for i, a in enumerate(_ANGLE)]
    specs += [("h [m]", "height", "height_m", 0, 1.0, " m")]
    specs += [(f"s_{ch} [{_CH_UNITS[i]}]", f"s, channel {ch}", "s", i, 1.0, "") for i, ch in enumerate(CHANNELS)]
    specs += [(f"nu_eq_{ch} [{_NU_UNITS[i]}]", f"nu_eq, channel {ch}", "nu_eq", i, 1.0, "")
              for i, ch in enumerate(CHANNELS)]
    specs += [(f"w_{i + 1} [rpm]", f"rotor {i + 1} speed", "rotor_speed_rad_s", i, RAD_S_TO_RPM, " rpm")
              for i in range(4)]
    for ylabel, title, name, col, scale, unit in specs:
        p = overlay(title, ylabel, name, col, scale, unit)
        if p is not None:
            parts.append(p)
    keys = []
    flat = [dict(flat_metrics(m)) for m in ms]
    for fm in flat:
        keys += [k for k in fm if k not in keys]
    rows = [tuple([k] + [fm.get(k, float("nan")) for fm in flat]) for k in keys]
    parts += [_h("Metrics side by side"),
              _table(rows, [("key", "metric")] + [(f"f{j}", lab) for j, lab in enumerate(labels)], "metrics",
                     height=420)]
    return column(*parts, sizing_mode="stretch_width")


def write_page(layout, path, title: str, data: dict | None = None) -> Path:
    """Write ``layout`` as one self-contained HTML file (Bokeh's JS and CSS inlined; ``data`` also
    embedded as JSON under ``<script id="fsa-data">``)."""
    page = file_html(layout, INLINE, title)
    if data is not None:
        head, body = page.rsplit("</body>", 1)            # the last one: the inlined JS holds the word too
        page = (head + f'<script type="application/json" id="fsa-data">{_metrics_json_script(data)}</script>\n'
                + "</body>" + body)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, page)
    return path


def tabs(panels: dict):
    """A Bokeh Tabs of ``{title: layout}``."""
    return Tabs(tabs=[TabPanel(child=v, title=k) for k, v in panels.items()])


