"""Figures in the style of the paper's Figs. 4-11 from one or several time histories.

Every figure overlays any number of flights (one for ``sitl fly``, several for a comparison),
marks the fault time with a dashed vertical line, and is written as PNG:

- ``tracking.png``  attitude and height against their commands (Figs. 4, 8)
- ``sliding.png``   sigma and s per channel (Figs. 5, 9)
- ``nu_eq.png``     SMDO equivalent control per channel (Figs. 6, 10)
- ``rotors.png``    rotor speeds with their limits (Figs. 7, 11)
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flightstack.frames import RAD_S_TO_RPM
from tools.history import History  # noqa: E402

__all__ = ["write_figures", "FIGURES"]

FIGURES = ("tracking.png", "sliding.png", "nu_eq.png", "rotors.png")
_CH = (r"$p$", r"$q$", r"$r$", r"$T/m$")


def _mark_fault(ax, hists):
    for h in hists:
        tf = h.meta.get("fault_time_s")
        if tf is not None and h.meta.get("faults"):
            ax.axvline(tf, color="0.4", ls="--", lw=0.8)
            return


def _finish(fig, axes, path, hists, labels):
    for ax in np.ravel(axes):
        ax.grid(True, lw=0.3)
        _mark_fault(ax, hists)
    np.ravel(axes)[-1].set_xlabel("t [s]")
    if len(hists) > 1 or labels[0]:
        np.ravel(axes)[0].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_figures(hists: list[History], labels: list[str], out_dir: str | Path, title: str = "") -> list[Path]:
    """Write the four figures for the flights ``hists`` into ``out_dir``; return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f for f in FIGURES]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]

    # tracking (Figs. 4, 8)
    fig, axes = plt.subplots(4, 1, figsize=(7, 8), sharex=True)
    names = (r"$\phi$ [deg]", r"$\theta$ [deg]", r"$\psi$ [deg]", "h [m]")
    for j, (h, lab) in enumerate(zip(hists, labels)):
        c = colors[j % len(colors)]
        for i in range(3):
            if j == 0:
                axes[i].plot(h.t, np.rad2deg(h["euler_c_rad"][:, i]), "k--", lw=1.0, label="command")
            axes[i].plot(h.t, np.rad2deg(h["euler_rad"][:, i]), color=c, lw=1.0, label=lab or "response")
        if j == 0:
            axes[3].plot(h.t, h["height_c_m"], "k--", lw=1.0)
        axes[3].plot(h.t, -h["position_ned_m"][:, 2], color=c, lw=1.0)
    for ax, n in zip(axes, names):
        ax.set_ylabel(n)
    axes[0].set_title(title or "attitude and height tracking")
    _finish(fig, axes, paths[0], hists, labels)

    # sliding variables (Figs. 5, 9)
    fig, axes = plt.subplots(4, 2, figsize=(9, 8), sharex=True)
    for j, (h, lab) in enumerate(zip(hists, labels)):
        c = colors[j % len(colors)]
        for i in range(4):
            axes[i, 0].plot(h.t, h["sigma"][:, i], color=c, lw=0.8, label=lab or None)
            axes[i, 1].plot(h.t, h["s"][:, i], color=c, lw=0.8)
    for i in range(4):
        axes[i, 0].set_ylabel(r"$\sigma$ " + _CH[i])
        axes[i, 1].set_ylabel(r"$s$ " + _CH[i])
    axes[0, 0].set_title(title or "sliding variables")
    _finish(fig, axes, paths[1], hists, labels)

    # equivalent control (Figs. 6, 10)
    fig, axes = plt.subplots(4, 1, figsize=(7, 8), sharex=True)
    for j, (h, lab) in enumerate(zip(hists, labels)):
        c = colors[j % len(colors)]
        for i in range(4):
            axes[i].plot(h.t, h["nu_eq"][:, i], color=c, lw=0.8, label=lab or None)
    units = (r"[rad/s$^2$]",) * 3 + (r"[m/s$^2$]",)
    for i in range(4):
        axes[i].set_ylabel(r"$\hat\nu_{eq}$ " + _CH[i] + " " + units[i])
    axes[0].set_title(title or r"observed perturbation $\hat\nu_{eq}$")
    _finish(fig, axes, paths[2], hists, labels)

    # rotor speeds (Figs. 7, 11)
    fig, axes = plt.subplots(4, 1, figsize=(7, 8), sharex=True)
    for j, (h, lab) in enumerate(zip(hists, labels)):
        c = colors[j % len(colors)]
        for i in range(4):
            axes[i].plot(h.t, h["rotor_speed_rad_s"][:, i] * RAD_S_TO_RPM, color=c, lw=0.8, label=lab or None)
    lo, hi = np.asarray(hists[0].meta["rotor_limits_rad_s"]) * RAD_S_TO_RPM
    for i in range(4):
        axes[i].axhline(lo, color="r", lw=0.6, ls=":")
        axes[i].axhline(hi, color="r", lw=0.6, ls=":")
        axes[i].set_ylabel(rf"$\omega_{i + 1}$ [rpm]")
    axes[0].set_title(title or "measured rotor speeds (limits dotted)")
    _finish(fig, axes, paths[3], hists, labels)
    return paths
