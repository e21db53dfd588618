"""A flight stack built in this process, with two local UDP sockets standing in for the plant and
the ground station: no plant process, no flight. The tests feed it pymavlink messages and read
what it answers.

Waiting is on the sockets only (``select`` with a generous failure timeout): a datagram sent on
the loopback is waited for with the receiving endpoint's ``wait`` before the stack handles it,
and what the stack sent is read up to a *barrier*, a marker the test makes the same endpoint send
last (datagrams from one socket to another arrive in order), so that "nothing else was sent" is
a fact and not a guess about timing.
"""
from __future__ import annotations

import select
import socket

from flightstack.process import FlightStack
from flightstack.mavlink.protocol import mavlink

__all__ = ["TIMEOUT_S", "InProcessVehicle", "udp_socket", "read_until_barrier", "pack", "of_type", "acks", "texts",
           "said"]

TIMEOUT_S = 10.0            # a failure timeout only: every wait ends as soon as the datagram is there
GCS_SYSTEM, GCS_COMPONENT = 255, 190
PLANT_SYSTEM = 100


def udp_socket() -> socket.socket:
    """A UDP socket bound to a free loopback port."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    s.bind(("127.0.0.1", 0))
    return s


def pack(mav, *msgs) -> bytes:
    """``msgs`` packed by pymavlink as the sender ``mav`` (one datagram), with its sequence."""
    out = []
    for m in msgs:
        out.append(m.pack(mav))
        mav.seq = (mav.seq + 1) % 256
    return b"".join(out)


_barriers = [0]


def read_until_barrier(sock: socket.socket, link) -> list:
    """Every message ``link`` (a :class:`~flightstack.mavlink.udp.MavUdp`) has sent to ``sock``,
    read up to a marker that ``link`` is made to send now (NAMED_VALUE_INT "BARRIER"), in order."""
    _barriers[0] += 1
    mark = _barriers[0]
    link.send(mavlink.MAVLink_named_value_int_message(0, b"BARRIER", mark))
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    out = []
    while True:
        ready, _, _ = select.select([sock], [], [], TIMEOUT_S)
        assert ready, f"nothing from the stack within {TIMEOUT_S} s"
        data = sock.recv(65536)
        for m in parser.parse_buffer(data) or []:
            if m.get_type() == "NAMED_VALUE_INT" and m.name == "BARRIER" and m.value == mark:
                return out
            out.append(m)


class InProcessVehicle:
    """A :class:`flightstack.process.FlightStack` (lockstep clock) whose plant link and
    ground-station link talk to two local sockets of the test.

    Parameters
    ----------
    log_dir : folder for the stack's logs (``tmp_path``)
    scenario, stack : as ``FlightStack`` takes them; ``flight_gcs`` starts disarmed on the ground
        (``params/flightstack/gcs.yaml``), ``stack="default"`` armed (the scripted flights)
    ground_stations : how many ground stations (a socket and a link each; station 0 unless told)
    """

    def __init__(self, log_dir, scenario: str = "flight_gcs", stack: str | None = None, ground_stations: int = 1):
        self.plant = udp_socket()
        self.gcs_socks = [udp_socket() for _ in range(ground_stations)]
        self.gcs_sock = self.gcs_socks[0]
        self.fs = FlightStack(scenario, None, stack, self.plant.getsockname(), log_dir,
                              gcs=[s.getsockname() for s in self.gcs_socks])
        self.stations = self.fs.gcs.stations
        self.gcs = self.stations[0]
        self.me = mavlink.MAVLink(None, srcSystem=GCS_SYSTEM, srcComponent=GCS_COMPONENT)
        self.sim = mavlink.MAVLink(None, srcSystem=PLANT_SYSTEM, srcComponent=mavlink.MAV_COMP_ID_AUTOPILOT1)
        self.t_s = 0.0

    # ground station -> stack
    def send(self, *msgs, station: int = 0) -> None:
        """``msgs`` from ground station ``station`` in one datagram, handled by one tick of the
        ground-station links."""
        link = self.stations[station].link
        self.gcs_socks[station].sendto(pack(self.me, *msgs), link.address)
        assert link.wait(TIMEOUT_S), "the datagram did not arrive"
        self.fs.gcs.tick(self.t_s)

    def command(self, command: int, *params, station: int = 0) -> list:
        """A COMMAND_LONG to the vehicle (unused params 0 unless given); returns what the stack
        sent that ground station."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(1, mavlink.MAV_COMP_ID_AUTOPILOT1, command, 0, *p),
                  station=station)
        return self.from_gcs_link(station)

    def set_param(self, name: str, value: float, station: int = 0) -> list:
        """A PARAM_SET (REAL32, as every parameter is on the wire); returns what the stack sent
        that ground station (the echo, a refusal's STATUSTEXT)."""
        self.send(mavlink.MAVLink_param_set_message(1, mavlink.MAV_COMP_ID_AUTOPILOT1, name.encode(), float(value),
                                                    mavlink.MAV_PARAM_TYPE_REAL32), station=station)
        return self.from_gcs_link(station)

    def enable_fault_injection(self) -> None:
        """SYS_FAILURE_EN = 1, as a user enables MAV_CMD_INJECT_FAILURE (off by default)."""
        echo = of_type(self.set_param("SYS_FAILURE_EN", 1), "PARAM_VALUE")
        assert [(e.param_id, e.param_value) for e in echo] == [("SYS_FAILURE_EN", 1.0)]

    def from_gcs_link(self, station: int = 0) -> list:
        """What the stack sent ground station ``station`` since the last call."""
        return read_until_barrier(self.gcs_socks[station], self.stations[station].link)

    # plant <-> stack
    def send_from_plant(self, data: bytes) -> None:
        """A datagram from the plant's side (system 100) to the stack's plant link; returns once
        it is waiting there (the test then reads it with the link, as the loop would)."""
        self.plant.sendto(data, self.fs.plant.address)
        assert self.fs.plant.wait(TIMEOUT_S), "the datagram did not arrive"

    def from_plant_link(self) -> list:
        """What the stack sent the plant since the last call."""
        return read_until_barrier(self.plant, self.fs.plant.udp)

    def close(self) -> None:
        self.fs.close()
        self.plant.close()
        for s in self.gcs_socks:
            s.close()


def of_type(msgs, name: str) -> list:
    return [m for m in msgs if m.get_type() == name]


def acks(msgs) -> list:
    """(command, result) of the COMMAND_ACKs in ``msgs``."""
    return [(m.command, m.result) for m in of_type(msgs, "COMMAND_ACK")]


def texts(msgs) -> list:
    return [m.text for m in of_type(msgs, "STATUSTEXT")]


def said(replies) -> list:
    """The STATUSTEXTs in ``replies``, a text sent in chunks (same nonzero ``id``) joined."""
    out, ids = [], []
    for m in of_type(replies, "STATUSTEXT"):
        if m.id and ids and ids[-1] == m.id:
            out[-1] += m.text
        else:
            out.append(m.text)
            ids.append(m.id)
    return out
