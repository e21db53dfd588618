"""The Sec. 5 ablation's machinery: the ``sensors_set`` and ``doublet_transition_s`` factors land in
a MAVLink run's files (and ``sensors_set`` is refused in process), the seven Sec. 5 claims judged
per variant from stored rows under several bands and allowances (``sitl campaign claims``)."""
from __future__ import annotations

import pytest
import yaml

from flightstack.schema import ParamError
from sitl.campaign.claims import row_metrics, sec5_rows, variant_claims
from sitl.campaign.factors import Plan
from sitl.campaign.results import flatten
from sitl.campaign.schema import load_campaign
from sitl.study import FLIGHT_INDI_KS, FLIGHT_NDI_HG, FLIGHT_NDI_VHG, evaluate_flight_claims


def _write(path, spec):
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def test_sensors_and_doublet_factors_land_in_the_mavlink_runs_files(tmp_path):
    spec = {"campaign": {"scenario": "flight_fault55", "transport": "mavlink"},
            "factors": {"variant": [{"label": "quiet", "set": {"sensors_set": {"imu": {"quantization_bits": 0},
                                                                               "wifi": {"loss": 0.0}}}},
                                    {"label": "slow doublet", "set": {"doublet_transition_s": 0.5}}]}}
    plan = Plan(load_campaign(_write(tmp_path / "s.yaml", spec)))
    quiet, slow = plan.run(0).config, plan.run(1).config
    assert quiet["sensors"]["imu"]["quantization_bits"] == 0 and quiet["sensors"]["wifi"]["loss"] == 0.0
    assert quiet["sensors"]["imu"]["gyro_noise_density"] == 8.7e-5          # the rest of bebop2_flight kept
    assert slow["sensors"]["imu"]["quantization_bits"] == 16 and slow["sensors"]["wifi"]["loss"] == 0.02
    assert [d["transition_s"] for d in slow["scenario"]["commands"]["doublets"]] == [0.5]
    assert [d["transition_s"] for d in quiet["scenario"]["commands"]["doublets"]] == [0.15]


@pytest.mark.parametrize("factors, transport, key, expected", [
    ({"sensors_set": {"imu": {"quantization_bits": 0}}}, "inprocess", "factors.sensors_set", "no sensors_set"),
    ({"variant": [{"label": "x", "set": {"sensors_set": {"imu": {"quantization_bits": 0}}}}]}, "inprocess",
     "factors.variant[0].set.sensors_set", "no sensors_set"),
    ({"sensors_set": {"imu": {"quantisation_bits": 0}}}, "mavlink", "factors.sensors_set.imu.quantisation_bits",
     "a key of the sensors file's imu section"),
    ({"sensors_set": {"gps": {"rate_hz": 5.0}}}, "mavlink", "factors.sensors_set.gps", "a sensors-file section"),
    ({"sensors_set": {"wifi": {"loss": 1.5}}}, "mavlink", "factors.sensors_set.wifi.loss", "a number in [0, 1]"),
])
def test_bad_sensors_set_refused_with_file_and_key(tmp_path, factors, transport, key, expected):
    spec = {"campaign": {"scenario": "flight_fault55", "transport": transport}, "factors": factors}
    with pytest.raises(ParamError) as e:
        load_campaign(_write(tmp_path / "b.yaml", spec))
    assert key in str(e.value) and expected in str(e.value)


def _row(scenario, controller, ks, lost_by_band, sat=(0.0,) * 4, crashed=False, variant="v"):
    m = {"scenario": scenario, "controller": controller, "ks": list(ks), "crashed": crashed, "crash_reason": "",
         "sliding_lost_s": lost_by_band["3"], "sliding_lost_post_fault_s": lost_by_band["3"],
         "sliding_lost_s_by_band": lost_by_band, "sliding_lost_post_fault_s_by_band": lost_by_band,
         "max_abs_nu_eq": [0.1] * 4, "max_abs_sigma": [0.1] * 4, "rotor_saturated_s": list(sat)}
    return dict(flatten(m), **{"factor.variant": variant, "status": "crashed" if crashed else "ok"})


def test_sec5_claims_per_band_and_allowance():
    """INDI off its r band 0.8 s at 3 K_s dt and 0 s at 10 fails C1 at (3, 0.1 s) and (3, 0.5 s), holds
    at (3, 1 s) and (10, 0.1 s); NDI-VHG off p 12 s fails C6 everywhere; rotor 1 saturating 0.3 s
    under VHG, none under INDI, reproduces C7; an NDI run with the plain flight gains is not a claim's."""
    z = {"3": [0.0] * 4, "10": [0.0] * 4}
    yaw = {"3": [0.0, 0.0, 0.8, 0.0], "10": [0.0] * 4}
    off = {"3": [0.3, 0.3, 0.3, 0.3], "10": [0.3, 0.3, 0.3, 0.3]}
    rows = [_row("flight_nofault", "indi-smc", FLIGHT_INDI_KS, yaw),
            _row("flight_fault55", "indi-smc", FLIGHT_INDI_KS, yaw),
            _row("flight_nofault", "ndi-smc", FLIGHT_INDI_KS, off),
            _row("flight_fault55", "ndi-smc", FLIGHT_INDI_KS, off, crashed=True),
            _row("flight_nofault", "ndi-smc", FLIGHT_NDI_HG, z),
            _row("flight_fault55", "ndi-smc", FLIGHT_NDI_HG, off, crashed=True),
            _row("flight_fault55", "ndi-smc", FLIGHT_NDI_VHG, {"3": [12.0, 0, 0, 0], "10": [12.0, 0, 0, 0]},
                 sat=(0.3, 0.0, 0.0, 0.0)),
            _row("flight_fault55", "ndi-smc", (5.0, 5.0, 5.0, 5.0), z)]
    chosen = sec5_rows(rows)
    assert len(chosen) == 7
    metrics = [m for _, m in chosen]
    assert metrics[-1]["rotor_saturated_s"] == [0.3, 0.0, 0.0, 0.0]
    res = variant_claims(metrics, 0.1, ["3", "10"], [0.1, 0.5, 1.0], evaluate_flight_claims)
    assert [c["reproduced"] for c in res["claims"]] == ["no", "yes", "yes", "yes", "yes", "no", "yes"]
    assert [res["sensitivity"][k][0] for k in ("3/0.1", "3/0.5", "3/1", "10/0.1")] == ["no", "no", "yes", "yes"]
    assert {res["sensitivity"][k][5] for k in res["sensitivity"]} == {"no"}
    assert row_metrics(rows[0])["sliding_lost_s_by_band"]["3"] == [0.0, 0.0, 0.8, 0.0]


@pytest.mark.slow
def test_a_gains_search_over_mavlink_probes_two_process_flights(tmp_path):
    """A tune-mode MAVLink campaign run: every probe is a two-process flight with the emulated
    sensors; its first probe (the file's gains) is the flight ``transport: mavlink`` flies in fly
    mode (lockstep: the same flight), and the search stops at ``max_flights``."""
    import json

    from sitl.campaign.runs import fly_metrics, run_task
    spec = {"campaign": {"scenario": "flight_fault55", "transport": "mavlink", "mode": "tune"},
            "overrides": {"scenario": {"scenario": {"duration_s": 2.5},
                                       "commands": {"doublets": [{"axis": "pitch", "amplitude_deg": 10.0,
                                                                  "start_s": 1.0, "half_period_s": 0.5,
                                                                  "transition_s": 0.15}]}}},
            "factors": {"controller": [{"controller": "flight_indi_smc", "label": "INDI-S/S"}]},
            "tune": {"channels": "r", "max_flights": 2}}
    plan = Plan(load_campaign(_write(tmp_path / "t.yaml", spec)))
    task = plan.run(0).task()
    row = run_task(task)
    assert row["status"] == "ok", row["error"]
    probes = json.loads(row["tune.probes_json"])
    assert 1 <= row["tune.flights"] <= 2 and len(probes) == row["tune.flights"]
    assert probes[0]["ks"] == [20.0, 20.0, 1.0, 1.0]
    m = fly_metrics(dict(task["config"], mode="fly"))
    assert probes[0]["lost_s"] == pytest.approx(m["sliding_lost_s"], abs=1e-9)
