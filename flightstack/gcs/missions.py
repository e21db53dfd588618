"""The mission protocol of a vehicle without missions: ground stations finish their connect
sequence, and an upload is refused with the reason.

The vehicle stores no mission, fence or rally plan (its MISSION mode flies the scenario's
scripted commands). So, for every ``mission_type``:

- MISSION_REQUEST_LIST (QGroundControl asks at connect) is answered with MISSION_COUNT 0;
- an upload (MISSION_COUNT > 0, or a MISSION_ITEM(_INT) sent unasked) with MISSION_ACK
  MAV_MISSION_UNSUPPORTED and a STATUSTEXT saying why; an empty upload (count 0) and
  MISSION_CLEAR_ALL with MISSION_ACK ACCEPTED: no plan is what the vehicle has;
- MISSION_REQUEST(_INT) of an item with MISSION_ACK MAV_MISSION_INVALID_SEQUENCE: there is none.
"""
from __future__ import annotations

from flightstack.mavlink.protocol import mavlink

__all__ = ["MISSION_IDS", "NO_MISSIONS", "mission_answer"]

MISSION_IDS = frozenset((mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST, mavlink.MAVLINK_MSG_ID_MISSION_COUNT,
                         mavlink.MAVLINK_MSG_ID_MISSION_CLEAR_ALL, mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
                         mavlink.MAVLINK_MSG_ID_MISSION_REQUEST, mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT,
                         mavlink.MAVLINK_MSG_ID_MISSION_ITEM))
NO_MISSIONS = "mission refused: this vehicle stores no missions"


def mission_answer(m) -> tuple:
    """(the answer to mission-protocol message ``m``, the refusal reason or '')."""
    t, kind = m.get_type(), m.mission_type
    to = (m.get_srcSystem(), m.get_srcComponent())
    if t == "MISSION_REQUEST_LIST":
        return mavlink.MAVLink_mission_count_message(*to, 0, kind), ""
    if t in ("MISSION_COUNT", "MISSION_CLEAR_ALL") and getattr(m, "count", 0) == 0:
        return mavlink.MAVLink_mission_ack_message(*to, mavlink.MAV_MISSION_ACCEPTED, kind), ""
    if t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
        return (mavlink.MAVLink_mission_ack_message(*to, mavlink.MAV_MISSION_INVALID_SEQUENCE, kind),
                f"mission item {m.seq} refused: the vehicle has none")
    return mavlink.MAVLink_mission_ack_message(*to, mavlink.MAV_MISSION_UNSUPPORTED, kind), NO_MISSIONS
