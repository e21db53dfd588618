"""The estimator's aiding sensors beside the IMU and the mocap: which plant-link messages aid
the INS, and how each is read.

:data:`AIDS` maps a MAVLink message type to its reader ``(ins, msg) -> bool`` (True: the INS
took it). The plant link (``flightstack.plant_link``) queues every message of these types for
the tick, and the tick (``flightstack.flight_loop``) hands each to its reader after the mocap
corrections. A new aiding sensor: its reader and its entry here.

- DISTANCE_SENSOR facing down (MAV_SENSOR_ROTATION_PITCH_270; the Bebop 2's sonar,
  ``sitl.sensors.sonar``): a range within ``[min_distance, max_distance]`` (cm) becomes the
  height ``range cos(tilt)`` over a flat floor at the sample time ``time_boot_ms`` and corrects
  the INS height while the mocap is lost (``Ins.height_fix``).
"""
from __future__ import annotations

from flightstack.mavlink.protocol import mavlink

__all__ = ["AIDS", "distance_sensor"]

_DOWN = mavlink.MAV_SENSOR_ROTATION_PITCH_270
_CM = 0.01
_MS = 1e-3


def distance_sensor(ins, m) -> bool:
    """A DISTANCE_SENSOR: a downward range (module docstring) to the INS height; False if it
    does not face down, is out of its range or the INS does not take it."""
    if m.orientation != _DOWN or not m.min_distance <= m.current_distance <= m.max_distance:
        return False
    q = ins.q
    cos_tilt = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])
    return ins.height_fix(m.time_boot_ms * _MS, m.current_distance * _CM * cos_tilt)


#: MAVLink type -> reader
AIDS = {"DISTANCE_SENSOR": distance_sensor}
