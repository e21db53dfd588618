"""Faults the vehicle must survive or say (docs/reliability.md): a dead or frozen flight stack in
real time, a stalled loop, a full disk, hostile parameter files, damaged campaign parts, two
campaign clients on one folder, bounded meters."""
from __future__ import annotations

import signal

import numpy as np
import pytest

from flightstack.mavlink.udp import mavlink
from sitl.config import load_scenario
from sitl.launcher import fly_mavlink
from sitl.vehicle import build_plant_params
from support import scenario_copy, tlog_records
from tools.flightdata import load_flight_data


def _statustexts(path) -> list[str]:
    out = []
    for _, pkt in tlog_records(path):
        m = mavlink.MAVLink(None).decode(bytearray(pkt))
        if m.get_type() == "STATUSTEXT":
            out.append(m.text)
    return out


def _w_min(sc) -> float:
    return build_plant_params(load_scenario(sc).airframe).w_min


@pytest.mark.slow
@pytest.mark.realtime
def test_realtime_stack_killed_plant_idles_the_rotors_says_so_and_stops(tmp_path):
    """Real time, the stack SIGKILLed 1 s into a hover: the plant's ESCs see the command stream
    stop, send every rotor to idle (once the stream has been quiet for esc.command_timeout_s),
    say so (stderr, a STATUSTEXT in sitl.tlog, an event in sitl_stats.json), and the plant stops
    on its own with exit status 0; the history shows the idle command from the event on."""
    sc = scenario_copy(tmp_path, "flight_nofault", 20.0)
    done = {"at_s": None}

    def kill(flight):
        if done["at_s"] is None and flight.sim_s >= 1.0:
            flight.stack.send_signal(signal.SIGKILL)
            done["at_s"] = flight.sim_s

    res = fly_mavlink(str(sc), tmp_path / "k", realtime=True, timeout_s=90, while_flying=kill)
    pl = res["sitl"]
    assert done["at_s"] is not None and res["stack_rc"] == -signal.SIGKILL
    assert res["plant_rc"] == 0 and res["flightstack"] is None      # the stack wrote nothing: killed
    idle = [e for e in pl["events"] if e["text"].startswith("ESC: no command")]
    assert len(idle) == 1 and idle[0]["t_s"] >= done["at_s"]
    assert "motors to idle" in idle[0]["text"]
    # it stopped by itself: silent stack, or the fall it caused (idle rotors in the air)
    assert pl["stop_reason"].startswith(("flight stack silent", "crashed"))
    assert pl["simulated_s"] < 20.0
    h = load_flight_data(tmp_path / "k" / "plant_history.npz")
    after = h.t > idle[0]["t_s"] + 1e-9
    assert after.any() and np.all(h["w_cmd"][after] == _w_min(sc))
    assert h["w_cmd"][h.t < done["at_s"]].min() > _w_min(sc)          # flying before the kill
    assert any(t.startswith("ESC: no command") for t in _statustexts(tmp_path / "k" / "sitl.tlog"))
    assert "motors to idle" in (tmp_path / "k" / "sitl.out").read_text()


@pytest.mark.slow
@pytest.mark.realtime
def test_realtime_stack_frozen_is_a_stall_and_not_a_clean_flight(tmp_path):
    """Real time, the stack frozen (SIGSTOP) 1 s into the flight until the plant has said its
    rotors went to idle, then resumed: the plant idled the rotors; the stack, resumed, records
    a stall at least as long as the plant's command timeout (it was stopped at least that long),
    says so on stderr and in its stats, and exits 1 with a summary that says "not a clean
    flight"."""
    sc = scenario_copy(tmp_path, "flight_nofault", 20.0)
    out = tmp_path / "s"
    state = {"stopped_at": None, "resumed": False}

    def freeze(flight):
        if state["stopped_at"] is None and flight.sim_s >= 1.0:
            flight.stack.send_signal(signal.SIGSTOP)
            state["stopped_at"] = flight.sim_s
        elif state["stopped_at"] is not None and not state["resumed"]:
            said = (out / "sitl.out").read_text()
            if "motors to idle" in said or flight.plant.poll() is not None:
                flight.stack.send_signal(signal.SIGCONT)
                state["resumed"] = True

    res = fly_mavlink(str(sc), out, realtime=True, timeout_s=90, while_flying=freeze)
    assert state["resumed"]
    fs, pl = res["flightstack"], res["sitl"]
    assert any(e["text"].startswith("ESC: no command") for e in pl["events"])
    assert fs["stalls"], fs.get("stalls")
    longest = max(s["length_s"] for s in fs["stalls"])
    assert longest >= 0.1                         # esc.command_timeout_s: the plant waited that long
    assert any(e["text"].startswith("STALL: loop stalled") for e in fs["events"])
    assert res["stack_rc"] == 1
    said = (out / "flightstack.out").read_text()
    assert "loop stalled for" in said and "not a clean flight" in said
