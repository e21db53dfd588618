"""The metrics the README defines, checked against answers computed by hand.

``tests/test_analysis.py`` compares ``fsa`` with the runner, but both call ``tools.metrics``, so a
wrong formula would pass there. Here a synthetic flight (500 Hz, 12 s, fault at 5 s) is built
from pieces whose metrics are known in closed form: constants (RMS |a|), sines over whole
periods (RMS A / sqrt(2): the mean of sin^2 over N >= 3 equally spaced samples of whole periods
is exactly 1/2), steps of known duration (saturation and off-band times), and errors that
return inside a threshold at known times (recovery). The expected values below are written from
those piece definitions (durations and amplitudes), never computed from the samples by the code
under test. Each piece before a window's start is made large, so a wrong window start changes
the answer. The same flight goes through ``tools.metrics.flight_metrics`` (built per tick,
``tools.flightdata.FlightData.from_ticks``, as the runner's) and through the metric functions
``fsa`` composes (on the same signals built one by one, as a tlog's); each is compared with the
analytic value. Tolerance 1e-9 (the sums are exact up to floating-point rounding).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from sitl.config import load_scenario
from tools.flightdata import FlightData, Signal
from tools.gains import gain_advice, gains_text
from tools.metrics import control_timing, flight_metrics, rotor_metrics, sliding_metrics, tracking_metrics

RATE = 500.0
DT = 1.0 / RATE
N = 6000                                  # 12 s
T = np.arange(N) * DT
TF = 5.0                                  # fault time
K_TF, K_1, K_3 = 2500, 500, 1500          # ticks of t_f, 1 s, 3 s
KS = np.array([2.0, 2.0, 0.5, 1.0])
BAND = 3.0 * KS * DT                      # the README's band, 3 K_s dt: (0.012, 0.012, 0.003, 0.006)
PER = 500                                 # ticks per period of the 1 Hz sines
TOL = 1e-9


def piecewise(pieces) -> np.ndarray:
    """A signal from pieces ``(k0, k1, kind, a)`` on ticks [k0, k1): ``"c"`` the constant a,
    ``"sin"`` a sin(2 pi (k - k0) / PER) (whole periods), ``"alt"`` a (-1)^k, ``"ramp"`` a k."""
    x = np.full(N, np.nan)
    for k0, k1, kind, a in pieces:
        k = np.arange(k0, k1)
        x[k0:k1] = {"c": np.full(k.size, a), "sin": a * np.sin(2 * np.pi * (k - k0) / PER),
                    "alt": a * (-1.0) ** k, "ramp": a * k}[kind]
    assert np.isfinite(x).all()
    return x


def rms_pieces(pieces, k_from: int, k_to: int = N) -> float:
    """The RMS over [k_from, k_to) from the piece definitions: a^2 per tick for a constant,
    a^2 / 2 for a sine over whole periods (pieces must not be cut by the window)."""
    total, count = 0.0, 0
    for k0, k1, kind, a in pieces:
        lo, hi = max(k0, k_from), min(k1, k_to)
        if hi <= lo:
            continue
        if kind == "sin":
            assert (lo, hi) == (k0, k1) and (k1 - k0) % PER == 0
        total += (hi - lo) * a * a * (0.5 if kind == "sin" else 1.0)
        count += hi - lo
    assert count == k_to - k_from
    return math.sqrt(total / count)


# --------------------------------------------------------------------------- the synthetic flight
# attitude errors theta_c - theta, deg
PHI = [(0, K_1, "c", 50.0), (K_1, K_TF, "sin", 2.0), (K_TF, 3000, "c", 10.0), (3000, N, "sin", 2.0)]
THETA = [(0, K_1, "c", -30.0), (K_1, K_TF, "c", 0.0), (K_TF, 2750, "c", 3.0), (2750, N, "c", 0.5)]
PSI = [(0, K_1, "c", -20.0), (K_1, K_TF, "c", 0.0), (K_TF, 2600, "c", -3.0), (2600, 2950, "c", -0.5),
       (2950, 3000, "c", -3.0), (3000, N, "c", 0.0)]
# height error h_c - h, m
HEIGHT = [(0, K_3, "c", 0.8), (K_3, K_TF, "sin", 0.01), (K_TF, 2650, "c", 0.2), (2650, 3750, "c", 0.03),
          (3750, 3800, "c", 0.5), (3800, N, "c", 0.03)]
# sliding variables s, in units of the channel's band
S_P = [(0, 100, "c", 10.0), (100, 2000, "c", 0.9), (2000, 2150, "c", 1.5), (2150, N, "c", -0.9)]
S_Q = [(0, N, "c", 5.0)]                                                  # never reaches its band
S_R = [(0, 1000, "c", 2.0), (1000, N, "c", -2.0)]                        # changes sign outside the band
S_T = [(0, 3000, "c", 0.5), (3000, 3050, "c", -1.05), (3050, N, "c", 0.5)]
NU = [[(0, K_1, "c", 5.0), (K_1, 3000, "c", -1.7), (3000, N, "c", 1.2)],
      [(0, 4000, "c", 0.3), (4000, 4001, "c", -0.9), (4001, N, "c", 0.3)],
      [(0, N, "c", 0.0)],
      [(0, K_1, "alt", 3.0), (K_1, N, "alt", 0.25)]]
SIGMA = [[(0, K_1, "c", 10.0), (K_1, 5000, "c", 0.4), (5000, 5001, "c", -0.7), (5001, N, "c", 0.4)],
         [(0, N, "c", 0.05)], [(0, N, "c", -0.02)], [(0, K_1, "c", -1.0), (K_1, N, "c", 0.003)]]
W_CMD = [[(0, N, "ramp", 0.1)], [(0, K_1, "c", 0.0), (K_1, N, "alt", 1.0)],
         [(0, K_1, "alt", 50.0), (K_1, N, "c", 700.0)], [(0, N, "c", 0.0)]]
SAT = np.zeros((N, 4))
SAT[250:1000, 0] = 1.0          # 0.5 - 2 s: 1 s of it from 1 s
SAT[1500:1625, 1] = -1.0        # 3 - 3.25 s at the lower limit
SAT[5750:6000, 3] = 1.0         # the last 0.5 s

EXPECTED = {
    # RMS from 1 s, before the fault [1 s, t_f), after it [t_f, end), deg
    "rms_error_deg": {a: rms_pieces(p, K_1) for a, p in zip(("phi", "theta", "psi"), (PHI, THETA, PSI))},
    "rms_error_pre_fault_deg": {"phi": 2.0 / math.sqrt(2), "theta": 0.0, "psi": 0.0},
    "rms_error_post_fault_deg": {"phi": 4.0,                               # (0.5 s x 100 + 3 s x 2) / 3.5 s = 16
                                 "theta": rms_pieces(THETA, K_TF), "psi": rms_pieces(PSI, K_TF)},
    "height_rms_error_m": rms_pieces(HEIGHT, K_3),
    "height_rms_error_pre_fault_m": 0.01 / math.sqrt(2),
    "height_rms_error_post_fault_m": rms_pieces(HEIGHT, K_TF),
    "max_abs_nu_eq": [1.7, 0.9, 0.0, 0.25],
    "max_abs_sigma": [0.7, 0.05, 0.02, 0.003],
    # off the band after first entering it: p 0.3 s (4-4.3 s); q never enters: the whole 12 s;
    # r from its sign change at 2 s: 10 s; T 0.1 s at 6 s. After the fault: p back inside, q and r
    # never inside from 5 s (7 s), T 0.1 s
    "sliding_lost_s": [0.3, 12.0, 10.0, 0.1],
    "sliding_lost_post_fault_s": [0.0, 7.0, 7.0, 0.1],
    "sliding_band": list(BAND),
    "rotor_saturated_s": [1.0, 0.25, 0.0, 0.5],
}
assert abs(EXPECTED["rms_error_post_fault_deg"]["phi"] - rms_pieces(PHI, K_TF)) < TOL     # the hand sum
assert abs(EXPECTED["rms_error_pre_fault_deg"]["phi"] - rms_pieces(PHI, K_1, K_TF)) < TOL


def _signals() -> dict:
    psi_c = 3.1                                      # near +pi: the yaw error must be wrapped
    err = np.deg2rad(np.column_stack([piecewise(PHI), piecewise(THETA), piecewise(PSI)]))
    euler_c = np.column_stack([np.full(N, 0.05), np.full(N, -0.1), np.full(N, psi_c)])
    euler = euler_c - err
    euler[:, 2] = (euler[:, 2] + np.pi) % (2 * np.pi) - np.pi      # the plant's psi in (-pi, pi]
    assert np.any(euler[:, 2] < 0)                                  # it did wrap
    height = 1.0 - piecewise(HEIGHT)
    return {
        "t_s": T.copy(), "euler_c_rad": euler_c, "euler_rad": euler, "height_c_m": np.ones(N),
        "position_ned_m": np.column_stack([np.zeros(N), np.zeros(N), -height]),
        "s": np.column_stack([piecewise(p) for p in (S_P, S_Q, S_R, S_T)]) * BAND,
        "nu_eq": np.column_stack([piecewise(p) for p in NU]),
        "sigma": np.column_stack([piecewise(p) for p in SIGMA]),
        "saturated": SAT.copy(), "w_cmd": np.column_stack([piecewise(p) for p in W_CMD]),
    }


def _ticks_flight(controller: str = "indi-smc") -> FlightData:
    meta = {"control_rate_hz": RATE, "post_fault_from_s": TF, "fault": True, "ks": list(KS), "controller": controller,
            "sliding_band_factor": 3.0, "crashed": False, "scenario": "synthetic", "simulated_s": N * DT}
    return FlightData.from_ticks(_signals(), meta)


def _signals_flight(ks_per_tick=None) -> FlightData:
    d = _signals()
    src = "synthetic"
    sig = {k: Signal(T, d[k], src) for k in ("euler_rad", "euler_c_rad", "height_c_m", "sigma", "s", "nu_eq",
                                              "saturated", "w_cmd")}
    sig["height_m"] = Signal(T, -d["position_ned_m"][:, 2], src)
    sig["ks"] = Signal(T, np.tile(KS, (N, 1)) if ks_per_tick is None else ks_per_tick, src)
    meta = {"post_fault_from_s": TF, "fault": True, "controller": "indi-smc", "per_tick": True,
            "sliding_band_factor": 3.0, "nominal_control_rate_hz": RATE, "ks_source": "synthetic"}
    return FlightData(path=Path("synthetic.tlog"), kind="flight stack", signals=sig, meta=meta, t=T)


def _fsa(log: FlightData) -> dict:
    """fsa's metrics of the synthetic log (``analysis_metrics`` without the tlog-only parts)."""
    timing = control_timing(log)
    assert timing["per_tick"] and timing["rate_hz"] == RATE and not timing["declared"]
    out = {}
    out.update(tracking_metrics(log, TF))
    out.update(sliding_metrics(log, TF, timing))
    out.update(rotor_metrics(log, timing))
    return out


def _close(got, want):
    if isinstance(want, dict):
        assert set(got) == set(want)
        for k in want:
            assert got[k] == pytest.approx(want[k], abs=TOL), k
    else:
        assert got == pytest.approx(want, abs=TOL)


# --------------------------------------------------------------------------- the runner's metrics
RUNNER_KEYS = ["rms_error_deg", "rms_error_post_fault_deg", "height_rms_error_m", "max_abs_nu_eq", "max_abs_sigma",
               "sliding_lost_s", "sliding_lost_post_fault_s", "sliding_band", "rotor_saturated_s"]


@pytest.mark.parametrize("key", RUNNER_KEYS)
def test_flight_metrics_against_hand_computed_values(key):
    """``tools.metrics.flight_metrics``: RMS windows from 1 s and from t_f, height from 3 s,
    max |nu_eq| and |sigma| from 1 s, time off the 3 K_s dt band after first entry (or a sign
    change), rotor saturation from 1 s, each the value the pieces give."""
    _close(flight_metrics(_ticks_flight())[key], EXPECTED[key])


def test_flight_metrics_without_smdo():
    """Plain INDI has no SMDO: no nu_eq maximum and no time off the band; the rest is computed."""
    m = flight_metrics(_ticks_flight("indi"))
    assert m["max_abs_nu_eq"] is None and m["sliding_lost_s"] is None and m["sliding_lost_post_fault_s"] is None
    _close(m["max_abs_sigma"], EXPECTED["max_abs_sigma"])


@pytest.mark.parametrize("scenario, start", [("sim_nofault", 5.0), ("sim_fault25", 5.0), ("sim_fault50", 5.0),
                                             ("flight_fault55", 1.0), ("no-fault-no-setting", None)])
def test_post_fault_window_start(tmp_path, scenario, start):
    """The post-fault window starts at the first fault unless ``metrics.post_fault_from_s`` says
    otherwise: ``sim_nofault`` has no fault and uses 5 s so the three Sec. 4 cases compare (and
    the Sec. 5 flights measure from 1 s, the manoeuvre); without a fault and without that
    setting there is no post-fault window, and the metric is null."""
    if scenario == "no-fault-no-setting":
        data = yaml.safe_load(load_scenario("sim_nofault").path.read_text())
        del data["metrics"]["post_fault_from_s"]
        scenario = tmp_path / "nf.yaml"
        scenario.write_text(yaml.safe_dump(data))
    assert load_scenario(scenario).fault_time_s == start
    if start is None:
        h = _ticks_flight()
        h.meta["post_fault_from_s"] = None
        m = flight_metrics(h)
        assert m["rms_error_post_fault_deg"] is None and m["sliding_lost_post_fault_s"] is None


# --------------------------------------------------------------------------- fsa
FSA_KEYS = RUNNER_KEYS + ["rms_error_pre_fault_deg", "height_rms_error_pre_fault_m", "height_rms_error_post_fault_m"]


@pytest.fixture(scope="module")
def fsa_metrics():
    return _fsa(_signals_flight())


@pytest.mark.parametrize("key", FSA_KEYS)
def test_fsa_metrics_against_hand_computed_values(fsa_metrics, key):
    """``fsa``'s metrics of the same flight: the runner's definitions, plus the windows before the
    fault ([1 s, t_f), height [3 s, t_f)) and the height after it."""
    _close(fsa_metrics[key], EXPECTED[key])


def test_fsa_recovery_time_and_peak_transient(fsa_metrics):
    """Recovery: from t_f until the error stays within max(3 x its pre-fault RMS, 1 deg or 0.05 m)
    for 1 s. phi: threshold 3 sqrt(2) = 4.24 deg (pre-fault RMS sqrt(2)), back within it at 6 s
    (1 s). theta: pre-fault RMS 0, so the 1 deg floor: 3 deg until 5.5 s, then 0.5 deg (0.5 s).
    psi: inside from 5.2 s but out again at 5.9 s (0.7 s < the 1 s hold), inside for good from 6 s
    (1 s). Height: pre-fault RMS 0.0071 m, 3x below the 0.05 m floor; 0.2 m until 5.3 s, inside
    for 2.2 s, then out at 7.5 s: recovered at 0.3 s. Peak in [t_f, t_f + 2 s]: 10, 3, 3 deg and
    0.2 m (the 0.5 m at 7.5 s is outside the window)."""
    m = fsa_metrics
    _close(m["recovery_threshold"], {"phi_deg": 3 * math.sqrt(2), "theta_deg": 1.0, "psi_deg": 1.0,
                                     "height_m": 0.05})
    _close(m["recovery_time_s"], {"phi": 1.0, "theta": 0.5, "psi": 1.0, "height": 0.3})
    _close(m["peak_transient"], {"phi_deg": 10.0, "theta_deg": 3.0, "psi_deg": 3.0, "height_m": 0.2})


def test_fsa_sliding_intervals(fsa_metrics):
    """The intervals off the band are those of the pieces: p 4-4.3 s, q the whole flight (it never
    reached its band, and the whole flight counts as lost), r from its sign change at 2 s, T
    6-6.1 s; together they cover the time off the band."""
    iv = fsa_metrics["sliding_lost_intervals_s"]
    assert iv == [[[4.0, 4.3]], [[0.0, 12.0]], [[2.0, 12.0]], [[6.0, 6.1]]]
    for lost, ivs in zip(EXPECTED["sliding_lost_s"], iv):
        assert sum(b - a for a, b in ivs) == pytest.approx(lost, abs=1e-6)


def test_fsa_band_follows_ks_changed_in_flight():
    """With K_s,T doubled from 8 s (a PARAM_SET in flight), the band doubles from then on: s_T at
    1.5 old bands from 8 s is inside the new band and adds nothing to the 0.1 s off it."""
    ks = np.tile(KS, (N, 1))
    ks[4000:, 3] *= 2.0
    log = _signals_flight(ks)
    log.signals["s"].values[4000:, 3] = 1.5 * BAND[3]
    m = _fsa(log)
    assert m["sliding_lost_s"] == pytest.approx(EXPECTED["sliding_lost_s"], abs=TOL)
    assert m["sliding_band"][3] == pytest.approx(2 * BAND[3], abs=TOL)


def test_fsa_chattering(fsa_metrics):
    """Chattering, the RMS of the first difference per tick from 1 s: nu_eq p one jump of 2.9 in
    5499 differences, q a one-tick spike (two jumps of 1.2), r 0, T switching +-0.25 every tick
    (2 x 0.25); w_cmd a ramp of 0.1 per tick, switching +-1 (2), constant, zero."""
    ch = fsa_metrics["chattering"]
    n_diff = N - K_1 - 1
    _close(ch["nu_eq"], [2.9 / math.sqrt(n_diff), math.sqrt(2 * 1.2 ** 2 / n_diff), 0.0, 0.5])
    _close(ch["w_cmd_rad_s"], [0.1, 2.0, 0.0, 0.0])
    assert ch["rate_hz"] == RATE


def test_fsa_gain_advice():
    """``fsa gains``: |eps| is the largest |nu_eq| while s was inside its band, or the drift of an
    excursion, ``(s_peak - s_before) / (n dt) + mean(K_s sign(s))``, if larger; K_s,needed = 1.1
    |eps|. p: |nu_eq| 5 while inside (0.2-1 s); its excursion jumps from 0.9 to 1.5 bands in one
    tick: 0.6 x 0.012 / 0.002 + 2 = 5.6, so needed 6.16 > 2: too low. q never reached its band:
    no |eps| while inside, off the band the whole 12 s (one interval), too low."""
    adv = gain_advice(_signals_flight())
    p, q = adv["channels"][0], adv["channels"][1]
    assert p["eps_held_max"] == pytest.approx(5.0, abs=TOL)
    assert p["eps_off_band_lower_bound"] == pytest.approx(5.6, abs=TOL)
    assert p["ks_needed"] == pytest.approx(6.16, abs=TOL) and p["verdict"] == "too low"
    assert q["eps_held_max"] is None and q["sliding_lost_s"] == pytest.approx(12.0, abs=TOL)
    assert q["lost_intervals_s"] == [[0.0, 12.0]] and q["verdict"] == "too low"
    assert "q: s stayed inside its band" not in gains_text(adv)
