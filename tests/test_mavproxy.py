"""The real MAVProxy ground station flies the SITL vehicle (issue 4, "the MAVProxy test").

A scripted MAVProxy session (MAVProxy as a subprocess, its console driven line by line through
stdin, each command sent when MAVProxy's own output says the previous one took effect) against
``flight_gcs`` over the ground-station link: ``param fetch``, ``param set KS_R 0.3``, ``arm
throttle``, ``takeoff 1.0``, ``mode 6`` (LAND, by number: MAVProxy knows only ArduPilot's mode
names and shows our modes under ArduCopter's, 4 "GUIDED", 6 "RTL", 2 "ALT_HOLD"), the automatic
disarm after landing, then ``long DO_SET_MODE 1 4`` (POSITION, the raw command; arming already
selects POSITION, so LAND is the first real mode change). The facts are
checked on the vehicle's side: the stack's events and stats (``flightstack_stats.json``), the
HEARTBEATs and PARAM_VALUEs MAVProxy logged (``mav.tlog``), the plant's truth.

MAVProxy is installed by the project's install step; without it this test is skipped.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest
import yaml

pytest.importorskip("MAVProxy", reason="MAVProxy is not installed (it is in the test extra: pip install -e '.[test]')")

from pymavlink import mavutil  # noqa: E402

from flightstack.config import load_scenario  # noqa: E402
from flightstack.gcs.parameters import load_registry  # noqa: E402
from flightstack.modes import LAND, LANDED, POSITION  # noqa: E402
from sitl.launcher import fly_mavlink  # noqa: E402
from support import tlog_records, udp_port_of  # noqa: E402
from tools.flightdata import load_flight_data  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.realtime]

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


HEARTBEAT = r"HEARTBEAT \{type : 2, autopilot : 0, base_mode : (\d+), custom_mode : (\d+)"
LOCAL_POS = r"LOCAL_POSITION_NED \{time_boot_ms : (\d+), x : (\S+), y : (\S+), z : ([-0-9.e+]+)"


def test_a_scripted_mavproxy_session_flies_the_vehicle(tmp_path):
    data = yaml.safe_load(load_scenario("flight_gcs").path.read_text())
    data["scenario"]["duration_s"] = 60.0              # an upper bound: the script ends the flight
    scenario = tmp_path / "flight_gcs_mavproxy.yaml"
    scenario.write_text(yaml.safe_dump(data))
    mp = MAVProxySession(tmp_path / "mavproxy", 0)          # udpin on any free port: read back below
    st = {"step": "connect", "since": 0, "asked": None, "fetched": None}

    def ask(command, answer):
        """The newest match of ``answer`` since ``command`` was last typed; types it again once
        the previous one was answered (never more than one question waiting)."""
        m = mp.find(answer, st["asked"]) if st["asked"] is not None else None
        if st["asked"] is None or m is not None:
            st["asked"] = mp.send(command)
        return m

    def local_position():
        """(t_s, z) of the vehicle from MAVProxy's ``status LOCAL_POSITION_NED``."""
        m = ask("status LOCAL_POSITION_NED", LOCAL_POS)
        return (int(m.group(1)) / 1000.0, float(m.group(4))) if m else (None, None)

    def go(step, command=None):
        st["step"] = step
        st["asked"] = None
        st["since"] = mp.send(command) if command else len(mp.lines)

    def script(flight):
        s, since = st["step"], st["since"]
        if s == "connect" and mp.find(r"online system 1"):
            go("fetch", "param fetch")
        elif s == "fetch" and (m := mp.find(r"Received (\d+) parameters", since)):
            st["fetched"] = int(m.group(1))
            go("debug", "long SET_MESSAGE_INTERVAL 350 10000")    # the FCS internals at 100 Hz
        elif s == "debug" and mp.find(r"SET_MESSAGE_INTERVAL: ACCEPTED", since):
            go("set", "param set KS_R 0.3")
        elif s == "set":                            # MAVProxy's cache changes only on the stack's echo
            m = ask("param show KS_R", r"KS_R\s+([-0-9.e+]+)$")
            if m and abs(float(m.group(1)) - 0.3) < 1e-6:
                go("wait_fix")
        elif s == "wait_fix":                       # mocap fix since 2 s of the vehicle's time
            t, _ = local_position()
            if t is not None and t >= 3.0:
                go("arm", "arm throttle")
        elif s == "arm" and mp.find(r"^(\S+> )*ARMED", since):
            go("takeoff", "takeoff 1.0")
        elif s == "takeoff":
            _, z = local_position()
            if z is not None and z < -0.9:
                go("land", f"mode {LAND}")
        elif s == "land" and mp.find(r"DISARMED", since):
            go("position", f"long DO_SET_MODE 1 {POSITION}")
        elif s == "position" and mp.find(r"DO_SET_MODE: ACCEPTED", since):
            go("final")
        elif s == "final":                          # MAVProxy sees the vehicle disarmed in POSITION ...
            m = ask("status HEARTBEAT", HEARTBEAT)
            if m and not int(m.group(1)) & ARMED and int(m.group(2)) == POSITION:
                go("logged")
        elif s == "logged":                         # ... and has logged it
            if (False, POSITION) in heartbeats(tmp_path / "mavproxy" / "mav.tlog"):
                go("done")
                flight.plant.send_signal(signal.SIGTERM)   # the plant ends the flight: no need to fly on

    try:
        assert mp.wait_for(r"Waiting for heartbeat", 60.0), f"MAVProxy did not start:\n{mp}"
        port = udp_port_of(mp.proc.pid)
        # in real time, as a ground station meets a vehicle: in lockstep the streams come at their
        # rates in simulated time, ten and more times faster than MAVProxy reads them
        res = fly_mavlink(str(scenario), tmp_path / "f", timeout_s=120, gcs=f"127.0.0.1:{port}", realtime=True,
                          while_flying=script)
    finally:
        mp.close()
    assert st["step"] == "done", f"MAVProxy session stuck at {st['step']!r}:\n{mp}"
    out = "\n".join(mp.lines)
    fs = res["flightstack"]
    assert res["stack_rc"] == 0 and fs["stop_reason"] == "end of flight", fs["stop_reason"]
    assert res["plant_rc"] == 0 and res["sitl"]["stop_reason"] == "signal SIGTERM"

    # parameters: MAVProxy fetched every parameter the stack declares, and the set took
    registry = load_registry()
    assert st["fetched"] == len(registry), (st["fetched"], len(registry))
    saved = [ln.split()[0] for ln in (tmp_path / "mavproxy" / "mav.parm").read_text().splitlines() if ln.strip()]
    assert sorted(saved) == sorted(p.name for p in registry)
    assert "Failed to set" not in out
    assert fs["gcs"]["param_sets"] == 1 and fs["gcs"]["param_refused"] == 0
    assert fs["ks"][2] == pytest.approx(0.3)

    assert fs["gcs"]["refused_commands"] == 0

    # the stack's own record, in order
    texts = [e["text"] for e in fs["events"]]
    want = ["param KS_R = 0.3", "armed", "take-off to 1.00 m", "mode LAND: ground station",
            "mode LANDED", "disarmed (landed)", "mode POSITION: ground station"]
    at = [next((i for i, t in enumerate(texts) if t.startswith(w)), None) for w in want]
    assert None not in at and at == sorted(at), texts
    assert fs["mode"] == POSITION

    # the HEARTBEATs MAVProxy logged: armed in POSITION, LAND, LANDED, disarmed in POSITION again
    tlog = mavutil.mavlink_connection(str(tmp_path / "mavproxy" / "mav.tlog"))
    beats, counts, acks, texts = [], set(), [], []
    while (m := tlog.recv_match(type=["HEARTBEAT", "PARAM_VALUE", "COMMAND_ACK", "STATUSTEXT"])) is not None:
        if m.get_srcSystem() != 1 or m.get_srcComponent() != mavutil.mavlink.MAV_COMP_ID_AUTOPILOT1:
            continue
        if m.get_type() == "PARAM_VALUE":
            counts.add(m.param_count)
        elif m.get_type() == "COMMAND_ACK":
            acks.append((m.command, m.result))
        elif m.get_type() == "STATUSTEXT":
            texts.append(m.text)
        elif not beats or beats[-1] != (bool(m.base_mode & ARMED), m.custom_mode):
            beats.append((bool(m.base_mode & ARMED), m.custom_mode))
    assert counts == {len(registry)}
    # every vehicle command MAVProxy sent was accepted, as MAVProxy recorded the acknowledgements
    C, A = mavutil.mavlink, mavutil.mavlink.MAV_RESULT_ACCEPTED
    for cmd in (C.MAV_CMD_COMPONENT_ARM_DISARM, C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_SET_MESSAGE_INTERVAL):
        assert (cmd, A) in acks, cmd
    assert acks.count((C.MAV_CMD_DO_SET_MODE, A)) == 2
    assert "armed" in texts and "mode LAND: ground station" in texts         # the STATUSTEXTs it got
    states = [(True, POSITION), (True, LAND), (True, LANDED), (False, LANDED), (False, POSITION)]
    it = iter(beats)
    assert all(s in it for s in states), beats           # in this order (other states may lie between)
    assert beats[0] == (False, POSITION)

    # the tlog MAVProxy recorded is analysed by fsa: a ground-station log with the FCS internals
    from tools.cli import main as fsa
    import json
    assert fsa(["analyze", str(tmp_path / "mavproxy" / "mav.tlog"), "--out", str(tmp_path / "a"), "--quiet"]) == 0
    m = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert m["log_kind"] == "ground station" and m["fcs_record_rate_hz"] == pytest.approx(100.0, rel=0.05)
    assert "sigma" not in m["missing_signals"] and "nu_eq" not in m["missing_signals"]
    assert m["ks"][2] == pytest.approx(0.3)                     # from the PARAM_VALUE echo in the log

    # the truth: it flew to about 1 m and is back on the ground
    ph = load_flight_data(tmp_path / "f" / "plant_history.npz")
    z = ph["position_ned_m"][:, 2]
    assert z.min() < -0.9 and z[-1] > -0.05
