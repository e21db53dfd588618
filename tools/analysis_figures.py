"""Figures of ``fsa analyze`` / ``fsa compare`` in the style of the paper's Figs. 4-20, from one
or several :class:`tools.flightlog.FlightLog` (one line per flight, the fault time dashed):

- ``tracking.png``  attitude and height against their commands (Figs. 4, 8, 13, 16)
- ``sliding.png``   sigma and s per channel, the sliding band of s dotted (Figs. 5, 9, 15, 18)
- ``nu_eq.png``     the SMDO's nu_eq per channel, +-K_s dotted (Figs. 6, 10, 14, 17)
- ``rotors.png``    measured rotor speeds (ESC) and commands, the limits dotted (Figs. 7, 11, 19)
- ``psd.png``       Welch PSD of the SMC/SMDO part of the command ``u_smc`` (left) and of the
  whole command ``u`` (right) per rotor (Fig. 20)

Long flights are drawn through a min/max envelope of at most ``MAX_POINTS`` points per line, so
a 10-minute 512 Hz log plots as fast as a short one and keeps its chattering envelope. A figure
whose signals no flight has is not written; :func:`write_analysis_figures` says why.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.signal import welch  # noqa: E402

from flightstack.frames import RAD_S_TO_RPM  # noqa: E402
from tools.metrics import FROM_S, sliding_band  # noqa: E402

__all__ = ["write_analysis_figures", "FIGURE_NAMES", "envelope", "psd", "MAX_POINTS", "PSD_SEGMENT"]

FIGURE_NAMES = ("tracking.png", "sliding.png", "nu_eq.png", "rotors.png", "psd.png")
MAX_POINTS = 4000
PSD_SEGMENT = 1024            #: Welch segment length, samples (2 s at 512 Hz)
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
    yy = np.full(nb * size, np.nan)
    yy[:n] = y
    yy = yy.reshape(nb, size)
    nan = np.isnan(yy)
    i0 = np.argmin(np.where(nan, np.inf, yy), axis=1)
    i1 = np.argmax(np.where(nan, -np.inf, yy), axis=1)
    base = np.arange(nb) * size
    a = np.minimum(base + np.minimum(i0, i1), n - 1)
    b = np.minimum(base + np.maximum(i0, i1), n - 1)
    idx = np.column_stack([a, b]).ravel()
    return t[idx], y[idx]


def psd(x: np.ndarray, rate_hz: float):
    """Welch PSD (``scipy.signal.welch``, Hann, ``PSD_SEGMENT`` samples, mean removed) per column
    of ``x`` (n, k); returns (f_hz, (n_f, k)); ``None`` when too short."""
    x = np.asarray(x, dtype=float)
    x = x[np.all(np.isfinite(x), axis=1)]
    if x.shape[0] < 64:
        return None
    f, p = welch(x, fs=rate_hz, nperseg=min(PSD_SEGMENT, x.shape[0]), axis=0, detrend="constant")
    return f, p


def _plot(ax, t, y, **kw):
    tt, yy = envelope(t, y)
    ax.plot(tt, yy, **kw)


def _mark_fault(ax, logs, colors):
    for j, log in enumerate(logs):
        tf = log.meta.get("fault_time_s")
        if tf is not None and log.meta.get("fault_marked"):
            ax.axvline(tf, color=colors[j % len(colors)] if len(logs) > 1 else "0.4", ls="--", lw=0.8)


def _finish(fig, axes, path, logs, colors, titles=(), xlabel="t [s]", legend=True, fault=True):
    """Titles on the top row (one per column), ``xlabel`` on the bottom row, grid, fault marks,
    legend; save to ``path`` and close. Returns ``path``."""
    grid = np.asarray(axes).reshape(np.shape(axes)[0], -1)
    for ax, t in zip(grid[0], titles):
        ax.set_title(t, fontsize=9)
    for ax in grid[-1]:
        ax.set_xlabel(xlabel)
    for ax in np.ravel(axes):
        ax.grid(True, lw=0.3)
        if fault:
            _mark_fault(ax, logs, colors)
    if legend:
        h, lab = np.ravel(axes)[0].get_legend_handles_labels()
        if h:
            np.ravel(axes)[0].legend(fontsize=7, loc="upper right")
    ncols = np.shape(axes)[1] if np.ndim(axes) == 2 else 1
    fig.subplots_adjust(left=0.11 if ncols == 1 else 0.09, right=0.98, top=0.95, bottom=0.07,
                        hspace=0.18, wspace=0.32)   # fixed margins: tight_layout costs seconds per figure
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_analysis_figures(logs: list, out_dir, title: str = "") -> tuple[list, dict]:
    """Write the figures for ``logs`` into ``out_dir``.

    Returns
    -------
    (paths written, {figure name: why it was not written})
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    written, skipped = [], {}
    multi = len(logs) > 1
    suffix = f" ({title})" if title else ""

    # tracking (Figs. 4, 8, 13, 16)
    have = [lg for lg in logs if lg.has("euler_rad") or lg.has("height_m")]
    if have:
        fig, axes = plt.subplots(4, 1, figsize=(7.5, 8), sharex=True)
        names = (r"$\phi$ [deg]", r"$\theta$ [deg]", r"$\psi$ [deg]", "h [m]")
        cmd_drawn = False
        for j, lg in enumerate(logs):
            c = colors[j % len(colors)]
            lab = lg.label if multi else "response"
            if lg.has("euler_c_rad"):
                ec = lg["euler_c_rad"]
                for i in range(3):
                    _plot(axes[i], ec.t_s, np.rad2deg(ec.values[:, i]), color="k", ls="--", lw=0.9,
                          label=None if cmd_drawn else "command")
                cmd_drawn = True
            if lg.has("height_c_m"):
                _plot(axes[3], lg["height_c_m"].t_s, lg["height_c_m"].values, color="k", ls="--", lw=0.9)
            if lg.has("euler_rad"):
                e = lg["euler_rad"]
                for i in range(3):
                    _plot(axes[i], e.t_s, np.rad2deg(e.values[:, i]), color=c, lw=1.0, label=lab if i == 0 else None)
            if lg.has("height_m"):
                _plot(axes[3], lg["height_m"].t_s, lg["height_m"].values, color=c, lw=1.0)
        for ax, n in zip(axes, names):
            ax.set_ylabel(n)
        written.append(_finish(fig, axes, out / "tracking.png", logs, colors,
                               titles=("attitude and height tracking" + suffix,)))
    else:
        skipped["tracking.png"] = "no attitude or height in any log"

    # sliding variables (Figs. 5, 9, 15, 18)
    have = [lg for lg in logs if lg.has("sigma") and lg.has("s")]
    if have:
        fig, axes = plt.subplots(4, 2, figsize=(9.5, 8), sharex=True)
        for j, lg in enumerate(logs):
            if not (lg.has("sigma") and lg.has("s")):
                continue
            c = colors[j % len(colors)]
            sg, s = lg["sigma"], lg["s"]
            for i in range(4):
                _plot(axes[i, 0], sg.t_s, sg.values[:, i], color=c, lw=0.8, label=lg.label if (multi and i == 0) else None)
                _plot(axes[i, 1], s.t_s, s.values[:, i], color=c, lw=0.8)
            if lg.has("ks") and not multi and s.rate_hz > 0:
                band = sliding_band(lg["ks"].values, lg.meta["sliding_band_factor"], 1.0 / s.rate_hz)
                for i in range(4):
                    _plot(axes[i, 1], s.t_s, band[:, i], color="r", ls=":", lw=0.7)
                    _plot(axes[i, 1], s.t_s, -band[:, i], color="r", ls=":", lw=0.7)
        for i in range(4):
            axes[i, 0].set_ylabel(r"$\sigma$ " + _CH[i])
            axes[i, 1].set_ylabel(r"$s$ " + _CH[i])
        written.append(_finish(fig, axes, out / "sliding.png", logs, colors,
                               titles=("sliding variables" + suffix, "s (band F K_s dt dotted)" if not multi else "s")))
    else:
        skipped["sliding.png"] = "sigma and s are only in the flight stack's tlog (DEBUG_FLOAT_ARRAY FCS)"

    # equivalent control (Figs. 6, 10, 14, 17)
    have = [lg for lg in logs if lg.has("nu_eq") and lg.meta.get("controller") != "indi"]
    if have:
        fig, axes = plt.subplots(4, 1, figsize=(7.5, 8), sharex=True)
        for j, lg in enumerate(logs):
            if lg not in have:
                continue
            c = colors[j % len(colors)]
            nu = lg["nu_eq"]
            for i in range(4):
                _plot(axes[i], nu.t_s, nu.values[:, i], color=c, lw=0.8, label=lg.label if (multi and i == 0) else None)
            if lg.has("ks"):
                k = lg["ks"]
                for i in range(4):
                    _plot(axes[i], k.t_s, k.values[:, i], color=c, ls=":", lw=0.7)
                    _plot(axes[i], k.t_s, -k.values[:, i], color=c, ls=":", lw=0.7)
        units = (r"[rad/s$^2$]",) * 3 + (r"[m/s$^2$]",)
        for i in range(4):
            axes[i].set_ylabel(r"$\hat\nu_{eq}$ " + _CH[i] + " " + units[i])
        written.append(_finish(fig, axes, out / "nu_eq.png", logs, colors,
                               titles=(r"observed perturbation $\hat\nu_{eq}$ ($\pm K_s$ dotted)" + suffix,)))
    else:
        skipped["nu_eq.png"] = "nu_eq is only in the flight stack's tlog (DEBUG_FLOAT_ARRAY FCS), and only with an SMDO"

    # rotor speeds (Figs. 7, 11, 19)
    have = [lg for lg in logs if lg.has("rotor_speed_rad_s") or lg.has("w_cmd")]
    if have:
        fig, axes = plt.subplots(4, 1, figsize=(7.5, 8), sharex=True)
        for j, lg in enumerate(logs):
            c = colors[j % len(colors)]
            if lg.has("w_cmd"):
                w = lg["w_cmd"]
                for i in range(4):
                    _plot(axes[i], w.t_s, w.values[:, i] * RAD_S_TO_RPM, color=c, lw=0.5, alpha=0.45,
                          label=("command" if not multi else None) if i == 0 else None)
            if lg.has("rotor_speed_rad_s"):
                w = lg["rotor_speed_rad_s"]
                for i in range(4):
                    _plot(axes[i], w.t_s, w.values[:, i] * RAD_S_TO_RPM, color=c, lw=0.9,
                          label=(lg.label if multi else "measured (ESC)") if i == 0 else None)
        lo, hi = np.asarray(logs[0].meta["rotor_limits_rad_s"]) * RAD_S_TO_RPM
        for i in range(4):
            axes[i].axhline(lo, color="r", lw=0.6, ls=":")
            axes[i].axhline(hi, color="r", lw=0.6, ls=":")
            axes[i].set_ylabel(rf"$\omega_{i + 1}$ [rpm]")
        written.append(_finish(fig, axes, out / "rotors.png", logs, colors,
                               titles=("rotor speeds: measured (ESC), commands light, limits dotted" + suffix,)))
    else:
        skipped["rotors.png"] = "no ESC_TELEMETRY_1_TO_4, no rotor commands in any log"

    # PSD of u_smc and u (Fig. 20)
    have = [lg for lg in logs if lg.has("u_smc") and lg.has("u")]
    if have:
        fig, axes = plt.subplots(4, 2, figsize=(9.5, 8), sharex=True)
        drawn = False
        for j, lg in enumerate(logs):
            if lg not in have:
                continue
            c = colors[j % len(colors)]
            for col, name in enumerate(("u_smc", "u")):
                sig = lg[name]
                m = sig.t_s >= FROM_S
                res = psd(sig.values[m], sig.rate_hz)
                if res is None:
                    continue
                f, pxx = res
                for i in range(4):
                    axes[i, col].loglog(f[1:], pxx[1:, i], color=c, lw=0.8,
                                        label=lg.label if (i == 0 and col == 0 and multi) else None)
                drawn = True
        for i in range(4):
            axes[i, 0].set_ylabel(rf"rotor {i + 1}" + "\n" + r"PSD [(rad/s)$^4$/Hz]")
        if drawn:
            written.append(_finish(fig, axes, out / "psd.png", logs, colors, xlabel="f [Hz]", fault=False,
                                   titles=(r"PSD of $u_s$ (SMC/SMDO part)" + suffix, r"PSD of $u$ (whole command)")))
        else:
            plt.close(fig)
            skipped["psd.png"] = "fewer than 64 ticks after 1 s"
    else:
        skipped["psd.png"] = "u_smc and u are only in the flight stack's tlog (DEBUG_FLOAT_ARRAY FCS)"
    return written, skipped
