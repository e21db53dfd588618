"""Read a flight stack's ``.tlog`` into a :class:`tools.history.History` (the same schema as the
in-process runner's), so that ``tools.metrics`` and ``tools.figures`` serve both.

Sources in the log (see ``flightstack.link.telemetry``): the stack's DEBUG_FLOAT_ARRAY "FCS"
(controller internals, commands, estimates, mode), HIL_STATE_QUATERNION (truth, from the plant),
HIL_ACTUATOR_CONTROLS. Rows are the stack's ticks (one FCS record each); truth is taken from the
HIL_STATE_QUATERNION with the same ``time_usec``. A truncated or damaged log is read up to the
damage.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pymavlink import mavutil

from flightstack.link.telemetry import DEBUG_LAYOUT, DEBUG_NAME, latlon_to_ned
from sitl.vehicle import quat_to_euler

from .history import History

__all__ = ["read_stack_tlog"]


def read_stack_tlog(path: str | Path, meta: dict | None = None) -> History:
    """History of a flight from the stack's tlog.

    Parameters
    ----------
    path : the ``flightstack.tlog``
    meta : metadata to attach (controller, ks, control_rate_hz, ... as the in-process runner's)
    """
    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega", robust_parsing=True)
    fcs, truth, statustext = [], {}, []
    name = DEBUG_NAME.decode()
    while True:
        try:
            m = conn.recv_match()
        except Exception:        # damaged tail
            break
        if m is None:
            break
        t = m.get_type()
        if t == "DEBUG_FLOAT_ARRAY" and m.name == name:
            fcs.append((m.time_usec, list(m.data)))
        elif t == "HIL_STATE_QUATERNION":
            truth[m.time_usec] = m
        elif t == "STATUSTEXT":
            statustext.append(m.text)
    conn.close()
    n = len(fcs)
    t_us = np.array([f[0] for f in fcs], dtype=np.int64)
    d = np.array([f[1] for f in fcs]) if n else np.zeros((0, 58))
    data = {"t_s": t_us * 1e-6}
    for key, sl in DEBUG_LAYOUT.items():
        v = d[:, sl]
        data[key] = v[:, 0] if v.shape[1] == 1 and key in ("thrust_c", "height_c_m", "mode") else v
    pos = np.full((n, 3), np.nan)
    eul = np.full((n, 3), np.nan)
    rates = np.full((n, 3), np.nan)
    vel = np.full((n, 3), np.nan)
    for i, tu in enumerate(t_us):
        m = truth.get(int(tu))
        if m is None:
            continue
        x, y = latlon_to_ned(m.lat, m.lon)
        pos[i] = (x, y, -m.alt * 1e-3)
        quat_to_euler(np.asarray(m.attitude_quaternion, dtype=float), eul[i])
        rates[i] = (m.rollspeed, m.pitchspeed, m.yawspeed)
        vel[i] = (m.vx * 0.01, m.vy * 0.01, m.vz * 0.01)
    data.update(position_ned_m=pos, euler_rad=eul, rates_rad_s=rates, velocity_ned_m_s=vel)
    meta = dict(meta or {})
    meta.setdefault("statustext", statustext)
    return History(data=data, meta=meta)
