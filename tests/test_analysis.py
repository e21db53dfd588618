"""Post-flight analysis of telemetry logs (``fsa``), on logs recorded here from real
SITL flights (plant and flight stack as two processes, lockstep, 6 s copies of the Sec. 5
scenarios) and from a pymavlink ground station on the stack's ground-station link.

Tolerances: the runner's metrics (``sitl fly --mavlink``: ``mavlink_history`` + ``flight_metrics``) take
the truth from the plant's float64 history, ``fsa`` from the HIL_STATE_QUATERNION the stack
logged (float32 quaternion, altitude in whole millimetres): attitude RMS within 1e-4 deg, height
RMS within 5e-5 m (0.5 mm rounding, averaged). Everything computed from the FCS record
(sigma, s, nu_eq, the saturation flags) is the same data: equal to 1e-12.
"""
from __future__ import annotations

import json
import math
import random
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from groundstation import GroundStation
from support import scenario_copy, tlog_records
from pymavlink import mavutil

from sitl.config import load_scenario
from flightstack.mavlink.tlog import TlogWriter
from flightstack.mavlink.protocol import mavlink
from flightstack.mavlink.fcs import DEBUG_SIZE
from flightstack.mavlink.messages import END_OF_FLIGHT
from sitl.launcher import fly_mavlink, mavlink_history
from tools import cli
from tools.gains import DEFAULT_MARGIN, DEFAULT_MAX_LOST_S
from tools.metrics import TRANSIENT_WINDOW_S, chattering, flight_metrics
from tools.tlog_flight import flight_from_tlog

pytestmark = pytest.mark.slow   # two-process SITL flights

CHANNELS = ("p", "q", "r", "T")


# --------------------------------------------------------------------------- flights
def _fly(folder: Path, name: str, controller=None, ks=None) -> dict:
    """Fly a 6 s copy of ``name``; the runner's metrics as ``sitl fly --mavlink`` computes them."""
    folder.mkdir(parents=True, exist_ok=True)
    sc = scenario_copy(folder, name, 6.0)
    res = fly_mavlink(str(sc), folder / "run", controller=controller, ks=ks, timeout_s=180)
    assert res["plant_rc"] == 0 and res["stack_rc"] == 0
    ref = flight_metrics(mavlink_history(res, load_scenario(sc)))
    return {"dir": folder / "run", "tlog": folder / "run" / "flightstack.tlog", "scenario": sc, "ref": ref, "res": res}


@pytest.fixture(scope="module")
def nofault(tmp_path_factory):
    """INDI-SMC/SMDO, flight_nofault, flown with the ``sitl fly --mavlink`` command itself (its metrics.json)."""
    from sitl.cli import main as sitl_main
    d = tmp_path_factory.mktemp("nofault")
    sc = scenario_copy(d, "flight_nofault", 6.0)
    assert sitl_main(["fly", str(sc), "--mavlink", "--out", str(d / "run"), "--gcs", "none"]) == 0
    ref = json.loads((d / "run" / "metrics.json").read_text())
    return {"dir": d / "run", "tlog": d / "run" / "flightstack.tlog", "scenario": sc, "ref": ref}


@pytest.fixture(scope="module")
def fault55(tmp_path_factory):
    return _fly(tmp_path_factory.mktemp("fault55"), "flight_fault55")


@pytest.fixture(scope="module")
def ndi_low(tmp_path_factory):
    """NDI-SMC/SMDO with INDI's gains, no fault: loses sliding (README, Sec. 5.2)."""
    return _fly(tmp_path_factory.mktemp("ndi_low"), "flight_nofault", "flight_ndi_smc", [20.0, 20.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def ndi_low_fault55(tmp_path_factory):
    """NDI-SMC/SMDO with INDI's gains, damaged rotor: loses sliding and crashes (Sec. 5.3)."""
    return _fly(tmp_path_factory.mktemp("ndi_low_fault55"), "flight_fault55", "flight_ndi_smc",
                [20.0, 20.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def ndi_hg(tmp_path_factory):
    """NDI-SMC/SMDO with the high gains diag(20, 50, 20, 10), no fault: holds sliding."""
    return _fly(tmp_path_factory.mktemp("ndi_hg"), "flight_nofault", "flight_ndi_smc")


@pytest.fixture(scope="module")
def gcs_flight(tmp_path_factory):
    """A ground station records every packet it receives (TlogWriter), fetches the parameters,
    asks for the FCS record at 64 Hz and injects a rotor fault at 3 s of flight. ``gcs.tlog``
    leaves the FCS records out (a ground station that did not ask for them: the link's
    default), ``gcs_fcs.tlog`` keeps them."""
    d = tmp_path_factory.mktemp("gcs")
    gcs = GroundStation(d)
    tlog, tlog_fcs = TlogWriter(d / "gcs.tlog"), TlogWriter(d / "gcs_fcs.tlog")
    st = {"asked": False, "fault": False}

    def poll(flight):
        now = int(time.time() * 1e6)                 # a ground station stamps what it receives
        for m in gcs.new:
            tlog_fcs.write(now, bytes(m.get_msgbuf()))
            if m.get_type() != "DEBUG_FLOAT_ARRAY":
                tlog.write(now, bytes(m.get_msgbuf()))
        tlog.flush()
        tlog_fcs.flush()
        if gcs.addr and not st["asked"]:
            st["asked"] = True
            gcs.send(mavlink.MAVLink_param_request_list_message(1, 1))
            gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"SYS_FAILURE_EN", 1, mavlink.MAV_PARAM_TYPE_REAL32))
            gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY, 1e6 / 64)
        if gcs.addr and not st["fault"] and gcs.t_ms > 3000:
            st["fault"] = True
            gcs.command(mavlink.MAV_CMD_INJECT_FAILURE, mavlink.FAILURE_UNIT_SYSTEM_MOTOR,
                        mavlink.FAILURE_TYPE_WRONG, 3, 0.5)

    res = gcs.fly(d / "f", poll)
    tlog.close()
    tlog_fcs.close()
    assert st["fault"] and res["stack_rc"] == 0
    return {"gcs_tlog": d / "gcs.tlog", "gcs_fcs_tlog": d / "gcs_fcs.tlog", "stack_tlog": d / "f" / "flightstack.tlog",
            "res": res, "dir": d}


def _fsa(argv, capsys) -> tuple[int, str, str]:
    rc = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def _count(path: Path, mtype: str) -> int:
    """Records of one type, counted with pymavlink's own tlog reader."""
    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    n = 0
    while (m := conn.recv_match()) is not None:
        n += m.get_type() == mtype
    conn.close()
    return n


def _record_starts(data: bytes) -> list:
    """The byte offset of every record of a tlog's bytes."""
    starts, i = [], 0
    for _, pkt in tlog_records(data):
        starts.append(i)
        i += 8 + len(pkt)
    return starts


# --------------------------------------------------------------------------- metrics
def _assert_metrics_match(m: dict, ref: dict) -> None:
    assert m["crashed"] == ref["crashed"]
    assert m["controller"] == ref["controller"] and m["ks"] == ref["ks"]
    # the runner's fault_time_s is the start of the post-fault window, fsa's post_fault_from_s
    assert m["post_fault_from_s"] == pytest.approx(ref["fault_time_s"])
    for key in ("rms_error_deg", "rms_error_post_fault_deg"):
        if ref[key] is None:
            assert m[key] is None
            continue
        for a in ("phi", "theta", "psi"):
            assert abs(m[key][a] - ref[key][a]) < 1e-4, (key, a)
    if ref["height_rms_error_m"] is None:
        assert m["height_rms_error_m"] is None
    else:
        assert abs(m["height_rms_error_m"] - ref["height_rms_error_m"]) < 5e-5
    for key in ("max_abs_nu_eq", "max_abs_sigma", "sliding_lost_s", "sliding_lost_post_fault_s", "rotor_saturated_s"):
        if ref[key] is None:
            assert m[key] is None, key
        else:
            np.testing.assert_allclose(m[key], ref[key], rtol=1e-12, atol=1e-12, err_msg=key)


def test_console_script_is_registered():
    from importlib.metadata import entry_points
    eps = {e.name: e.value for e in entry_points(group="console_scripts")}
    assert eps.get("fsa") == "tools.cli:main"


def test_analyze_matches_the_runner_without_fault(nofault, tmp_path, capsys):
    out = tmp_path / "a"
    rc, stdout, err = _fsa(["analyze", nofault["tlog"], "--scenario", nofault["scenario"], "--out", out], capsys)
    assert rc == 0 and "Traceback" not in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["log_kind"] == "flight stack" and m["control_rate_hz"] == 512.0
    _assert_metrics_match(m, nofault["ref"])
    # no fault: no fault time, the post-fault metrics from the scenario's window, said so
    assert m["fault_time_s"] is None and m["fault_source"] is None
    assert m["post_fault_source"].endswith("metrics.post_fault_from_s")
    assert "no fault in the flight; post-fault window from 1.000 s" in stdout and "fault time" not in stdout
    # every figure of the paper's set, and the report names the chattering measure
    for name in ("tracking.png", "sliding.png", "nu_eq.png", "rotors.png", "psd.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = (out / "summary.md").read_text()
    assert "RMS of the first difference per control tick" in summary
    # chattering as defined: the RMS first difference of the logged w_cmd from 1 s
    h = flight_from_tlog(nofault["tlog"])
    w = h["w_cmd"][h.t >= 1.0].astype(np.float64)                  # logged as float32
    expect = np.sqrt(np.mean(np.diff(w, axis=0) ** 2, axis=0))
    np.testing.assert_allclose(m["chattering"]["w_cmd_rad_s"], expect, rtol=1e-9)
    # the plant's end-of-flight text and the mocap record are read from the log
    assert m["crash_reason"] == "end of flight" and m["events"]["mocap"]["received"] == _count(nofault["tlog"],
                                                                                               "ATT_POS_MOCAP")


def test_analyze_matches_the_runner_with_the_damaged_rotor(fault55, tmp_path, capsys):
    out = tmp_path / "b"
    rc, _, _ = _fsa(["analyze", fault55["tlog"], "--scenario", fault55["scenario"], "--out", out, "--no-figures"],
                    capsys)
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    _assert_metrics_match(m, fault55["ref"])
    # the fault as it happened (rotor 3 damaged from t = 0), the metrics window from the scenario's 1 s
    assert m["fault_source"] == "scenario flight_fault55_6s: faults[0]" and m["fault_time_s"] == 0.0
    assert m["post_fault_from_s"] == 1.0 and m["fault_text"].endswith("from the start")
    # peak transient: the largest error in [t_f, t_f + 2 s], against the plant's float64 truth
    from flightstack.control.outer import wrap_pi
    h = mavlink_history(fault55["res"], load_scenario(fault55["scenario"]))
    tf = fault55["ref"]["fault_time_s"]
    win = (h.t >= tf) & (h.t <= tf + TRANSIENT_WINDOW_S)
    err = np.rad2deg(np.abs(wrap_pi.py_func(h["euler_c_rad"] - h["euler_rad"])))[win].max(axis=0)
    for i, a in enumerate(("phi", "theta", "psi")):
        assert abs(m["peak_transient"][f"{a}_deg"] - err[i]) < 1e-4
    eh = np.abs(h["height_c_m"] + h["position_ned_m"][:, 2])[win].max()
    assert abs(m["peak_transient"]["height_m"] - eh) < 1e-3


def test_mavlink_runs_measure_every_sliding_band(fault55):
    """A two-process run's metrics carry the time off the band at every band factor of the
    scenario's ``sliding_band_sensitivity`` (3, 10, 30 K_s dt), as an in-process run's do, so that
    ``sitl campaign claims`` judges MAVLink campaigns under every band: the scenario's own factor
    (3) gives ``sliding_lost_s`` itself, and a wider band is never left for longer."""
    m = fault55["ref"]
    by = m["sliding_lost_s_by_band"]
    assert sorted(by, key=float) == ["3", "10", "30"]
    assert by["3"] == m["sliding_lost_s"]
    for i in range(4):
        assert by["3"][i] >= by["10"][i] >= by["30"][i] >= 0.0
    assert m["sliding_lost_post_fault_s_by_band"]["3"] == m["sliding_lost_post_fault_s"]


def test_analyze_matches_the_runner_on_a_crash(ndi_low_fault55, tmp_path, capsys):
    out = tmp_path / "c"
    rc, _, _ = _fsa(["analyze", ndi_low_fault55["tlog"], "--scenario", ndi_low_fault55["scenario"], "--out", out,
                     "--no-figures"], capsys)
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["crashed"] is True and m["crash_reason"].startswith("crashed")
    _assert_metrics_match(m, ndi_low_fault55["ref"])


# --------------------------------------------------------------------------- gains
def _gains(flight, tmp_path, capsys) -> dict:
    js = tmp_path / "gains.json"
    rc, stdout, _ = _fsa(["gains", flight["tlog"], "--scenario", flight["scenario"], "--json", js], capsys)
    assert rc == 0
    adv = json.loads(js.read_text())
    assert [c["channel"] for c in adv["channels"]] == list(CHANNELS)
    for c in adv["channels"]:
        assert f"{c['channel']:<3}" in stdout and c["verdict"] in stdout
    return adv


@pytest.mark.parametrize("flight_name", ["ndi_low", "ndi_low_fault55"])
def test_gains_too_low_where_sliding_was_lost(flight_name, request, tmp_path, capsys):
    flight = request.getfixturevalue(flight_name)
    adv = _gains(flight, tmp_path, capsys)
    lost_ref = flight["ref"]["sliding_lost_s"]
    assert max(lost_ref) > DEFAULT_MAX_LOST_S                  # the flight did lose sliding
    for c, lost in zip(adv["channels"], lost_ref):
        assert c["sliding_lost_s"] == pytest.approx(lost, abs=1e-12)
        if lost > DEFAULT_MAX_LOST_S:
            assert c["verdict"] == "too low", c
            assert c["ks_needed"] > c["ks_flown"]              # the estimate agrees with the verdict
            # the reported intervals cover the time off the band
            assert sum(b - a for a, b in c["lost_intervals_s"]) >= lost - 1e-5     # rounded to 1 us
        else:
            assert c["verdict"] == "enough" or c["ks_needed"] > c["ks_flown"], c
        if c["verdict"] == "enough":
            assert c["ks_needed"] <= c["ks_flown"]
    if flight_name == "ndi_low":                                # Sec. 5.2: s_r diverges; roll is held
        by = {c["channel"]: c for c in adv["channels"]}
        assert by["r"]["verdict"] == "too low" and by["p"]["verdict"] == "enough"


def test_gains_enough_where_sliding_held(ndi_hg, tmp_path, capsys):
    adv = _gains(ndi_hg, tmp_path, capsys)
    assert max(ndi_hg["ref"]["sliding_lost_s"]) <= DEFAULT_MAX_LOST_S
    for c, nu_max, lost in zip(adv["channels"], ndi_hg["ref"]["max_abs_nu_eq"], ndi_hg["ref"]["sliding_lost_s"]):
        assert c["verdict"] == "enough", c
        # K_s,needed = eta + max|eps|, eta = margin x max|eps|; sliding held: max|eps| >= max|nu_eq| from 1 s
        assert c["ks_needed"] == pytest.approx((1 + DEFAULT_MARGIN) * c["eps_estimate"])
        assert c["ks_needed"] <= c["ks_flown"]
        if lost == 0.0:
            assert c["eps_held_max"] >= nu_max - 1e-12


# --------------------------------------------------------------------------- damaged logs, bad input
def test_truncated_log_is_analysed_up_to_the_damage(nofault, tmp_path):
    data = nofault["tlog"].read_bytes()
    starts = _record_starts(data)
    cut_record = starts[len(starts) // 2]
    bad = tmp_path / "truncated.tlog"
    bad.write_bytes(data[:cut_record + 17])                # the last record cut inside its header
    py_fsa = Path(sys.executable).parent / "fsa"
    cmd = [str(py_fsa)] if py_fsa.exists() else [sys.executable, "-m", "tools.cli"]
    p = subprocess.run(cmd + ["analyze", str(bad), "--out", str(tmp_path / "t"), "--no-figures", "--quiet",
                              "--ks", "20,20,1,1"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "Traceback" not in p.stderr
    assert f"truncated: the last 17 bytes (from byte {cut_record}" in p.stderr
    m = json.loads((tmp_path / "t" / "metrics.json").read_text())
    good = tmp_path / "good_part.tlog"
    good.write_bytes(data[:cut_record])
    assert m["events"]["ticks"]["count"] == _count(good, "DEBUG_FLOAT_ARRAY")
    assert m["damage"] == [{"kind": "truncated", "offset": cut_record, "length": 17,
                            "after_t_s": m["damage"][0]["after_t_s"]}]
    assert abs(m["damage"][0]["after_t_s"] - flight_from_tlog(good).t[-1]) < 2e-3


def test_corrupted_bytes_are_skipped_and_reported(nofault, tmp_path, capsys):
    data = bytearray(nofault["tlog"].read_bytes())
    starts = _record_starts(bytes(data))
    at = len(data) // 3
    data[at:at + 300] = random.Random(300).randbytes(300)
    bad = tmp_path / "corrupt.tlog"
    bad.write_bytes(bytes(data))
    rc, _, err = _fsa(["analyze", bad, "--out", tmp_path / "c", "--no-figures", "--ks", "20,20,1,1"], capsys)
    assert rc == 0
    first_hit = max(s for s in starts if s <= at)          # the record the damage starts in
    assert f"damaged data at byte {first_hit} " in err
    m = json.loads((tmp_path / "c" / "metrics.json").read_text())
    full = flight_from_tlog(nofault["tlog"])
    assert m["flight_s"] == pytest.approx(full.t[-1], abs=1e-6)     # read on past the damage
    assert 0 < len(full.t) - m["events"]["ticks"]["count"] <= 2      # at most the ticks in 300 bytes


def test_bad_input_one_line_exit_2(tmp_path, capsys):
    missing = tmp_path / "nothere.tlog"
    not_tlog = tmp_path / "scenario.yaml"
    not_tlog.write_text(load_scenario("flight_nofault").path.read_text() * 20)
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    for path in (missing, not_tlog, empty):
        for cmd in (["analyze", path], ["gains", path], ["export", path, "--csv", tmp_path / "x"]):
            rc, _, err = _fsa(cmd, capsys)
            assert rc == 2, (cmd, err)
            lines = err.strip().splitlines()
            assert len(lines) == 1 and str(path) in lines[0] and "Traceback" not in err
    rc, _, err = _fsa(["analyze", missing, "--ks", "1,2"], capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1


# --------------------------------------------------------------------------- export
def test_export_csv_one_row_per_packet(nofault, tmp_path, capsys):
    out = tmp_path / "csv"
    rc, _, _ = _fsa(["export", nofault["tlog"], "--csv", out, "--quiet"], capsys)
    assert rc == 0
    import csv
    with open(out / "fcs_debug.csv") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    assert len(body) == _count(nofault["tlog"], "DEBUG_FLOAT_ARRAY")
    assert len(header) == 2 + DEBUG_SIZE and header[2:6] == ["sigma_p", "sigma_q", "sigma_r", "sigma_T"]
    h = flight_from_tlog(nofault["tlog"])
    col = header.index("nu_eq_q")
    np.testing.assert_allclose([float(r[col]) for r in body], h["nu_eq"][:, 1], rtol=1e-7, atol=1e-12)
    with open(out / "esc.csv") as f:
        assert sum(1 for _ in f) - 1 == _count(nofault["tlog"], "ESC_TELEMETRY_1_TO_4")
    texts = (out / "statustext.csv").read_text()
    assert END_OF_FLIGHT in texts
    assert (out / "truth.csv").exists()


# --------------------------------------------------------------------------- compare
def test_compare_overlays_and_tabulates(nofault, fault55, tmp_path, capsys):
    out = tmp_path / "cmp"
    rc, stdout, _ = _fsa(["compare", nofault["tlog"], fault55["tlog"], "--labels", "intact,damaged",
                          "--scenario", nofault["scenario"], "--out", out], capsys)
    assert rc == 0
    table = (out / "compare.md").read_text()
    assert "| metric | intact | damaged |" in table
    ms = json.loads((out / "metrics.json").read_text())
    assert [m["label"] for m in ms] == ["intact", "damaged"]
    row = next(line for line in table.splitlines() if line.startswith("| time off the band [s]"))
    cells = [c.strip() for c in row.strip("|").split("|")[1:]]
    assert cells == ["(" + ", ".join(f"{x:.3g}" for x in m["sliding_lost_s"]) + ")" for m in ms]
    for name in ("tracking.png", "sliding.png", "nu_eq.png", "rotors.png", "psd.png"):
        assert (out / name).stat().st_size > 10_000


# --------------------------------------------------------------------------- ground station
def test_ground_station_tlog(gcs_flight, tmp_path, capsys):
    out = tmp_path / "g"
    rc, stdout, err = _fsa(["analyze", gcs_flight["gcs_tlog"], "--out", out], capsys)
    assert rc == 0 and "Traceback" not in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["log_kind"] == "ground station"
    # what the ground-station link does not carry is listed, in metrics.json, summary and stdout
    for sig in ("sigma", "s", "nu_eq", "u_smc", "u", "height_c_m", "truth"):
        assert sig in m["missing_signals"]
    summary = (out / "summary.md").read_text()
    assert "## Signals the log lacks" in summary and "`nu_eq`" in summary
    assert "the log lacks:" in stdout and "nu_eq" in stdout
    assert (out / "tracking.png").exists() and (out / "rotors.png").exists()
    for name in ("sliding.png", "nu_eq.png", "psd.png"):
        assert not (out / name).exists() and f"{name} not written" in stdout
    assert m["sliding_lost_s"] is None and m["chattering"]["nu_eq"] is None
    # settings read from the log: the gains (PARAM_VALUE) and the law, as the stack flew them
    stats = gcs_flight["res"]["flightstack"]
    assert m["ks"] == stats["ks"] and m["ks_source"].startswith("PARAM_VALUE")
    assert m["controller"] == stats["controller"]
    # the fault time from the relayed STATUSTEXT, close to the stack's own record of the event
    t_event = next(e["t_s"] for e in stats["events"] if e["text"].startswith("FAULT:"))
    assert m["fault_source"].startswith("STATUSTEXT") and abs(m["fault_time_s"] - t_event) < 0.05
    # the attitude tracking error is the stack's (estimate vs command) at the streamed ticks
    h = flight_from_tlog(gcs_flight["stack_tlog"])
    conn = mavutil.mavlink_connection(str(gcs_flight["gcs_tlog"]), dialect="ardupilotmega")
    att_ms = []
    while (msg := conn.recv_match(type="ATTITUDE")) is not None:
        att_ms.append(msg.time_boot_ms)
    tick_ms = np.floor(h.t * 1000).astype(int)           # the stack's int(t_s * 1000)
    rows = np.searchsorted(tick_ms, att_ms)
    from flightstack.control.outer import wrap_pi
    e = np.rad2deg(wrap_pi.py_func(h["euler_c_rad"][rows] - h["euler_est_rad"][rows]))
    keep = np.asarray([t >= 1000 for t in att_ms])
    for i, a in enumerate(("phi", "theta", "psi")):
        assert abs(m["rms_error_deg"][a] - math.sqrt(np.mean(e[keep, i] ** 2))) < 1e-3
    # rotor speeds from the relayed ESC telemetry; no switching-gain advice without s and nu_eq
    assert m["sources"]["rotor_speed_rad_s"].startswith("ESC_TELEMETRY_1_TO_4")
    rc, _, err = _fsa(["gains", gcs_flight["gcs_tlog"]], capsys)
    assert rc == 1 and "cannot advise" in err and "nu_eq" in err


def test_stack_tlog_of_a_ground_station_fault(gcs_flight, tmp_path, capsys):
    """The fault injected from the ground station is in the stack's own log as STATUSTEXT and
    sets the post-fault window there too."""
    rc, _, _ = _fsa(["analyze", gcs_flight["stack_tlog"], "--out", tmp_path / "s", "--no-figures"], capsys)
    assert rc == 0
    m = json.loads((tmp_path / "s" / "metrics.json").read_text())
    t_event = next(e["t_s"] for e in gcs_flight["res"]["flightstack"]["events"] if e["text"].startswith("FAULT:"))
    assert abs(m["fault_time_s"] - t_event) <= 1.0 / 512 + 1e-9
    assert m["rms_error_pre_fault_deg"] is not None and m["rms_error_post_fault_deg"] is not None


def test_ground_station_tlog_with_fcs_below_the_loop_rate(gcs_flight, tmp_path, capsys):
    """A ground station that asked for the FCS record at 64 Hz: the sliding quantities are
    analysed per record (nothing per tick), the gain advice uses nu_eq while s was in its band."""
    out = tmp_path / "gf"
    rc, stdout, _ = _fsa(["analyze", gcs_flight["gcs_fcs_tlog"], "--out", out, "--no-figures"], capsys)
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["log_kind"] == "ground station" and m["per_tick"] is False
    assert abs(m["fcs_record_rate_hz"] - 64.0) < 1.0 and m["control_rate_hz"] == 512.0
    assert "per_tick_fcs" in m["missing_signals"] and "nu_eq" not in m["missing_signals"]
    assert m["chattering"]["nu_eq"] is None and m["height_rms_error_m"] is not None
    # the 64 Hz records are a subset of the stack's ticks: their largest |nu_eq| cannot exceed the stack's,
    # and it is the largest over the stack's ticks at the recorded stamps (the same float32 values)
    h = flight_from_tlog(gcs_flight["stack_tlog"])
    full = np.abs(h["nu_eq"][h.t >= 1.0]).max(axis=0)
    assert np.all(np.asarray(m["max_abs_nu_eq"]) <= full + 1e-12)
    rec = flight_from_tlog(gcs_flight["gcs_fcs_tlog"]).signals["nu_eq"]
    rows = np.searchsorted(h.t, rec.t_s)
    assert np.all(rows < h.t.size) and np.array_equal(h.t[rows], rec.t_s)         # every record is a tick
    np.testing.assert_array_equal(h["nu_eq"][rows], rec.values)
    at_stamps = np.abs(h["nu_eq"][rows][rec.t_s >= 1.0]).max(axis=0)
    np.testing.assert_allclose(m["max_abs_nu_eq"], at_stamps, rtol=0, atol=1e-12)
    # nu_eq is a low-pass (tau >= 0.1 s) of K_s sign(s): sampled at 64 Hz its peaks are not missed
    assert np.all(at_stamps >= 0.5 * full) and np.all(full > 0)
    js = tmp_path / "g.json"
    rc, _, _ = _fsa(["gains", gcs_flight["gcs_fcs_tlog"], "--json", js], capsys)
    adv = json.loads(js.read_text())
    assert rc == 0 and adv["per_tick"] is False
    assert all(c["eps_off_band_lower_bound"] is None and c["eps_held_max"] is not None for c in adv["channels"])


# --------------------------------------------------------------------------- definitions
def test_chattering_is_the_rms_first_difference():
    a = 0.7
    k = np.arange(1000)
    x = np.column_stack([a * (-1.0) ** k, np.full(k.size, 3.0)])     # switching every tick, constant
    assert chattering(x) == pytest.approx([2 * a, 0.0])


def test_reader_agrees_with_pymavlink(nofault):
    from flightstack.mavlink.tlog import read_tlog
    tl = read_tlog(nofault["tlog"])
    conn = mavutil.mavlink_connection(str(nofault["tlog"]), dialect="ardupilotmega")
    seen = {}
    while (m := conn.recv_match()) is not None:
        seen.setdefault(m.get_type(), []).append(m)
    assert {k: len(v) for k, v in seen.items()} == tl.counts and not tl.damage
    for name, msgs in seen.items():
        arr = tl.messages[name]
        for f in msgs[-1].get_fieldnames():
            v, w = getattr(msgs[-1], f), arr.data[f][-1]
            if isinstance(v, str):
                assert bytes(w).decode() == v
            else:
                np.testing.assert_array_equal(np.asarray(v, dtype=float), np.asarray(w, dtype=float))
    # the flight clock: a record without a time field gets the time of the tick it was logged in
    # (lockstep stamps: the epoch of the first tick + simulated time)
    assert tl.first_stamp_us == struct.unpack(">Q", nofault["tlog"].read_bytes()[:8])[0]
    esc = tl.messages["ESC_TELEMETRY_1_TO_4"]
    np.testing.assert_allclose(esc.t_s, (esc.stamp_us - tl.first_stamp_us) * 1e-6, atol=1e-9)
