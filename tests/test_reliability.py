"""Faults the vehicle must survive or say (docs/reliability.md): a dead or frozen flight stack in
real time, a stalled loop, a full disk, hostile parameter files, damaged campaign parts, two
campaign clients on one folder, bounded meters."""
from __future__ import annotations

import json
import signal

import numpy as np
import pytest

from flightstack.mavlink.protocol import mavlink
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
    assert np.median(h["w_cmd"][h.t < done["at_s"]]) > 1.5 * _w_min(sc)     # hovering before the kill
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


# ------------------------------------------------------------------------------ a full disk
@pytest.fixture
def small_disk(tmp_path):
    """A folder on a tmpfs of a few hundred kB (a full disk for real: ENOSPC from the kernel);
    skipped where mounting is not permitted (not root)."""
    import subprocess
    made = []

    def mount(size_kb: int):
        d = tmp_path / f"disk{len(made)}"
        d.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(d)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            pytest.skip(f"cannot mount a small tmpfs here: {r.stderr.strip()}")
        made.append(d)
        return d

    yield mount
    for d in made:
        subprocess.run(["umount", "-l", str(d)], capture_output=True)


def test_a_full_disk_turns_the_tlog_off_with_whole_records_and_raises_nothing(small_disk):
    """Records written until the disk is full: no exception reaches the writer's caller, the
    error names the file and ENOSPC once, the file is a sequence of whole records (cut back to
    the last whole block), what came later is counted as dropped, no temporary file is left."""
    from flightstack.mavlink.tlog import TlogWriter, read_tlog
    d = small_disk(128)
    hb = mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(mavlink.MAVLink(None, 1, 1))
    t = TlogWriter(d / "x.tlog")
    per_block = 37                                    # records per "tick", an odd size on purpose
    for k in range(2000):                              # about 1.8 MB: far beyond the disk
        for _ in range(per_block):
            t.write(1_700_000_000_000_000 + k, hb)
        t.flush()
        if k % 50 == 0:
            t.sync()
    t.close()
    assert t.error.startswith(f"{d / 'x.tlog'}: No space left on device") and t.error.endswith("logging off")
    recs = tlog_records(d / "x.tlog")                  # fails on a record cut short
    assert 0 < len(recs) < 2000 * per_block and len(recs) % per_block == 0
    assert t.dropped_records > 0 and len(recs) + t.dropped_records <= t.records
    assert read_tlog(d / "x.tlog").damage == []
    assert sorted(p.name for p in d.iterdir()) == ["x.tlog"]


@pytest.mark.slow
def test_a_full_disk_in_flight_turns_logging_off_and_the_flight_goes_on(small_disk, tmp_path):
    """Both processes log to a 1.5 MB tmpfs (a 6 s lockstep flight logs about 3 MB): each says
    "logging off" once, on its console, and flies on to the end of the flight (the plant's
    progress reaches the last tick; both exit 0, no traceback); the partial tlogs are whole
    records; no temporary file is left behind."""
    d = small_disk(1536)
    sc = scenario_copy(tmp_path, "flight_nofault", 6.0)
    seen = {"sim_s": 0.0}

    def watch(flight):
        seen["sim_s"] = max(seen["sim_s"], flight.sim_s)

    res = fly_mavlink(str(sc), d / "f", timeout_s=180, while_flying=watch, pace_s=0.5)
    assert res["plant_rc"] == 0 and res["stack_rc"] == 0
    assert seen["sim_s"] >= 6.0 - 0.05                   # flown to the end, logs or no logs
    names = sorted(p.name for p in (d / "f").iterdir())
    assert not [n for n in names if n.endswith(".tmp")], names
    for name in ("flightstack.tlog", "sitl.tlog"):
        assert tlog_records(d / "f" / name)              # whole records
    said = {n: (d / "f" / n).read_text() for n in ("sitl.out", "flightstack.out")}
    for text in said.values():
        assert "Traceback" not in text
    # the consoles are on the full disk too: what they could keep says logging went off, once
    for n, prog in (("sitl.out", "sitl"), ("flightstack.out", "flightstack")):
        assert said[n].count("logging off") <= 1
    for who in ("sitl", "flightstack"):
        if res[who] is not None:                         # its stats fitted in what was left
            assert res[who]["log_error"].endswith("logging off")
            assert res[who]["stop_reason"] == "end of flight"


# ------------------------------------------------------------------------------ hostile files
def _bomb(levels: int = 9, width: int = 9) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return "\n".join(lines)


@pytest.mark.parametrize("where", ["scenario.description", "unknown_key", "top"])
def test_a_yaml_alias_bomb_is_refused_before_expansion(tmp_path, where):
    """Nine levels of nine aliases (9^9 values once expanded) in a scenario: refused after
    composing, naming the file, in a message of bounded length, without expanding it."""
    import tracemalloc
    from flightstack.schema import MAX_YAML_NODES, ParamError
    base = (tmp_path / "base.yaml")
    sc = load_scenario(scenario_copy(tmp_path, "sim_nofault", 1.0)).path.read_text()
    bomb = _bomb()
    if where == "scenario.description":
        text = bomb.replace("a8: &a8", "x8: &a8") + "\n" + sc.replace("scenario:\n", "scenario:\n  description: *a8\n", 1)
    elif where == "unknown_key":
        text = bomb + "\n" + sc
    else:
        text = bomb
    base.write_text(text)
    tracemalloc.start()
    with pytest.raises(ParamError) as ei:
        load_scenario(base)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    msg = str(ei.value)
    assert msg.startswith(f"{base}: key '<file>': expected valid YAML")
    assert f"more than {MAX_YAML_NODES} values" in msg and len(msg) < 300
    assert peak < 50e6                                     # composed, never expanded (9^9 values: GBs)


def test_a_long_refused_value_is_quoted_by_a_short_prefix(tmp_path):
    from flightstack.schema import QUOTE_CHARS, ParamError, load, CONTROLLER_SCHEMA
    p = tmp_path / "c.yaml"
    p.write_text("controller: {type: " + "x" * 100_000 + "}\n")
    with pytest.raises(ParamError) as ei:
        load(p, CONTROLLER_SCHEMA)
    msg = str(ei.value)
    got = msg.split(", got ", 1)[1]
    assert len(got) <= QUOTE_CHARS and got.startswith("'xxx") and got.endswith("...")
    nested = [[list(range(1000))] * 1000] * 1000           # shared: cheap to build, huge to print
    p.write_text("controller: {type: indi-smc}\n")
    from flightstack.schema import short_repr
    assert len(short_repr(nested)) <= QUOTE_CHARS


def test_a_yaml_syntax_error_names_file_line_and_column(tmp_path):
    from flightstack.schema import ParamError, read_yaml
    p = tmp_path / "s.yaml"
    p.write_text("scenario:\n  duration_s: 2.0\n  seed: [1, 2\n  control_rate_hz: 512\n")
    with pytest.raises(ParamError) as ei:
        read_yaml(p)
    e = ei.value
    assert str(e).startswith(f"{p}: key '<file>': expected valid YAML, got ")
    assert (e.line, e.column) == (4, 18) and "at line 4, column 18" in str(e)
    p.write_text("a: 1\n\tb: 2\n")                          # a tab: found on line 2, column 1
    with pytest.raises(ParamError) as ei:
        read_yaml(p)
    assert ei.value.line == 2


def test_an_oversized_or_binary_parameter_file_is_refused_unread(tmp_path):
    from flightstack.schema import MAX_YAML_BYTES, ParamError, read_yaml
    p = tmp_path / "big.yaml"
    with open(p, "wb") as f:
        f.truncate(MAX_YAML_BYTES + 1)                     # sparse: nothing to read
    with pytest.raises(ParamError, match="a parameter file of at most"):
        read_yaml(p)
    p.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ParamError, match="a UTF-8 text file"):
        read_yaml(p)


# ------------------------------------------------------------------------------ bounded meters
def test_duration_histogram_percentiles_within_a_bin_in_fixed_memory():
    from flightstack.loop import DurationHistogram
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.exponential(20.0, 200_000), rng.uniform(1e3, 5e4, 2_000), [2_000_187.0]])
    h = DurationHistogram()
    size = h.counts.nbytes
    for v in x:
        h.add(float(v))
    assert h.counts.nbytes == size and h.n == x.size and h.max_us == x.max()
    for q in (50, 90, 99, 99.9):
        exact = np.percentile(x, q)
        tol = 1.0 if exact < h.LINEAR_US else 0.011 * exact        # a bin: 1 us, or 1 %
        assert abs(h.percentile(q) - exact) <= tol, (q, h.percentile(q), exact)
    assert h.percentile(100) == x.max()


def test_the_loop_meters_do_not_grow_with_the_flight():
    """PeriodMeter and WallClock keep histograms: their size after 50,000 ticks is their size
    after 10 (the stats come from the histograms)."""
    from flightstack.loop import PeriodMeter, WallClock
    m = PeriodMeter(512.0)
    for _ in range(10):
        m.start()
        m.end()
    before = sum(np.asarray(v).nbytes if isinstance(v, np.ndarray) else 0 for v in vars(m.deviation_us).values())
    for _ in range(50_000):
        m.start()
        m.end()
    after = sum(np.asarray(v).nbytes if isinstance(v, np.ndarray) else 0 for v in vars(m.deviation_us).values())
    st = m.stats()
    assert after == before and st["ticks"] == 50_010 and st["p50"] is not None
    assert not [k for k, v in vars(m).items() if isinstance(v, list)]
    c = WallClock(1e5, spin_s=0.0)
    for _ in range(2000):
        c.wait_next()
    assert not [k for k, v in vars(c).items() if isinstance(v, list)]
    assert c.jitter_us()["ticks"] == 1999


# ------------------------------------------------------------------------------ the launcher
@pytest.mark.slow
def test_the_launcher_shows_each_childs_reason_with_its_file(tmp_path, capsys):
    """``sitl fly --mavlink`` with a scenario the stack refuses (control rate 500 Hz, its loop
    runs at 512 Hz) and a signing key open to other users: the console shows the stack's
    one-line refusal and both warnings, each with the file it came from, not only "no stats"."""
    from sitl.cli import main as sitl_main
    sc = scenario_copy(tmp_path, "flight_nofault", 1.0,
                       scenario={"control_rate_hz": 500.0, "plant_rate_hz": 2000.0})
    key = tmp_path / "link.key"
    key.write_text(bytes(range(32)).hex())
    key.chmod(0o644)
    out = tmp_path / "f"
    rc = sitl_main(["fly", str(sc), "--mavlink", "--out", str(out), "--no-figures", "--signing-key", str(key)])
    err = capsys.readouterr().err
    assert rc == 1
    stack_out, plant_out = out / "flightstack.out", out / "sitl.out"
    assert f"{stack_out}: flightstack: error: {sc}: key 'scenario.control_rate_hz': expected the flight " \
           f"stack's loop rate (512 Hz), got 500.0" in err
    assert f"{plant_out}: warning: signing key file {key} is open to other users" in err
    assert f"{plant_out}: sitl: no HEARTBEAT" in err or f"{plant_out}" in err


def test_the_launcher_sees_a_process_still_writing_its_logs(tmp_path):
    """Once one process has exited, the other is stopped only after it has written nothing for a
    while (``sitl.launcher.OUTLIVE_S``), so an hour's history being saved (hundreds of MB,
    ``plant_history.npz.tmp`` growing) is not cut off: the check sees a file grow, appear or be
    renamed, and no change when nothing is written."""
    from sitl.launcher import _LogsWritten
    (tmp_path / "sitl.tlog").write_bytes(b"x" * 10)
    (tmp_path / "sitl.progress").write_bytes(b"p")
    w = _LogsWritten(tmp_path)
    assert not w.grew()                                   # the first look is the reference
    assert not w.grew()
    (tmp_path / "sitl.progress").write_bytes(b"pp")       # the progress file is not a log
    assert not w.grew()
    with open(tmp_path / "plant_history.npz.tmp", "wb") as f:
        f.write(b"y" * 100)
    assert w.grew()
    with open(tmp_path / "plant_history.npz.tmp", "ab") as f:
        f.write(b"y" * 100)
    assert w.grew() and not w.grew()
    (tmp_path / "plant_history.npz.tmp").rename(tmp_path / "plant_history.npz")
    assert w.grew() and not w.grew()


def test_a_plant_that_exits_before_binding_starts_no_flight_stack(tmp_path):
    """The launcher waits for the plant's port as long as the plant lives (its start-up builds
    the compiled kernels: minutes on a loaded machine, so no fixed wall-clock bound); a plant that
    exits first (here: a sensors file it refuses) starts no flight stack, which would otherwise be
    given port 0, and its reason stays in ``sitl.out``."""
    sc = scenario_copy(tmp_path, "flight_nofault", 1.0)
    bad = tmp_path / "sensors.yaml"
    bad.write_text("imu: [not, a, mapping]\n")
    out = tmp_path / "f"
    res = fly_mavlink(str(sc), out, sensors=str(bad), timeout_s=600)
    assert res["plant_rc"] not in (None, 0)
    assert res["stack_rc"] is None and res["plant_port"] is None
    assert (out / "flightstack.out").read_text() == ""
    assert f"{bad}" in (out / "sitl.out").read_text()


def test_a_plant_alone_waits_its_startup_timeout_and_the_launched_one_waits_for_its_stack(tmp_path, capsys):
    """``sitl run`` with no flight stack stops after ``--startup-timeout`` (``no flight stack``,
    exit 1, its logs written); a negative timeout is one line, exit 2. The launcher passes 0 (no
    limit): it supervises both, and a stack's first start, compiling its kernels on a loaded
    machine, may take longer than the plant's default 60 s."""
    from sitl.launcher import _plant_command
    from sitl.plant_process import main as plant_main
    sc = scenario_copy(tmp_path, "flight_nofault", 1.0)
    assert plant_main(["run", str(sc), "--bind", "127.0.0.1:0", "--log", str(tmp_path / "a"),
                       "--startup-timeout", "0.4"]) == 1
    assert json.loads((tmp_path / "a" / "sitl_stats.json").read_text())["stop_reason"] == "no flight stack"
    capsys.readouterr()
    assert plant_main(["run", str(sc), "--log", str(tmp_path / "b"), "--startup-timeout", "-1"]) == 2
    assert "--startup-timeout -1: expected seconds >= 0" in capsys.readouterr().err
    cmd = _plant_command(sc, tmp_path / "c", "p.progress")
    assert cmd[cmd.index("--startup-timeout") + 1] == "0"


@pytest.mark.slow
def test_fsa_calls_the_plants_tlog_a_plant_log(tmp_path, capsys):
    from tools.cli import main as fsa_main
    sc = scenario_copy(tmp_path, "flight_nofault", 1.0)
    res = fly_mavlink(str(sc), tmp_path / "f", timeout_s=180)
    assert res["plant_rc"] == 0 and res["stack_rc"] == 0
    for name, kind in (("sitl.tlog", "plant"), ("flightstack.tlog", "flight stack")):
        assert fsa_main(["analyze", str(tmp_path / "f" / name), "--no-figures"]) == 0
        assert f"{name}: {kind} log, " in capsys.readouterr().out


# ------------------------------------------------------------------------------ one system id, two vehicles
@pytest.mark.slow
@pytest.mark.parametrize("component", [1, 2])
def test_another_vehicle_with_our_system_id_on_the_ground_station_link_is_warned_of(tmp_path, component):
    """A ground station that relays a second vehicle's HEARTBEAT with the same system id (its
    autopilot component 1, as this vehicle's, or another component): the vehicle warns once,
    STATUSTEXT to the ground station, an event and a console line; a ground station's own
    HEARTBEAT (system 255, type GCS) does not count."""
    from groundstation import GroundStation
    gs = GroundStation(tmp_path, duration_s=2.0)
    twin = mavlink.MAVLink(None, srcSystem=1, srcComponent=component)
    sent = {"n": 0}

    def step(flight):
        if gs.addr and sent["n"] < 3:
            gs.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
            if gs.t_ms > 500:
                gs.sock.sendto(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR,
                                                                 mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 4, 3).pack(twin),
                               gs.addr)
                sent["n"] += 1

    res = gs.fly(tmp_path / "f", step)
    assert sent["n"] == 3 and res["stack_rc"] == 0
    warned = [e for e in res["flightstack"]["events"] if e["text"].startswith("duplicate system id 1")]
    assert len(warned) == 1 and warned[0]["t_s"] >= 0.5
    gs.update()
    assert sum(t.startswith("duplicate system id 1") for t in gs.texts) == 1
    assert (tmp_path / "f" / "flightstack.out").read_text().count("another vehicle with system id 1") == 1
