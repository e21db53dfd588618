"""A minimal pymavlink ground station on a UDP port, for the tests that fly the SITL vehicle."""
from __future__ import annotations

import socket
import time

import yaml

from flightstack.config import load_scenario
from flightstack.link.mavio import mavlink
from sitl.launch import fly_mavlink, free_udp_port


class GroundStation:
    """Listens on a free port (the stack's ``--gcs`` peer); a short copy of ``scenario`` to fly.

    ``key``: 32-byte MAVLink 2 signing key; then every message sent is signed.
    """

    def __init__(self, tmp_path, scenario="flight_nofault", duration_s=6.0, key=None):
        data = yaml.safe_load(load_scenario(scenario).path.read_text())
        data["scenario"]["duration_s"] = duration_s
        self.scenario = tmp_path / f"{scenario}_gcs.yaml"
        self.scenario.write_text(yaml.safe_dump(data))
        self.port = free_udp_port()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)   # full-rate streams
        self.sock.bind(("127.0.0.1", self.port))
        self.sock.setblocking(False)
        self.me = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rx = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rx.robust_parsing = True
        if key is not None:
            for m in (self.me, self.rx):
                m.signing.secret_key = key
            self.me.signing.sign_outgoing = True
            self.me.signing.link_id = 7
            # the signing clock, as mavutil's setup_signing sets it: 10 us units since 2015-01-01
            self.me.signing.timestamp = int((time.time() - 1420070400) * 1e5)
        self.addr = None            # the stack's ground-station endpoint, learnt from its packets

    def received(self) -> list:
        """Every message that has arrived since the last call."""
        out = []
        while True:
            try:
                data, self.addr = self.sock.recvfrom(65536)
            except BlockingIOError:
                return out
            out.extend(m for m in (self.rx.parse_buffer(data) or []) if m.get_type() != "BAD_DATA")

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.me), self.addr)
        self.me.seq = (self.me.seq + 1) % 256

    def command(self, command: int, *params) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(1, 1, command, 0, *p))

    def fly(self, out_dir, poll, **kw):
        return fly_mavlink(str(self.scenario), out_dir, timeout_s=kw.pop("timeout_s", 180),
                           gcs=f"127.0.0.1:{self.port}", while_flying=poll, **kw)
