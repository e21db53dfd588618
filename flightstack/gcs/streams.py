"""The telemetry streams of one ground-station link: which message is sent how often, and when.

Each streamed message (``flightstack.gcs.telemetry.DEFAULT_RATES_HZ``) has an interval, its
default until MAV_CMD_SET_MESSAGE_INTERVAL changes it (the HEARTBEAT never slower than 1 Hz nor
stopped; none faster than the loop), and the time it is next due; EXTENDED_SYS_STATE and
HOME_POSITION are sent at once, too, when what they report changes. Timed on the stack's clock
(simulated time in lockstep).
"""
from __future__ import annotations

import math

from flightstack.gcs.telemetry import DEFAULT_RATES_HZ, telemetry_message
from flightstack.mavlink.protocol import mavlink

__all__ = ["TelemetryStreams"]

_ON_CHANGE = (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
#: the HEARTBEAT may be made faster, never slower than the MAVLink rate of 1 Hz, nor stopped: a
#: ground station takes a vehicle without one for lost
_HEARTBEAT_MAX_INTERVAL_US = 1e6


def _default_interval_s(mid: int) -> float:
    hz = DEFAULT_RATES_HZ[mid]
    return 1.0 / hz if hz > 0 else math.inf


class TelemetryStreams:
    """The streams of one link.

    Parameters
    ----------
    vehicle : ``flightstack.vehicle.VehicleView``, what the messages report
    store : ``flightstack.parameter_store.ParameterStore`` (``failsafe.mocap_timeout_s``, read live)
    link_stats : the link's ``LinkStats`` (SYS_STATUS reports its refusals)

    Attributes
    ----------
    interval_s : message id -> its interval, s (inf: stopped)
    next_due : message id -> the flight time it is next due, s
    """

    def __init__(self, vehicle, store, link_stats):
        self.vehicle, self.store, self.link_stats = vehicle, store, link_stats
        self.interval_s = {mid: _default_interval_s(mid) for mid in DEFAULT_RATES_HZ}
        self.next_due = {mid: 0.0 for mid in self.interval_s}
        self._sent_state = {mid: None for mid in _ON_CHANGE}     # the state last reported: resent on change

    def set_interval(self, mid: int, us: float, t_s: float) -> tuple[int, str]:
        """MAV_CMD_SET_MESSAGE_INTERVAL of message ``mid`` to ``us`` microseconds (-1: stop, 0: the
        default), from flight time ``t_s``: (MAV_RESULT, the reason of a refusal or '')."""
        if mid not in self.interval_s:
            return mavlink.MAV_RESULT_DENIED, f"SET_MESSAGE_INTERVAL refused: message {mid} not streamed"
        if mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT and (us == -1 or us > _HEARTBEAT_MAX_INTERVAL_US):
            return mavlink.MAV_RESULT_DENIED, "SET_MESSAGE_INTERVAL refused: HEARTBEAT stays at 1 Hz or faster"
        if us == -1:
            self.interval_s[mid] = math.inf                   # stop the stream
        elif us == 0:
            self.interval_s[mid] = _default_interval_s(mid)
        elif us > 0:
            self.interval_s[mid] = max(us * 1e-6, self.vehicle.period_s)   # at most the loop rate
        else:
            return mavlink.MAV_RESULT_DENIED, f"SET_MESSAGE_INTERVAL refused: {us:g} us (-1 stop, 0 default)"
        self.next_due[mid] = t_s
        return mavlink.MAV_RESULT_ACCEPTED, ""

    def message(self, mid: int, t_s: float):
        """Streamed message ``mid`` now (None: HOME_POSITION before the first fix); a message
        sent on change remembers what it reported."""
        msg = telemetry_message(self.vehicle, mid, t_s, self.store.settings["failsafe"]["mocap_timeout_s"],
                                self.link_stats.refused())
        if mid in self._sent_state and msg is not None:
            self._sent_state[mid] = self._state(mid)
        return msg

    def _state(self, mid: int):
        """What EXTENDED_SYS_STATE and HOME_POSITION report, to see a change."""
        v = self.vehicle
        return v.landed_state if mid == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE else v.home_count

    def due(self, t_s: float) -> list:
        """The messages due at flight time ``t_s`` (the landed state and home also at once when
        they change), their next times set."""
        next_due, interval = self.next_due, self.interval_s
        for mid, sent in self._sent_state.items():
            if sent != self._state(mid) and interval[mid] < math.inf:
                next_due[mid] = t_s
        msgs = []
        for mid, t in next_due.items():
            if t_s + 1e-6 < t:                                 # stamps are whole us
                continue
            next_due[mid] = t + interval[mid] if t_s - t < interval[mid] else t_s + interval[mid]
            if interval[mid] < math.inf:
                msg = self.message(mid, t_s)
                if msg is not None:
                    msgs.append(msg)
        return msgs
