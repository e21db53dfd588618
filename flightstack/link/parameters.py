"""The MAVLink parameter microservice for the controller's gains (part of issue 4).

The parameters are views into the running controller's :class:`ControllerParams` arrays, so a
PARAM_SET changes the gain the next control tick uses; nothing else holds a copy. Names are
upper case, at most 16 characters; channels p, q, r, T for the inner loop. Ranges and units are
those of the controller file's schema (``flightstack.params.CONTROLLER_SCHEMA``). The set and its
order are fixed while running. ``CTRL_TYPE`` (0 NDI-SMC/SMDO, 1 INDI-SMC/SMDO, 2 INDI) is read-only
in flight: switching the law while armed is refused.

Refused, with the value in force echoed and a STATUSTEXT saying why: an unknown name, a wrong
type, NaN, infinity, an out-of-range value, a locked parameter.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import CONTROLLER_SCHEMA
from .mavio import mavlink

__all__ = ["Parameter", "ParameterTable"]

_CH = ("P", "Q", "R", "T")


@dataclass
class Parameter:
    name: str
    array: np.ndarray | None       # the live array (None: read-only constant)
    index: int
    lo: float
    hi: float
    unit: str
    doc: str
    value: float = 0.0             # for read-only entries
    locked_in_flight: bool = False

    def get(self) -> float:
        return float(self.array[self.index]) if self.array is not None else self.value


class ParameterTable:
    """The gains of one controller as MAVLink parameters.

    Parameters
    ----------
    params : ControllerParams of the running controller (its arrays are written in place)
    """

    def __init__(self, params):
        il, ol = CONTROLLER_SCHEMA["inner_loop"], CONTROLLER_SCHEMA["outer_loop"]
        rows = []

        def vec(prefix, arr, spec, doc, lo=None):
            for i in range(arr.size):
                rows.append(Parameter(f"{prefix}_{_CH[i]}", arr, i, spec.lo if lo is None else lo, spec.hi,
                                      spec.unit, f"{doc}, channel {_CH[i].lower()}"))

        vec("KC", params.k_c, il["k_c"], "K_c of Eq. (3)")
        vec("KSIG", params.k_sigma, il["k_sigma"], "K_sigma of Eqs. (10), (19)")
        vec("KS", params.k_s, il["k_s"], "SMDO switching gain K_s")
        vec("TAU", params.tau_s, il["tau_s"], "SMDO low-pass time constant", lo=params.dt)
        for i, ax in enumerate(("ROLL", "PITCH", "YAW")):
            rows.append(Parameter(f"KATT_{ax}", params.k_att, i, ol["k_att"].lo, ol["k_att"].hi, ol["k_att"].unit,
                                  f"attitude NDI gain K_att, {ax.lower()}"))
        rows.append(Parameter("KP_H", params.k_height, 0, ol["k_p"].lo, ol["k_p"].hi, ol["k_p"].unit, "height loop K_p"))
        rows.append(Parameter("KD_H", params.k_height, 1, ol["k_d"].lo, ol["k_d"].hi, ol["k_d"].unit, "height loop K_d"))
        rows.append(Parameter("CTRL_TYPE", None, 0, 0, 2, "", "inner-loop law: 0 NDI-SMC, 1 INDI-SMC, 2 INDI",
                              value=float(params.law), locked_in_flight=True))
        assert all(len(r.name) <= 16 and r.name.isupper() for r in rows)
        self.rows = rows
        self.by_name = {r.name: i for i, r in enumerate(rows)}

    def __len__(self) -> int:
        return len(self.rows)

    def value_message(self, index: int):
        r = self.rows[index]
        ptype = mavlink.MAV_PARAM_TYPE_INT32 if r.array is None else mavlink.MAV_PARAM_TYPE_REAL32
        return mavlink.MAVLink_param_value_message(r.name.encode(), r.get(), ptype, len(self.rows), index)

    def set(self, name: str, value: float, param_type: int, armed: bool):
        """Apply a PARAM_SET; returns (index or None, refusal reason or None)."""
        i = self.by_name.get(name)
        if i is None:
            return None, f"param {name}: unknown name"
        r = self.rows[i]
        expected = mavlink.MAV_PARAM_TYPE_INT32 if r.array is None else mavlink.MAV_PARAM_TYPE_REAL32
        if param_type != expected:
            return i, f"param {name}: wrong type {param_type}, expected {expected}"
        if not math.isfinite(value):
            return i, f"param {name}: not a finite number"
        if r.locked_in_flight and armed:
            return i, f"param {name}: locked while armed"
        if (r.lo is not None and value < r.lo) or (r.hi is not None and value > r.hi):
            return i, f"param {name}: {value:g} outside [{r.lo:g}, {r.hi:g}]"
        if r.array is None:
            return i, f"param {name}: read-only"
        r.array[r.index] = value
        return i, None
