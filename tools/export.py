"""Time histories of a tlog as CSV files, one per message type or signal group.

- ``fcs_debug.csv``: the flight stack's DEBUG_FLOAT_ARRAY "FCS" records, one row per record,
  columns ``t_s``, ``time_usec`` and one per element of ``flightstack.mavlink.fcs.DEBUG_LAYOUT``
  (``sigma_p .. sigma_T``, ``u_1 .. u_4`` per rotor, ...; see :func:`debug_columns`);
- ``truth.csv``: HIL_STATE_QUATERNION (the plant's truth) with Euler angles and NED position;
- ``statustext.csv``: STATUSTEXT with chunked texts joined (``t_s``, ``severity``, ``sysid``, ``text``);
- one ``<message>.csv`` (lower case, e.g. ``attitude.csv``, ``esc.csv`` for ESC_TELEMETRY_1_TO_4)
  for every other message type in the log: ``t_s`` (flight time, see ``flightstack.mavlink.tlog``),
  ``stamp_us`` (log stamp), ``sysid``, ``compid`` and every field (arrays as ``name_1 .. name_n``,
  character fields as text).

Files are written row block by row block (bounded memory).
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from flightstack.mavlink.fcs import DEBUG_LAYOUT, DEBUG_NAME

from flightstack.mavlink.tlog import TlogData

from tools.tlog_messages import statustexts, truth_values

__all__ = ["export_csv", "debug_columns", "FILE_NAMES"]

#: message type -> file name, where not the lower-case type name
FILE_NAMES = {"DEBUG_FLOAT_ARRAY": "fcs_debug.csv", "HIL_STATE_QUATERNION": "truth.csv",
              "ESC_TELEMETRY_1_TO_4": "esc.csv", "STATUSTEXT": "statustext.csv"}
_BLOCK = 20000
_ROTOR_FIELDS = ("u0", "du", "u", "w_cmd", "u_smc", "saturated")
_SUFFIX = {3: ("p", "q", "r"), 4: ("p", "q", "r", "T")}


def debug_columns() -> list:
    """Column names of the FCS layout, in data order: channels p, q, r, T for the sliding
    quantities, rotors 1-4 for inputs, phi/theta/psi for Euler angles, p/q/r for rates."""
    cols = []
    for key, sl in DEBUG_LAYOUT.items():
        n = sl.stop - sl.start
        if n == 1:
            cols.append(key)
        elif key in _ROTOR_FIELDS:
            cols += [f"{key}_{i}" for i in range(1, n + 1)]
        elif key.startswith("euler"):
            base = key[:-4] if key.endswith("_rad") else key
            cols += [f"{base}_{a}_rad" for a in ("phi", "theta", "psi")]
        else:
            cols += [f"{key}_{c}" for c in _SUFFIX[n]]
    return cols


def _write(path: Path, header: list, blocks, fmt="%.9g") -> int:
    """Write ``header`` and the rows of each (n, k) float block (formats ``fmt``, one or one per
    column) or list of rows; returns the rows written."""
    n = 0
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for b in blocks:
            if isinstance(b, np.ndarray):
                np.savetxt(f, b, delimiter=",", fmt=fmt)
                n += b.shape[0]
            else:
                w.writerows(b)
                n += len(b)
    return n


def _formats(dt: np.dtype) -> list:
    """savetxt formats of the flattened fields (exact integers, float32 to 9 and float64 to 17
    significant digits), after t_s, stamp_us, sysid, compid."""
    out = ["%.10g", "%d", "%d", "%d"]
    for name in dt.names:
        sub = dt[name].base
        f = "%d" if sub.kind in "iu" else ("%.9g" if sub.itemsize == 4 else "%.17g")
        out += [f] * (dt[name].shape[0] if dt[name].shape else 1)
    return out


def _flat_columns(dt: np.dtype) -> list:
    cols = []
    for name in dt.names:
        sub = dt[name]
        if sub.kind == "S":
            cols.append(name)
        elif sub.shape:
            cols += [f"{name}_{i}" for i in range(1, sub.shape[0] + 1)]
        else:
            cols.append(name)
    return cols


def _generic_rows(m, lo, hi):
    """Rows lo..hi of a message type as lists (text fields decoded)."""
    d = m.data[lo:hi]
    texts = [n for n in d.dtype.names if d.dtype[n].kind == "S"]
    if not texts:
        parts = [m.t_s[lo:hi, None], m.stamp_us[lo:hi, None].astype(float), m.sysid[lo:hi, None].astype(float),
                 m.compid[lo:hi, None].astype(float)]
        for name in d.dtype.names:
            v = d[name].astype(float)
            parts.append(v if v.ndim == 2 else v[:, None])
        return np.hstack(parts)
    rows = []
    for k in range(hi - lo):
        r = [f"{m.t_s[lo + k]:.10g}", int(m.stamp_us[lo + k]), int(m.sysid[lo + k]), int(m.compid[lo + k])]
        for name in d.dtype.names:
            v = d[name][k]
            if d.dtype[name].kind == "S":
                r.append(bytes(v).decode("ascii", errors="replace"))
            elif np.ndim(v):
                r += [f"{x:.9g}" if d.dtype[name].base.kind == "f" else int(x) for x in np.asarray(v)]
            else:
                r.append(f"{float(v):.9g}" if d.dtype[name].kind == "f" else int(v))
        rows.append(r)
    return rows


def export_csv(tl: TlogData, out_dir) -> dict:
    """Write the CSV files for the decoded log ``tl`` (read with ``types=None``) into ``out_dir``.

    Returns
    -------
    dict file name -> rows written
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for name, m in sorted(tl.messages.items()):
        if not len(m):
            continue
        if name == "DEBUG_FLOAT_ARRAY":
            fcs = m.select(m.data["name"] == DEBUG_NAME)
            if len(fcs):
                cols = debug_columns()
                width = len(cols)

                def blocks(fcs=fcs, width=width):
                    for lo in range(0, len(fcs), _BLOCK):
                        hi = min(lo + _BLOCK, len(fcs))
                        tu = fcs.data["time_usec"][lo:hi].astype(np.float64)
                        yield np.hstack([tu[:, None] * 1e-6, tu[:, None],
                                         fcs.data["data"][lo:hi, :width].astype(np.float64)])
                written["fcs_debug.csv"] = _write(out / "fcs_debug.csv", ["t_s", "time_usec"] + cols, blocks(),
                                                  ["%.10g", "%d"] + ["%.9g"] * width)
            other = m.select(m.data["name"] != DEBUG_NAME)
            if len(other):
                written["debug_float_array_other.csv"] = _write(
                    out / "debug_float_array_other.csv", ["t_s", "stamp_us", "sysid", "compid"]
                    + _flat_columns(other.data.dtype), (_generic_rows(other, lo, min(lo + _BLOCK, len(other)))
                                                        for lo in range(0, len(other), _BLOCK)))   # has text: rows
            continue
        if name == "STATUSTEXT":
            ev = statustexts(tl)
            written["statustext.csv"] = _write(out / "statustext.csv", ["t_s", "severity", "sysid", "text"],
                                               [[[f"{e['t_s']:.10g}", e["severity"], e["sysid"], e["text"]]
                                                 for e in ev]])
            continue
        if name == "HIL_STATE_QUATERNION":
            def tblocks(m=m):
                for lo in range(0, len(m), _BLOCK):
                    hi = min(lo + _BLOCK, len(m))
                    d = m.data[lo:hi]
                    tv = truth_values(d)
                    yield np.column_stack([d["time_usec"] * 1e-6, tv["euler_rad"], tv["rates_rad_s"],
                                           tv["position_ned_m"], tv["velocity_ned_m_s"]])
            written["truth.csv"] = _write(out / "truth.csv", [
                "t_s", "phi_rad", "theta_rad", "psi_rad", "p_rad_s", "q_rad_s", "r_rad_s", "x_ned_m", "y_ned_m",
                "z_ned_m", "vx_ned_m_s", "vy_ned_m_s", "vz_ned_m_s"], tblocks(), ["%.10g"] + ["%.9g"] * 12)
            continue
        fname = FILE_NAMES.get(name, name.lower() + ".csv")
        written[fname] = _write(out / fname, ["t_s", "stamp_us", "sysid", "compid"] + _flat_columns(m.data.dtype),
                                (_generic_rows(m, lo, min(lo + _BLOCK, len(m))) for lo in range(0, len(m), _BLOCK)),
                                _formats(m.data.dtype))
    return written
