"""A flight as recorded in one tlog: named signals with their sources, events, settings, and a
list of what the log lacks.

Two kinds of log are understood:

- **flight stack** (``runs/.../flightstack.tlog``, recognised by its plant-link traffic,
  HIL_SENSOR and HIL_ACTUATOR_CONTROLS): the stack's DEBUG_FLOAT_ARRAY "FCS" record of every
  control tick (layout ``flightstack.mavlink.messages.DEBUG_LAYOUT``) is the tick grid; the truth
  (HIL_STATE_QUATERNION, sent by the plant and logged by the stack) is matched to it by
  ``time_usec``; ESC_TELEMETRY_1_TO_4, ATT_POS_MOCAP, HEARTBEAT, STATUSTEXT, PARAM_VALUE as logged.
- **ground station** (a tlog of what a ground station received on the stack's ground-station
  link): attitude (ATTITUDE, the stack's estimate), attitude command (ATTITUDE_TARGET), position
  (LOCAL_POSITION_NED, estimate), rotor commands (SERVO_OUTPUT_RAW), measured rotor speeds
  (ESC_TELEMETRY_1_TO_4), mode (HEARTBEAT ``custom_mode``), health (SYS_STATUS), events
  (STATUSTEXT), the gains if the ground station fetched them (PARAM_VALUE), and the FCS records
  only if it asked for them (SET_MESSAGE_INTERVAL of DEBUG_FLOAT_ARRAY, off by default), possibly
  at less than the loop rate: then ``meta["per_tick"]`` is false and the per-tick measures
  (chattering, the excursion estimate of ``eps``) are not computed.

Preferred sources: attitude and height from the truth, else the FCS estimate, else
ATTITUDE/LOCAL_POSITION_NED; commands from the FCS record, else ATTITUDE_TARGET (no height
command outside the FCS record); rotor commands from the FCS record, else SERVO_OUTPUT_RAW.

Every signal is a :class:`Signal` (time, values, where it came from, its sample rate). What is
missing is listed in :attr:`FlightLog.missing` with the reason.

Settings not in every log, and where they are taken from (first found wins):

- switching gains ``K_s``: PARAM_VALUE ``KS_P..KS_T`` in the log (a change in flight applies from
  the record's time on), else ``--ks``, else ``flightstack_stats.json`` next to the tlog;
- fault time (start of the post-fault window): ``--fault-time``, else the first STATUSTEXT
  starting ``"FAULT:"``, else the scenario (``--scenario``, or the name in
  ``flightstack_stats.json``): ``metrics.post_fault_from_s``, else its first fault;
- rotor limits: ``--rotor-limits-rpm``, else the scenario's airframe, else ``bebop2``;
- sliding band factor: the scenario's ``metrics.sliding_band_factor``, else the schema default.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flightstack.frames import RPM_TO_RAD_S, quat_to_euler_array
from flightstack.mavlink.fcs import DEBUG_LAYOUT, DEBUG_NAME
from flightstack.mavlink.messages import END_OF_FLIGHT, latlon_to_ned
from flightstack.modes import MODE_NAMES

from flightstack.mavlink.tlog import MessageArrays, TlogData, read_tlog

__all__ = ["Signal", "FlightLog", "load_flight", "ANALYSIS_TYPES", "CHANNELS", 
           "latlon_to_ned_arrays", "statustexts", "fcs_records", "fcs_columns", "truth_values", "truth_at"]

CHANNELS = ("p", "q", "r", "T")
_CTRL_TYPES = {0: "ndi-smc", 1: "indi-smc", 2: "indi"}      # CTRL_TYPE parameter (flightstack.control.model)
_KS_NAMES = ("KS_P", "KS_Q", "KS_R", "KS_T")
_MAV_TYPE_GCS = 6
_MOCAP_HEALTH_BIT = 1 << 14                                 # MAV_SYS_STATUS_SENSOR_VISION_POSITION

#: message types the analysis decodes (the others are only counted)
ANALYSIS_TYPES = frozenset({
    "DEBUG_FLOAT_ARRAY", "HIL_STATE_QUATERNION", "ESC_TELEMETRY_1_TO_4", "ATT_POS_MOCAP", "HEARTBEAT",
    "STATUSTEXT", "PARAM_VALUE", "ATTITUDE", "ATTITUDE_TARGET", "LOCAL_POSITION_NED", "SERVO_OUTPUT_RAW",
    "SYS_STATUS",
})

@dataclass
class Signal:
    """A time history: ``t_s`` (n,), ``values`` (n,) or (n, k), ``source`` (message and field, and
    whether it is truth or an estimate), ``rate_hz`` (median sample rate)."""

    t_s: np.ndarray
    values: np.ndarray
    source: str
    rate_hz: float = float("nan")

    def __post_init__(self):
        if self.t_s.size > 1 and not math.isfinite(self.rate_hz):
            dt = np.diff(self.t_s)
            dt = dt[dt > 0]
            self.rate_hz = float(1.0 / np.median(dt)) if dt.size else float("nan")

    def window(self, t0: float | None = None, t1: float | None = None) -> np.ndarray:
        """Boolean mask of ``t0 <= t < t1`` (open ends for ``None``)."""
        m = np.ones(self.t_s.shape, dtype=bool)
        if t0 is not None:
            m &= self.t_s >= t0
        if t1 is not None:
            m &= self.t_s < t1
        return m


@dataclass
class FlightLog:
    """One flight read from a tlog (see the module docstring).

    ``kind``: ``"flight stack"`` or ``"ground station"``; ``signals``: name -> Signal;
    ``missing``: name -> why it is not there; ``events``: STATUSTEXT records (``t_s``, ``text``,
    ``severity``, ``sysid``); ``meta``: settings and where each came from; ``tlog``: the decoded
    log (:class:`flightstack.mavlink.tlog.TlogData`).
    """

    path: Path
    kind: str
    signals: dict = field(default_factory=dict)
    missing: dict = field(default_factory=dict)
    events: list = field(default_factory=list)
    meta: dict = field(default_factory=dict)
    tlog: TlogData | None = None

    def has(self, name: str) -> bool:
        return name in self.signals

    def __getitem__(self, name: str) -> Signal:
        return self.signals[name]

    @property
    def label(self) -> str:
        return self.meta.get("label") or self.path.stem


def _text(raw) -> str:
    return bytes(raw).split(b"\0", 1)[0].decode("ascii", errors="replace")


def statustexts(tl: TlogData, join: bool = True) -> list:
    """STATUSTEXT records with MAVLink 2 chunks (same ``id`` > 0) joined (``join``; else one
    event a record, as logged)."""
    m = tl.get("STATUSTEXT")
    if m is None:
        return []
    out, open_chunks = [], {}
    for k in range(len(m)):
        rec = m.data[k]
        text = _text(rec["text"])
        sid, seq, sys_ = int(rec["id"]), int(rec["chunk_seq"]), int(m.sysid[k])
        ev = {"t_s": float(m.t_s[k]), "text": text, "severity": int(rec["severity"]), "sysid": sys_}
        if sid == 0 or not join:
            out.append(ev)
            continue
        key = (sys_, sid)
        if seq == 0 or key not in open_chunks:
            open_chunks[key] = ev
            out.append(ev)
        else:
            open_chunks[key]["text"] += text
        if len(bytes(rec["text"]).rstrip(b"\0")) < 50:
            open_chunks.pop(key, None)
    return out


def _param_values(tl: TlogData) -> dict:
    """name -> list of (t_s, value) from PARAM_VALUE records."""
    m = tl.get("PARAM_VALUE")
    out: dict = {}
    if m is None:
        return out
    for k in range(len(m)):
        name = _text(m.data[k]["param_id"])
        out.setdefault(name, []).append((float(m.t_s[k]), float(m.data[k]["param_value"])))
    return out


def _stats_next_to(path: Path, name: str) -> dict | None:
    f = path.parent / name
    try:
        return json.loads(f.read_text()) if f.exists() else None
    except (OSError, ValueError):
        return None


def _scenario(name_or_path):
    """The validated scenario, or None when it cannot be found or read."""
    from tools.schemas import load_scenario
    from flightstack.params import ParamError
    try:
        return load_scenario(name_or_path)
    except (ParamError, OSError, ValueError):
        return None


def load_flight(path, ks=None, fault_time_s=None, scenario=None, rotor_limits_rpm=None, label=None,
                progress=None, tlog: TlogData | None = None) -> FlightLog:
    """Read ``path`` and assemble its :class:`FlightLog`.

    Parameters
    ----------
    path : tlog file
    ks : (4,) switching gains to use when the log has no PARAM_VALUE for them, or None
    fault_time_s : start of the post-fault window (overrides the log and the scenario), or None
    scenario : scenario name or YAML path (fault time, band factor, rotor limits), or None
    rotor_limits_rpm : (lo, hi) rotor speed limits, rpm, or None
    label : name of the flight in figures and tables (default: the file name)
    progress : reading progress callback (see :func:`flightstack.mavlink.tlog.read_tlog`)
    tlog : an already decoded log (skips reading)

    Raises
    ------
    flightstack.mavlink.tlog.TlogError : the file cannot be read as a tlog
    """
    path = Path(path)
    tl = tlog if tlog is not None else read_tlog(path, ANALYSIS_TYPES, progress)
    log = FlightLog(path=path, kind="", tlog=tl)
    log.meta["label"] = label or path.name
    log.events = statustexts(tl)
    stats = _stats_next_to(path, "flightstack_stats.json")
    plant_stats = _stats_next_to(path, "sitl_stats.json")
    sc = None
    if scenario is not None:
        sc = _scenario(scenario)
        if sc is None:
            raise FileNotFoundError(f"{scenario}: scenario not found or not readable")
        log.meta["scenario_source"] = "--scenario"
    elif stats and stats.get("scenario"):
        sc = _scenario(stats["scenario"])
        log.meta["scenario_source"] = "flightstack_stats.json" if sc is not None else None
    log.meta["scenario"] = sc.name if sc is not None else (stats or {}).get("scenario")
    dbg = fcs_records(tl)
    plant_link = tl.counts.get("HIL_SENSOR", 0) > 0 or tl.counts.get("HIL_ACTUATOR_CONTROLS", 0) > 0
    log.kind = "flight stack" if plant_link else "ground station"
    if log.kind == "ground station":
        _ground_station_signals(log)
    if dbg is not None:
        _fcs_signals(log, dbg, sc)
    else:
        log.meta["per_tick"] = False
    _common_signals(log)
    _settings(log, ks, fault_time_s, sc, rotor_limits_rpm, stats, plant_stats)
    _derived_signals(log)
    _list_missing(log)
    return log


def fcs_records(tl: TlogData) -> MessageArrays | None:
    """The flight stack's FCS records (DEBUG_FLOAT_ARRAY named ``DEBUG_NAME``), None if none."""
    dbg = tl.get("DEBUG_FLOAT_ARRAY")
    if dbg is None:
        return None
    fcs = dbg.data["name"] == DEBUG_NAME                 # numpy compares S fields without trailing NULs
    return (dbg if fcs.all() else dbg.select(fcs)) if fcs.any() else None


def fcs_columns(dbg: MessageArrays) -> tuple:
    """(tick times, µs (int64), {``DEBUG_LAYOUT`` name: (n, k) columns}) of FCS records; the
    columns are float32 as logged, views (no copies: long logs)."""
    d = dbg.data["data"]
    return dbg.data["time_usec"].astype(np.int64), {key: d[:, sl] for key, sl in DEBUG_LAYOUT.items()}


def truth_values(rec: np.ndarray) -> dict:
    """The plant's state in HIL_STATE_QUATERNION records (structured array): ``euler_rad``,
    ``rates_rad_s``, ``position_ned_m`` (NED about the reference point, from lat/lon/alt),
    ``velocity_ned_m_s``; (n, 3) float64 each."""
    x, y = latlon_to_ned_arrays(rec["lat"], rec["lon"])
    return {
        "euler_rad": quat_to_euler_array(rec["attitude_quaternion"]),
        "rates_rad_s": np.column_stack([rec["rollspeed"], rec["pitchspeed"], rec["yawspeed"]]).astype(np.float64),
        "position_ned_m": np.column_stack([x, y, -rec["alt"].astype(np.float64) * 1e-3]),
        "velocity_ned_m_s": np.column_stack([rec["vx"], rec["vy"], rec["vz"]]).astype(np.float64) * 0.01,
    }


def truth_at(truth: MessageArrays | None, t_us: np.ndarray) -> dict:
    """:func:`truth_values` at the ticks ``t_us`` (µs): the HIL_STATE_QUATERNION record with the
    same ``time_usec`` (the first, if several), NaN at ticks without one (all of them for
    ``truth`` None)."""
    t_us = np.asarray(t_us, dtype=np.int64)
    out = {k: np.full((t_us.size, 3), np.nan) for k in ("position_ned_m", "euler_rad", "rates_rad_s",
                                                          "velocity_ned_m_s")}
    if truth is None or not len(truth) or not t_us.size:
        return out
    tt = truth.data["time_usec"].astype(np.int64)
    order = np.argsort(tt, kind="stable")
    tt_sorted = tt[order]
    pos = np.minimum(np.searchsorted(tt_sorted, t_us), tt_sorted.size - 1)
    ok = tt_sorted[pos] == t_us
    for k, v in truth_values(truth.data[order[pos[ok]]]).items():
        out[k][ok] = v
    return out


def _fcs_signals(log: FlightLog, dbg, sc) -> None:
    """Signals of the FCS records (and the truth matched to them)."""
    tl = log.tlog
    t_us, cols = fcs_columns(dbg)
    t = t_us * 1e-6
    src = "DEBUG_FLOAT_ARRAY FCS"
    fcs = {key: Signal(t, v[:, 0] if v.shape[1] == 1 else v, f"{src} {key}") for key, v in cols.items()}
    rate = fcs["sigma"].rate_hz
    # per tick? the stack's own log always; a ground station's when it asked at the loop rate
    if sc is not None:
        nominal, nom_src = float(sc.data["scenario"]["control_rate_hz"]), f"scenario {sc.name}"
    else:
        from flightstack.config import load_stack
        nominal, nom_src = float(load_stack("default")["stack"]["loop_rate_hz"]), "flight-stack default settings"
    per_tick = log.kind == "flight stack" or rate >= 0.98 * nominal
    log.meta["per_tick"] = per_tick
    log.meta["fcs_rate_hz"] = rate
    log.meta["nominal_control_rate_hz"], log.meta["nominal_control_rate_source"] = nominal, nom_src
    for key, sig in fcs.items():
        if key in ("euler_c_rad", "mode", "w_cmd", "saturated") or key not in log.signals:
            log.signals[key] = sig
    # truth from the plant (HIL_STATE_QUATERNION, logged by the stack), matched by time_usec
    truth = tl.get("HIL_STATE_QUATERNION")
    if truth is not None:
        tr = truth_at(truth, t_us)
        tsrc = "HIL_STATE_QUATERNION (truth, from the plant)"
        for key in ("euler_rad", "rates_rad_s", "position_ned_m"):
            log.signals[key] = Signal(t, tr[key], tsrc, rate)
        log.signals["height_m"] = Signal(t, -tr["position_ned_m"][:, 2], tsrc + " alt", rate)
    else:                        # the estimates; a ground station's ATTITUDE/LOCAL_POSITION_NED stay if there
        log.signals.setdefault("euler_rad", Signal(t, fcs["euler_est_rad"].values,
                                                   f"{src} euler_est_rad (the stack's estimate)", rate))
        log.signals.setdefault("height_m", Signal(t, fcs["height_est_m"].values,
                                                  f"{src} height_est_m (the stack's estimate)", rate))
    mocap = tl.get("ATT_POS_MOCAP")
    if mocap is not None:
        log.signals["mocap_capture"] = Signal(mocap.t_s, mocap.t_s.copy(), "ATT_POS_MOCAP time_usec (capture time, "
                                                                          "as received by the stack)")


def latlon_to_ned_arrays(lat_e7: np.ndarray, lon_e7: np.ndarray):
    """Vectorised ``flightstack.mavlink.messages.latlon_to_ned``, m: that function itself, called
    once for each distinct latitude and longitude (flat earth about its reference point: north
    depends on the latitude alone, east on the longitude alone), so the two agree to the bit."""
    lat_u, lat_i = np.unique(np.asarray(lat_e7, dtype=np.float64).ravel(), return_inverse=True)
    lon_u, lon_i = np.unique(np.asarray(lon_e7, dtype=np.float64).ravel(), return_inverse=True)
    x = np.array([latlon_to_ned(v, 0)[0] for v in lat_u.tolist()], dtype=np.float64)
    y = np.array([latlon_to_ned(0, v)[1] for v in lon_u.tolist()], dtype=np.float64)
    return x[lat_i].reshape(np.shape(lat_e7)), y[lon_i].reshape(np.shape(lon_e7))


def _vehicle_sysid(tl: TlogData) -> int | None:
    hb = tl.get("HEARTBEAT")
    if hb is None:
        return None
    keep = hb.data["type"] != _MAV_TYPE_GCS
    if not keep.any():
        return None
    ids, cnt = np.unique(hb.sysid[keep], return_counts=True)
    return int(ids[np.argmax(cnt)])


def _from_vehicle(tl: TlogData, name: str, sysid):
    m = tl.get(name)
    if m is None or sysid is None:
        return m
    m = m.select(m.sysid == sysid)
    return m if len(m) else None


def _ground_station_signals(log: FlightLog) -> None:
    tl = log.tlog
    sysid = _vehicle_sysid(tl)
    log.meta["vehicle_sysid"] = sysid
    att = _from_vehicle(tl, "ATTITUDE", sysid)
    if att is not None:
        e = np.column_stack([att["roll"], att["pitch"], att["yaw"]]).astype(np.float64)
        log.signals["euler_rad"] = Signal(att.t_s, e, "ATTITUDE (the stack's estimate)")
        log.signals["euler_est_rad"] = log.signals["euler_rad"]
        log.signals["rates_rad_s"] = Signal(att.t_s, np.column_stack([att["rollspeed"], att["pitchspeed"],
                                                                      att["yawspeed"]]).astype(np.float64),
                                            "ATTITUDE rates (the stack's estimate)")
    tgt = _from_vehicle(tl, "ATTITUDE_TARGET", sysid)
    if tgt is not None:
        log.signals["euler_c_rad"] = Signal(tgt.t_s, quat_to_euler_array(tgt["q"]), "ATTITUDE_TARGET q (attitude command)")
        log.signals["omega_c"] = Signal(tgt.t_s, np.column_stack([tgt["body_roll_rate"], tgt["body_pitch_rate"],
                                                                  tgt["body_yaw_rate"]]).astype(np.float64),
                                        "ATTITUDE_TARGET body rates (rate command)")
    lp = _from_vehicle(tl, "LOCAL_POSITION_NED", sysid)
    if lp is not None:
        p = np.column_stack([lp["x"], lp["y"], lp["z"]]).astype(np.float64)
        log.signals["position_ned_m"] = Signal(lp.t_s, p, "LOCAL_POSITION_NED (the stack's estimate)")
        log.signals["height_m"] = Signal(lp.t_s, -p[:, 2], "LOCAL_POSITION_NED -z (the stack's estimate)")
        log.signals["height_est_m"] = log.signals["height_m"]
    hb = _from_vehicle(tl, "HEARTBEAT", sysid)
    if hb is not None:
        keep = hb.data["type"] != _MAV_TYPE_GCS
        log.signals["mode"] = Signal(hb.t_s[keep], hb.data["custom_mode"][keep].astype(np.float64),
                                     "HEARTBEAT custom_mode (1 Hz)")
        log.signals["armed"] = Signal(hb.t_s[keep], ((hb.data["base_mode"][keep] & 128) > 0).astype(np.float64),
                                      "HEARTBEAT base_mode armed flag")
    ss = _from_vehicle(tl, "SYS_STATUS", sysid)
    if ss is not None:
        present = ss["onboard_control_sensors_present"].astype(np.int64)
        health = ss["onboard_control_sensors_health"].astype(np.int64)
        ok = np.where(present & _MOCAP_HEALTH_BIT, (health & _MOCAP_HEALTH_BIT) > 0, True)
        log.signals["mocap_healthy"] = Signal(ss.t_s, ok.astype(np.float64), "SYS_STATUS vision-position health")


def _common_signals(log: FlightLog) -> None:
    """Signals both kinds may have: ESC rotor speeds, and the stack's rotor commands when there
    is no FCS record (SERVO_OUTPUT_RAW)."""
    tl = log.tlog
    esc = tl.get("ESC_TELEMETRY_1_TO_4")
    if esc is not None:
        src = "ESC_TELEMETRY_1_TO_4 rpm (measured" + (", received from the plant)" if log.kind == "flight stack"
                                                       else ", relayed by the stack)")
        log.signals["rotor_speed_rad_s"] = Signal(esc.t_s, esc["rpm"].astype(np.float64) * RPM_TO_RAD_S, src)


def _settings(log: FlightLog, ks, fault_time_s, sc, rotor_limits_rpm, stats, plant_stats) -> None:
    from flightstack.params import AIRFRAME_SCHEMA, load, resolve
    from tools.schemas import METRICS_SCHEMA
    meta = log.meta
    params = _param_values(log.tlog)
    # switching gains
    if all(n in params for n in _KS_NAMES):
        # before a channel's first PARAM_VALUE: --ks, the stats file, else that first value (a
        # ground station's parameter list reports the values in force); then only changes count
        first = [params[n][0][1] for n in _KS_NAMES]
        base = list(ks) if ks is not None else (list(stats["ks"]) if stats and stats.get("ks") else first)
        changes = []
        for i, n in enumerate(_KS_NAMES):
            cur = float(base[i])
            for t, v in params[n]:
                if v != cur:
                    changes.append((t, i, float(v)))
                    cur = v
        meta["ks"] = [float(params[n][-1][1]) for n in _KS_NAMES]
        meta["ks_timeline"] = sorted(changes)
        meta["ks_initial"] = [float(v) for v in base]
        meta["ks_source"] = "PARAM_VALUE KS_P..KS_T in the log"
    elif ks is not None:
        meta["ks"] = meta["ks_initial"] = [float(v) for v in ks]
        meta["ks_source"] = "--ks"
    elif stats and stats.get("ks") is not None:
        meta["ks"] = meta["ks_initial"] = [float(v) for v in stats["ks"]]
        meta["ks_source"] = "flightstack_stats.json"
    else:
        meta["ks"] = meta["ks_initial"] = None
        meta["ks_source"] = None
    meta.setdefault("ks_timeline", [])
    if "CTRL_TYPE" in params:
        meta["controller"] = _CTRL_TYPES.get(int(params["CTRL_TYPE"][-1][1]), "?")
        meta["controller_source"] = "PARAM_VALUE CTRL_TYPE in the log"
    elif stats and stats.get("controller"):
        meta["controller"] = stats["controller"]
        meta["controller_source"] = "flightstack_stats.json"
    elif (log.has("s") and np.ptp(log["s"].t_s) >= 1.0 and not np.any(log["s"].values)
          and not np.any(log["nu_eq"].values)):
        meta["controller"] = "indi"
        meta["controller_source"] = "inferred: s and nu_eq are zero throughout (no SMDO)"
    else:
        meta["controller"] = "?"
        meta["controller_source"] = None
    # fault time
    fault_ev = next((e for e in log.events if e["text"].startswith("FAULT:")), None)
    meta["faults_seen"] = [e for e in log.events if e["text"].startswith("FAULT:")]
    if fault_time_s is not None:
        meta["fault_time_s"], meta["fault_source"], meta["fault_marked"] = float(fault_time_s), "--fault-time", True
    elif fault_ev is not None:
        meta["fault_time_s"] = fault_ev["t_s"]
        meta["fault_source"] = f"STATUSTEXT \"{fault_ev['text']}\""
        meta["fault_marked"] = True
    elif sc is not None and sc.fault_time_s is not None:
        meta["fault_time_s"] = float(sc.fault_time_s)
        meta["fault_source"] = (f"scenario {sc.name}: " + ("metrics.post_fault_from_s"
                                                           if sc.data["metrics"]["post_fault_from_s"] is not None
                                                           else "first fault"))
        meta["fault_marked"] = bool(sc.data["faults"])
    else:
        meta["fault_time_s"], meta["fault_source"], meta["fault_marked"] = None, None, False
    # rotor limits
    if rotor_limits_rpm is not None:
        lo, hi = rotor_limits_rpm
        meta["rotor_limits_source"] = "--rotor-limits-rpm"
    else:
        af = sc.airframe if sc is not None else load(resolve("bebop2", "airframes"), AIRFRAME_SCHEMA)
        lo, hi = af["actuator"]["min_speed_rpm"], af["actuator"]["max_speed_rpm"]
        meta["rotor_limits_source"] = f"airframe of scenario {sc.name}" if sc is not None else "airframe bebop2 (default)"
    meta["rotor_limits_rad_s"] = [float(lo) * RPM_TO_RAD_S, float(hi) * RPM_TO_RAD_S]
    meta["sliding_band_factor"] = float(sc.data["metrics"]["sliding_band_factor"] if sc is not None
                                        else METRICS_SCHEMA["sliding_band_factor"].default)
    meta["sliding_band_factor_source"] = f"scenario {sc.name}" if sc is not None else "schema default"
    # crash: the plant's end-of-flight STATUSTEXT (logged by the stack), else sitl_stats.json
    end = next((e for e in log.events if e["text"].startswith(END_OF_FLIGHT)), None)
    if end is not None:
        reason = end["text"][len(END_OF_FLIGHT):].strip(" ()")
        meta["stop_reason"], meta["stop_source"] = reason, "plant STATUSTEXT"
    elif plant_stats and plant_stats.get("stop_reason"):
        meta["stop_reason"], meta["stop_source"] = plant_stats["stop_reason"], "sitl_stats.json"
    else:
        meta["stop_reason"], meta["stop_source"] = None, None
    r = meta["stop_reason"]
    meta["crashed"] = None if r is None else r.startswith(("crashed", "non-finite"))
    meta["stack_stats"] = {k: stats[k] for k in ("overruns", "late_ticks", "missed_deadlines", "jitter_us",
                                                  "duplicate_samples", "rejected_values", "stop_reason")
                           if stats and k in stats} if stats else None


def _derived_signals(log: FlightLog) -> None:
    """Rotor commands and saturation from SERVO_OUTPUT_RAW when there is no FCS record; the
    time-varying K_s per tick."""
    tl = log.tlog
    lo, hi = log.meta["rotor_limits_rad_s"]
    if not log.has("w_cmd"):
        so = _from_vehicle(tl, "SERVO_OUTPUT_RAW", log.meta.get("vehicle_sysid"))
        if so is not None:
            pwm = np.column_stack([so[f"servo{i}_raw"] for i in range(1, 5)]).astype(np.float64)
            w = lo + np.clip((pwm - 1000.0) / 1000.0, 0.0, 1.0) * (hi - lo)
            sat = np.where(pwm <= 1000, -1.0, np.where(pwm >= 2000, 1.0, 0.0))
            src = "SERVO_OUTPUT_RAW (PWM 1000-2000 = rotor limits)"
            log.signals["w_cmd"] = Signal(so.t_s, w, src)
            log.signals["saturated"] = Signal(so.t_s, sat, src + ", at PWM 1000 or 2000")
    if log.has("s") and log.meta["ks"] is not None:
        t = log["s"].t_s
        ks = np.tile(np.asarray(log.meta["ks_initial"], dtype=float), (t.size, 1))
        for tc, i, v in log.meta["ks_timeline"]:
            ks[t >= tc, i] = v
        log.signals["ks"] = Signal(t, ks, "K_s in force (" + log.meta["ks_source"] + ")", log["s"].rate_hz)
    if log.has("mode"):
        m = log["mode"]
        v = m.values.astype(int)
        ch = np.flatnonzero(np.diff(v)) + 1
        log.meta["mode_changes"] = [{"t_s": float(m.t_s[k]), "mode": MODE_NAMES.get(int(v[k]), str(int(v[k])))}
                                    for k in ch]
        log.meta["mode_start"] = MODE_NAMES.get(int(v[0]), str(int(v[0]))) if v.size else None


_FCS_ONLY = ("sigma", "s", "nu_eq", "u", "u_smc", "du", "u0", "omega_dot0", "thrust_c", "height_c_m", "mocap_age_s",
             "esc_fresh", "height_rate_est_m_s")


def _list_missing(log: FlightLog) -> None:
    """Every signal the analysis uses that the log lacks, with the reason."""
    miss = log.missing
    fcs_why = ("only in DEBUG_FLOAT_ARRAY FCS: the flight stack's own tlog, or a ground station that asked for it "
               "(SET_MESSAGE_INTERVAL of message 350, off by default); this log has none")
    for k in _FCS_ONLY:
        if not log.has(k):
            miss[k] = fcs_why + (" (no height tracking error)" if k == "height_c_m" else "")
    if "HIL_STATE_QUATERNION" not in log.tlog.messages:
        miss["truth"] = "no HIL_STATE_QUATERNION (ground truth): attitude and height are the stack's estimates"
    for k, why in (("euler_rad", "no attitude (no HIL_STATE_QUATERNION, FCS or ATTITUDE)"),
                   ("euler_c_rad", "no attitude command (no FCS or ATTITUDE_TARGET)"),
                   ("height_m", "no height (no HIL_STATE_QUATERNION, FCS or LOCAL_POSITION_NED)"),
                   ("rotor_speed_rad_s", "no ESC_TELEMETRY_1_TO_4: measured rotor speeds unknown"),
                   ("w_cmd", "no rotor commands (no FCS, no SERVO_OUTPUT_RAW)"),
                   ("mode", "no flight mode (no FCS, no HEARTBEAT)")):
        if not log.has(k):
            miss[k] = why
    if not log.has("mocap_capture"):
        miss["mocap_capture"] = ("mocap poses (ATT_POS_MOCAP) are not in the log" +
                                 (": a ground station does not receive them (see SYS_STATUS mocap health)"
                                  if log.kind == "ground station" else "") + "; mocap loss not measured")
    if log.meta.get("ks") is None:
        miss["ks"] = "K_s flown unknown: no PARAM_VALUE KS_P..KS_T in the log, no --ks, no flightstack_stats.json"
    if log.has("sigma") and not log.meta.get("per_tick"):
        miss["per_tick_fcs"] = (f"FCS records at {log.meta['fcs_rate_hz']:.4g} Hz, below the "
                                f"{log.meta['nominal_control_rate_hz']:g} Hz loop: chattering and the off-band "
                                f"eps estimate not computed, sliding times counted per record")
