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

import signal

import pytest
import yaml

pytest.importorskip("MAVProxy", reason="MAVProxy is not installed (it is in the test extra: pip install -e '.[test]')")

from pymavlink import mavutil  # noqa: E402

from flightstack.config import load_scenario  # noqa: E402
from flightstack.gcs.param_protocol import load_registry  # noqa: E402
from flightstack.modes import LAND, LANDED, POSITION  # noqa: E402
from sitl.launcher import fly_mavlink  # noqa: E402
from mavproxy_session import MAVProxySession, heartbeats  # noqa: E402
from support import udp_port_of  # noqa: E402
from tools.flightdata import load_flight_data  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.realtime]

ARMED = mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED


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


def test_mavsdk_and_mavproxy_fly_the_vehicle_together(tmp_path):
    """Two ground stations on two ports (``--gcs`` twice), in real time: MAVSDK-Python and a
    scripted MAVProxy. Each gets the streams and the answers to its own commands; MAVProxy arms
    and MAVSDK disarms; a parameter set by either is echoed to both, and at the end both hold the
    same values of every parameter."""
    pytest.importorskip("mavsdk", minversion="4", reason="MAVSDK-Python 4 is not installed (test extra)")
    from mavsdk.plugins.action import ActionResult
    from mavsdk_station import MavsdkStation
    from support import scenario_copy

    ms = MavsdkStation()
    mp = MAVProxySession(tmp_path / "mavproxy", 0)
    saved = tmp_path / "mavproxy" / "after.parm"
    st = {"step": "connect", "since": 0, "asked": None}

    def go(step, command=None):
        st["step"], st["asked"] = step, None
        st["since"] = mp.send(command) if command else len(mp.lines)

    def shows(name, value) -> bool:
        """MAVProxy's cache holds ``value`` for ``name`` (``param show``, typed again once answered:
        its cache changes only on the vehicle's echo)."""
        m = mp.find(rf"{name}\s+([-0-9.e+]+)$", st["asked"]) if st["asked"] is not None else None
        if st["asked"] is None or m is not None:
            st["asked"] = mp.send(f"param show {name}")
        return m is not None and abs(float(m.group(1)) - value) < 1e-6

    def script(flight):
        s, since = st["step"], st["since"]
        if s == "connect" and mp.find(r"online system 1") and ms.ready() and ms.healthy():
            go("fetch", "param fetch")
        elif s == "fetch" and mp.find(r"Received (\d+) parameters", since):
            ms.start("set", ms.param.set_param_float, "KS_R", 0.25)          # MAVSDK sets ...
            go("set")
        elif s == "set" and ms.finished("set") and shows("KS_R", 0.25):       # ... MAVProxy sees it
            go("set by mavproxy", "param set KS_P 15")
        elif s == "set by mavproxy" and shows("KS_P", 15.0):
            ms.start("read", ms.param.get_all_params)
            go("read")
        elif s == "read" and ms.finished("read"):
            go("arm", "arm throttle")                                         # MAVProxy arms ...
        elif s == "arm" and ms.latest.get("armed"):
            ms.start("disarm", ms.action.disarm)                              # ... MAVSDK disarms
            go("disarm")
        elif s == "disarm" and ms.finished("disarm") and mp.find(r"DISARMED", since):
            go("save", f"param save {saved}")
        elif s == "save" and mp.find(r"Saved (\d+) parameters to", since):
            go("done")
            flight.plant.send_signal(signal.SIGTERM)

    try:
        assert mp.wait_for(r"Waiting for heartbeat", 60.0), f"MAVProxy did not start:\n{mp}"
        port = udp_port_of(mp.proc.pid)
        res = fly_mavlink(str(scenario_copy(tmp_path, "flight_gcs", 60.0)), tmp_path / "f", timeout_s=120,
                          gcs=[f"127.0.0.1:{ms.port}", f"127.0.0.1:{port}"], realtime=True, while_flying=script)
    finally:
        mp.close()
        ms.close()
    assert st["step"] == "done", f"stuck at {st['step']!r}: {ms.results}\n{mp}"
    # both hold the same value of every parameter, the two sets included
    read = ms.results["read"]
    mavsdk_values = {p.name: p.value for p in read.float_params}
    mavproxy_values = {ln.split()[0]: float(ln.split()[1]) for ln in saved.read_text().splitlines() if ln.strip()}
    assert read.int_params == [] and set(mavsdk_values) == set(mavproxy_values) == {p.name for p in load_registry()}
    assert mavsdk_values == {k: pytest.approx(v, abs=1e-6) for k, v in mavproxy_values.items()}   # MAVProxy: %f
    assert mavsdk_values["KS_R"] == pytest.approx(0.25) and mavsdk_values["KS_P"] == 15.0
    # the commands of each obeyed, each answered to its sender only
    assert ms.results["disarm"] == ActionResult.SUCCESS
    it = iter(ms.history["armed"])
    assert all(a in it for a in (False, True, False)), ms.history["armed"]
    tlog = mavutil.mavlink_connection(str(tmp_path / "mavproxy" / "mav.tlog"))
    arm_acks, attitudes = [], 0
    while (m := tlog.recv_match(type=["COMMAND_ACK", "ATTITUDE"])) is not None:
        if m.get_srcSystem() == 1 and m.get_type() == "ATTITUDE":
            attitudes += 1
        elif m.get_srcSystem() == 1 and m.command == mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            arm_acks.append(m.result)
    assert arm_acks == [mavutil.mavlink.MAV_RESULT_ACCEPTED]         # its arm; MAVSDK's disarm not
    assert attitudes > 50 and "attitude_euler" in ms.latest            # the streams on both
    fs = res["flightstack"]
    texts = [e["text"] for e in fs["events"]]
    at = [next((i for i, t in enumerate(texts) if t.startswith(w)), None)
          for w in ("param KS_R = 0.25", "param KS_P = 15", "armed", "disarmed")]
    assert None not in at and at == sorted(at), texts
    mavsdk_link, mavproxy_link = fs["gcs"]["stations"]
    assert mavsdk_link["param_sets"] == 1 and mavproxy_link["param_sets"] == 1
