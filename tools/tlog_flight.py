"""The :class:`tools.flightdata.FlightData` of one tlog (read with :func:`flightstack.mavlink.tlog.read_tlog`).

Two kinds of log are understood (a third, the plant's own ``sitl.tlog``, the same plant-link
traffic seen from the plant, without the FCS records, is read as a flight-stack log and called a
"plant" log):

- **flight stack** (``runs/.../flightstack.tlog``, recognised by its plant-link traffic,
  HIL_SENSOR and HIL_ACTUATOR_CONTROLS): the stack's DEBUG_FLOAT_ARRAY "FCS" record of every
  control tick (layout ``flightstack.mavlink.fcs.DEBUG_LAYOUT``) is the tick grid; the truth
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
What is missing is listed in ``FlightData.missing`` with the reason; the settings and their
sources are those of ``tools.flight_settings``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from flightstack.config import load_stack
from flightstack.frames import RPM_TO_RAD_S, quat_to_euler_array
from flightstack.mavlink.fcs import DEBUG_LAYOUT
from flightstack.mavlink.tlog import SPILL_BYTES, TlogData, TlogError, read_tlog
from flightstack.modes import MODE_NAMES

from tools.flight_settings import apply_settings, find_scenario, stats_next_to
from tools.flightdata import FlightData, LazySignal, LoadedValues, Signal, median_rate_hz
from tools.tlog_messages import (MAV_TYPE_GCS, fcs_columns, fcs_records, from_vehicle, statustexts, truth_at,
                                 vehicle_sysid)

__all__ = ["flight_from_tlog", "ANALYSIS_TYPES"]

_MOCAP_HEALTH_BIT = 1 << 14                                 # MAV_SYS_STATUS_SENSOR_VISION_POSITION

#: message types decoded (the others are only counted)
ANALYSIS_TYPES = frozenset({
    "DEBUG_FLOAT_ARRAY", "HIL_STATE_QUATERNION", "ESC_TELEMETRY_1_TO_4", "ATT_POS_MOCAP", "HEARTBEAT",
    "STATUSTEXT", "PARAM_VALUE", "ATTITUDE", "ATTITUDE_TARGET", "LOCAL_POSITION_NED", "SERVO_OUTPUT_RAW",
    "SYS_STATUS", "POSITION_TARGET_LOCAL_NED",
})
_FCS = "DEBUG_FLOAT_ARRAY FCS"


def flight_from_tlog(path, ks=None, fault_time_s=None, scenario=None, rotor_limits_rpm=None, label=None,
                     progress=None, empty_ok: bool = False, spill_bytes: int | None = SPILL_BYTES) -> FlightData:
    """Read ``path`` and assemble its flight.

    Parameters
    ----------
    path : tlog file
    ks : (4,) switching gains to use when the log has no PARAM_VALUE for them, or None
    fault_time_s : fault time, the start of the post-fault window (overrides the log and the scenario), or None
    scenario : the flight's scenario (a ``Scenario``, name or YAML path: post-fault window, band
        factor, rotor limits), or None (then the one named in ``flightstack_stats.json``, if any)
    rotor_limits_rpm : (lo, hi) rotor speed limits, rpm, or None
    label : name of the flight in figures and tables (default: the file name)
    progress : reading progress callback (see :func:`flightstack.mavlink.tlog.read_tlog`)
    empty_ok : an existing file without a valid record gives a flight-stack flight without ticks
        (instead of TlogError)
    spill_bytes : a message type's decoded records beyond this are kept on disk (see
        :func:`flightstack.mavlink.tlog.read_tlog`); None: all in memory

    Raises
    ------
    flightstack.mavlink.tlog.TlogError : the file cannot be read as a tlog
    FileNotFoundError : ``scenario`` not found or not readable
    """
    path = Path(path)
    try:
        tl = read_tlog(path, ANALYSIS_TYPES, progress, spill_bytes=spill_bytes)
    except TlogError:
        if not (empty_ok and path.is_file()):
            raise
        tl = TlogData(path=path, size_bytes=path.stat().st_size, records=0)
    fd = FlightData(path=path, kind="", tlog=tl)
    fd.meta["label"] = label or path.name
    fd.events = statustexts(tl)
    stats = stats_next_to(path, "flightstack_stats.json")
    plant_stats = stats_next_to(path, "sitl_stats.json")
    sc = None
    if scenario is not None:
        sc = find_scenario(scenario)
        if sc is None:
            raise FileNotFoundError(f"{scenario}: scenario not found or not readable")
        fd.meta["scenario_source"] = "--scenario"
    elif stats and stats.get("scenario"):
        sc = find_scenario(stats["scenario"])
        fd.meta["scenario_source"] = "flightstack_stats.json" if sc is not None else None
    fd.meta["scenario"] = sc.name if sc is not None else (stats or {}).get("scenario")
    dbg = fcs_records(tl)
    plant_link = tl.counts.get("HIL_SENSOR", 0) > 0 or tl.counts.get("HIL_ACTUATOR_CONTROLS", 0) > 0
    # the plant's own log (sitl.tlog) carries the same plant-link traffic, but no FCS record
    fd.kind = ("plant" if dbg is None and tl.records else "flight stack") if plant_link or not tl.records \
        else "ground station"
    if fd.kind == "ground station":
        _ground_station_signals(fd)
    _position_target(fd)
    if dbg is not None:
        _fcs_signals(fd, dbg, sc)
    elif not tl.records:
        _fcs_signals(fd, None, sc)
    else:
        fd.meta["per_tick"] = False
    _esc_signals(fd)
    apply_settings(fd, ks, fault_time_s, sc, rotor_limits_rpm, stats, plant_stats)
    _derived_signals(fd)
    _list_missing(fd)
    return fd


def _fcs_signals(fd: FlightData, dbg, sc) -> None:
    """Signals of the FCS records (and the truth matched to them); ``dbg`` None: no ticks."""
    tl = fd.tlog
    if dbg is not None:
        t_us, cols = fcs_columns(dbg)
        t = dbg.t_s                        # time_usec x 1e-6, the reader's (the same numbers as t_us * 1e-6)
    else:
        t_us = np.zeros(0, np.int64)
        cols = {key: np.zeros((0, sl.stop - sl.start), np.float32) for key, sl in DEBUG_LAYOUT.items()}
        t = t_us * 1e-6
    fd.t = t
    rate0 = median_rate_hz(t)
    loaded = LoadedValues()                # a long log's signals: a few in memory at a time
    fcs = {key: (LazySignal(t, (lambda v=v: _squeeze(v())), f"{_FCS} {key}", rate0, loaded=loaded) if callable(v)
                 else Signal(t, _squeeze(v), f"{_FCS} {key}", rate0)) for key, v in cols.items()}
    rate = fcs["sigma"].rate_hz
    # per tick? the stack's own log always; a ground station's when it asked at the loop rate
    if sc is not None:
        nominal, nom_src = float(sc.data["scenario"]["control_rate_hz"]), f"scenario {sc.name}"
    else:
        nominal, nom_src = float(load_stack("default")["stack"]["loop_rate_hz"]), "flight-stack default settings"
    fd.meta["per_tick"] = fd.kind in ("flight stack", "plant") or rate >= 0.98 * nominal
    fd.meta["fcs_rate_hz"] = rate
    fd.meta["nominal_control_rate_hz"], fd.meta["nominal_control_rate_source"] = nominal, nom_src
    for key, sig in fcs.items():
        if key in ("euler_c_rad", "mode", "w_cmd", "saturated") or key not in fd.signals:
            fd.signals[key] = sig
    # truth from the plant (HIL_STATE_QUATERNION, logged by the stack), matched by time_usec
    truth = tl.get("HIL_STATE_QUATERNION")
    if truth is not None:
        tr = truth_at(truth, t_us, ("euler_rad", "position_ned_m"))
        tsrc = "HIL_STATE_QUATERNION (truth, from the plant)"
        fd.signals["euler_rad"] = Signal(t, tr["euler_rad"], tsrc, rate)
        if truth.spilled:          # a long log: rates and position matched again when used (the analysis does not)
            for key in ("rates_rad_s", "position_ned_m"):
                fd.signals[key] = LazySignal(t, lambda key=key: truth_at(truth, fcs_columns(dbg)[0], (key,))[key],
                                             tsrc, rate, loaded=loaded)
        else:
            fd.signals["rates_rad_s"] = Signal(t, truth_at(truth, t_us, ("rates_rad_s",))["rates_rad_s"], tsrc, rate)
            fd.signals["position_ned_m"] = Signal(t, tr["position_ned_m"], tsrc, rate)
        fd.signals["height_m"] = Signal(t, -tr["position_ned_m"][:, 2], tsrc + " alt", rate)
        del tr
    else:                        # the estimates; a ground station's ATTITUDE/LOCAL_POSITION_NED stay if there
        fd.signals.setdefault("euler_rad", Signal(t, fcs["euler_est_rad"].values,
                                                  f"{_FCS} euler_est_rad (the stack's estimate)", rate))
        fd.signals.setdefault("height_m", Signal(t, fcs["height_est_m"].values,
                                                 f"{_FCS} height_est_m (the stack's estimate)", rate))
    mocap = tl.get("ATT_POS_MOCAP")
    if mocap is not None:
        fd.signals["mocap_capture"] = Signal(mocap.t_s, mocap.t_s.copy(), "ATT_POS_MOCAP time_usec (capture time, "
                                                                         "as received by the stack)")


def _squeeze(v: np.ndarray) -> np.ndarray:
    return v[:, 0] if v.shape[1] == 1 else v


def _position_target(fd: FlightData) -> None:
    """``position_c_ned_m``: the position controller's target, from POSITION_TARGET_LOCAL_NED (the
    stack logs and streams it while a position is flown: POSITION, OFFBOARD, LAND; a MISSION has
    none)."""
    pt = from_vehicle(fd.tlog, "POSITION_TARGET_LOCAL_NED", vehicle_sysid(fd.tlog))
    if pt is not None:
        fd.signals["position_c_ned_m"] = Signal(pt.t_s, np.column_stack([pt["x"], pt["y"], pt["z"]]).astype(np.float64),
                                                "POSITION_TARGET_LOCAL_NED (the position controller's target)")


def _ground_station_signals(fd: FlightData) -> None:
    tl = fd.tlog
    sysid = vehicle_sysid(tl)
    fd.meta["vehicle_sysid"] = sysid
    att = from_vehicle(tl, "ATTITUDE", sysid)
    if att is not None:
        e = np.column_stack([att["roll"], att["pitch"], att["yaw"]]).astype(np.float64)
        fd.signals["euler_rad"] = Signal(att.t_s, e, "ATTITUDE (the stack's estimate)")
        fd.signals["euler_est_rad"] = fd.signals["euler_rad"]
        fd.signals["rates_rad_s"] = Signal(att.t_s, np.column_stack([att["rollspeed"], att["pitchspeed"],
                                                                     att["yawspeed"]]).astype(np.float64),
                                           "ATTITUDE rates (the stack's estimate)")
    tgt = from_vehicle(tl, "ATTITUDE_TARGET", sysid)
    if tgt is not None:
        fd.signals["euler_c_rad"] = Signal(tgt.t_s, quat_to_euler_array(tgt["q"]), "ATTITUDE_TARGET q (attitude command)")
        fd.signals["omega_c"] = Signal(tgt.t_s, np.column_stack([tgt["body_roll_rate"], tgt["body_pitch_rate"],
                                                                 tgt["body_yaw_rate"]]).astype(np.float64),
                                       "ATTITUDE_TARGET body rates (rate command)")
    lp = from_vehicle(tl, "LOCAL_POSITION_NED", sysid)
    if lp is not None:
        p = np.column_stack([lp["x"], lp["y"], lp["z"]]).astype(np.float64)
        fd.signals["position_ned_m"] = Signal(lp.t_s, p, "LOCAL_POSITION_NED (the stack's estimate)")
        fd.signals["height_m"] = Signal(lp.t_s, -p[:, 2], "LOCAL_POSITION_NED -z (the stack's estimate)")
        fd.signals["height_est_m"] = fd.signals["height_m"]
    hb = from_vehicle(tl, "HEARTBEAT", sysid)
    if hb is not None:
        keep = hb.data["type"] != MAV_TYPE_GCS
        fd.signals["mode"] = Signal(hb.t_s[keep], hb.data["custom_mode"][keep].astype(np.float64),
                                    "HEARTBEAT custom_mode (1 Hz)")
        fd.signals["armed"] = Signal(hb.t_s[keep], ((hb.data["base_mode"][keep] & 128) > 0).astype(np.float64),
                                     "HEARTBEAT base_mode armed flag")
    ss = from_vehicle(tl, "SYS_STATUS", sysid)
    if ss is not None:
        present = ss["onboard_control_sensors_present"].astype(np.int64)
        health = ss["onboard_control_sensors_health"].astype(np.int64)
        ok = np.where(present & _MOCAP_HEALTH_BIT, (health & _MOCAP_HEALTH_BIT) > 0, True)
        fd.signals["mocap_healthy"] = Signal(ss.t_s, ok.astype(np.float64), "SYS_STATUS vision-position health")


def _esc_signals(fd: FlightData) -> None:
    """The measured rotor speeds (ESC_TELEMETRY_1_TO_4), both kinds of log."""
    esc = fd.tlog.get("ESC_TELEMETRY_1_TO_4")
    if esc is not None:
        src = "ESC_TELEMETRY_1_TO_4 rpm (measured" + (", received from the plant)" if fd.kind == "flight stack"
                                                       else ", relayed by the stack)")
        fd.signals["rotor_speed_rad_s"] = Signal(esc.t_s, esc["rpm"].astype(np.float64) * RPM_TO_RAD_S, src)


def _derived_signals(fd: FlightData) -> None:
    """Rotor commands and saturation from SERVO_OUTPUT_RAW when there is no FCS record; the
    K_s in force per tick; the mode changes."""
    lo, hi = fd.meta["rotor_limits_rad_s"]
    if not fd.has("w_cmd"):
        so = from_vehicle(fd.tlog, "SERVO_OUTPUT_RAW", fd.meta.get("vehicle_sysid"))
        if so is not None:
            pwm = np.column_stack([so[f"servo{i}_raw"] for i in range(1, 5)]).astype(np.float64)
            w = lo + np.clip((pwm - 1000.0) / 1000.0, 0.0, 1.0) * (hi - lo)
            sat = np.where(pwm <= 1000, -1.0, np.where(pwm >= 2000, 1.0, 0.0))
            src = "SERVO_OUTPUT_RAW (PWM 1000-2000 = rotor limits)"
            fd.signals["w_cmd"] = Signal(so.t_s, w, src)
            fd.signals["saturated"] = Signal(so.t_s, sat, src + ", at PWM 1000 or 2000")
    if fd.has("s") and fd.meta["ks"] is not None:
        s = fd.signals["s"]
        ks0 = np.asarray(fd.meta["ks_initial"], dtype=float)
        if fd.meta["ks_timeline"]:
            ks = np.tile(ks0, (s.t_s.size, 1))
            for tc, i, v in fd.meta["ks_timeline"]:
                ks[s.t_s >= tc, i] = v
        else:                                  # constant: one row seen on every tick (no n x 4 copy)
            ks = np.broadcast_to(ks0, (s.t_s.size, 4))
        fd.signals["ks"] = Signal(s.t_s, ks, "K_s in force (" + fd.meta["ks_source"] + ")", s.rate_hz)
    if fd.has("mode"):
        m = fd.signals["mode"]
        v = m.values.astype(int)
        ch = np.flatnonzero(np.diff(v)) + 1
        fd.meta["mode_changes"] = [{"t_s": float(m.t_s[k]), "mode": MODE_NAMES.get(int(v[k]), str(int(v[k])))}
                                   for k in ch]
        fd.meta["mode_start"] = MODE_NAMES.get(int(v[0]), str(int(v[0]))) if v.size else None


_FCS_ONLY = ("sigma", "s", "nu_eq", "u", "u_smc", "du", "u0", "omega_dot0", "thrust_c", "height_c_m", "mocap_age_s",
             "esc_fresh", "height_rate_est_m_s")


def _list_missing(fd: FlightData) -> None:
    """Every signal the analysis uses that the log lacks, with the reason."""
    miss = fd.missing
    fcs_why = ("only in DEBUG_FLOAT_ARRAY FCS: the flight stack's own tlog, or a ground station that asked for it "
               "(SET_MESSAGE_INTERVAL of message 350, off by default); this log has none")
    for k in _FCS_ONLY:
        if not fd.has(k):
            miss[k] = fcs_why + (" (no height tracking error)" if k == "height_c_m" else "")
    if "HIL_STATE_QUATERNION" not in fd.tlog.messages:
        miss["truth"] = "no HIL_STATE_QUATERNION (ground truth): attitude and height are the stack's estimates"
    for k, why in (("euler_rad", "no attitude (no HIL_STATE_QUATERNION, FCS or ATTITUDE)"),
                   ("euler_c_rad", "no attitude command (no FCS or ATTITUDE_TARGET)"),
                   ("height_m", "no height (no HIL_STATE_QUATERNION, FCS or LOCAL_POSITION_NED)"),
                   ("rotor_speed_rad_s", "no ESC_TELEMETRY_1_TO_4: measured rotor speeds unknown"),
                   ("w_cmd", "no rotor commands (no FCS, no SERVO_OUTPUT_RAW)"),
                   ("mode", "no flight mode (no FCS, no HEARTBEAT)")):
        if not fd.has(k):
            miss[k] = why
    if not fd.has("mocap_capture"):
        miss["mocap_capture"] = ("mocap poses (ATT_POS_MOCAP) are not in the log" +
                                 (": a ground station does not receive them (see SYS_STATUS mocap health)"
                                  if fd.kind == "ground station" else "") + "; mocap loss not measured")
    if fd.meta.get("ks") is None:
        miss["ks"] = "K_s flown unknown: no PARAM_VALUE KS_P..KS_T in the log, no --ks, no flightstack_stats.json"
    if fd.has("sigma") and not fd.meta.get("per_tick"):
        miss["per_tick_fcs"] = (f"FCS records at {fd.meta['fcs_rate_hz']:.4g} Hz, below the "
                                f"{fd.meta['nominal_control_rate_hz']:g} Hz loop: chattering and the off-band "
                                f"eps estimate not computed, sliding times counted per record")
