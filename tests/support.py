"""Helpers shared by the tests: scenario and sensor-file copies, tlog records, seeded random
MAVLink messages, a lossy UDP relay."""
from __future__ import annotations

import os
import random
import re
import select
import socket
import threading
from pathlib import Path

import numpy as np
import yaml

from flightstack.mavlink.protocol import layout
from flightstack.mavlink.protocol import mavlink
from flightstack.schema import dump_yaml
from sitl.config import load_scenario, load_sensors

__all__ = ["scenario_copy", "sensors_copy", "tlog_records", "random_wire_values", "struct_args",
           "random_message", "datagram_message_ids", "udp_port_of", "loopback_barrier",
           "LossyRelay"]


def scenario_copy(folder, name: str, duration_s: float, **sections) -> Path:
    """A copy of the shipped scenario ``name`` in ``folder`` lasting ``duration_s``; each keyword
    replaces (a dict: updates) the top-level section of that name."""
    data = yaml.safe_load(load_scenario(name).path.read_text())
    data["scenario"]["duration_s"] = duration_s
    for key, value in sections.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key].update(value)
        else:
            data[key] = value
    path = Path(folder) / f"{Path(name).stem}_{duration_s:g}s.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def sensors_copy(folder, base: str, name: str = "sensors.yaml", **sections) -> Path:
    """A copy of the sensors file ``base`` in ``folder``; each keyword updates that section."""
    data = load_sensors(base)
    for key, value in sections.items():
        data[key].update(value)
    path = Path(folder) / name
    path.write_text(dump_yaml(data))
    return path


def tlog_records(source) -> list[tuple[int, bytes]]:
    """(stamp_us, packet) of every record of a tlog (a path or its bytes), framed as the format
    is: an 8-byte big-endian stamp, then one MAVLink 1 or 2 packet (signature included). Fails
    if the log ends inside a record."""
    data = source if isinstance(source, (bytes, bytearray)) else Path(source).read_bytes()
    i, out = 0, []
    while i < len(data):
        assert i + 10 <= len(data), f"the tlog ends inside the record at byte {i}"
        magic, length = data[i + 8], data[i + 9]
        if magic == 0xFD:
            n = 12 + length + (13 if data[i + 10] & mavlink.MAVLINK_IFLAG_SIGNED else 0)
        else:
            assert magic == 0xFE, f"no MAVLink packet at byte {i + 8} (0x{magic:02x})"
            n = 8 + length
        assert i + 8 + n <= len(data), f"the tlog ends inside the record at byte {i}"
        out.append((int.from_bytes(data[i:i + 8], "big"), bytes(data[i + 8:i + 8 + n])))
        i += 8 + n
    return out


def random_wire_values(cls, rng: random.Random, full_range: bool = False) -> list:
    """Random values in wire order for every value of message class ``cls`` (integers
    integral and exact in float64, or over their type's whole range with ``full_range``; floats
    float32; about a third zeros, for the trailing-zero truncation of MAVLink 2)."""
    vals = []
    for _, code in layout(cls).table:
        if code == 8:
            vals.append(float(np.float32(rng.uniform(-100, 100))) if rng.random() > 0.3 else 0.0)
        elif code == 9:
            vals.append(rng.uniform(-1e6, 1e6))
        else:
            bits = 8 << (int(code) >> 1)
            top = bits if full_range else min(bits, 53)    # float64 holds integers exactly up to 2^53
            lo, hi = (-(2 ** (top - 1)), 2 ** (top - 1)) if code & 1 else (0, 2 ** top)
            vals.append(rng.randrange(lo, hi) if rng.random() > 0.3 else 0)
    return vals


def struct_args(cls, vals) -> list:
    """Wire-order values as ``struct`` takes them for ``cls.unpacker`` (a ``char[n]`` field as
    n bytes)."""
    out, j = [], 0
    for count, letter in re.findall(r"(\d*)([a-zA-Z])", cls.unpacker.format):
        n = int(count or 1)
        if letter in "sc":
            out.append(bytes(int(v) for v in vals[j:j + n]))
        else:
            out.extend(vals[j:j + n])
        j += n
    return out


def random_message(cls, rng: random.Random):
    """A pymavlink message of class ``cls`` with random field values (:func:`random_wire_values`
    over the types' whole ranges), built as pymavlink builds a decoded one (``char`` fields end
    at their first NUL)."""
    values = random_wire_values(cls, rng, full_range=True)
    items = cls.unpacker.unpack(cls.unpacker.pack(*struct_args(cls, values)))
    wire_of = cls.orders                           # constructor field -> its place on the wire
    field_at = {w: c for c, w in enumerate(wire_of)}
    sizes = [1 if cls.fieldtypes[field_at[w]] == "char" else max(cls.array_lengths[w], 1)
             for w in range(len(wire_of))]
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    args = []
    for c, w in enumerate(wire_of):
        chunk = items[starts[w]:starts[w] + sizes[w]]
        if cls.fieldtypes[c] == "char":
            args.append(chunk[0].split(b"\x00", 1)[0])
        elif cls.array_lengths[w]:
            args.append(list(chunk))
        else:
            args.append(chunk[0])
    return cls(*args)


def datagram_message_ids(data: bytes) -> list[int]:
    """The message ids of the MAVLink 2 packets of a datagram, in order."""
    i, ids = 0, []
    while i + 10 <= len(data) and data[i] == 0xFD:
        ids.append(int.from_bytes(data[i + 7:i + 10], "little"))
        i += 12 + data[i + 1] + (13 if data[i + 2] & mavlink.MAVLINK_IFLAG_SIGNED else 0)
    return ids


def udp_port_of(pid: int, host: str = "127.0.0.1") -> int:
    """The UDP port a process has bound on ``host`` (Linux: its socket inodes in /proc/PID/fd,
    looked up in /proc/net/udp), for a program told to bind port 0 that does not say which."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    want = "".join(f"{int(b):02X}" for b in reversed(host.split(".")))
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        cols = line.split()
        local, inode = cols[1], cols[9]
        if inode in inodes and local.split(":")[0] == want:
            return int(local.split(":")[1], 16)
    raise AssertionError(f"process {pid} has no UDP socket on {host}")


def loopback_barrier(tx: socket.socket, timeout_s: float = 10.0) -> None:
    """Return once every datagram ``tx`` sent on the loopback has been delivered: one more, to
    a socket of our own, arrives after them (loopback delivery keeps the sender's order)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        tx.sendto(b"barrier", probe.getsockname())
        assert select.select([probe], [], [], timeout_s)[0], "loopback datagram not delivered"


class LossyRelay:
    """A UDP relay between the stack and the plant that drops or holds back chosen datagrams.

    The stack is given the relay's address for the plant (``fly_mavlink(via=relay.start)``);
    datagram ``n`` (counted from 0 per direction) is dropped when ``n`` is in ``drop_to_stack``
    or ``drop_to_plant``, and a datagram to the plant in ``hold_to_plant`` is held back until the
    next one to the plant has gone through (an answer that comes late: after the plant's retry
    and the stack's repeated answer). ``dropped`` counts what was dropped each way,
    ``dropped_datagrams`` holds the message ids of each dropped datagram
    (:func:`datagram_message_ids`), ``delayed`` those of each held-back one.
    """

    def __init__(self, drop_to_stack=(), drop_to_plant=(), hold_to_plant=()):
        self.drop = {"stack": set(drop_to_stack), "plant": set(drop_to_plant)}
        self.hold = set(hold_to_plant)
        self.count = {"stack": 0, "plant": 0}
        self.dropped = {"stack": 0, "plant": 0}
        self.dropped_datagrams = {"stack": [], "plant": []}
        self.delayed = []
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self._running = True
        self._thread = None

    def start(self, plant_port: int) -> tuple[str, int]:
        """Relay to the plant at ``plant_port``; returns the address to give the stack."""
        self.plant = ("127.0.0.1", plant_port)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self.sock.getsockname()

    def _run(self) -> None:
        stack, held = None, []                 # held: datagrams to the plant, sent after the next one
        while self._running:
            if not select.select([self.sock], [], [], 0.1)[0]:
                continue
            data, addr = self.sock.recvfrom(65536)
            to = "stack" if addr == self.plant else "plant"
            if to == "plant":
                stack = addr
            dest = self.plant if to == "plant" else stack
            n = self.count[to]
            self.count[to] += 1
            if n in self.drop[to] or dest is None:
                self.dropped[to] += 1
                self.dropped_datagrams[to].append(datagram_message_ids(data))
            elif to == "plant" and n in self.hold:
                held.append(data)
                self.delayed.append(datagram_message_ids(data))
            else:
                self.sock.sendto(data, dest)
                if to == "plant":
                    for late in held:
                        self.sock.sendto(late, self.plant)
                    held.clear()

    def close(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join()
        self.sock.close()


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 free now, for a peer that must be told its port before it listens
    (a PX4-API simulator such as RotorPy's ``PX4Multirotor`` opens its own server)."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port
