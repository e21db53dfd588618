"""A minimal pymavlink ground station on a UDP port, for the tests that fly the SITL vehicle."""
from __future__ import annotations

import socket
import time

from flightstack.mavlink.protocol import mavlink
from sitl.launcher import fly_mavlink
from support import scenario_copy


class GroundStation:
    """Listens on a port of its own (the stack's ``--gcs`` peer) and keeps what the vehicle said.

    Parameters
    ----------
    tmp_path : folder for the scenario copy
    scenario, duration_s : the shipped scenario to fly, and how long
    key : 32-byte MAVLink 2 signing key; then every message sent is signed
    host : the address it listens on (127.0.0.2: a host of its own on the loopback)

    After each :meth:`update`: ``new`` (the messages that came with it), ``last`` (type -> the
    newest message), ``counts`` (type -> number), ``acks`` ((command, result), in order),
    ``texts`` (STATUSTEXT), ``params`` (name -> value), ``param_count``, ``t_ms`` (the newest
    ``time_boot_ms`` of LOCAL_POSITION_NED or ATTITUDE: the vehicle's flight time).
    """

    def __init__(self, tmp_path, scenario="flight_nofault", duration_s=6.0, key=None, host="127.0.0.1"):
        self.scenario = scenario_copy(tmp_path, scenario, duration_s)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)   # full-rate streams
        self.sock.bind((host, 0))
        self.host = host
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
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
        self.new, self.last, self.counts = [], {}, {}
        self.acks, self.texts, self.params = [], [], {}
        self.param_count = None
        self.t_ms = 0

    def received(self) -> list:
        """Every message that has arrived since the last call."""
        out = []
        while True:
            try:
                data, self.addr = self.sock.recvfrom(65536)
            except BlockingIOError:
                return out
            out.extend(m for m in (self.rx.parse_buffer(data) or []) if m.get_type() != "BAD_DATA")

    def update(self) -> list:
        """Read what arrived and keep it (see the class docstring); returns the new messages."""
        self.new = self.received()
        for m in self.new:
            t = m.get_type()
            self.last[t] = m
            self.counts[t] = self.counts.get(t, 0) + 1
            if t == "COMMAND_ACK":
                self.acks.append((m.command, m.result))
            elif t == "STATUSTEXT":
                self.texts.append(m.text)
            elif t == "PARAM_VALUE":
                self.params[m.param_id] = m.param_value
                self.param_count = m.param_count
            elif t in ("LOCAL_POSITION_NED", "ATTITUDE"):
                self.t_ms = max(self.t_ms, m.time_boot_ms)
        return self.new

    @property
    def armed(self) -> bool:
        hb = self.last.get("HEARTBEAT")
        return hb is not None and bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self):
        hb = self.last.get("HEARTBEAT")
        return None if hb is None else hb.custom_mode

    def pack(self, msg) -> bytes:
        """``msg`` as this ground station sends it; signed, with a timestamp at least the newest
        it has heard from the vehicle, as one pymavlink connection signs."""
        if self.me.signing.sign_outgoing:
            self.me.signing.timestamp = max(self.me.signing.timestamp, self.rx.signing.timestamp)
        return msg.pack(self.me)

    def send(self, msg) -> None:
        self.sock.sendto(self.pack(msg), self.addr)
        self.me.seq = (self.me.seq + 1) % 256

    def command(self, command: int, *params) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(1, 1, command, 0, *p))

    def fly(self, out_dir, step, pace_s=0.1, **kw):
        """Fly the scenario with this ground station; ``step(flight)`` is called after every
        :meth:`update` while it flies. Lockstep flights are paced: at most ``pace_s`` of
        simulated time passes between two looks (``sitl.launcher.fly_mavlink``)."""
        def poll(flight):
            self.update()
            step(flight)
        if kw.get("realtime"):
            pace_s = None
        return fly_mavlink(str(self.scenario), out_dir, timeout_s=kw.pop("timeout_s", 180),
                           gcs=f"{self.host}:{self.port}", while_flying=poll, pace_s=pace_s, **kw)
