"""Read a flight stack's ``.tlog`` into a :class:`tools.history.History` (the same schema as the
in-process runner's), so that ``tools.metrics`` and ``tools.figures`` serve both.

Built on the one tlog reader (:func:`flightstack.mavlink.tlog.read_tlog`) and the one decoding of the
stack's records (``tools.flightlog``): rows are the stack's ticks (its DEBUG_FLOAT_ARRAY "FCS"
records: controller internals, commands, estimates, mode); the truth (HIL_STATE_QUATERNION, from
the plant) is matched to them by ``time_usec``. A damaged log is read past the damage, a
truncated one up to it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from flightstack.mavlink.fcs import DEBUG_LAYOUT

from tools.flightlog import fcs_columns, fcs_records, statustexts, truth_at
from tools.history import History
from flightstack.mavlink.tlog import TlogError, read_tlog

__all__ = ["read_stack_tlog"]

_TYPES = frozenset({"DEBUG_FLOAT_ARRAY", "HIL_STATE_QUATERNION", "STATUSTEXT"})
_SCALARS = ("thrust_c", "height_c_m", "mode")     # (n,) in the History; the other fields stay (n, k)


def read_stack_tlog(path: str | Path, meta: dict | None = None) -> History:
    """History of a flight from the stack's tlog.

    Parameters
    ----------
    path : the ``flightstack.tlog``; an empty file, or one without a valid record, gives a
        History without rows
    meta : metadata to attach (controller, ks, control_rate_hz, ... as the in-process runner's);
        ``statustext`` (the STATUSTEXT texts, one a record) is added unless given

    Raises
    ------
    flightstack.mavlink.tlog.TlogError : the file is missing or cannot be read
    """
    try:
        tl = read_tlog(path, _TYPES)
    except TlogError:
        if not Path(path).is_file():
            raise
        tl = None                                  # empty or not a tlog: no ticks
    dbg = fcs_records(tl) if tl is not None else None
    if dbg is not None:
        t_us, cols = fcs_columns(dbg)
    else:
        t_us = np.zeros(0, np.int64)
        cols = {key: np.zeros((0, sl.stop - sl.start)) for key, sl in DEBUG_LAYOUT.items()}
    data = {"t_s": t_us * 1e-6}
    for key, v in cols.items():
        v = v.astype(np.float64)
        data[key] = v[:, 0] if key in _SCALARS else v
    data.update(truth_at(tl.get("HIL_STATE_QUATERNION") if tl is not None else None, t_us))
    meta = dict(meta or {})
    meta.setdefault("statustext", [e["text"] for e in statustexts(tl, join=False)] if tl is not None else [])
    return History(data=data, meta=meta)
