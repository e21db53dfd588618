"""Figures in the style of the paper's Figs. 4-20 from one or several flights
(:class:`tools.flightdata.FlightData`; one line per flight, each fault dashed at its own time, or
noted "from the start" for a rotor damaged from t = 0; :func:`tools.events.fault_marks`),
for ``sitl fly``, ``sitl study`` and ``fsa``:

- ``tracking.png``  attitude and height against their commands (Figs. 4, 8, 13, 16)
- ``sliding.png``   sigma and s per channel, the sliding band of s dotted (Figs. 5, 9, 15, 18)
- ``nu_eq.png``     the SMDO's nu_eq per channel, +-K_s dotted (Figs. 6, 10, 14, 17)
- ``rotors.png``    measured rotor speeds and commands, the limits dotted (Figs. 7, 11, 19)
- ``psd.png``       Welch PSD of the SMC/SMDO part of the command ``u_smc`` (left) and of the
  whole command ``u`` (right) per rotor (Fig. 20)

Long flights are drawn through a min/max envelope of at most ``MAX_POINTS`` points per line, so
a 10-minute 512 Hz log plots as fast as a short one and keeps its chattering envelope. A figure
whose signals no flight has is not written, nor a PSD panel of a constant command (its PSD is
zero: no log scale); :func:`write_figures` says why.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.signal import welch  # noqa: E402

from flightstack.frames import RAD_S_TO_RPM  # noqa: E402
from tools.events import fault_marks  # noqa: E402
from tools.blocks import BLOCK_ROWS  # noqa: E402
from tools.metrics import FROM_S, band_of, control_timing  # noqa: E402

__all__ = ["write_figures", "envelope", "psd", "MAX_POINTS", "PSD_SEGMENT", "PSD_SEGMENTS_PER_PASS"]

MAX_POINTS = 4000
PSD_SEGMENT = 1024            #: Welch segment length, samples (2 s at 512 Hz)
PSD_SEGMENTS_PER_PASS = 256   #: Welch segments of a long record taken at a time (4 MB of a float64 4-vector)
_CH = (r"$p$", r"$q$", r"$r$", r"$T/m$")


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS):
    """(t, y) reduced to the min and max of ``y`` in each of ``max_points // 2`` equal buckets
    (each pair in time order; NaN ignored), or unchanged when short enough."""
    n = t.size
    if n <= max_points:
        return t, y
    nb = max_points // 2
    size = -(-n // nb)
    nb = -(-n // size)
    i0, i1 = np.empty(nb, np.int64), np.empty(nb, np.int64)
    per = max(1, (1 << 20) // size)                   # buckets a pass: bounded temporaries on long logs
    for r0 in range(0, nb, per):
        r1 = min(nb, r0 + per)
        yy = np.full((r1 - r0) * size, np.nan)
        part = y[r0 * size:min(n, r1 * size)]
        yy[:part.size] = part
        yy = yy.reshape(r1 - r0, size)
        nan = np.isnan(yy)
        i0[r0:r1] = np.argmin(np.where(nan, np.inf, yy), axis=1)
        i1[r0:r1] = np.argmax(np.where(nan, -np.inf, yy), axis=1)
    base = np.arange(nb) * size
    a = np.minimum(base + np.minimum(i0, i1), n - 1)
    b = np.minimum(base + np.maximum(i0, i1), n - 1)
    idx = np.column_stack([a, b]).ravel()
    return t[idx], y[idx]


def psd(x: np.ndarray, rate_hz: float, rows: np.ndarray | None = None,
        segments_per_pass: int = PSD_SEGMENTS_PER_PASS):
    """Welch PSD (``scipy.signal.welch``, Hann, ``PSD_SEGMENT`` samples, half overlap, mean
    removed) per column of ``x`` (n, k), in float64, over the rows of the mask ``rows`` (default
    all) whose values are all finite; returns (f_hz, (n_f, k)); ``None`` with fewer than 64 such
    rows. A record of more than ``segments_per_pass`` segments is taken that many segments at a
    time (bounded temporaries on long logs): the mean of all the segments' periodograms, as one
    ``welch`` call gives it, to rounding."""
    keep = np.empty(len(x), bool)                   # the rows used: selected, all finite
    for a in range(0, len(x), BLOCK_ROWS):
        keep[a:a + BLOCK_ROWS] = np.all(np.isfinite(x[a:a + BLOCK_ROWS]), axis=1)
    if rows is not None:
        keep &= rows
    m = int(np.count_nonzero(keep))
    if m < 64:
        return None
    nperseg = min(PSD_SEGMENT, m)
    step = nperseg - nperseg // 2                   # welch's default overlap, nperseg // 2
    nseg = (m - nperseg) // step + 1
    if nseg <= segments_per_pass:
        return welch(np.asarray(x[keep], dtype=float), fs=rate_hz, nperseg=nperseg, axis=0, detrend="constant")
    lo = int(np.argmax(keep))
    idx = None if keep[lo:lo + m].all() else np.flatnonzero(keep)      # the rows used, if not one run
    total = None
    for j0 in range(0, nseg, segments_per_pass):
        j1 = min(nseg, j0 + segments_per_pass)
        a, b = j0 * step, (j1 - 1) * step + nperseg                      # segments j0 .. j1 - 1
        part = np.asarray(x[lo + a:lo + b] if idx is None else x[idx[a:b]], dtype=float)
        f, p = welch(part, fs=rate_hz, nperseg=nperseg, axis=0, detrend="constant")
        total = p * (j1 - j0) if total is None else total + p * (j1 - j0)
    return f, total / nseg


def _plot(ax, t, y, **kw):
    tt, yy = envelope(t, y)
    ax.plot(tt, yy, **kw)


def _plot_pm(ax, t, y, **kw):
    """``y`` and ``-y`` (a band about zero)."""
    _plot(ax, t, y, **kw)
    _plot(ax, t, -y, **kw)


def _drawn(flights, have, colors):
    """(index, flight, colour) of the flights in ``have``."""
    return ((j, fd, colors[j % len(colors)]) for j, fd in enumerate(flights) if fd in have)


def _mark_fault(ax, flights, colors, top=False):
    """Each fault where it happened: a dashed line at its time; a fault from the start written in
    the top panel (``top``) instead (no line: nothing changed during the flight)."""
    notes = []
    for j, fd in enumerate(flights):
        if not fd.meta.get("fault"):
            continue
        c = colors[j % len(colors)] if len(flights) > 1 else "0.4"
        for mk in fault_marks(fd):
            if mk["from_start"]:
                notes.append((mk["text"] + (f" ({fd.label})" if len(flights) > 1 else ""), c))
            else:
                ax.axvline(mk["t_s"], color=c, ls="--", lw=0.8)
    if top:
        for k, (text, c) in enumerate(notes):
            ax.text(0.01, 0.97 - 0.09 * k, text, transform=ax.transAxes, ha="left", va="top", fontsize=7, color=c)


def _finish(fig, axes, path, flights, colors, titles=(), xlabel="t [s]", fault=True):
    """Titles on the top row (one per column), ``xlabel`` on the bottom row, grid, fault marks,
    legend; save to ``path`` and close. Returns ``path``."""
    grid = np.asarray(axes).reshape(np.shape(axes)[0], -1)
    for ax, t in zip(grid[0], titles):
        ax.set_title(t, fontsize=9)
    for ax in grid[-1]:
        ax.set_xlabel(xlabel)
    for k, ax in enumerate(np.ravel(axes)):
        ax.grid(True, lw=0.3)
        if fault:
            _mark_fault(ax, flights, colors, top=k == 0)
    if np.ravel(axes)[0].get_legend_handles_labels()[0]:
        np.ravel(axes)[0].legend(fontsize=7, loc="upper right")
    ncols = np.shape(axes)[1] if np.ndim(axes) == 2 else 1
    fig.subplots_adjust(left=0.11 if ncols == 1 else 0.09, right=0.98, top=0.95, bottom=0.07,
                        hspace=0.18, wspace=0.32)   # fixed margins: tight_layout costs seconds per figure
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _tracking(flights, have, labels, colors, suffix, skipped):
    multi = len(flights) > 1
    fig, axes = plt.subplots(4, 1, figsize=(7.5, 8), sharex=True)
    cmd_drawn = False
    for j, fd in enumerate(flights):
        c = colors[j % len(colors)]
        lab = labels[j] if multi else "response"
        if fd.has("euler_c_rad"):
            ec = fd.signals["euler_c_rad"]
            for i in range(3):
                _plot(axes[i], ec.t_s, np.rad2deg(ec.values[:, i]), color="k", ls="--", lw=0.9,
                      label=None if cmd_drawn else "command")
            cmd_drawn = True
        if fd.has("height_c_m"):
            _plot(axes[3], fd.signals["height_c_m"].t_s, fd["height_c_m"], color="k", ls="--", lw=0.9)
        if fd.has("euler_rad"):
            e = fd.signals["euler_rad"]
            for i in range(3):
                _plot(axes[i], e.t_s, np.rad2deg(e.values[:, i]), color=c, lw=1.0, label=lab if i == 0 else None)
        if fd.has("height_m"):
            _plot(axes[3], fd.signals["height_m"].t_s, fd["height_m"], color=c, lw=1.0)
    for ax, n in zip(axes, (r"$\phi$ [deg]", r"$\theta$ [deg]", r"$\psi$ [deg]", "h [m]")):
        ax.set_ylabel(n)
    return fig, axes, {"titles": ("attitude and height tracking" + suffix,)}, None


def _sliding(flights, have, labels, colors, suffix, skipped):
    multi = len(flights) > 1
    fig, axes = plt.subplots(4, 2, figsize=(9.5, 8), sharex=True)
    for j, fd, c in _drawn(flights, have, colors):
        sg, s = fd.signals["sigma"], fd.signals["s"]
        for i in range(4):
            _plot(axes[i, 0], sg.t_s, sg.values[:, i], color=c, lw=0.8, label=labels[j] if (multi and i == 0) else None)
            _plot(axes[i, 1], s.t_s, s.values[:, i], color=c, lw=0.8)
        band_dt = control_timing(fd)["band_dt"]
        if fd.has("ks") and not multi and band_dt:
            band = band_of(fd["ks"], fd.meta["sliding_band_factor"], band_dt)
            for i in range(4):
                _plot_pm(axes[i, 1], s.t_s, band[:, i], color="r", ls=":", lw=0.7)
    for i in range(4):
        axes[i, 0].set_ylabel(r"$\sigma$ " + _CH[i])
        axes[i, 1].set_ylabel(r"$s$ " + _CH[i])
    return fig, axes, {"titles": ("sliding variables" + suffix, "s (band F K_s dt dotted)" if not multi else "s")}, None


def _nu_eq(flights, have, labels, colors, suffix, skipped):
    multi = len(flights) > 1
    fig, axes = plt.subplots(4, 1, figsize=(7.5, 8), sharex=True)
    for j, fd, c in _drawn(flights, have, colors):
        nu = fd.signals["nu_eq"]
        for i in range(4):
            _plot(axes[i], nu.t_s, nu.values[:, i], color=c, lw=0.8, label=labels[j] if (multi and i == 0) else None)
        if fd.has("ks"):
            k = fd.signals["ks"]
            for i in range(4):
                _plot_pm(axes[i], k.t_s, k.values[:, i], color=c, ls=":", lw=0.7)
        eps = fd.perturbation_name
        if fd.has(eps):                 # the true perturbation of the law flown (nu_eq -> -eps, Eqs. 10, 19)
            e = fd.signals[eps]
            for i in range(4):
                _plot(axes[i], e.t_s, -e.values[:, i], color=c, ls="--", lw=0.6, alpha=0.7)
    units = (r"[rad/s$^2$]",) * 3 + (r"[m/s$^2$]",)
    for i in range(4):
        axes[i].set_ylabel(r"$\hat\nu_{eq}$ " + _CH[i] + " " + units[i])
    return fig, axes, {"titles": (r"observed perturbation $\hat\nu_{eq}$ ($\pm K_s$ dotted; true $-\varepsilon$ "
                                  r"dashed where logged)" + suffix,)}, None


def _rotors(flights, have, labels, colors, suffix, skipped):
    multi = len(flights) > 1
    fig, axes = plt.subplots(4, 1, figsize=(7.5, 8), sharex=True)
    for j, fd in enumerate(flights):
        c = colors[j % len(colors)]
        if fd.has("w_cmd"):
            w = fd.signals["w_cmd"]
            for i in range(4):
                _plot(axes[i], w.t_s, w.values[:, i] * RAD_S_TO_RPM, color=c, lw=0.5, alpha=0.45,
                      label=("command" if not multi else None) if i == 0 else None)
        if fd.has("rotor_speed_rad_s"):
            w = fd.signals["rotor_speed_rad_s"]
            for i in range(4):
                _plot(axes[i], w.t_s, w.values[:, i] * RAD_S_TO_RPM, color=c, lw=0.9,
                      label=(labels[j] if multi else "measured") if i == 0 else None)
    lo, hi = np.asarray(flights[0].meta["rotor_limits_rad_s"]) * RAD_S_TO_RPM
    for i in range(4):
        axes[i].axhline(lo, color="r", lw=0.6, ls=":")
        axes[i].axhline(hi, color="r", lw=0.6, ls=":")
        axes[i].set_ylabel(rf"$\omega_{i + 1}$ [rpm]")
    return fig, axes, {"titles": ("rotor speeds: measured, commands light, limits dotted" + suffix,)}, None


def _psd(flights, have, labels, colors, suffix, skipped):
    """Panels of a zero PSD are left empty and noted in ``skipped``; the figure is not written
    (the reason returned) if nothing was drawn."""
    multi = len(flights) > 1
    fig, axes = plt.subplots(4, 2, figsize=(9.5, 8), sharex=True)
    drawn, short = False, False
    for j, fd, c in _drawn(flights, have, colors):
        for col, name in enumerate(("u_smc", "u")):
            sig = fd.signals[name]
            res = psd(sig.values, sig.rate_hz, rows=sig.t_s >= FROM_S)
            if res is None:
                short = True
                continue
            f, pxx = res
            flat = []
            for i in range(4):
                if not np.any(pxx[1:, i] > 0):
                    flat.append(i + 1)
                    continue
                axes[i, col].loglog(f[1:], pxx[1:, i], color=c, lw=0.8,
                                    label=labels[j] if (i == 0 and col == 0 and multi) else None)
                drawn = True
            if flat:
                skipped[f"psd.png panels of {name}" + (f" ({labels[j]})" if multi else "")] = (
                    f"rotor(s) {', '.join(map(str, flat))}: {name} is constant after {FROM_S:g} s (a zero PSD, "
                    "no log scale)")
    for i in range(4):
        axes[i, 0].set_ylabel(rf"rotor {i + 1}" + "\n" + r"PSD [(rad/s)$^4$/Hz]")
        for ax in axes[i]:
            if not ax.lines:
                ax.set_yticks([])
                ax.text(0.5, 0.5, "not drawn: a constant command (zero PSD)", transform=ax.transAxes, ha="center",
                        va="center", fontsize=8, color="0.4")
    why = None if drawn else (f"fewer than 64 ticks after {FROM_S:g} s" if short else "every PSD is zero (constant "
                                                                                      "commands)")
    return fig, axes, {"xlabel": "f [Hz]", "fault": False,
                       "titles": (r"PSD of $u_s$ (SMC/SMDO part)" + suffix, r"PSD of $u$ (whole command)")}, why


#: name, which flights it draws, how, why not when none
_FIGURES = (
    ("tracking.png", lambda fd: fd.has("euler_rad") or fd.has("height_m"), _tracking,
     "no attitude or height in any flight"),
    ("sliding.png", lambda fd: fd.has("sigma") and fd.has("s"), _sliding,
     "sigma and s are only in the flight stack's tlog (DEBUG_FLOAT_ARRAY FCS)"),
    ("nu_eq.png", lambda fd: fd.has("nu_eq") and fd.has_smdo, _nu_eq,
     "no flight has the nu_eq of an SMDO (plain INDI has none; of the tlogs only the flight stack's own records it, "
     "DEBUG_FLOAT_ARRAY FCS)"),
    ("rotors.png", lambda fd: fd.has("rotor_speed_rad_s") or fd.has("w_cmd"), _rotors,
     "no ESC_TELEMETRY_1_TO_4, no rotor commands in any flight"),
    ("psd.png", lambda fd: fd.has("u_smc") and fd.has("u"), _psd,
     "u_smc and u are only in the flight stack's tlog (DEBUG_FLOAT_ARRAY FCS)"),
)


def write_figures(flights: list, out_dir, title: str = "", labels: list | None = None) -> tuple[list, dict]:
    """Write the figures of ``flights`` into ``out_dir``.

    Parameters
    ----------
    flights : list of FlightData, drawn over each other
    out_dir : output folder (created)
    title : added to each figure's title
    labels : the flights' names in the legends (default: their ``label``)

    Returns
    -------
    (paths written, {figure or panels: why not written})
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    labels = list(labels) if labels is not None else [fd.label for fd in flights]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    written, skipped = [], {}
    suffix = f" ({title})" if title else ""
    for name, wanted, draw, why_not in _FIGURES:
        have = [fd for fd in flights if wanted(fd)]
        if not have:
            skipped[name] = why_not
            continue
        fig, axes, finish, why = draw(flights, have, labels, colors, suffix, skipped)
        if why is None:
            written.append(_finish(fig, axes, out / name, flights, colors, **finish))
        else:
            plt.close(fig)
            skipped[name] = why
    return written, skipped
