"""MAVProxy as a ground station: a subprocess whose console a test drives line by line through
stdin, each command typed when MAVProxy's own output says the previous one took effect."""
from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time

from pymavlink import mavutil

from support import tlog_records

__all__ = ["MAVProxySession", "heartbeats"]

ARMED = mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED


class MAVProxySession:
    """MAVProxy listening on ``udpin:127.0.0.1:port`` (the stack's ``--gcs`` peer), run in
    ``cwd`` (its mav.tlog and mav.parm land there), its console on a pipe."""

    def __init__(self, cwd, port):
        cwd.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ, HOME=str(cwd), PYTHONUNBUFFERED="1")     # no ~/.mavproxy/mavinit.scr
        self.t0 = time.monotonic()
        self.proc = subprocess.Popen(
            # param_ftp 0: the stack has no MAVLink FTP, fetch with PARAM_REQUEST_LIST; flushlogs: a
            # complete mav.tlog
            [sys.executable, "-m", "MAVProxy.mavproxy", f"--master=udpin:127.0.0.1:{port}",
             "--cmd=set param_ftp 0; set flushlogs 1"],
            cwd=cwd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, bufsize=1)
        self.lines: list[str] = []
        self.transcript: list[str] = []             # what we typed and what MAVProxy printed, timed
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            line = line.rstrip("\n")
            self.lines.append(line)
            self.transcript.append(f"{time.monotonic() - self.t0:7.2f}    {line}")

    def send(self, command: str) -> int:
        """Type ``command``; returns the output index from which its answer is to be looked for."""
        mark = len(self.lines)
        self.transcript.append(f"{time.monotonic() - self.t0:7.2f} >> {command}")
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return mark

    def find(self, pattern: str, since: int = 0):
        """The last match of regex ``pattern`` in the output from line ``since`` on, or None."""
        for line in reversed(self.lines[since:]):
            m = re.search(pattern, line)
            if m:
                return m
        return None

    def wait_for(self, pattern: str, timeout_s: float):
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            if self.find(pattern):
                return True
            if self.proc.poll() is not None:
                break
            time.sleep(0.02)
        return False

    def close(self) -> int:
        """End of input: MAVProxy stops (its exit status is 1 by design)."""
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            return self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.terminate()
            try:
                return self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                return self.proc.wait()

    def __str__(self):
        return "\n".join(self.transcript[-80:])


def heartbeats(tlog) -> list[tuple[bool, int]]:
    """(armed, custom_mode) of every HEARTBEAT of the vehicle (system 1, component 1) in a tlog,
    read from the records' bytes (cheap enough to ask while MAVProxy writes it)."""
    out = []
    for _, pkt in tlog_records(tlog):
        if pkt[0] == 0xFD and pkt[5:10] == bytes([1, 1, 0, 0, 0]):         # system 1, component 1, id 0
            payload = pkt[10:10 + pkt[1]].ljust(9, b"\x00")
            out.append((bool(payload[6] & ARMED), int.from_bytes(payload[0:4], "little")))
    return out
