"""The Python API (``flightlab``): flights as objects with DataFrames, overrides validated as the
files are, one documented exception per user mistake, the kernels in a loop of one's own, the
gains search's reasons, a scheduler that is not there, and an import that compiles nothing.

Each test asserts a physical or numerical fact of the flights it flies (short: 6 s of
``sim_fault50``, the fault at 5 s), or the exact exception and the key its message names.
"""
from __future__ import annotations

import json
import socket
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml

import flightlab as fl
from flightlab import kernels
from flightstack.config import controller_from_data, load_controller
from flightstack.config import load_scenario as autopilot_scenario
from sitl.inprocess import fly as fly_inprocess

SHORT = {"scenario": {"duration_s": 6.0}}      # the fault at 5 s, 1 s after it


@pytest.fixture(scope="module")
def short_flight():
    return fl.fly("sim_fault50", scenario_overrides=SHORT)


def test_history_is_a_dataframe_on_the_tick_grid_with_units(short_flight):
    f = short_flight
    h = f.history
    assert h.index.name == "t_s" and len(h) == 3000                   # 6 s at 500 Hz
    assert np.allclose(np.diff(h.index.to_numpy()), 1 / 500.0)
    assert np.array_equal(h["s_q"].to_numpy(), f.data["s"][:, 1])     # channel q of the SMDO's s
    assert np.array_equal(h["height_m"].to_numpy(), -h["position_ned_m_d"].to_numpy())
    assert np.array_equal(h["w_cmd_3"].to_numpy(), f.data["w_cmd"][:, 2])
    cols = f.columns()
    assert cols.loc["s_q", "unit"] == "rad/s" and cols.loc["s_T", "unit"] == "m/s"
    assert cols.loc["euler_rad_theta", "unit"] == "rad" and cols.loc["nu_eq_T", "unit"] == "m/s^2"
    assert set(cols.index) == set(h.columns)
    # rotor 3 loses half its effectiveness at t = 5 s, as the scenario says
    eff = h["effectiveness_3"]
    assert eff[eff.index < 5.0].eq(1.0).all() and eff[eff.index >= 5.0].eq(0.5).all()
    assert f.metrics["scenario"] == "sim_fault50" and not f.crashed
    assert f.label == "sim_fault50 indi-smc"


def test_a_gain_changed_from_python_changes_the_flight(short_flight):
    """K_s,q 2 -> 6: the q channel's time off its band (which scales with K_s: band 3 K_s dt)
    and the flight's K_s metadata follow the override."""
    g = fl.fly("sim_fault50", scenario_overrides=SHORT, controller_overrides={"inner_loop": {"k_s": [2, 6, 0.5, 1]}})
    assert g.metrics["ks"] == [2.0, 6.0, 0.5, 1.0] and short_flight.metrics["ks"] == [2.0, 2.0, 0.5, 1.0]
    assert np.allclose(g.history["ks_q"], 6.0)
    assert g.metrics["sliding_lost_s"][1] < short_flight.metrics["sliding_lost_s"][1]
    # the same flight through the keyword ks and through the command line's path
    k = fl.fly("sim_fault50", ks=[2, 6, 0.5, 1], scenario_overrides=SHORT)
    assert np.array_equal(k.history["s_q"].to_numpy(), g.history["s_q"].to_numpy())


@pytest.mark.parametrize("kwargs, key", [
    ({"scenario_overrides": {"scenario": {"duration_s": -1.0}}}, "scenario.duration_s"),
    ({"scenario_overrides": {"scenario": {"durations": 3.0}}}, "scenario.durations"),
    ({"scenario_overrides": {"faults": [{"rotor": 5, "effectiveness": 0.5, "time_s": 1.0}]}}, "faults[0].rotor"),
    ({"controller_overrides": {"inner_loop": {"k_s": [-1.0, 2.0, 0.5, 1.0]}}}, "inner_loop.k_s"),
    ({"controller_overrides": {"inner_loop": {"k_s": [1.0, 2.0]}}}, "inner_loop.k_s"),
    ({"controller_overrides": {"controller": {"type": "pid"}}}, "controller.type"),
    ({"ks": [-1.0, 2.0, 3.0, 4.0]}, "ks"),
    ({"ks": [1.0, 2.0, 3.0]}, "ks"),
    ({"ks": [1.0, 2.0, float("nan"), 4.0]}, "ks"),
])
def test_a_bad_value_raises_param_error_naming_the_key(kwargs, key):
    with pytest.raises(fl.ParamError) as exc:
        fl.fly("sim_fault50", **kwargs)
    assert exc.value.key == key and f"key '{key}'" in str(exc.value)


def test_an_unknown_name_raises_param_error_listing_the_known_ones():
    with pytest.raises(fl.ParamError, match=r"expected a scenario name \(one of: .*sim_fault50"):
        fl.fly("sim_fault5O")
    with pytest.raises(fl.ParamError, match="a controller name"):
        fl.fly("sim_fault50", "indi-pid")
    with pytest.raises(fl.ParamError, match="a studie name|a study name|studies"):
        fl.study("sec44")


def test_the_internal_calls_no_longer_trip_on_their_own_outputs():
    """The issue's confusions: ``fly()`` given the autopilot's scenario, a loaded controller given
    back to ``controller_from_data``, an edited controller dict and ``ks`` checked as files are."""
    ctrl = load_controller("indi-smc")
    again = controller_from_data(ctrl, "edited")
    assert np.array_equal(again["inner_loop"]["k_s"], ctrl["inner_loop"]["k_s"])
    sc = fl.load_scenario("sim_fault50", SHORT)
    fd = fly_inprocess(autopilot_scenario("sim_nofault"), ctrl)          # the autopilot's sections only
    assert fd.meta["scenario"] == "sim_nofault" and not fd.meta["crashed"]
    bad = dict(ctrl, inner_loop=dict(ctrl["inner_loop"], k_s=np.array([-1.0, 2.0, 0.5, 1.0])))
    with pytest.raises(fl.ParamError, match="inner_loop.k_s"):
        fly_inprocess(sc, bad)
    with pytest.raises(fl.ParamError, match="key 'ks'"):
        fly_inprocess(sc, ctrl, ks=[-1, 2, 3, 4])


def test_overrides_merge_into_the_file_and_leave_both_unchanged():
    base = {"a": {"b": 1, "c": [1, 2]}, "d": 3}
    over = {"a": {"c": [5]}, "e": 4}
    assert fl.merge_overrides(base, over) == {"a": {"b": 1, "c": [5]}, "d": 3, "e": 4}
    assert base == {"a": {"b": 1, "c": [1, 2]}, "d": 3} and over == {"a": {"c": [5]}, "e": 4}
    sc = fl.load_scenario("sim_fault50", {"faults": [], "scenario": {"duration_s": 2.0}})
    assert sc.data["faults"] == [] and sc.data["scenario"]["duration_s"] == 2.0
    assert sc.data["scenario"]["control_rate_hz"] == 500.0          # the rest of the file kept


def test_compare_and_gains_of_flights(short_flight, tmp_path):
    g = fl.fly("sim_fault50", ks=[2, 6, 0.5, 1], scenario_overrides=SHORT)
    table = fl.compare([short_flight, g], labels=["K_s,q 2", "K_s,q 6"], out=tmp_path)
    assert list(table.index) == ["K_s,q 2", "K_s,q 6"]
    assert table.loc["K_s,q 6", "sliding_lost_s_q"] == g.metrics["sliding_lost_s"][1]
    assert sorted(p.name for p in tmp_path.glob("*.png"))
    adv = fl.gains(short_flight)
    assert [c["channel"] for c in adv["channels"]] == ["p", "q", "r", "T"]
    m = fl.analyze(short_flight, tmp_path / "a", figures=False)
    assert json.loads((tmp_path / "a" / "metrics.json").read_text())["ks"] == m["ks"] == [2.0, 2.0, 0.5, 1.0]


def test_fly_with_out_writes_what_sitl_fly_writes(tmp_path):
    f = fl.fly("sim_nofault", scenario_overrides={"scenario": {"duration_s": 2.0}}, out=tmp_path)
    back = fl.load_history(tmp_path)
    assert np.array_equal(back.history["s_q"].to_numpy(), f.history["s_q"].to_numpy())
    assert json.loads((tmp_path / "metrics.json").read_text())["sliding_lost_s"] == f.metrics["sliding_lost_s"]


def test_a_study_from_python(tmp_path):
    study = tmp_path / "mini.yaml"
    study.write_text(yaml.safe_dump({"study": {"claims": "none"}, "runs": [
        {"scenario": str(_short_scenario(tmp_path)), "controller": "indi_smc", "label": "INDI"},
        {"scenario": str(_short_scenario(tmp_path)), "controller": "ndi_smc", "ks": [2.0, 2.0, 0.5, 1.0],
         "label": "NDI low"}]}))
    s = fl.study(study, tmp_path / "out")
    assert list(s.table["label"]) == ["INDI", "NDI low"] and s.claims.empty
    assert s.table.loc[1, "ks"] == [2.0, 2.0, 0.5, 1.0]
    h = s.flight("NDI low").history
    assert h.index[-1] == pytest.approx(3.0 - 1 / 500.0) or s.table.loc[1, "crashed"]


def _short_scenario(folder: Path) -> Path:
    p = folder / "sim_fault50_3s.yaml"
    if not p.exists():
        data = yaml.safe_load(fl.load_scenario("sim_fault50").path.read_text())
        data["scenario"]["duration_s"] = 3.0
        p.write_text(yaml.safe_dump(data))
    return p


def test_the_kernels_in_a_loop_of_ones_own():
    """At the hover trim (rotor speeds giving T = m g, level, at the commanded height) the
    controller's first and hundredth rotor commands are that trim: the kernels fed by hand."""
    af = fl.load_scenario("sim_nofault").airframe
    m, g, k = af["airframe"]["mass_kg"], af["environment"]["gravity_m_s2"], af["simple_model"]["thrust_coeff_k"]
    w_hover = np.sqrt(m * g / (4 * k))
    P = kernels.controller_params("indi-smc", control_rate_hz=500.0)
    ctrl = kernels.FlightController(P)
    meas = np.zeros(kernels.MEAS_SIZE)
    meas[kernels.MEAS_THRUST_PER_MASS] = g
    meas[kernels.MEAS_HEIGHT] = 1.0
    meas[kernels.MEAS_ROTOR_SPEEDS] = w_hover
    sp = np.zeros(kernels.SETPOINT_SIZE)
    sp[kernels.SP_HEIGHT] = 1.0
    for _ in range(100):
        w = ctrl.step(meas, sp)
    assert np.allclose(w, w_hover, rtol=0.02), (w, w_hover)
    assert ctrl.output[kernels.OUTPUT_FIELDS["s"][0]].shape == (4,)
    with pytest.raises(fl.ParamError, match="key 'ks'"):
        kernels.controller_params("indi-smc", ks=[1, 2, 3])


def test_importing_compiles_nothing_and_opens_no_socket():
    code = """
import socket, sys
def refuse(*a, **k):
    raise AssertionError("network touched on import")
socket.socket.connect = refuse
socket.socket.bind = refuse
socket.create_connection = refuse
import flightlab, flightlab.kernels
from numba.core.registry import CPUDispatcher
compiled = [n for mod in list(sys.modules.values()) for n, v in vars(mod).items()
            if isinstance(v, CPUDispatcher) and v.overloads]
kernels = [n for mod in list(sys.modules.values()) for n, v in vars(mod).items() if isinstance(v, CPUDispatcher)]
print(len(kernels), compiled, "distributed" in sys.modules, "matplotlib.pyplot" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert int(out[0]) > 10                       # the kernels are there ...
    assert out[1] == "[]"                         # ... none compiled
    assert out[2:] == ["False", "False"]          # no Dask, no pyplot either


def test_every_public_name_is_documented():
    import inspect
    for name in fl.__all__:
        obj = getattr(fl, name)
        assert inspect.getdoc(obj), name
        if inspect.isfunction(obj):
            doc = inspect.getdoc(obj)
            params = [p for p in inspect.signature(obj).parameters if p not in ("self",)]
            if params:
                assert "Parameters" in doc and "Returns" in doc, name
    for name in kernels.__all__:
        assert hasattr(kernels, name), name


def test_tune_without_a_holding_gain_says_why(tmp_path, capsys):
    """Three rotors dead from the start of a flight begun at 2 m: every flight falls, no gain can
    hold, the search says the case has no trim and the command exits 1."""
    from sitl.cli import main
    sc = tmp_path / "dead.yaml"
    data = yaml.safe_load(fl.load_scenario("sim_fault50").path.read_text())
    data["scenario"].update(duration_s=2.0, initial_height_m=2.0)
    data["faults"] = [{"rotor": r, "effectiveness": 0.0, "time_s": 0.0} for r in (1, 2, 3)]
    sc.write_text(yaml.safe_dump(data))
    rc = main(["tune", str(sc), "--channels", "T", "--out", str(tmp_path / "t")])
    out = capsys.readouterr().out
    assert rc == 1
    assert "no holding gains up to K_s = 10000: the case has no trim" in out, out
    res = json.loads((tmp_path / "t" / "tune.json").read_text())
    assert not res["held"] and "no trim" in res["note"]
    assert all(p["crashed"] for p in res["probes"])


def test_a_dead_scheduler_is_one_error_after_a_short_connect_timeout(tmp_path, monkeypatch):
    """Nothing listens at the address: ParamError naming --scheduler; the client is asked to give
    up after SCHEDULER_CONNECT_TIMEOUT_S (a few seconds), not Dask's 30 s."""
    from sitl.campaign import engine
    assert engine.SCHEDULER_CONNECT_TIMEOUT_S <= 5
    asked = {}
    import distributed
    real = distributed.Client

    def client(address, timeout=None, **kw):
        asked["timeout"] = timeout
        return real(address, timeout=timeout, **kw)
    monkeypatch.setattr(distributed, "Client", client)
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()                                  # a free port: nobody listens
    with pytest.raises(fl.ParamError, match=rf"--scheduler.*tcp://127.0.0.1:{port}"):
        fl.campaign("fault_envelope", tmp_path / "c", scheduler=f"tcp://127.0.0.1:{port}", limit=1)
    assert asked["timeout"] == f"{engine.SCHEDULER_CONNECT_TIMEOUT_S}s"


def test_a_campaign_folder_that_is_not_one():
    with pytest.raises(fl.ParamError, match="no results folder"):
        fl.campaign_results("/nonexistent/campaign")


# ---- tlogs: a flight over MAVLink read back -----------------------------------------------------

@pytest.fixture(scope="module")
def mavlink_flight(tmp_path_factory):
    d = tmp_path_factory.mktemp("mav")
    return fl.fly("flight_nofault", mavlink=True, out=d, scenario_overrides={"scenario": {"duration_s": 3.0}})


@pytest.mark.slow
def test_a_tlog_reads_into_the_same_flight_object(mavlink_flight):
    f = mavlink_flight
    assert not f.crashed and f.history.index.name == "t_s"
    assert len(f.history) == pytest.approx(3.0 * 512, abs=2)
    log = fl.read_tlog(f.out / "flightstack.tlog", scenario="flight_nofault")
    assert log.from_tlog and log.metrics["log_kind"] == "flight stack"
    # the FCS record of every tick: the same s as the flight read with the plant's truth
    assert np.allclose(log.history["s_q"].to_numpy(), f.history["s_q"].to_numpy())
    assert log.metrics["ks"] == f.metrics["ks"]
    adv = fl.gains(log)
    assert [c["channel"] for c in adv["channels"]] == ["p", "q", "r", "T"]
    assert "STATUSTEXT" in log.metrics["message_counts"] or log.events.columns[0] == "t_s"


@pytest.mark.slow
def test_a_damaged_tlog_warns_and_a_non_tlog_raises(mavlink_flight, tmp_path):
    raw = (mavlink_flight.out / "flightstack.tlog").read_bytes()
    damaged = tmp_path / "damaged.tlog"
    cut = len(raw) // 2
    damaged.write_bytes(raw[:cut] + bytes(range(256)) * 4 + raw[cut:len(raw) - 7])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = fl.read_tlog(damaged)
    kinds = [w.category for w in caught]
    assert fl.FlightLogWarning in kinds
    assert any(str(damaged) in str(w.message) and "byte" in str(w.message) for w in caught)
    assert len(log.history) > 0.9 * len(mavlink_flight.history)          # read beyond the damage
    junk = tmp_path / "junk.tlog"
    junk.write_bytes(bytes(np.random.default_rng(1).integers(0, 256, 5000, dtype=np.uint8)))
    with pytest.raises(fl.TlogError, match="junk.tlog"):
        fl.read_tlog(junk)
    with pytest.raises(fl.TlogError, match="missing.tlog: no such file"):
        fl.read_tlog(tmp_path / "missing.tlog")
