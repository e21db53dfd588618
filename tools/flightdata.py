"""One flight as data: named signals on their own time bases, the settings it was flown with, its
events, and what it lacks. The one model of ``sitl fly`` (in process and ``--mavlink``),
``sitl study`` and ``fsa``; ``tools.metrics`` and ``tools.figures`` read nothing else.

Built by

- :meth:`FlightData.from_ticks`: arrays with one row per control tick on one grid ``t_s`` (the
  in-process runner ``sitl.inprocess.fly``, the plant's ``plant_history.npz``);
- :func:`tools.tlog_flight.flight_from_tlog`: a flight stack's or a ground station's tlog;
- :func:`load_flight_data`: a file written by :func:`save_flight_data` (``history.npz``).

Signals are named with their units (``_rad``, ``_m_s``; positions and velocities NED, Euler angles
ZYX from NED to body); the controller's are those of ``flightstack.control.controller.OUTPUT_FIELDS``
and of the FCS record ``flightstack.mavlink.fcs.DEBUG_LAYOUT``. Their 4-vectors are in the channels
:data:`CHANNELS` (``T`` the thrust channel, T/m in m/s^2), rotor quantities per rotor 1-4.
``from_ticks`` adds, where the arrays allow, ``height_m = -position_ned_m[:, 2]`` and ``ks`` (the
metadata's K_s on every tick), the two signals every source provides for the metrics (derived
signals: not saved, derived again on loading).

Metadata read by the metrics and the figures: ``controller``, ``ks``, ``sliding_band_factor``,
``rotor_limits_rad_s``, ``post_fault_from_s`` (t_f, the start of the post-fault window, s, or
None) and ``post_fault_source``, ``fault`` (the flight had a fault: t_f is marked in the figures
only then; see :func:`tools.flight_settings.scenario_fault_window`), ``control_rate_hz`` (the
declared control rate: the runner's; a tlog's is measured from its ticks), ``crashed``, and for a
tlog the sources of each setting (``tools.flight_settings``).

Saved as ``.npz`` (``numpy.load``-able): the tick grid under ``t_s``, every signal on it under its
name, a signal on another time base under its name with its times under ``t_s.<name>``, the
metadata as JSON text under ``meta_json``.
"""
from __future__ import annotations

import json
import math
import os
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flightstack.control.laws import LAW_CODES, Law
from flightstack.mavlink.tlog import TlogData

__all__ = ["Signal", "LazySignal", "LoadedValues", "FlightData", "save_flight_data", "load_flight_data",
           "median_rate_hz", "CHANNELS", "LOADED_BYTES"]

CHANNELS = ("p", "q", "r", "T")     #: the sliding channels of 4-vectors (T: thrust, T/m)
_TIME_PREFIX = "t_s."
#: the values of a flight's :class:`LazySignal` kept in memory together (:class:`LoadedValues`), bytes
LOADED_BYTES = 192 << 20


@dataclass(eq=False)
class Signal:
    """A time history: ``t_s`` (n,) s, ``values`` (n,) or (n, k), ``source`` (where it came from:
    message and field, truth or estimate), ``rate_hz`` (median sample rate unless given),
    ``derived`` (computed from other signals or the metadata: not saved, derived again on loading)."""

    t_s: np.ndarray
    values: np.ndarray
    source: str
    rate_hz: float = float("nan")
    derived: bool = False

    def __post_init__(self):
        if not math.isfinite(self.rate_hz):
            self.rate_hz = median_rate_hz(self.t_s)


class LoadedValues:
    """The values of a flight's lazy signals (:class:`LazySignal`) read so far, the most recently used last,
    kept up to ``budget_bytes`` together: reading one more lets go of the least recently used
    others beyond the budget (read again when next used; an array a caller holds stays valid), so
    an analysis that uses the signals of a long log one stage after the other holds a few of them
    at a time, not all it has used."""

    def __init__(self, budget_bytes: int = LOADED_BYTES):
        self.budget_bytes = budget_bytes
        self._held: OrderedDict = OrderedDict()         # id -> LazySignal

    def used(self, sig: "LazySignal") -> None:
        """``sig`` was just used (its values are in memory)."""
        key = id(sig)
        if key in self._held:
            self._held.move_to_end(key)
            return
        self._held[key] = sig
        total = sum(s.nbytes for s in self._held.values())
        while total > self.budget_bytes and len(self._held) > 1:
            _, old = self._held.popitem(last=False)
            total -= old.nbytes
            old.drop()


class LazySignal:
    """A :class:`Signal` whose ``values`` are read when used by ``loader()`` (a long tlog's
    column group kept on disk by the reader: only the signals an analysis uses take memory), and
    kept while ``loaded`` (a :class:`LoadedValues`, shared by a flight's lazy signals) holds them;
    without one, kept once read."""

    def __init__(self, t_s: np.ndarray, loader, source: str, rate_hz: float = float("nan"), derived: bool = False,
                 loaded: LoadedValues | None = None):
        self.t_s, self._loader, self.source, self.derived = t_s, loader, source, derived
        self.rate_hz = rate_hz if math.isfinite(rate_hz) else median_rate_hz(t_s)
        self._values, self._loaded = None, loaded

    @property
    def values(self) -> np.ndarray:
        if self._values is None:
            self._values = self._loader()
            if self._loaded is None:
                self._loader = None
        if self._loaded is not None:
            self._loaded.used(self)
        return self._values

    @property
    def nbytes(self) -> int:
        """Bytes of the values in memory (0 when not read)."""
        return 0 if self._values is None else int(self._values.nbytes)

    def drop(self) -> None:
        """Let go of the values (read again when next used); only with a loader to read them."""
        if self._loader is not None:
            self._values = None


def median_rate_hz(t: np.ndarray) -> float:
    """1 / the median positive interval of the times ``t`` (s), Hz; NaN without one."""
    dt = np.diff(t)
    dt = dt[dt > 0]
    return float(1.0 / np.median(dt)) if dt.size else float("nan")


@dataclass(eq=False)
class FlightData:
    """One flight (see the module docstring).

    Attributes
    ----------
    signals : name -> :class:`Signal`
    meta : settings, and for a tlog where each came from
    t : the tick grid (control ticks), s; None when the flight has no per-tick record
    kind : ``"per tick"`` (from arrays), ``"flight stack"`` or ``"ground station"`` (tlogs)
    events : STATUSTEXT records (``t_s``, ``text``, ``severity``, ``sysid``)
    missing : signal name -> why the source lacks it
    path : the file read, or None
    tlog : the decoded tlog (:class:`flightstack.mavlink.tlog.TlogData`), or None
    """

    signals: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    t: np.ndarray | None = None
    kind: str = "per tick"
    events: list = field(default_factory=list)
    missing: dict = field(default_factory=dict)
    path: Path | None = None
    tlog: TlogData | None = None

    def has(self, name: str) -> bool:
        return name in self.signals

    def __getitem__(self, name: str) -> np.ndarray:
        """The values of signal ``name``."""
        return self.signals[name].values

    @property
    def law(self) -> Law | None:
        """The law flown (``meta["controller"]``), None where the record does not say ('?')."""
        code = LAW_CODES.get(self.meta.get("controller"))
        return None if code is None else Law(code)

    @property
    def has_smdo(self) -> bool:
        """False only for a flight known to have flown a law without SMDO (plain INDI); a law
        not known is read as having one (its signals decide)."""
        return self.law is not Law.INDI

    @property
    def perturbation_name(self) -> str:
        """The true perturbation of the law flown: ``eps_ndi`` (NDI-SMC/SMDO, Eq. 7), else
        ``eps_indi`` (Eq. 17; also for a law not known)."""
        law = self.law                    # (a Law is an int: NDI-SMC's is 0, never test it for truth)
        return (Law.INDI_SMC if law is None else law).perturbation

    @property
    def label(self) -> str:
        """Name of the flight in figures and tables: ``meta["label"]``, else the file name."""
        return self.meta.get("label") or (self.path.name if self.path is not None else "")

    @classmethod
    def from_ticks(cls, data: dict, meta: dict, source: str = "per-tick record") -> "FlightData":
        """The flight of per-tick arrays ``data`` (``t_s`` the grid, s; every other array one row
        per tick) and ``meta``; adds ``height_m`` and ``ks`` where missing and derivable."""
        t = np.asarray(data["t_s"])
        rate = float(meta["control_rate_hz"]) if meta.get("control_rate_hz") else median_rate_hz(t)
        fd = cls(meta=meta, t=t)
        for name, v in data.items():
            if name != "t_s":
                fd.signals[name] = Signal(t, v, f"{source} {name}", rate)
        fd.add_tick_derived(source)
        return fd

    def add_tick_derived(self, source: str = "per-tick record") -> None:
        """``height_m`` from ``position_ned_m`` and ``ks`` (``meta["ks"]`` on every tick of ``s``)
        unless present."""
        if "position_ned_m" in self.signals and "height_m" not in self.signals:
            p = self.signals["position_ned_m"]
            self.signals["height_m"] = Signal(p.t_s, -p.values[:, 2], f"{source} -position_ned_m z", p.rate_hz, True)
        if "s" in self.signals and "ks" not in self.signals and self.meta.get("ks") is not None:
            self.set_constant_ks(self.meta["ks"], f"{source} meta ks")
            self.meta.setdefault("ks_source", "the gains flown")

    def set_constant_ks(self, ks, source: str) -> None:
        """Signal ``ks``: the gains ``ks`` (4,) in force on every tick of ``s``."""
        s = self.signals["s"]
        self.signals["ks"] = Signal(s.t_s, np.tile(np.asarray(ks, dtype=float), (s.t_s.size, 1)), source, s.rate_hz,
                                    True)


def save_flight_data(path: str | Path, fd: FlightData) -> Path:
    """Write ``fd`` to ``path`` (.npz; layout in the module docstring; derived signals left out)."""
    path = Path(path)
    arrays = {} if fd.t is None else {"t_s": fd.t}
    for name, sig in fd.signals.items():
        if sig.derived:
            continue
        arrays[name] = sig.values
        if fd.t is None or not (sig.t_s is fd.t or np.array_equal(sig.t_s, fd.t)):
            arrays[_TIME_PREFIX + name] = sig.t_s
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:                 # write aside, then rename: never a half file
            np.savez_compressed(f, meta_json=np.array(json.dumps(fd.meta)), **arrays)
        os.replace(tmp, path)
    except BaseException:                          # a full disk: no file left aside
        tmp.unlink(missing_ok=True)
        raise
    return path


def load_flight_data(path: str | Path) -> FlightData:
    """Read a flight written by :func:`save_flight_data`."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta_json"]))
        arrays = {k: z[k] for k in z.files if k != "meta_json"}
    t = arrays.pop("t_s", None)
    times = {k[len(_TIME_PREFIX):]: arrays.pop(k) for k in list(arrays) if k.startswith(_TIME_PREFIX)}
    rate = float(meta["control_rate_hz"]) if meta.get("control_rate_hz") else float("nan")
    fd = FlightData(meta=meta, t=t, path=Path(path))
    src = f"{Path(path).name}"
    for name, v in arrays.items():
        fd.signals[name] = Signal(times[name], v, f"{src} {name}") if name in times else Signal(t, v, f"{src} {name}",
                                                                                                 rate)
    fd.add_tick_derived(src)
    return fd
