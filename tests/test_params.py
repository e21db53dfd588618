"""Parameter files: schema validation (flightstack.schema) and every shipped YAML in params/.

Bad files are made by loading a good file, mutating it and dumping it into tmp_path. Each
refusal must be a ParamError whose message names the file, the key and what was expected.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from flightstack.control.controller_params import LAW_CODES, build_controller_params
from flightstack.schema import AIRFRAME_SCHEMA, CONTROLLER_SCHEMA, ParamError, load, params_dir, resolve
from flightstack.config import load_airframe
from sitl.inprocess import load_controller, load_scenario
from sitl.schemas import STUDY_SCHEMA

PARAMS = params_dir()
GOOD_CONTROLLER = PARAMS / "controllers" / "indi_smc.yaml"
GOOD_SCENARIO = PARAMS / "scenarios" / "sim_nofault.yaml"
GOOD_AIRFRAME = PARAMS / "airframes" / "bebop2.yaml"
CONTROL_RATE_HZ = 500.0


def _dump(tmp_path: Path, data, name: str) -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def _mutated(tmp_path: Path, good: Path, mutate, name="bad.yaml") -> Path:
    data = yaml.safe_load(good.read_text())
    mutate(data)
    return _dump(tmp_path, data, name)


def _assert_refused(exc: ParamError, path: Path, key: str, expected_fragment: str, got=None):
    msg = str(exc)
    assert exc.file == str(path)
    assert exc.key == key
    assert msg.startswith(f"{path}: key '{key}': expected ")
    assert expected_fragment in msg
    if got is not None:
        assert f"got {got!r}" in msg


# ------------------------------------------------------------------------------------------------
# controller files: each failure mode
# ------------------------------------------------------------------------------------------------
def _set(section, key, value):
    def f(d):
        d[section][key] = value
    return f


def _del(section, key=None):
    def f(d):
        if key is None:
            del d[section]
        else:
            del d[section][key]
    return f


def _top(key, value):
    def f(d):
        d[key] = value
    return f


NAN, INF = float("nan"), float("inf")

CONTROLLER_CASES = [
    # id, mutation, key, expected fragment, got
    ("unknown-key", _set("inner_loop", "k_x", [1.0, 2.0, 3.0, 4.0]), "inner_loop.k_x",
     "a known key (one of: k_c, k_s, k_sigma, rate_command_derivative, tau_s)", "unknown key"),
    ("unknown-top-key", _top("gains", {"k": 1.0}), "gains", "a known key", "unknown key"),
    ("string-for-number", _set("outer_loop", "k_p", "ten"), "outer_loop.k_p",
     "a number in [0, 1000] (1/s^2)", "ten"),
    ("bool-for-number", _set("outer_loop", "k_d", True), "outer_loop.k_d", "a number", True),
    ("string-in-array", _set("inner_loop", "k_c", [8.0, 8.0, "six", 0.0]), "inner_loop.k_c",
     "a list of numbers of shape (4,)", None),
    ("bool-in-array", _set("inner_loop", "k_sigma", [0.5, True, 0.5, 1.0]), "inner_loop.k_sigma",
     "a list of numbers of shape (4,)", None),
    ("bad-choice", _set("controller", "type", "pid"), "controller.type",
     "one of 'indi-smc', 'ndi-smc', 'indi'", "pid"),
    ("number-for-choice", _set("estimation", "angular_acceleration", 3), "estimation.angular_acceleration",
     "one of 'washout', 'ideal'", 3),
    ("section-not-mapping", _top("inner_loop", 5), "inner_loop", "a mapping of keys to values", 5),
    ("missing-key", _del("outer_loop", "k_p"), "outer_loop.k_p", "a number", "missing value"),
    ("null-value", _set("outer_loop", "k_p", None), "outer_loop.k_p", "a number", "missing value"),
    ("missing-section", _del("outer_loop"), "outer_loop.k_att", "shape (3,)", "missing value"),
    ("missing-k_s-for-smc", _del("inner_loop", "k_s"), "inner_loop.k_s",
     "a list of 4 numbers for a indi-smc controller", "missing value"),
    ("below-range", _set("outer_loop", "k_p", -1.0), "outer_loop.k_p", "in [0, 1000]", -1.0),
    ("above-range", _set("estimation", "washout_cutoff_hz", 500.0), "estimation.washout_cutoff_hz",
     "a number in [0.1, 200] (Hz)", 500.0),
    ("array-element-out-of-range", _set("inner_loop", "tau_s", [0.0, 0.05, 0.08, 0.05]), "inner_loop.tau_s",
     "in [0.0001, 10] (s)", None),
    ("negative-gain", _set("inner_loop", "k_s", [2.0, -2.0, 0.5, 1.0]), "inner_loop.k_s", "in [0, 10000]", None),
    ("short-array", _set("inner_loop", "k_c", [8.0, 8.0, 6.0]), "inner_loop.k_c", "shape (4,)", None),
    ("nested-array", _set("outer_loop", "k_att", [[2.0, 2.0, 1.0]]), "outer_loop.k_att", "shape (3,)", None),
    ("scalar-for-array", _set("inner_loop", "k_sigma", 0.5), "inner_loop.k_sigma", "shape (4,)", 0.5),
    ("nan-number", _set("outer_loop", "k_p", NAN), "outer_loop.k_p", "a number", None),
    ("inf-number", _set("outer_loop", "k_d", -INF), "outer_loop.k_d", "a number", -INF),
    ("inf-in-array", _set("inner_loop", "k_c", [8.0, INF, 6.0, 0.0]), "inner_loop.k_c",
     "shape (4,) in [0, 10000] (1/s) (finite)", None),
    ("nan-in-array", _set("inner_loop", "tau_s", [NAN, 0.05, 0.08, 0.05]), "inner_loop.tau_s", "(finite)", None),
]


@pytest.mark.parametrize("mutate, key, fragment, got", [c[1:] for c in CONTROLLER_CASES],
                         ids=[c[0] for c in CONTROLLER_CASES])
def test_controller_file_refused(tmp_path, mutate, key, fragment, got):
    p = _mutated(tmp_path, GOOD_CONTROLLER, mutate)
    with pytest.raises(ParamError) as ei:
        load_controller(p)
    _assert_refused(ei.value, p, key, fragment, got)


def test_nan_and_inf_are_written_as_yaml_specials(tmp_path):
    """The NaN/inf cases above really put YAML's .nan / .inf into the file."""
    p = _mutated(tmp_path, GOOD_CONTROLLER, _set("outer_loop", "k_p", NAN))
    assert "k_p: .nan" in p.read_text()
    with pytest.raises(ParamError) as ei:
        load_controller(p)
    assert math.isnan(ei.value.got)


def test_good_controller_roundtrip_loads(tmp_path):
    """The unmutated dump loads to the same values (so the refusals above are the mutations')."""
    p = _mutated(tmp_path, GOOD_CONTROLLER, lambda d: None)
    a, b = load_controller(p), load_controller(GOOD_CONTROLLER)
    for key in ("k_c", "k_sigma", "k_s", "tau_s"):
        np.testing.assert_array_equal(a["inner_loop"][key], b["inner_loop"][key])
    assert a["outer_loop"]["k_p"] == b["outer_loop"]["k_p"] == 10.0


def test_load_controller_accepts_paths_with_hyphens(tmp_path):
    """Bare names map '-' to '_' ('indi-smc' -> indi_smc.yaml); a path must be used as given."""
    d = tmp_path / "my-controllers"
    d.mkdir()
    p = d / "ndi-smc-copy.yaml"
    p.write_text((PARAMS / "controllers" / "ndi_smc.yaml").read_text())
    c = load_controller(p)
    assert c["_path"] == str(p)
    np.testing.assert_array_equal(c["inner_loop"]["k_s"], [4.0, 5.0, 3.0, 8.0])
    assert load_controller("indi-smc")["_path"] == str(PARAMS / "controllers" / "indi_smc.yaml")


def test_unknown_controller_name_lists_known(tmp_path):
    with pytest.raises(ParamError) as ei:
        load_controller("pid_controller")
    assert "indi_smc" in str(ei.value) and "ndi_smc" in str(ei.value)
    assert "pid_controller" in str(ei.value)


def test_missing_file_refused(tmp_path):
    p = tmp_path / "nope.yaml"
    with pytest.raises(ParamError) as ei:
        load(p, CONTROLLER_SCHEMA)
    _assert_refused(ei.value, p, "<file>", "a readable YAML file")


def test_invalid_yaml_refused(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("controller: {type: indi\n  inner_loop: [\n")
    with pytest.raises(ParamError) as ei:
        load(p, CONTROLLER_SCHEMA)
    _assert_refused(ei.value, p, "<file>", "valid YAML")


# ------------------------------------------------------------------------------------------------
# YAML 1.2 numbers: 5.0e4 (no exponent sign) is a number
# ------------------------------------------------------------------------------------------------
def test_plain_pyyaml_reads_unsigned_exponent_as_string():
    """Precondition: PyYAML's YAML 1.1 resolver needs an exponent sign; '5.0e4' is a string."""
    assert yaml.safe_load("x: 5.0e4")["x"] == "5.0e4"


def test_unsigned_exponents_read_as_numbers(tmp_path):
    text = GOOD_CONTROLLER.read_text()
    text = (text.replace("k_p: 10.0", "k_p: 1.0e1").replace("k_d: 5.0", "k_d: 5e0")
            .replace("washout_cutoff_hz: 20.0", "washout_cutoff_hz: 2.0E1")
            .replace("tau_s: [0.05, 0.05, 0.08, 0.05]", "tau_s: [5.0e-2, 5e-2, 8.0E-2, .5e-1]")
            .replace("k_s: [2.0, 2.0, 0.5, 1.0]", "k_s: [2e0, 2.0e+0, 5.0e-1, 1e0]"))
    assert text.count("e") > GOOD_CONTROLLER.read_text().count("e")
    p = tmp_path / "exp.yaml"
    p.write_text(text)
    c = load_controller(p)
    assert type(c["outer_loop"]["k_p"]) is float and c["outer_loop"]["k_p"] == 10.0
    assert c["outer_loop"]["k_d"] == 5.0
    assert c["estimation"]["washout_cutoff_hz"] == 20.0
    np.testing.assert_array_equal(c["inner_loop"]["tau_s"], [0.05, 0.05, 0.08, 0.05])
    np.testing.assert_array_equal(c["inner_loop"]["k_s"], [2.0, 2.0, 0.5, 1.0])


def test_shipped_airframe_unsigned_exponent_is_a_number():
    """bebop2.yaml writes the rotor rate limit as 5.0e4: it must load as 50000 rad/s^2."""
    assert "rate_limit_rad_s2: 5.0e4" in GOOD_AIRFRAME.read_text()
    af = load(GOOD_AIRFRAME, AIRFRAME_SCHEMA)
    assert af["actuator"]["rate_limit_rad_s2"] == 5.0e4
    np.testing.assert_array_equal(af["simple_model"]["rate_damping_Nms"], [5.0e-5, 5.0e-5, 1.0e-4])


def test_integer_written_for_float_is_accepted_as_float(tmp_path):
    p = _mutated(tmp_path, GOOD_CONTROLLER, _set("outer_loop", "k_p", 12))
    c = load_controller(p)
    assert type(c["outer_loop"]["k_p"]) is float and c["outer_loop"]["k_p"] == 12.0


# ------------------------------------------------------------------------------------------------
# scenario and airframe files
# ------------------------------------------------------------------------------------------------
def _scen(section, key, value):
    def f(d):
        d[section][key] = value
    return f


def _doublet(key, value):
    def f(d):
        if value is None:
            del d["commands"]["doublets"][0][key]
        else:
            d["commands"]["doublets"][0][key] = value
    return f


def _fault(key, value):
    def f(d):
        d["faults"] = [{"rotor": 3, "effectiveness": 0.75, "time_s": 5.0}]
        d["faults"][0][key] = value
    return f


SCENARIO_CASES = [
    ("rate-not-multiple", _scen("scenario", "plant_rate_hz", 1250.0), "scenario.plant_rate_hz",
     "an integer multiple of control_rate_hz (500 Hz)", 1250.0),
    ("rate-not-multiple-2", lambda d: d["scenario"].update(control_rate_hz=300.0, plant_rate_hz=2000.0),
     "scenario.plant_rate_hz", "an integer multiple of control_rate_hz (300 Hz)", 2000.0),
    ("plant-slower-than-control", lambda d: d["scenario"].update(control_rate_hz=4000.0, plant_rate_hz=2000.0),
     "scenario.plant_rate_hz", "an integer multiple", 2000.0),
    ("fault-rotor-float", _fault("rotor", 2.5), "faults[0].rotor", "an integer in [1, 4]", 2.5),
    ("fault-rotor-range", _fault("rotor", 5), "faults[0].rotor", "an integer in [1, 4]", 5),
    ("fault-effectiveness", _fault("effectiveness", 1.5), "faults[0].effectiveness", "in [0, 1]", 1.5),
    ("doublet-axis", _doublet("axis", "x"), "commands.doublets[0].axis", "one of 'roll', 'pitch', 'yaw'", "x"),
    ("doublet-missing", _doublet("start_s", None), "commands.doublets[0].start_s", "a number", "missing value"),
    ("seed-float", _scen("scenario", "seed", 1.5), "scenario.seed", "an integer", 1.5),
    ("wind-shape", lambda d: d["wind"].update(constant_ned_m_s=[1.0, 2.0]), "wind.constant_ned_m_s",
     "shape (3,)", None),
    ("unknown-scenario-key", _scen("scenario", "rate_hz", 500.0), "scenario.rate_hz", "a known key",
     "unknown key"),
]


@pytest.mark.parametrize("mutate, key, fragment, got", [c[1:] for c in SCENARIO_CASES],
                         ids=[c[0] for c in SCENARIO_CASES])
def test_scenario_file_refused(tmp_path, mutate, key, fragment, got):
    p = _mutated(tmp_path, GOOD_SCENARIO, mutate, "bad_scenario.yaml")
    with pytest.raises(ParamError) as ei:
        load_scenario(p)
    _assert_refused(ei.value, p, key, fragment, got)


@pytest.mark.parametrize("control, plant, steps", [(500.0, 2000.0, 4), (500.0, 1000.0, 2), (250.0, 5000.0, 20),
                                                   (512.0, 2048.0, 4), (1000.0, 1000.0, 1)])
def test_scenario_integer_rate_ratio_accepted(tmp_path, control, plant, steps):
    """An integer ratio is accepted, the rates kept as given, and the runner integrates that
    many RK4 steps per control tick (``Scenario.plant_steps_per_tick``, used by ``sitl.inprocess`` and
    the plant process)."""
    p = _mutated(tmp_path, GOOD_SCENARIO,
                 lambda d: d["scenario"].update(control_rate_hz=control, plant_rate_hz=plant), "ok.yaml")
    sc = load_scenario(p)
    assert (sc.data["scenario"]["control_rate_hz"], sc.data["scenario"]["plant_rate_hz"]) == (control, plant)
    n = sc.plant_steps_per_tick
    assert type(n) is int and n == steps


def _airframe_fixed(d):
    # plain safe_load reads 5.0e4 as a string (see above); restore the number before dumping
    d["actuator"]["rate_limit_rad_s2"] = 5.0e4


AIRFRAME_CASES = [
    ("inertia-shape", lambda d: d["airframe"].update(inertia_kgm2=[[1e-3, 0.0, 0.0], [0.0, 1e-3, 0.0]]),
     "airframe.inertia_kgm2", "shape (3, 3)", None),
    ("positions-shape", lambda d: d["airframe"].update(rotor_positions_m=d["airframe"]["rotor_positions_m"][:3]),
     "airframe.rotor_positions_m", "shape (4, 3)", None),
    ("mass-zero", lambda d: d["airframe"].update(mass_kg=0.0), "airframe.mass_kg", "in [0.001, 100] (kg)", 0.0),
    ("regressor-length", lambda d: d["aero_model"].update(k_Ct0=d["aero_model"]["k_Ct0"][:15]),
     "aero_model.k_Ct0", "shape (16,)", None),
    ("k-string", lambda d: d["simple_model"].update(thrust_coeff_k="1.9e-6 N"), "simple_model.thrust_coeff_k",
     "a number", "1.9e-6 N"),
    ("max-rpm-nan", lambda d: d["actuator"].update(max_speed_rpm=NAN), "actuator.max_speed_rpm", "a number", None),
    ("missing-gravity", lambda d: d["environment"].pop("gravity_m_s2"), "environment.gravity_m_s2",
     "a number", "missing value"),
]


@pytest.mark.parametrize("mutate, key, fragment, got", [c[1:] for c in AIRFRAME_CASES],
                         ids=[c[0] for c in AIRFRAME_CASES])
def test_airframe_file_refused(tmp_path, mutate, key, fragment, got):
    def m(d):
        _airframe_fixed(d)
        mutate(d)
    p = _mutated(tmp_path, GOOD_AIRFRAME, m, "bad_airframe.yaml")
    with pytest.raises(ParamError) as ei:
        load(p, AIRFRAME_SCHEMA)
    _assert_refused(ei.value, p, key, fragment, got)


def test_scenario_with_bad_airframe_path_refused(tmp_path):
    af = _mutated(tmp_path, GOOD_AIRFRAME,
                  lambda d: (_airframe_fixed(d), d["airframe"].update(mass_kg=-1.0)), "af.yaml")
    p = _mutated(tmp_path, GOOD_SCENARIO, lambda d: d.update(airframe=str(af)), "sc.yaml")
    with pytest.raises(ParamError) as ei:
        load_scenario(p)
    _assert_refused(ei.value, af, "airframe.mass_kg", "in [0.001, 100]", -1.0)


# ------------------------------------------------------------------------------------------------
# every shipped file loads, and its numbers make physical sense
# ------------------------------------------------------------------------------------------------
SCENARIOS = sorted(p.stem for p in (PARAMS / "scenarios").glob("*.yaml"))
CONTROLLERS = sorted(p.stem for p in (PARAMS / "controllers").glob("*.yaml"))
AIRFRAMES = sorted((PARAMS / "airframes").glob("*.yaml"))
STUDIES = sorted((PARAMS / "studies").glob("*.yaml")) if (PARAMS / "studies").is_dir() else []


def test_shipped_files_found():
    assert {"sim_nofault", "sim_fault25", "sim_fault50"} <= set(SCENARIOS)
    assert {"indi_smc", "ndi_smc", "indi"} <= set(CONTROLLERS)
    assert AIRFRAMES


@pytest.mark.parametrize("path", AIRFRAMES, ids=lambda p: p.stem)
def test_shipped_airframe_loads(path):
    af = load_airframe(path)
    I = af["airframe"]["inertia_kgm2"]
    np.testing.assert_allclose(I, I.T, atol=0)
    assert np.all(np.linalg.eigvalsh(I) > 0)
    # hover: 4 k w^2 = m g inside the rotor speed limits
    w_h = math.sqrt(af["airframe"]["mass_kg"] * af["environment"]["gravity_m_s2"]
                    / (4 * af["simple_model"]["thrust_coeff_k"]))
    rpm = w_h * 60 / (2 * math.pi)
    assert af["actuator"]["min_speed_rpm"] < rpm < af["actuator"]["max_speed_rpm"]
    # hub positions agree with the arms
    pos = af["airframe"]["rotor_positions_m"]
    np.testing.assert_allclose(np.abs(pos[:, 0]), af["airframe"]["arm_l_m"])
    np.testing.assert_allclose(np.abs(pos[:, 1]), af["airframe"]["arm_b_m"])
    assert af["airframe"]["spin_sign"].sum() == 0     # torque-balanced pairs


@pytest.mark.parametrize("name", CONTROLLERS)
def test_shipped_controller_loads(name):
    c = load_controller(name)
    il = c["inner_loop"]
    for key in ("k_c", "k_sigma", "k_s", "tau_s"):
        if il[key] is not None:
            assert il[key].shape == (4,) and il[key].dtype == float
    if c["controller"]["type"] != "indi":
        assert np.all(il["k_s"] > 0)                   # Eq. (8) needs K_s >= eta > 0
        assert np.all(il["k_sigma"] > 0)               # Eqs. (10), (19): K_sigma > 0
        assert np.all(il["tau_s"] >= 1.0 / CONTROL_RATE_HZ)   # tau >= sampling interval (Sec. 2.1)
    assert 0 < c["estimation"]["washout_cutoff_hz"] < CONTROL_RATE_HZ / 2
    af = load_scenario("sim_nofault").airframe
    P = build_controller_params(c, af, CONTROL_RATE_HZ)
    assert P.law == LAW_CODES[c["controller"]["type"]]
    assert np.linalg.cond(P.g_bar) < 1e6              # Assumption 1: G_bar nonsingular


@pytest.mark.parametrize("name", SCENARIOS)
def test_shipped_scenario_loads(name):
    sc = load_scenario(name)
    s = sc.data["scenario"]
    ratio = s["plant_rate_hz"] / s["control_rate_hz"]
    assert ratio == round(ratio) and ratio >= 1
    if not name.startswith("identify_"):          # the excitation flights climb 0.5 m from hover at 1 m
        assert sc.data["commands"]["height_m"] == 1.0
    assert load_controller(sc.data["controller"])["controller"]["type"] in LAW_CODES
    faults = sc.data["faults"]
    if name.startswith("flight_"):                                # paper Sec. 5
        assert s["control_rate_hz"] == 512.0                      # Paparazzi's loop
        assert [(f["rotor"], f["effectiveness"]) for f in faults] == ([(3, 0.45)] if name == "flight_fault55" else [])
        return
    if not name.startswith("sim_"):
        return
    assert s["control_rate_hz"] == 500.0                      # paper Sec. 4
    assert sc.data["model_uncertainty"]["inertia_scale"] == 0.7   # I_bar = 70 % of I_v
    if name.startswith("sim_fault"):
        loss = int(name[len("sim_fault"):]) / 100.0
        assert len(faults) == 1 and faults[0]["rotor"] == 3
        assert faults[0]["effectiveness"] == pytest.approx(1.0 - loss)
        assert sc.fault_time_s == faults[0]["time_s"]
    else:
        assert faults == []


@pytest.mark.parametrize("path", STUDIES, ids=lambda p: p.stem)
def test_shipped_study_loads(path):
    st = load(path, STUDY_SCHEMA)
    assert st["runs"]
    for run in st["runs"]:
        sc = load_scenario(run["scenario"])
        c = load_controller(run["controller"])
        assert c["controller"]["type"] in LAW_CODES
        assert sc.data["scenario"]["duration_s"] > 0
        if run["ks"] is not None:
            assert run["ks"].shape == (4,) and np.all(run["ks"] >= 0)


def test_resolve_prefers_existing_path(tmp_path):
    p = tmp_path / "x.yaml"
    p.write_text("a: 1\n")
    assert resolve(p, "controllers") == p
    assert resolve("ndi_smc", "controllers") == PARAMS / "controllers" / "ndi_smc.yaml"


# --------------------------------------------------------------------------- MAVLink parameters
def _leaves(schema, prefix=""):
    for k, v in schema.items():
        if isinstance(v, dict):
            yield from _leaves(v, prefix + k + ".")
        else:
            yield prefix + k, v


# configuration, not tuning: what the vehicle is, how it starts, which estimator
_NOT_PARAMETERS = {"controller.description", "stack.description", "stack.system_id", "stack.plant_system_id",
                   "start.mode", "start.armed", "estimation.angular_acceleration"}


def test_every_tunable_value_is_a_declared_mavlink_parameter():
    from flightstack.gcs.param_protocol import load_registry
    from flightstack.schema import CONTROLLER_SCHEMA, STACK_SCHEMA
    reg = load_registry()
    declared = {}
    for r in reg:
        declared.setdefault((r.file, r.key), set()).add(r.index)
        assert r.description and (r.type == "INT32" or r.unit is not None)
    for file, schema in (("controller", CONTROLLER_SCHEMA), ("stack", STACK_SCHEMA)):
        for key, spec in _leaves(schema):
            if key in _NOT_PARAMETERS:
                continue
            indices = declared.get((file, key))
            assert indices, f"{file} {key} has no MAVLink parameter"
            if spec.kind == "array":
                assert indices == set(range(spec.shape[0])), key


@pytest.mark.parametrize("entry, complaint", [
    ({"name": "lower", "file": "stack", "key": "offboard.hold_s", "type": "REAL32", "min": 0, "max": 1, "description": "x"},
     "upper-case"),
    ({"name": "A_VERY_LONG_NAME_X", "file": "stack", "key": "offboard.hold_s", "type": "REAL32", "min": 0, "max": 1,
      "description": "x"}, "16 characters"),
    ({"name": "X", "file": "stack", "key": "offboard.nope", "type": "REAL32", "min": 0, "max": 1, "description": "x"},
     "key of the stack file schema"),
    ({"name": "X", "file": "stack", "key": "offboard.hold_s", "type": "REAL32", "min": -5, "max": 1, "description": "x"},
     "inside the schema"),
    ({"name": "X", "file": "plant", "key": "offboard.hold_s", "type": "REAL32", "min": 0, "max": 1, "description": "x"},
     "file controller|stack"),
])
def test_a_bad_parameter_declaration_is_refused_naming_the_entry(tmp_path, entry, complaint):
    from flightstack.gcs.param_protocol import load_registry
    f = tmp_path / "reg.yaml"
    f.write_text(yaml.safe_dump({"parameters": [entry]}))
    with pytest.raises(ParamError, match=complaint) as e:
        load_registry(f)
    assert str(f) in str(e.value) and "parameters[0]" in str(e.value)


# --------------------------------------------------------------------------- a scenario's readers
AUTOPILOT_CASES = [
    ("doublet-axis", _doublet("axis", "x"), "commands.doublets[0].axis", "one of 'roll', 'pitch', 'yaw'", "x"),
    ("unknown-commands-key", _scen("commands", "height", 1.0), "commands.height", "a known key", "unknown key"),
    ("rate-string", _scen("scenario", "control_rate_hz", "fast"), "scenario.control_rate_hz", "a number", "fast"),
    ("inertia-scale-range", _scen("model_uncertainty", "inertia_scale", 0.0), "model_uncertainty.inertia_scale",
     "in [0.01, 10]", 0.0),
]


@pytest.mark.parametrize("mutate, key, fragment, got", [c[1:] for c in AUTOPILOT_CASES],
                         ids=[c[0] for c in AUTOPILOT_CASES])
def test_the_autopilot_refuses_its_sections_as_the_whole_file_is(tmp_path, mutate, key, fragment, got):
    """``flightstack.config.load_scenario`` (the ``flightstack run`` process) validates the
    autopilot's sections with the same refusals as the whole loader (``sitl``)."""
    from flightstack.config import load_scenario as load_autopilot_sections
    p = _mutated(tmp_path, GOOD_SCENARIO, mutate, "bad_scenario.yaml")
    for loader in (load_autopilot_sections, load_scenario):
        with pytest.raises(ParamError) as ei:
            loader(p)
        _assert_refused(ei.value, p, key, fragment, got)


def test_the_autopilot_reads_its_own_sections_only(tmp_path):
    """The autopilot reads exactly its sections (``SCENARIO_AUTOPILOT_SCHEMA``), the same values
    as the whole loader, and leaves the world's and the analysis's alone: a file whose wind,
    faults or plant rate the plant refuses is no concern of the autopilot's."""
    from flightstack.config import load_scenario as load_autopilot_sections
    from flightstack.schema import SCENARIO_AUTOPILOT_SCHEMA, dump_yaml
    whole = load_scenario(GOOD_SCENARIO)
    mine = load_autopilot_sections(GOOD_SCENARIO)
    assert list(mine.data) == list(SCENARIO_AUTOPILOT_SCHEMA)
    assert list(mine.data["scenario"]) == ["description", "duration_s", "control_rate_hz"]
    assert dump_yaml(mine.data) == dump_yaml({k: {kk: whole.data[k][kk] for kk in mine.data[k]} if k == "scenario"
                                              else whole.data[k] for k in mine.data})
    assert dump_yaml(mine.airframe) == dump_yaml(whole.airframe) and mine.name == whole.name
    for mutate in (lambda d: d["wind"].update(constant_ned_m_s=[1.0, 2.0]), _fault("rotor", 5),
                   _scen("scenario", "plant_rate_hz", 1250.0), _top("sensors", 3)):
        p = _mutated(tmp_path, GOOD_SCENARIO, mutate, "world.yaml")
        with pytest.raises(ParamError):
            load_scenario(p)
        assert dump_yaml(load_autopilot_sections(p).data) == dump_yaml(mine.data)


def test_flightstack_imports_nothing_of_the_simulator_or_the_analysis():
    """Every module of ``flightstack`` imports without ``sitl`` or ``tools``."""
    import subprocess
    import sys
    code = ("import importlib, pkgutil, sys, flightstack\n"
            "for m in pkgutil.walk_packages(flightstack.__path__, 'flightstack.'):\n"
            "    importlib.import_module(m.name)\n"
            "bad = sorted(n for n in sys.modules if n.split('.')[0] in ('sitl', 'tools'))\n"
            "assert not bad, bad\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       cwd=Path(__file__).resolve().parent.parent)
    assert r.returncode == 0, r.stderr
