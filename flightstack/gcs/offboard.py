"""Offboard setpoints from a ground station, as the modes take them.

SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED with a position (type_mask bits 0-2 clear;
velocity bits 3-5 clear: velocity feed-forward; bit 10 clear: yaw) and SET_ATTITUDE_TARGET with
an attitude (bit 7 clear) and, unless bit 6 is set, ``thrust`` in [0, 1] read as a climb-rate
stick: 0.5 holds the height, 0 and 1 descend and climb at ``position_control.max_climb_m_s``.
Anything else is refused and counted; so are a position target outside the fence and an attitude
target tilted beyond ``offboard.max_tilt_deg`` (``flightstack.modes``), which are said too.
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.frames import quat_to_euler
from flightstack.mavlink.protocol import mavlink

__all__ = ["OFFBOARD_IDS", "OffboardIntake"]

OFFBOARD_IDS = frozenset((mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
                          mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET))


class OffboardIntake:
    """One ground-station link's offboard setpoints: read, checked, given to the modes, counted.

    Parameters
    ----------
    modes : ``flightstack.modes.Modes`` (``position_target``, ``attitude_target``)
    store : ``flightstack.parameter_store.ParameterStore``, the settings in force (read live)
    events : ``flightstack.vehicle.FlightEvents``: a target beyond a limit is said (rate-limited)

    Attributes
    ----------
    setpoints : targets followed; refused : targets refused (malformed, or beyond a limit)
    """

    def __init__(self, modes, store, events):
        self.modes, self.store, self.events = modes, store, events
        self.setpoints = 0
        self.refused = 0

    def handle(self, m, t_s: float) -> None:
        """SET_POSITION_TARGET_LOCAL_NED or SET_ATTITUDE_TARGET ``m`` addressed to this vehicle, at
        flight time ``t_s`` (s) (module docstring): NED position (m), velocity (m/s), yaw (rad);
        attitude quaternion body to NED."""
        modes = self.modes
        if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            mask = m.type_mask
            if m.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED or mask & 0b111:
                self.refused += 1                        # needs a position in LOCAL_NED
                return
            p = (m.x, m.y, m.z)
            v = (0.0, 0.0, 0.0) if mask & 0b111000 else (m.vx, m.vy, m.vz)
            yaw = math.nan if mask & 1024 else m.yaw
            if not all(math.isfinite(x) for x in p + v):
                self.refused += 1
                return
            ok, why = modes.position_target(p, v, yaw)
        else:
            use_thrust = not m.type_mask & 64
            if m.type_mask & 128 or not all(map(math.isfinite, m.q)) or (use_thrust and not math.isfinite(m.thrust)) \
                    or abs(math.sqrt(sum(c * c for c in m.q)) - 1.0) > 0.01:
                self.refused += 1                        # needs a finite unit quaternion
                return
            euler = np.empty(3)
            quat_to_euler(np.array(m.q, dtype=float), euler)
            climb = 0.0 if not use_thrust else \
                (min(max(m.thrust, 0.0), 1.0) - 0.5) * 2.0 * self.store.settings["position_control"]["max_climb_m_s"]
            ok, why = modes.attitude_target(euler, climb)
        if not ok:
            self.refused += 1                            # beyond a limit: not followed, said (rate-limited)
            self.events.refuse(why, t_s)
            return
        self.setpoints += 1
