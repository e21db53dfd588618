"""The analysis half of the Python API (re-exported by :mod:`flightlab`): one flight as an object,
simulated or read from a tlog, and the calls that analyse it.

A :class:`Flight` wraps the one data model of a flight (:class:`tools.flightdata.FlightData`) and
gives it the shapes a notebook wants: the metrics as a dict, the time histories as a
:class:`pandas.DataFrame` indexed by time with one named, unit-documented column per component,
the events as a DataFrame, figures on demand. :func:`read_tlog` reads a tlog into the same
object, so a log and a simulated flight are analysed by the same calls (:func:`analyze`,
:func:`compare`, :func:`gains`).

Column names: a scalar signal keeps its name (``height_m``); a vector signal gets one column per
component, ``<signal>_<component>``: the sliding channels ``p, q, r, T`` (``s_q``, ``nu_eq_T``),
the rotors ``1..4`` (``w_cmd_3``), NED axes ``n, e, d`` (``position_ned_m_d``), Euler angles
``phi, theta, psi`` (``euler_rad_theta``), body axes ``x, y, z``. :meth:`Flight.columns` lists every
column with its unit, meaning and source.

Why this file is long: it is the public analysis API, mostly numpydoc docstrings (parameters,
units, shapes) of one class and five functions that belong together.
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from flightstack.control.controller import OUTPUT_FIELDS
from flightstack.mavlink.tlog import TlogError
from flightstack.schema import ParamError, check_ks
from tools.flightdata import CHANNELS, FlightData, load_flight_data

if TYPE_CHECKING:                       # pandas and matplotlib are imported when first used
    import pandas as pd

__all__ = ["Flight", "FlightLogWarning", "read_tlog", "analyze", "compare", "gains", "load_history",
           "SIGNAL_UNITS"]

_ROTORS = ("1", "2", "3", "4")
_BODY_RATES = ("p", "q", "r")
_NED = ("n", "e", "d")
_EULER = ("phi", "theta", "psi")
_BODY = ("x", "y", "z")

#: component labels of the vector signals (the rest: 0, 1, ...)
_COMPONENTS = {
    **{k: CHANNELS for k in ("sigma", "s", "nu_eq", "e", "ks", "eps_ndi", "eps_indi")},
    **{k: _ROTORS for k in ("u", "du", "u0", "w_cmd", "saturated", "u_smc", "u_cmd", "rotor_speed_rad_s",
                            "effectiveness", "esc_rpm", "servo_pwm")},
    **{k: _BODY_RATES for k in ("omega_dot0", "omega_c", "rates_rad_s", "omega_dot_rad_s2")},
    **{k: _NED for k in ("position_ned_m", "velocity_ned_m_s", "wind_ned_m_s")},
    **{k: _EULER for k in ("euler_rad", "euler_c_rad")},
    "specific_force_m_s2": _BODY,
}

#: unit and meaning of each signal ("a | b": a for the channels p, q, r, b for T)
SIGNAL_UNITS = {
    **{name: (unit, doc) for name, (_sl, unit, doc) in OUTPUT_FIELDS.items()},
    "position_ned_m": ("m", "position, NED (truth)"),
    "velocity_ned_m_s": ("m/s", "velocity, NED (truth)"),
    "euler_rad": ("rad", "Euler angles ZYX, NED to body FRD"),
    "euler_c_rad": ("rad", "attitude command, Euler angles ZYX"),
    "rates_rad_s": ("rad/s", "body rates p, q, r (FRD)"),
    "rotor_speed_rad_s": ("rad/s", "rotor speeds 1-4"),
    "specific_force_m_s2": ("m/s^2", "specific force, body FRD"),
    "omega_dot_rad_s2": ("rad/s^2", "angular acceleration, body FRD (truth)"),
    "height_m": ("m", "height above the ground, -position_ned_m_d"),
    "height_c_m": ("m", "height command"),
    "wind_ned_m_s": ("m/s", "wind, NED"),
    "effectiveness": ("", "rotor effectiveness (1 healthy, 0.5 a 50 % fault)"),
    "ks": ("rad/s^2 | m/s^2", "SMDO switching gains K_s in force"),
    "eps_ndi": ("rad/s^2 | m/s^2", "true perturbation of the NDI law, Eq. (7)"),
    "eps_indi": ("rad/s^2 | m/s^2", "true perturbation of the INDI law, Eq. (17)"),
}
"""Signal name -> (unit, meaning) of the time histories (``"a | b"``: unit a for the channels p, q, r,
b for T); :meth:`Flight.columns` gives the unit of each column."""


class FlightLogWarning(UserWarning):
    """A tlog was damaged or truncated: it is analysed up to and beyond the damage (the message
    names the file, the byte offset and the flight time)."""


def _unit(name: str, component: str) -> str:
    unit = SIGNAL_UNITS.get(name, ("", ""))[0]
    if "|" in unit:
        a, b = (x.strip() for x in unit.split("|"))
        return b if component == "T" else a
    return unit


def _labels(name: str, width: int) -> tuple:
    comp = _COMPONENTS.get(name)
    return comp if comp is not None and len(comp) == width else tuple(str(i) for i in range(width))


class Flight:
    """One flight, simulated or read from a tlog.

    Built by :func:`flightlab.fly`, :func:`read_tlog` or :func:`load_history`; wraps a
    :class:`tools.flightdata.FlightData` (attribute :attr:`data`).

    Parameters
    ----------
    data : tools.flightdata.FlightData
        The flight's signals, settings and events.
    out : path, optional
        The folder its files were written to, if any.
    """

    def __init__(self, data: FlightData, out: str | Path | None = None):
        self.data = data
        self.out = None if out is None else Path(out)
        self._metrics: dict | None = None
        self._history = None

    def __repr__(self) -> str:
        m = self.metrics
        return (f"<Flight {self.label or '?'}: {m.get('controller')} on {m.get('scenario')}, K_s {m.get('ks')}, "
                f"{'crashed: ' + str(m.get('crash_reason')) if m.get('crashed') else 'flown'}>")

    @property
    def label(self) -> str:
        """The flight's name in figures and tables (``meta['label']``, else the file name, else
        scenario and controller)."""
        m = self.data.meta
        return self.data.label or " ".join(str(m[k]) for k in ("scenario", "controller") if m.get(k))

    @property
    def meta(self) -> dict:
        """The settings it was flown with (controller, ``ks``, rates, fault window, ...)."""
        return self.data.meta

    @property
    def from_tlog(self) -> bool:
        """True for a flight read from a tlog (its metrics are ``fsa analyze``'s)."""
        return self.data.tlog is not None and self.data.meta.get("transport") != "mavlink"

    @property
    def metrics(self) -> dict:
        """The metrics: ``sitl fly``'s ``metrics.json`` for a simulated flight
        (:func:`tools.metrics.flight_metrics`), ``fsa analyze``'s for a tlog
        (:func:`tools.analysis.analysis_metrics`). Angles in deg, times in s (see the keys)."""
        if self._metrics is None:
            if self.from_tlog:
                from tools.analysis import analysis_metrics
                self._metrics = analysis_metrics(self.data)
            else:
                from tools.metrics import flight_metrics
                self._metrics = flight_metrics(self.data)
        return self._metrics

    @property
    def crashed(self) -> bool:
        """Whether the flight ended in a crash (``metrics['crash_reason']`` says why)."""
        return bool(self.metrics.get("crashed"))

    @property
    def history(self) -> "pd.DataFrame":
        """The time histories on the control-tick grid.

        Returns
        -------
        pandas.DataFrame
            Index ``t_s`` (s, one row per control tick); one column per component of every signal
            on that grid (names in the module docstring, units in :meth:`columns`). Signals on
            other time bases (a ground station's streams) are in :meth:`signal`.
        """
        if self._history is None:
            import pandas as pd
            fd = self.data
            t = np.zeros(0) if fd.t is None else np.asarray(fd.t)
            cols = {}
            for name, sig in fd.signals.items():
                if sig.t_s is not fd.t and not (sig.t_s.shape == t.shape and np.array_equal(sig.t_s, t)):
                    continue
                cols.update(_columns_of(name, sig.values))
            self._history = pd.DataFrame(cols, index=pd.Index(t, name="t_s"))
        return self._history

    def signal(self, name: str) -> "pd.DataFrame":
        """One signal on its own time base.

        Parameters
        ----------
        name : str
            A signal name (``list(flight.data.signals)``), e.g. ``"s"``, ``"euler_rad"``.

        Returns
        -------
        pandas.DataFrame
            Index ``t_s`` (s), one column per component.

        Raises
        ------
        KeyError
            The flight has no such signal (the message lists what it lacks and why).
        """
        import pandas as pd
        if name not in self.data.signals:
            why = self.data.missing.get(name)
            raise KeyError(f"{self.label}: no signal {name!r}" + (f" ({why})" if why else "")
                           + f"; it has: {', '.join(sorted(self.data.signals))}")
        sig = self.data.signals[name]
        return pd.DataFrame(_columns_of(name, sig.values), index=pd.Index(np.asarray(sig.t_s), name="t_s"))

    def columns(self) -> "pd.DataFrame":
        """Every column of :attr:`history` with its unit, meaning and source.

        Returns
        -------
        pandas.DataFrame
            Index the column name; columns ``signal``, ``component``, ``unit``, ``description``,
            ``source``.
        """
        import pandas as pd
        rows = []
        for col in self.history.columns:
            name, comp = _split_column(col, self.data.signals)
            sig = self.data.signals[name]
            rows.append({"column": col, "signal": name, "component": comp, "unit": _unit(name, comp),
                         "description": SIGNAL_UNITS.get(name, ("", ""))[1], "source": sig.source})
        return pd.DataFrame(rows).set_index("column")

    @property
    def events(self) -> "pd.DataFrame":
        """The flight's STATUSTEXT events (tlog) or its stack's events (MAVLink run).

        Returns
        -------
        pandas.DataFrame
            Columns ``t_s`` (s), ``text`` and, for a tlog, ``severity``, ``sysid``.
        """
        import pandas as pd
        ev = list(self.data.events) or list(self.data.meta.get("stack_events", []))
        return pd.DataFrame(ev, columns=sorted({k for e in ev for k in e}, key=lambda k: (k != "t_s", k))
                            if ev else ["t_s", "text"])

    def figures(self, out: str | Path, title: str | None = None) -> list[Path]:
        """Write the figures (tracking, sliding variables, ``nu_eq``, rotors, PSD) as PNG files.

        Parameters
        ----------
        out : path
            Folder (created if needed).
        title : str, optional
            Figure title (default: the label, controller and ``K_s``).

        Returns
        -------
        list of pathlib.Path
            The files written (a figure the flight lacks the signals for is skipped).
        """
        from tools.figures import write_figures
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        m = self.metrics
        label = self.label or str(m.get("controller"))
        figs, _skipped = write_figures([self.data], out, title or f"{label}: {m.get('controller')} K_s {m.get('ks')}",
                                       [label])
        return figs

    def plot(self, columns: str | Sequence[str], ax=None, **kwargs):
        """Plot columns of :attr:`history` over time with matplotlib.

        Parameters
        ----------
        columns : str or sequence of str
            Column names, e.g. ``"s_q"`` or ``["euler_rad_phi", "euler_c_rad_phi"]``.
        ax : matplotlib.axes.Axes, optional
            Axes to draw on (default: new ones).
        **kwargs
            Passed to :meth:`pandas.DataFrame.plot`.

        Returns
        -------
        matplotlib.axes.Axes
        """
        cols = [columns] if isinstance(columns, str) else list(columns)
        missing = [c for c in cols if c not in self.history.columns]
        if missing:
            raise KeyError(f"{self.label}: no column {missing[0]!r} (see Flight.columns())")
        return self.history[cols].plot(ax=ax, **kwargs)

    def gains(self, margin: float | None = None, eta=None, max_lost_s: float | None = None) -> dict:
        """The smallest ``K_s`` this flight shows was needed (:func:`gains`)."""
        return gains(self, margin=margin, eta=eta, max_lost_s=max_lost_s)


def _columns_of(name: str, values) -> dict:
    v = np.asarray(values)
    if v.ndim == 1:
        return {name: v}
    v = v.reshape(v.shape[0], -1)
    return {f"{name}_{c}": v[:, i] for i, c in enumerate(_labels(name, v.shape[1]))}


def _split_column(col: str, signals: dict) -> tuple:
    if col in signals:
        return col, ""
    for name in sorted(signals, key=len, reverse=True):
        if col.startswith(name + "_"):
            return name, col[len(name) + 1:]
    return col, ""


def _warn_damage(tl) -> None:
    for d in tl.damage:
        when = "before the first record" if d.t_s is None else f"after t = {d.t_s:.3f} s"
        what = ("truncated: an incomplete last record" if d.kind == "truncated"
                else "damaged data")
        warnings.warn(f"{tl.path}: {what} at byte {d.offset} ({when}), {d.length} bytes skipped",
                      FlightLogWarning, stacklevel=3)


def read_tlog(path: str | Path, ks: Sequence[float] | None = None, fault_time_s: float | None = None,
              scenario: str | Path | None = None, rotor_limits_rpm: tuple[float, float] | None = None,
              label: str | None = None) -> Flight:
    """Read a MAVLink telemetry log (the flight stack's or a ground station's) into a :class:`Flight`.

    Parameters
    ----------
    path : path
        The ``.tlog`` file.
    ks : (4,) sequence of float, optional
        Switching gains flown (rad/s^2 for p, q, r; m/s^2 for T), when the log has no PARAM_VALUE.
    fault_time_s : float, optional
        Fault time, the start of the post-fault window, s (overrides the log and the scenario).
    scenario : str or path, optional
        The flight's scenario (name or YAML file): post-fault window, band factor, rotor limits.
    rotor_limits_rpm : (float, float), optional
        Rotor speed limits (lo, hi), rpm.
    label : str, optional
        Name of the flight in figures and tables (default: the file name).

    Returns
    -------
    Flight

    Raises
    ------
    flightstack.mavlink.tlog.TlogError
        The file is missing or cannot be read as a tlog (the message names the file and why).
    flightstack.schema.ParamError
        ``scenario`` or ``ks`` refused (the message names the file or key).

    Warns
    -----
    FlightLogWarning
        The log is damaged or truncated; it is read up to and beyond the damage.
    """
    from tools.tlog_flight import flight_from_tlog
    p = Path(path)
    if not p.is_file():
        raise TlogError(f"{p}: no such file")
    if ks is not None:
        ks = check_ks(ks, f"{p} (ks)")
    try:
        fd = flight_from_tlog(p, ks=ks, fault_time_s=fault_time_s, scenario=scenario,
                              rotor_limits_rpm=rotor_limits_rpm, label=label)
    except FileNotFoundError as exc:
        raise ParamError(str(scenario), "<file>", "an existing scenario name or file", str(exc)) from None
    _warn_damage(fd.tlog)
    return Flight(fd)


def load_history(path: str | Path) -> Flight:
    """A flight saved by ``sitl fly`` (``history.npz``) as a :class:`Flight`.

    Parameters
    ----------
    path : path
        A ``history.npz`` (or ``plant_history.npz``) file, or the folder holding ``history.npz``.

    Returns
    -------
    Flight
    """
    p = Path(path)
    if p.is_dir():
        p = p / "history.npz"
    return Flight(load_flight_data(p), out=p.parent)


def analyze(flight: Flight, out: str | Path | None = None, figures: bool = True) -> dict:
    """``fsa analyze`` in Python: the metrics of one flight, and its files if ``out`` is given.

    Parameters
    ----------
    flight : Flight
        A simulated flight or one read with :func:`read_tlog`.
    out : path, optional
        Folder for ``metrics.json``, ``summary.md`` and the figures (nothing written if None).
    figures : bool
        Write the PNG figures into ``out``.

    Returns
    -------
    dict
        :attr:`Flight.metrics` with ``gain_advice`` (:func:`gains`, or None and
        ``gain_advice_note`` when the flight cannot tell).
    """
    m, _ = with_gain_advice(dict(flight.metrics), flight)
    if out is not None:
        import json

        from flightstack.runtime import write_text_atomic
        from tools.report import summary_markdown
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        figs = flight.figures(out) if figures else []
        skipped = {} if figures else {"figures": "figures=False"}
        write_text_atomic(out / "metrics.json", json.dumps(m, indent=2, default=float))
        if flight.from_tlog:
            write_text_atomic(out / "summary.md", summary_markdown(m, figs, skipped, adv))
    return m


def compare(flights: Sequence[Flight], labels: Sequence[str] | None = None,
            out: str | Path | None = None) -> "pd.DataFrame":
    """``fsa compare`` in Python: several flights' metrics side by side, and overlaid figures.

    Parameters
    ----------
    flights : sequence of Flight
    labels : sequence of str, optional
        One name per flight (default: their labels).
    out : path, optional
        Folder for the overlaid figures (none drawn if None).

    Returns
    -------
    pandas.DataFrame
        One row per flight (index the label): controller, ``K_s``, RMS attitude errors (deg, before
        and after t_f), height RMS error (m), time off the sliding band per channel (s), rotor
        saturation time per rotor (s), crash.
    """
    import pandas as pd
    flights = list(flights)
    if labels is not None:
        if len(labels) != len(flights):
            raise ValueError(f"labels: {len(labels)} labels for {len(flights)} flights")
        for f, lab in zip(flights, labels):
            f.data.meta["label"] = lab
    names = [f.label or f"flight {i + 1}" for i, f in enumerate(flights)]
    rows = []
    for f, name in zip(flights, names):
        m = f.metrics
        row: dict[str, Any] = {"flight": name, "controller": m.get("controller"), "ks": m.get("ks"),
                               "crashed": m.get("crashed")}
        for key in ("rms_error_deg", "rms_error_post_fault_deg"):
            for axis, v in zip(("phi", "theta", "psi"), _vals(m.get(key), 3)):
                row[f"{key}_{axis}"] = v
        row["height_rms_error_m"] = m.get("height_rms_error_m")
        for ch, v in zip(CHANNELS, _vals(m.get("sliding_lost_s"), 4)):
            row[f"sliding_lost_s_{ch}"] = v
        for r, v in zip(_ROTORS, _vals(m.get("rotor_saturated_s"), 4)):
            row[f"rotor_saturated_s_{r}"] = v
        rows.append(row)
    if out is not None:
        from tools.figures import write_figures
        Path(out).mkdir(parents=True, exist_ok=True)
        write_figures([f.data for f in flights], out, "", names)
    return pd.DataFrame(rows).set_index("flight")


def _vals(v, n: int) -> list:
    if v is None:
        return [None] * n
    if isinstance(v, dict):
        v = list(v.values())
    return list(v)


def with_gain_advice(metrics: dict, flight: Flight) -> tuple[dict, dict | None]:
    """``metrics`` (changed in place) with ``gain_advice`` (:func:`gains`), or with None there
    and ``gain_advice_note`` saying why the flight cannot tell; returns (metrics, the advice)."""
    try:
        adv = gains(flight)
    except ValueError as exc:
        adv = None
        metrics["gain_advice_note"] = str(exc)
    metrics["gain_advice"] = adv
    return metrics, adv


def gains(flight: Flight, margin: float | None = None, eta=None, max_lost_s: float | None = None) -> dict:
    """``fsa gains`` in Python: the smallest switching gains the flight shows were needed
    (``K_s,needed = eta + max|eps|``, Eqs. 8, 18).

    Parameters
    ----------
    flight : Flight
    margin : float, optional
        ``eta`` as a fraction of the estimated ``max|eps|`` (default 0.1).
    eta : float or (4,) sequence of float, optional
        Absolute ``eta`` per channel (rad/s^2 for p, q, r; m/s^2 for T); overrides ``margin``.
    max_lost_s : float, optional
        Sliding counts as held if off the band no longer than this, s (default 0.1).

    Returns
    -------
    dict
        ``channels``: per channel p, q, r, T its ``verdict``, ``ks_flown``, ``ks_needed`` and the
        evidence (see :func:`tools.gains.gain_advice`).

    Raises
    ------
    ValueError
        The flight has no per-tick record of ``s`` and ``nu_eq`` (a ground-station log).
    """
    from tools.gains import DEFAULT_MARGIN, DEFAULT_MAX_LOST_S, gain_advice
    return gain_advice(flight.data, margin=DEFAULT_MARGIN if margin is None else margin, eta=eta,
                       max_lost_s=DEFAULT_MAX_LOST_S if max_lost_s is None else max_lost_s)
