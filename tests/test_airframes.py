"""The shipped airframes beyond the Bebop 2 and the airframe file's physical checks.

The Crazyflie 2.0, the Hummingbird and PX4's SIH quad-X are RotorPy 3's parameter sets
(``rotorpy.vehicles.*_params``) mapped from RotorPy's FLU/ENU axes to this project's FRD/NED:
the test reads RotorPy's own dictionaries and checks every mapped value of the files.
"""
from __future__ import annotations

import importlib
import math

import numpy as np
import pytest
import yaml

from flightstack.config import load_airframe
from flightstack.schema import ParamError, params_dir
from sitl.config import load_scenario

AIRFRAMES = params_dir() / "airframes"
#: this project's file -> RotorPy's parameter module
ROTORPY = {"crazyflie2": "rotorpy.vehicles.crazyflie_params", "hummingbird": "rotorpy.vehicles.hummingbird_params",
           "px4_sihsim_quadx": "rotorpy.vehicles.px4_sihsim_quadx_params"}
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])      # a half turn about x: RotorPy body FLU -> body FRD


@pytest.mark.parametrize("name", sorted(ROTORPY))
def test_airframe_is_rotorpy_mapped_to_frd(name):
    """Every value RotorPy gives, mapped FLU -> FRD: mass, inertia C I C, hubs C r_i (RotorPy's
    numbering), spin signs (RotorPy's +1: reaction torque +k_m w^2 about z up = -lambda w^2 about z
    down, this project's SN = +1), thrust and torque coefficients, motor lag and limits, the
    aerodynamic coefficients and g."""
    qp = importlib.import_module(ROTORPY[name]).quad_params
    af = load_airframe(name)
    a = af["airframe"]
    assert a["mass_kg"] == qp["mass"]
    inertia_flu = np.array([[qp["Ixx"], qp["Ixy"], qp["Ixz"]], [qp["Ixy"], qp["Iyy"], qp["Iyz"]],
                            [qp["Ixz"], qp["Iyz"], qp["Izz"]]])
    np.testing.assert_array_equal(a["inertia_kgm2"], FLU_TO_FRD @ inertia_flu @ FLU_TO_FRD)
    hubs_flu = np.array([qp["rotor_pos"][f"r{i}"] for i in range(1, 5)])
    np.testing.assert_allclose(a["rotor_positions_m"], hubs_flu @ FLU_TO_FRD.T, rtol=1e-15, atol=1e-17)
    np.testing.assert_array_equal(a["spin_sign"], qp["rotor_directions"])
    # the same yaw moment of each rotor in both frames: FRD z-moment = -(FLU z-moment)
    w = 1.0
    m_yaw_flu = qp["rotor_directions"] * qp["k_m"] * w ** 2
    m_yaw_frd = -a["spin_sign"] * af["simple_model"]["torque_coeff_lambda"] * w ** 2
    np.testing.assert_allclose(m_yaw_frd, -m_yaw_flu, rtol=1e-15)
    assert af["simple_model"]["thrust_coeff_k"] == qp["k_eta"]
    assert af["simple_model"]["torque_coeff_lambda"] == qp["k_m"]
    act = af["actuator"]
    assert act["time_constant_s"] == qp["tau_m"]
    assert act["min_speed_rpm"] * 2 * math.pi / 60 == pytest.approx(qp["rotor_speed_min"], abs=1e-9)
    assert act["max_speed_rpm"] * 2 * math.pi / 60 == pytest.approx(qp["rotor_speed_max"], rel=1e-14)
    # RotorPy's motor is a first-order lag without a rate limit: the limit here never binds
    assert act["rate_limit_rad_s2"] > (qp["rotor_speed_max"] - qp["rotor_speed_min"]) / qp["tau_m"]
    ph = af["aero_physics"]
    assert (ph["rotor_drag_k_d"], ph["induced_inflow_k_z"], ph["translational_lift_k_h"], ph["flapping_k_flap"]) \
        == (qp["k_d"], qp["k_z"], qp["k_h"], qp["k_flap"])
    np.testing.assert_array_equal(ph["frame_drag_c_d"], [qp["c_Dx"], qp["c_Dy"], qp["c_Dz"]])
    assert af["environment"]["gravity_m_s2"] == 9.81       # RotorPy's Multirotor.g
    assert af["aero_model"] is None                        # no identified model: aero_model left out


def test_px4_quadx_numbering_is_px4s():
    """PX4 quad-X: motor 1 front-right, 2 rear-left, 3 front-left, 4 rear-right (body FRD), 1 and
    2 counter-clockwise seen from above (SN -1), 3 and 4 clockwise."""
    a = load_airframe("px4_sihsim_quadx")["airframe"]
    quadrant = [(np.sign(x), np.sign(y)) for x, y, _ in a["rotor_positions_m"]]
    assert quadrant == [(1, 1), (-1, -1), (1, -1), (-1, 1)]
    np.testing.assert_array_equal(a["spin_sign"], [-1, -1, 1, 1])


def _write(tmp_path, name, mutate, base="bebop2"):
    data = yaml.safe_load((AIRFRAMES / f"{base}.yaml").read_text())
    data["actuator"]["rate_limit_rad_s2"] = float(data["actuator"]["rate_limit_rad_s2"])   # YAML 1.1 reads 5.0e4 as text
    mutate(data)
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def test_arms_derived_from_the_hubs(tmp_path):
    """The hub positions are the one source: an airframe without arm lengths gets them from the
    hubs, the same values the Bebop 2's file states."""
    p = _write(tmp_path, "noarms.yaml", lambda d: (d["airframe"].pop("arm_l_m"), d["airframe"].pop("arm_b_m")))
    derived, given = load_airframe(p)["airframe"], load_airframe("bebop2")["airframe"]
    assert (derived["arm_l_m"], derived["arm_b_m"]) == (given["arm_l_m"], given["arm_b_m"]) == (0.0875, 0.115)


@pytest.mark.parametrize("mutate, key, fragment", [
    (lambda d: d["airframe"].update(arm_l_m=0.30), "airframe.arm_l_m", "|x| of every hub"),
    (lambda d: d["airframe"].update(arm_b_m=0.17), "airframe.arm_b_m", "|y| of every hub"),
    (lambda d: d["airframe"].update(inertia_kgm2=[[1e-3, 0, 0], [0, -1e-3, 0], [0, 0, 1e-3]]),
     "airframe.inertia_kgm2", "symmetric positive definite"),
    (lambda d: d["airframe"].update(inertia_kgm2=[[1e-3, 5e-4, 0], [0, 1e-3, 0], [0, 0, 1e-3]]),
     "airframe.inertia_kgm2", "symmetric positive definite"),
    (lambda d: d["airframe"].update(mass_kg=-0.3), "airframe.mass_kg", "in [0.001, 100]"),
    (lambda d: d["actuator"].update(max_speed_rpm=2000.0), "actuator.max_speed_rpm", "above actuator.min_speed_rpm"),
], ids=["arm_l-disagrees", "arm_b-disagrees", "inertia-negative", "inertia-asymmetric", "mass-negative",
        "max-below-min"])
def test_physically_wrong_airframe_refused(tmp_path, mutate, key, fragment):
    """One line naming the file and the key (an arm of 0.30 m with hubs at 0.0875 m: refused)."""
    p = _write(tmp_path, "bad.yaml", mutate)
    with pytest.raises(ParamError) as ei:
        load_airframe(p)
    msg = str(ei.value)
    assert msg.startswith(f"{p}: key '{key}'") and fragment in msg and "\n" not in msg


def _scenario(tmp_path, airframe, plant=None, name="sc.yaml"):
    data = yaml.safe_load((params_dir() / "scenarios" / "sim_nofault.yaml").read_text())
    data["airframe"] = airframe
    if plant is not None:
        data["plant"] = plant
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def test_identified_aerodynamics_need_the_identified_model(tmp_path):
    """An airframe without ``aero_model`` flies the hover model; with the scenario's identified
    aerodynamics it is refused, naming the airframe file and ``aero_model``."""
    sc = load_scenario(_scenario(tmp_path, "px4_sihsim_quadx", {"aerodynamics": "hover"}))
    assert sc.airframe["aero_model"] is None
    with pytest.raises(ParamError) as ei:
        load_scenario(_scenario(tmp_path, "px4_sihsim_quadx"))
    assert str(ei.value).startswith(f"{AIRFRAMES / 'px4_sihsim_quadx.yaml'}: key 'aero_model'")


def test_relative_airframe_path_from_the_scenario_folder(tmp_path, monkeypatch):
    """``airframe: my.yaml`` is the file beside the scenario, whatever the working directory."""
    (tmp_path / "sub").mkdir()
    _write(tmp_path / "sub", "my.yaml", lambda d: d["airframe"].update(mass_kg=0.4))
    p = _scenario(tmp_path / "sub", "my.yaml")
    monkeypatch.chdir(tmp_path)
    assert load_scenario(p).airframe["airframe"]["mass_kg"] == 0.4
