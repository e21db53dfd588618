"""The small services of a ground-station link: the mission protocol of a vehicle without
missions (``flightstack.gcs.missions``), TIMESYNC (``tc1`` the flight time in ns, ``ts1``
mirrored) and PING."""
from __future__ import annotations

from flightstack.gcs.missions import mission_answer
from flightstack.mavlink.protocol import mavlink

__all__ = ["SmallServices"]


class SmallServices:
    """One ground-station link's mission, TIMESYNC and PING answers, counted.

    Parameters
    ----------
    link : ``flightstack.mavlink.udp.MavUdp`` of the ground-station link: the answers go there
    events : ``flightstack.vehicle.FlightEvents``: a refused mission message is said (rate-limited)

    Attributes
    ----------
    timesyncs : TIMESYNC requests answered; missions_refused : mission messages refused
    """

    def __init__(self, link, events):
        self.link, self.events = link, events
        self.timesyncs = 0
        self.missions_refused = 0

    def mission(self, m, t_s: float) -> None:
        """A mission-protocol message ``m`` addressed to this vehicle, at flight time ``t_s`` (s):
        answered (``mission_answer``); a refusal counted and said."""
        answer, why = mission_answer(m)
        self.link.send(answer)
        if why:
            self.missions_refused += 1
            self.events.refuse(why, t_s)

    def time_and_ping(self, m, t_s: float) -> None:
        """TIMESYNC or PING ``m`` at flight time ``t_s`` (s): a request answered (TIMESYNC with
        ``tc1`` = ``t_s`` in ns; PING to all systems echoed to its sender)."""
        if m.get_type() == "TIMESYNC":
            if m.tc1 == 0:                                     # a request (a reply has our time in tc1)
                self.timesyncs += 1
                self.link.send(mavlink.MAVLink_timesync_message(int(round(t_s * 1e9)), m.ts1))
        elif m.target_system == 0:                             # PING: a request to all
            self.link.send(mavlink.MAVLink_ping_message(m.time_usec, m.seq, m.get_srcSystem(),
                                                        m.get_srcComponent()))
