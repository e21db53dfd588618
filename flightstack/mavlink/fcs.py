"""The FCS record: the flight stack's internals of every tick, as DEBUG_FLOAT_ARRAY (350), name
"FCS", array_id 1, ``time_usec`` the tick's IMU sample time. Written to the stack's tlog every
tick; sent to a ground station that asks for message 350 (``flightstack.gcs.link``).

The record is one ordered list of names, :data:`DEBUG_ORDER`: the stack's own fields
(:data:`STACK_FIELDS`, with their sizes) and controller outputs copied as they are (sizes from
``flightstack.control.controller.OUTPUT_FIELDS``). Every offset (:data:`DEBUG_LAYOUT`) follows
from that order; the order is the one on the wire and in the tlog.
"""
from __future__ import annotations

import numpy as np

from flightstack.control.setpoints import SP_EULER, SP_HEIGHT
from flightstack.control.controller import OUTPUT_FIELDS
from flightstack.estimation.measurement import MEAS_EULER, MEAS_HEIGHT, MEAS_HEIGHT_RATE
from flightstack.mavlink.protocol import layout
from flightstack.mavlink.protocol import mavlink

__all__ = ["DEBUG_NAME", "STACK_FIELDS", "DEBUG_ORDER", "DEBUG_LAYOUT", "DEBUG_SIZE", "FcsRecord"]

DEBUG_NAME = b"FCS"
#: the stack's own fields: name -> (size, unit, description); channels p, q, r, T/m for 4-vectors
STACK_FIELDS = {
    "euler_c_rad": (3, "rad", "attitude command phi_c, theta_c, psi_c (the tick's setpoint)"),
    "height_c_m": (1, "m", "height command h_c (the tick's setpoint)"),
    "mode": (1, "", "flight mode (flightstack.modes)"),
    "euler_est_rad": (3, "rad", "estimated Euler angles phi, theta, psi"),
    "height_est_m": (1, "m", "estimated height h (up)"),
    "height_rate_est_m_s": (1, "m/s", "estimated climb rate"),
    "w_cmd": (4, "rad/s", "rotor-speed commands sent to the plant: the controller's, the held speeds, or idle"),
    "esc_fresh": (1, "", "1: the tick's rotor speeds are ESC telemetry, 0: the actuator model"),
    "mocap_age_s": (1, "s", "age of the newest mocap pose (at most 1e6)"),
}
#: the record's fields in their order on the wire and in the tlog: a name of STACK_FIELDS is the
#: stack's own field, any other the controller output of that name (OUTPUT_FIELDS)
DEBUG_ORDER = ("sigma", "s", "nu_eq", "omega_dot0", "u0", "du", "omega_c", "thrust_c", "euler_c_rad", "height_c_m",
               "mode", "u", "euler_est_rad", "height_est_m", "height_rate_est_m_s", "w_cmd", "u_smc", "saturated",
               "esc_fresh", "mocap_age_s")


def _size(name: str) -> int:
    if name in STACK_FIELDS:
        return STACK_FIELDS[name][0]
    sl = OUTPUT_FIELDS[name].columns
    return sl.stop - sl.start


def _layout() -> dict:
    out, at = {}, 0
    for name in DEBUG_ORDER:
        out[name] = slice(at, at + _size(name))
        at = out[name].stop
    return out


#: name -> slice in the DEBUG_FLOAT_ARRAY data
DEBUG_LAYOUT = _layout()
DEBUG_SIZE = sum(_size(n) for n in DEBUG_ORDER)
_WIRE = layout(mavlink.MAVLink_debug_float_array_message)
_TIME = _WIRE.index["time_usec"].start
_CONTROLLER_PART = [n for n in DEBUG_ORDER if n not in STACK_FIELDS]
#: record data indices <- controller output indices, copied with one fancy-index assignment a tick
_COPY_TO = np.concatenate([np.arange(DEBUG_LAYOUT[n].start, DEBUG_LAYOUT[n].stop) for n in _CONTROLLER_PART])
_COPY_FROM = np.concatenate([np.arange(OUTPUT_FIELDS[n].columns.start, OUTPUT_FIELDS[n].columns.stop)
                             for n in _CONTROLLER_PART])
assert DEBUG_SIZE <= _WIRE.index["data"].stop - _WIRE.index["data"].start


class FcsRecord:
    """The FCS record of the last tick, as DEBUG_FLOAT_ARRAY wire values (:attr:`values`, for
    ``Codec.encode_array`` with :attr:`wire`); :attr:`data` is its float array, laid out as
    :data:`DEBUG_LAYOUT`."""

    wire = _WIRE

    def __init__(self):
        self.values = np.zeros(_WIRE.n_values)
        self.values[_WIRE.index["array_id"]] = 1
        name = _WIRE.index["name"]
        self.values[name.start:name.start + len(DEBUG_NAME)] = list(DEBUG_NAME)
        self.data = self.values[_WIRE.index["data"]]
        L = DEBUG_LAYOUT
        self._euler_c, self._height_c, self._mode = L["euler_c_rad"], L["height_c_m"], L["mode"]
        self._euler, self._height, self._height_rate = L["euler_est_rad"], L["height_est_m"], L["height_rate_est_m_s"]
        self._w_cmd, self._esc_fresh, self._mocap_age = L["w_cmd"], L["esc_fresh"], L["mocap_age_s"]

    @property
    def time_usec(self) -> int:
        """The tick's IMU sample time, us."""
        return int(self.values[_TIME])

    def fill(self, time_us, output, setpoint, mode, meas, w_cmd, esc_fresh, mocap_age_s) -> None:
        """The tick's record: ``output`` the controller's output vector (OUTPUT_FIELDS),
        ``setpoint`` (``flightstack.control.setpoints``), ``meas`` the measurement vector
        (MEAS_*), ``w_cmd`` (4,) rad/s as sent, ``mocap_age_s`` (inf: none yet)."""
        d = self.data
        d[_COPY_TO] = output[_COPY_FROM]
        d[self._euler_c] = setpoint[SP_EULER]
        d[self._height_c] = setpoint[SP_HEIGHT]
        d[self._mode] = mode
        d[self._euler] = meas[MEAS_EULER]
        d[self._height] = meas[MEAS_HEIGHT]
        d[self._height_rate] = meas[MEAS_HEIGHT_RATE]
        d[self._w_cmd] = w_cmd
        d[self._esc_fresh] = 1.0 if esc_fresh else 0.0
        d[self._mocap_age] = min(mocap_age_s, 1e6)
        self.values[_TIME] = time_us

    def message(self):
        """The record as a pymavlink message (for a ground station)."""
        return mavlink.MAVLink_debug_float_array_message(self.time_usec, DEBUG_NAME, 1, self.data.tolist())
