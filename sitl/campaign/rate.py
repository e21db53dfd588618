"""``sitl campaign rate DIR [--gains DIR ...] [--out DIR] [--no-figures]``: the paper's sampling-rate
argument (Theorem 2, Remark 4, Sec. 2.3) measured on a control-rate campaign
(``params/campaigns/sec4_rate.yaml``) and, with ``--gains`` (repeatable), its gains searches
(``sec4_rate_gains.yaml``, ``sec4_rate_gains_washout.yaml``).

The runs judged are INDI-SMC/SMDO with ``diag(2, 2, 0.5, 1)`` and NDI-SMC/SMDO with the paper's
gains of each case, per variant, control rate and case. Each is flown again from its stored
configuration (the in-process runner is deterministic) and measured per window (``pre``: from 1 s
to the fault, ``post``: from the fault, ``flight``: from 1 s without a fault):

- the true ``max |eps|`` of the law flown (Eq. 7 for NDI, Eq. 17 for INDI; ``sitl.perturbation``);
- INDI: Theorem 2's ``E`` at trim (``||E||_inf``, ``rho(E)``) and its component-wise ultimate
  bound ``(I - |E|)^-1 (|E| max|Delta v| + max|w|)`` (``sitl.perturbation.flight_theorem2``);
- NDI: the structural bound, the sum of the largest ``|term|`` of Eq. 7's terms along the flight
  (``sitl.perturbation.structural_bound``); Theorem 2 says nothing of NDI (Assumption 2).

**The crossover** per variant, case, window and channel: the lowest grid rate from which on (at it
and at every higher grid rate) INDI's value is below NDI's, given as the interval between it and
the grid rate below (``<= 100 Hz``: at every rate; ``none``: not at the highest rate), once for the
measured maxima and once for the bounds. **The scaling** of the smallest holding ``K_s`` (the
gains search) with the rate: per variant, case, law and channel, the slope ``a`` of ``log K_s``
against ``log rate`` (least squares over the rates where the search found holding gains; ``K_s ~
rate^a``) with its standard error.

``--no-bounds``: the stored maxima only (nothing flown again; the bound columns empty).

Writes ``OUT/rate.md``, ``OUT/rate.json`` and (figures) ``OUT/rate_<variant>.png``; the runs
measured in an ``OUT/rate*.json`` already there are taken from it by run id (not flown again);
``--variant V``: only V's runs, into ``OUT/rate_part_<V>.json`` (run one process per variant, then
once without ``--variant``).
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from flightstack.control.controller_params import build_controller_params
from flightstack.control.laws import Law, law_of
from flightstack.schema import ParamError
from tools.metrics import FROM_S

from sitl.campaign.results import CHANNEL_KEYS, ResultStore
from sitl.campaign.runs import config_objects
from sitl.inprocess import fly
from sitl.perturbation import flight_theorem2, structural_bound
from sitl.study import INDI_KS, PAPER_NDI_KS
from tools.text import MISSING, format_values
from sitl.vehicle import build_plant_params

__all__ = ["measure_run", "rate_table", "crossover", "fit_exponent", "write_rate", "PAPARAZZI_RATE_HZ"]

#: the cores of the two laws compared (INDI-SMC/SMDO, NDI-SMC/SMDO), as the tables key them
INDI, NDI = Law.INDI_SMC.core, Law.NDI_SMC.core

PAPARAZZI_RATE_HZ = 512.0         #: the flight tests' loop rate (Sec. 5.1)


def _is_judged(row: dict) -> bool:
    """INDI-SMC/SMDO with diag(2, 2, 0.5, 1) or NDI-SMC/SMDO with the paper's gains of its case."""
    ks = json.loads(row["config_json"])["ks"]
    ctrl = json.loads(row["config_json"])["controller"]
    ks = ks if ks is not None else ctrl["inner_loop"]["k_s"]
    law = law_of(row["controller_type"])
    if law is Law.INDI_SMC:
        return np.allclose(ks, INDI_KS)
    return law is Law.NDI_SMC and row["scenario"] in PAPER_NDI_KS and \
        np.allclose(ks, PAPER_NDI_KS[row["scenario"]])


def measure_run(config: dict) -> dict:
    """Fly one stored configuration again and measure it (module docstring): ``law``, ``crashed``,
    ``windows`` {name: {max_abs_eps, bound, E_inf_norm, E_spectral_radius, ...}}."""
    sc, ctrl, ks = config_objects(config)
    fd = fly(sc, ctrl, ks)
    cparams = build_controller_params(ctrl, sc.airframe, sc.data["scenario"]["control_rate_hz"],
                                      sc.data["model_uncertainty"]["inertia_scale"], ks)
    plant = build_plant_params(sc.airframe, sc.data["plant"])
    tf = fd.meta.get("post_fault_from_s")
    sb = structural_bound(fd, plant, cparams, FROM_S, tf)
    law = sb["law"]
    out = {"law": law, "crashed": bool(fd.meta["crashed"]), "windows": {}}
    th = flight_theorem2(fd, plant, cparams, FROM_S, tf) if law == INDI else {}
    for name, w in sb["windows"].items():
        rec = {"max_abs_eps": w["max_abs_eps"], "structural_bound": w["bound"],
               "E_inf_norm": max(w["E_row_norm"]), "E_spectral_radius": w["E_spectral_radius"]}
        if law == INDI and name in th:
            t = th[name]
            rec.update(theorem2_bound=t["component"], theorem2_norm_bound=t["norm"], rho_abs_E=t["rho_abs_E"],
                       max_abs_dv=t["max_abs_dv"], max_abs_w=t["max_abs_w"])
            rec["bound"] = t["component"]
        else:
            rec["bound"] = w["bound"]
        out["windows"][name] = rec
    return out


def _stored(row: dict) -> dict:
    """What :func:`measure_run` gives, from a row's stored metrics alone: the measured maxima per
    window, no bound (``--no-bounds``)."""
    vec = lambda k: None if row.get(f"{k}.p") is None else [row.get(f"{k}.{c}") for c in CHANNEL_KEYS]
    wins = {"flight": vec("max_abs_eps")} if row["scenario"] == "sim_nofault" else \
        {"pre": vec("max_abs_eps_pre_fault"), "post": vec("max_abs_eps_post_fault")}
    return {"law": law_of(row["controller_type"]).core, "crashed": row["status"] == "crashed",
            "windows": {k: {"max_abs_eps": v, "bound": None, "E_inf_norm": None, "E_spectral_radius": None}
                        for k, v in wins.items()}, "stored_only": True}


def rate_table(fly_dir, echo=print, cache: dict | None = None, variants=None, bounds=True) -> list:
    """The judged runs of a rate campaign, each measured (:func:`measure_run`), with the stored
    sliding verdicts: a list of dicts (variant, rate_hz, scenario, law, ks, crashed, lost_s, windows,
    run_id). ``cache``: run id -> an earlier :func:`measure_run` (the flight is deterministic);
    ``variants``: only these variants' runs; ``bounds=False``: the stored maxima only, nothing flown."""
    rows, _ = ResultStore(Path(fly_dir)).read(with_config=True)
    if not rows:
        raise ParamError(str(Path(fly_dir) / "results"), "<folder>", "a campaign folder with stored runs", "no results")
    out = []
    cache = cache or {}
    for r in sorted(rows, key=lambda r: r["index"]):
        if r["status"] not in ("ok", "crashed") or not _is_judged(r):
            continue
        if variants and (r.get("factor.variant") or "(base)") not in variants:
            continue
        cfg = json.loads(r["config_json"])
        rate = cfg["scenario"]["scenario"]["control_rate_hz"]
        m = cache.get(r["run_id"]) or (measure_run(cfg) if bounds else _stored(r))
        out.append({"variant": r.get("factor.variant") or "(base)", "rate_hz": rate,
                    "plant_rate_hz": cfg["scenario"]["scenario"]["plant_rate_hz"],
                    "washout_cutoff_hz": cfg["controller"]["estimation"]["washout_cutoff_hz"],
                    "angular_acceleration": cfg["controller"]["estimation"]["angular_acceleration"],
                    "scenario": r["scenario"], "ks": cfg["ks"] or cfg["controller"]["inner_loop"]["k_s"],
                    "lost_s": [r.get(f"sliding_lost_s.{c}") for c in CHANNEL_KEYS], "run_id": r["run_id"],
                    **{k: m[k] for k in ("law", "crashed", "windows")}, "stored_only": bool(m.get("stored_only"))})
        echo(f"rate: {out[-1]['variant']} / {rate:g} Hz / {r['scenario']} / {m['law']}")
    return out


def crossover(rates, indi, ndi) -> str:
    """The interval of the crossover (module docstring) from per-rate values (None: unknown)."""
    pairs = sorted((r, a, b) for r, a, b in zip(rates, indi, ndi))
    below = [a is not None and b is not None and a < b for _, a, b in pairs]
    if not pairs or not below[-1]:
        return "none"
    k = len(below) - 1
    while k > 0 and below[k - 1]:
        k -= 1
    return f"<= {pairs[0][0]:g}" if k == 0 else f"({pairs[k - 1][0]:g}, {pairs[k][0]:g}]"


def fit_exponent(rates, ks) -> tuple:
    """``(a, standard error, n)`` of ``log ks = a log rate + c`` over the finite positive pairs
    (``(None, None, n)`` with fewer than 3)."""
    pts = [(np.log(r), np.log(k)) for r, k in zip(rates, ks) if k is not None and np.isfinite(k) and k > 0]
    if len(pts) < 3:
        return None, None, len(pts)
    x, y = np.array(pts).T
    A = np.column_stack([x, np.ones_like(x)])
    coef, res, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    s2 = float(resid @ resid) / (len(x) - 2) if len(x) > 2 else 0.0
    se = float(np.sqrt(s2 / np.sum((x - x.mean()) ** 2)))
    return float(coef[0]), se, len(x)


def _gain_rows(gains_dirs: list) -> dict:
    """The searches of the gains folders ``gains_dirs`` by (variant, rate, scenario, law); a search
    found in two folders is refused (the folders would disagree on which answer is shown)."""
    rows = []
    for d in gains_dirs:
        rows += [dict(r, _folder=str(d)) for r in ResultStore(Path(d)).read(with_config=True)[0]]
    out, where = {}, {}
    for r in rows:
        if r["status"] != "ok":
            continue
        cfg = json.loads(r["config_json"])
        key = (r.get("factor.variant") or "(base)", cfg["scenario"]["scenario"]["control_rate_hz"], r["scenario"],
               law_of(r["controller_type"]).core)
        if key in where:
            raise ParamError(r["_folder"], "--gains", f"one search of {key} over the folders",
                             f"a second one (the first in {where[key]})")
        where[key] = r["_folder"]
        out[key] = {"held": bool(r.get("tune.held")), "note": r.get("tune.note") or "",
                    "ks": [r.get(f"tune.ks.{c}") for c in CHANNEL_KEYS] if r.get("tune.held") else [None] * 4,
                    "flights": r.get("tune.flights")}
    return out


def _gain_ks(gains: dict, variant, rates, scenario, law, c: int) -> list:
    """Channel ``c``'s smallest holding K_s of each rate (None: not searched or none found)."""
    return [(gains.get((variant, r, scenario, law)) or {}).get("ks", [None] * 4)[c] for r in rates]


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


_WINDOW_ORDER = ("flight", "pre", "post")
_WINDOWS: dict = {}          # scenario -> the windows its measured runs have (write_rate)


def _windows(scenario: str) -> list:
    return _WINDOWS.get(scenario) or (["flight"] if scenario == "sim_nofault" else ["pre", "post"])


def write_rate(fly_dir, gains_dirs=None, out_dir=None, figures=True, echo=print, variants=None, bounds=True) -> Path:
    """Write ``rate.md``, ``rate.json`` (and figures) of a rate campaign (module docstring); with
    ``variants``, measure only their runs into ``rate_part_<variant>.json`` (a later call without
    ``variants`` takes them from there: parts can be measured by several processes at once)."""
    out = Path(out_dir or fly_dir)
    out.mkdir(parents=True, exist_ok=True)
    cache = {}                          # the measured runs of earlier calls, by run id
    for f in sorted(out.glob("rate*.json")):
        cache.update({t["run_id"]: t for t in json.loads(f.read_text()).get("runs", []) if not t.get("stored_only")})
    table = rate_table(fly_dir, echo, cache, variants, bounds)
    if variants:
        path = out / f"rate_part_{_slug('_'.join(variants))}.json"
        path.write_text(json.dumps({"runs": table}, indent=1))
        return path
    gains_dirs = [gains_dirs] if isinstance(gains_dirs, (str, Path)) else list(gains_dirs or [])
    gains = _gain_rows(gains_dirs)
    gains_text = ", ".join(f"`{d}`" for d in gains_dirs)
    variants = list(dict.fromkeys(t["variant"] for t in table))
    scenarios = list(dict.fromkeys(t["scenario"] for t in table))
    by = {(t["variant"], t["rate_hz"], t["scenario"], t["law"]): t for t in table}
    for s in scenarios:                 # a no-fault case has pre/post windows where its scenario sets t_f
        names = {w for t in table if t["scenario"] == s for w in t["windows"]}
        _WINDOWS[s] = [w for w in _WINDOW_ORDER if w in names]
    rates = sorted({t["rate_hz"] for t in table})
    L = ["# The sampling-rate argument, measured", "",
         f"Runs: `{fly_dir}`" + (f"; gains search: {gains_text}" if gains_dirs else "") + ". INDI-SMC/SMDO with "
         "diag(2, 2, 0.5, 1), NDI-SMC/SMDO with the paper's gains of each case. Per window (flight: from 1 s; pre: "
         "1 s to the fault; post: from the fault): the true max |eps| of the law flown (INDI: Eq. 17, NDI: Eq. 7), "
         "`bound` = INDI: Theorem 2's component-wise ultimate bound (I - |E|)^-1 (|E| max|dv| + max|w|), NDI: the "
         "structural bound (sum of the largest |term| of Eq. 7); ||E||_inf and rho(E) of Theorem 2's E at trim; "
         "`lost` the time off the band (3 K_s dt) [s]. Channels p, q, r [rad/s^2], T/m [m/s^2]. "
         f"The flight tests' {PAPARAZZI_RATE_HZ:g} Hz lies between the 500 Hz and 1000 Hz rows.", ""]
    L += ["## Per rate", "",
          "| variant | case | window | rate [Hz] | INDI max abs eps | INDI bound (Thm 2) | ||E||_inf, rho(E) | "
          "NDI max abs eps | NDI bound (structural) | INDI lost [s] | NDI lost [s] | crashed (INDI, NDI) |",
          "|---|" + "---|" * 11]
    for v in variants:
        for s in scenarios:
            for w in _windows(s):
                for r in rates:
                    i, n = by.get((v, r, s, INDI)), by.get((v, r, s, NDI))
                    if i is None and n is None:
                        continue
                    iw = (i or {}).get("windows", {}).get(w, {})
                    nw = (n or {}).get("windows", {}).get(w, {})
                    e = f"{iw['E_inf_norm']:.3g}, {iw['E_spectral_radius']:.3g}" if iw.get("E_inf_norm") is not None else MISSING
                    L.append(f"| {v} | {s} | {w} | {r:g} | {format_values(iw.get('max_abs_eps'))} | "
                             f"{format_values(iw.get('bound'))} | {e} | {format_values(nw.get('max_abs_eps'))} | "
                             f"{format_values(nw.get('bound'))} | {format_values((i or {}).get('lost_s'), 2)} | "
                             f"{format_values((n or {}).get('lost_s'), 2)} | "
                             f"{_yn(i)}, {_yn(n)} |")
    L += ["", "## The crossover", "",
          "The lowest grid rate from which on INDI's value is below NDI's at it and every higher grid rate, as the "
          "interval from the grid rate below (`<= 100`: at every rate; `none`: not at the highest rate).", "",
          "| variant | case | window | measured max abs eps (p, q, r, T) | bounds (p, q, r, T) |", "|---|---|---|---|---|"]
    cross = []
    for v in variants:
        for s in scenarios:
            for w in _windows(s):
                res = {}
                for kind in ("max_abs_eps", "bound"):
                    res[kind] = []
                    for c in range(4):
                        ia = [_at(by.get((v, r, s, INDI)), w, kind, c) for r in rates]
                        na = [_at(by.get((v, r, s, NDI)), w, kind, c) for r in rates]
                        res[kind].append(crossover(rates, ia, na))
                cross.append({"variant": v, "scenario": s, "window": w, **res})
                L.append(f"| {v} | {s} | {w} | " + ", ".join(res["max_abs_eps"]) + " | " + ", ".join(res["bound"]) + " |")
    fits = []
    if gains:
        grates = sorted({k[1] for k in gains})
        L += ["", "## The smallest holding K_s (gains search)", "",
              "| variant | case | law | " + " | ".join(f"{r:g} Hz" for r in grates) + " |",
              "|---|---|---|" + "---|" * len(grates)]
        for v in dict.fromkeys(k[0] for k in gains):
            for s in dict.fromkeys(k[2] for k in gains):
                for law in (INDI, NDI):
                    if not any((v, r, s, law) in gains for r in grates):
                        continue                      # not searched (the scaled wash-out: INDI only)
                    cells = []
                    for r in grates:
                        g = gains.get((v, r, s, law))
                        cells.append(MISSING if g is None else (format_values(g["ks"]) if g["held"] else "not found"))
                    L.append(f"| {v} | {s} | {law.upper()} | " + " | ".join(cells) + " |")
        L += ["", "The crossover of the holding gains (INDI's K_s below NDI's at a grid rate and every higher one; "
              "a rate where INDI found none counts as not below; only where both laws were searched):", "",
              "| variant | case | p | q | r | T |", "|---|---|---|---|---|---|"]
        for v in dict.fromkeys(k[0] for k in gains):
            for s in dict.fromkeys(k[2] for k in gains):
                if not all(any((v, r, s, law) in gains for r in grates) for law in (INDI, NDI)):
                    continue
                cells = [crossover(grates, _gain_ks(gains, v, grates, s, INDI, c), _gain_ks(gains, v, grates, s, NDI, c))
                         for c in range(4)]
                cross.append({"variant": v, "scenario": s, "window": "gains search", "smallest_holding_ks": cells})
                L.append(f"| {v} | {s} | " + " | ".join(cells) + " |")
        L += ["", "Fitted exponent a of K_s ~ rate^a (least squares in log-log over the rates with holding gains; "
              "± its standard error, n rates):", "",
              "| variant | case | law | p | q | r | T |", "|---|---|---|---|---|---|---|"]
        for v in dict.fromkeys(k[0] for k in gains):
            for s in dict.fromkeys(k[2] for k in gains):
                for law in (INDI, NDI):
                    if not any((v, r, s, law) in gains for r in grates):
                        continue
                    cells = []
                    for c in range(4):
                        a, se, n = fit_exponent(grates, _gain_ks(gains, v, grates, s, law, c))
                        fits.append({"variant": v, "scenario": s, "law": law, "channel": CHANNEL_KEYS[c], "a": a,
                                     "se": se, "n": n})
                        cells.append(MISSING if a is None else f"{a:+.2f} ± {se:.2f} ({n})")
                    L.append(f"| {v} | {s} | {law.upper()} | " + " | ".join(cells) + " |")
    path = out / "rate.md"
    path.write_text("\n".join(L) + "\n")
    (out / "rate.json").write_text(json.dumps({"runs": table, "crossover": cross, "fits": fits,
                                               "gains": [{"variant": k[0], "rate_hz": k[1], "scenario": k[2],
                                                          "law": k[3], **g} for k, g in gains.items()]}, indent=1))
    if figures:
        for v in variants:
            _figure(by, gains, v, scenarios, rates, out / f"rate_{_slug(v)}.png")
    return path


def _yn(t) -> str:
    return MISSING if t is None else ("yes" if t["crashed"] else "no")


def _at(t, window, kind, c):
    if t is None:
        return None
    w = t["windows"].get(window)
    if not w or w.get(kind) is None:
        return None
    return w[kind][c]


def _figure(by, gains, variant, scenarios, rates, path) -> None:
    """max |eps| (post-fault window; the flight without a fault) and the smallest holding K_s
    against the rate, per channel, INDI solid, NDI dashed, one colour per case."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 4, figsize=(15, 7), sharex=True)
    colours = dict(zip(scenarios, ("tab:blue", "tab:orange", "tab:red")))
    for c in range(4):
        for s in scenarios:
            w = _windows(s)[-1]
            for law, style in ((INDI, "-"), (NDI, "--")):
                y = [_at(by.get((variant, r, s, law)), w, "max_abs_eps", c) for r in rates]
                axes[0, c].plot(rates, [np.nan if v is None else v for v in y], style, marker="o", ms=3,
                                color=colours[s], label=f"{law.upper()} {s}")
                g = list(zip(rates, _gain_ks(gains, variant, rates, s, law, c)))
                g = [(r, k) for r, k in g if k is not None]
                if g:
                    axes[1, c].plot(*zip(*g), style, marker="s", ms=3, color=colours[s])
        for ax in axes[:, c]:
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.axvline(PAPARAZZI_RATE_HZ, color="grey", lw=0.8, ls=":")
            ax.grid(True, which="both", alpha=0.3)
        axes[0, c].set_title(f"channel {CHANNEL_KEYS[c]}")
        axes[1, c].set_xlabel("control rate [Hz]")
    axes[0, 0].set_ylabel("max |eps| (post-fault; no fault: flight)")
    axes[1, 0].set_ylabel("smallest holding K_s")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{variant}: INDI-SMC/SMDO (solid) and NDI-SMC/SMDO (dashed) against the control rate; "
                 f"dotted: {PAPARAZZI_RATE_HZ:g} Hz")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
