"""The message types of a decoded tlog (:class:`flightstack.mavlink.tlog.TlogData`) as arrays:
the flight stack's FCS records, the plant's truth, STATUSTEXT events, PARAM_VALUE settings, and
the vehicle's own messages in a ground station's log. Used by ``tools.tlog_flight`` (the flight
data of a tlog) and ``tools.export`` (CSV).
"""
from __future__ import annotations

import numpy as np

from flightstack.frames import quat_to_euler_array
from flightstack.mavlink.fcs import DEBUG_LAYOUT, DEBUG_NAME
from flightstack.mavlink.messages import latlon_to_ned
from flightstack.mavlink.tlog import MessageArrays, TlogData

__all__ = ["statustexts", "param_values", "fcs_records", "fcs_columns", "truth_values", "truth_at",
           "latlon_to_ned_arrays", "vehicle_sysid", "from_vehicle", "MAV_TYPE_GCS"]

MAV_TYPE_GCS = 6                       #: HEARTBEAT ``type`` of a ground station


def _text(raw) -> str:
    return bytes(raw).split(b"\0", 1)[0].decode("ascii", errors="replace")


def statustexts(tl: TlogData, join: bool = True) -> list:
    """STATUSTEXT records (``t_s``, ``text``, ``severity``, ``sysid``) with MAVLink 2 chunks (same
    ``id`` > 0) joined (``join``; else one event a record, as logged)."""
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


def param_values(tl: TlogData) -> dict:
    """name -> list of (t_s, value) from PARAM_VALUE records."""
    m = tl.get("PARAM_VALUE")
    out: dict = {}
    if m is None:
        return out
    for k in range(len(m)):
        name = _text(m.data[k]["param_id"])
        out.setdefault(name, []).append((float(m.t_s[k]), float(m.data[k]["param_value"])))
    return out


def fcs_records(tl: TlogData) -> MessageArrays | None:
    """The flight stack's FCS records (DEBUG_FLOAT_ARRAY named ``DEBUG_NAME``), None if none."""
    dbg = tl.get("DEBUG_FLOAT_ARRAY")
    if dbg is None:
        return None
    fcs = dbg.data["name"] == DEBUG_NAME                 # numpy compares S fields without trailing NULs
    return (dbg if fcs.all() else dbg.select(fcs)) if fcs.any() else None


def fcs_columns(dbg: MessageArrays) -> tuple:
    """(tick times, µs (int64), {``DEBUG_LAYOUT`` name: (n, k) columns}) of FCS records; the
    columns are float32 as logged, views (no copies: long logs); of records kept on disk
    (``dbg.spilled``) each column is a function that reads it (called when the signal is used)."""
    if dbg.spilled:              # a long log's records on disk: a reader per column group, called when used
        spilled = dbg.data
        return spilled["time_usec"].astype(np.int64), {key: (lambda sl=sl: spilled.columns("data", sl))
                                                       for key, sl in DEBUG_LAYOUT.items()}
    d = dbg.data["data"]
    return dbg.data["time_usec"].astype(np.int64), {key: d[:, sl] for key, sl in DEBUG_LAYOUT.items()}


def latlon_to_ned_arrays(lat_e7: np.ndarray, lon_e7: np.ndarray):
    """Vectorised ``flightstack.mavlink.messages.latlon_to_ned``, m: that function itself, called
    once for each distinct latitude and longitude (flat earth about its reference point: north
    depends on the latitude alone, east on the longitude alone), so the two agree to the bit."""
    lat_u, lat_i = np.unique(np.asarray(lat_e7, dtype=np.float64).ravel(), return_inverse=True)
    lon_u, lon_i = np.unique(np.asarray(lon_e7, dtype=np.float64).ravel(), return_inverse=True)
    x = np.array([latlon_to_ned(v, 0)[0] for v in lat_u.tolist()], dtype=np.float64)
    y = np.array([latlon_to_ned(0, v)[1] for v in lon_u.tolist()], dtype=np.float64)
    return x[lat_i].reshape(np.shape(lat_e7)), y[lon_i].reshape(np.shape(lon_e7))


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


def truth_at(truth: MessageArrays | None, t_us: np.ndarray, keys=None, block: int = 1 << 18) -> dict:
    """:func:`truth_values` at the ticks ``t_us`` (µs): the HIL_STATE_QUATERNION record with the
    same ``time_usec`` (the first, if several), NaN at ticks without one (all of them for
    ``truth`` None); only ``keys`` (default all four). Computed ``block`` ticks at a time into the
    outputs (bounded temporaries on long logs); the records are not copied when they are the
    ticks in order (a flight stack's own log)."""
    t_us = np.asarray(t_us, dtype=np.int64)
    keys = tuple(keys or ("position_ned_m", "euler_rad", "rates_rad_s", "velocity_ned_m_s"))
    out = {k: np.full((t_us.size, 3), np.nan) for k in keys}
    if truth is None or not len(truth) or not t_us.size:
        return out
    tt = truth.data["time_usec"].astype(np.int64)
    if tt.size == t_us.size and np.array_equal(tt, t_us) and (tt.size < 2 or np.all(np.diff(tt) > 0)):
        for a in range(0, t_us.size, block):           # one record per tick, in order: no index needed
            for k, v in truth_values(truth.data[a:a + block]).items():
                if k in out:
                    out[k][a:a + block] = v
        return out
    order = np.argsort(tt, kind="stable")
    tt_sorted = tt[order]
    del tt
    pos = np.minimum(np.searchsorted(tt_sorted, t_us), tt_sorted.size - 1)
    ok = tt_sorted[pos] == t_us
    rows, where = order[pos[ok]], np.flatnonzero(ok)
    del order, pos, ok, tt_sorted
    for a in range(0, rows.size, block):
        for k, v in truth_values(truth.data[rows[a:a + block]]).items():
            if k in out:
                out[k][where[a:a + block]] = v
    return out


def vehicle_sysid(tl: TlogData) -> int | None:
    """The system id sending most non-ground-station HEARTBEATs, None without one."""
    hb = tl.get("HEARTBEAT")
    if hb is None:
        return None
    keep = hb.data["type"] != MAV_TYPE_GCS
    if not keep.any():
        return None
    ids, cnt = np.unique(hb.sysid[keep], return_counts=True)
    return int(ids[np.argmax(cnt)])


def from_vehicle(tl: TlogData, name: str, sysid: int | None) -> MessageArrays | None:
    """The records of type ``name`` sent by ``sysid`` (all of them for ``sysid`` None); None if none."""
    m = tl.get(name)
    if m is None or sysid is None:
        return m
    m = m.select(m.sysid == sysid)
    return m if len(m) else None
