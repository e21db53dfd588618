"""Theorem 2's bound (``sitl.perturbation.theorem2_residual``, ``theorem2_bound``) on recursions of
Eq. 27 with a known answer: the residual recovers the drive, a constant drive settles on the bound,
a random one stays within it, and no bound is given where the theorem's condition fails."""
from __future__ import annotations

import json

import numpy as np
import pytest

from sitl.perturbation import theorem2_bound, theorem2_residual

E_DIAG = np.diag([0.3, 0.3, 0.3, 0.1])
E_COUPLED = np.array([[0.3, 0.1, 0.0, 0.0], [0.05, 0.3, 0.0, 0.0], [0.0, 0.0, 0.2, 0.05], [0.0, 0.0, 0.0, 0.1]])


def _recursion(E, dv, w, eps0):
    """eps(k) = E eps(k-1) - E dv(k) + w(k), Eq. 27."""
    eps = [np.asarray(eps0, float)]
    for k in range(len(dv)):
        eps.append(E @ eps[-1] - E @ dv[k] + w[k])
    return np.array(eps)


@pytest.mark.parametrize("E", [E_DIAG, E_COUPLED], ids=["diagonal", "coupled"])
def test_the_residual_of_eq27_is_the_driving_term(E):
    rng = np.random.default_rng(3)
    n = 400
    v = np.cumsum(rng.normal(0, 0.1, (n, 4)), axis=0)
    w = rng.normal(0, 1.0, (n - 1, 4))
    eps = _recursion(E, np.diff(v, axis=0), w, rng.normal(0, 1, 4))
    dv_back, w_back = theorem2_residual(eps, v, E)
    assert np.allclose(dv_back, np.diff(v, axis=0)) and np.allclose(w_back, w, atol=1e-12)


def test_a_constant_drive_settles_on_the_bound():
    """With E >= 0, Delta v = 0 and a constant w >= 0 the recursion settles on (I - E)^-1 w: the
    component-wise bound is reached, not just respected; Eq. 31's norm form is w / (1 - b)."""
    w = np.array([1.0, 2.0, 0.5, 0.2])
    eps = _recursion(E_COUPLED, np.zeros((300, 4)), np.tile(w, (300, 1)), np.zeros(4))
    b = theorem2_bound(np.zeros(4), w, E_COUPLED)
    assert np.allclose(eps[-1], b["component"], rtol=1e-9)
    assert b["E_inf_norm"] == pytest.approx(0.4) and b["norm"] == pytest.approx(2.0 / 0.6)
    assert b["rho_abs_E"] < 1 and b["E_spectral_radius"] == pytest.approx(b["rho_abs_E"])


def test_the_bound_holds_for_random_drives_and_fails_open_beyond_the_condition():
    rng = np.random.default_rng(7)
    n = 2000
    v = np.cumsum(rng.normal(0, 0.2, (n, 4)), axis=0)
    w = rng.uniform(-1, 1, (n - 1, 4))
    eps = _recursion(E_COUPLED, np.diff(v, axis=0), w, np.zeros(4))
    dv, ww = theorem2_residual(eps, v, E_COUPLED)
    b = theorem2_bound(np.abs(dv).max(axis=0), np.abs(ww).max(axis=0), E_COUPLED)
    assert np.all(np.abs(eps).max(axis=0) <= np.array(b["component"]) + 1e-12)
    assert np.abs(eps).max() <= b["norm"]
    big = theorem2_bound(np.ones(4), np.ones(4), np.diag([1.2, 0.3, 0.3, 0.3]))     # ||E|| >= 1: no bound
    assert big["component"] is None and big["norm"] is None


# ------------------------------------------------------------------- sitl campaign rate: crossover, scaling
from sitl.campaign.rate import crossover, fit_exponent  # noqa: E402

RATES = [100.0, 200.0, 500.0, 1000.0, 2000.0]


@pytest.mark.parametrize("indi, ndi, expected", [
    ([5, 4, 3, 2, 1], [3, 3, 3, 3, 3], "(500, 1000]"),         # below from 1000 Hz on
    ([1, 1, 1, 1, 1], [3, 3, 3, 3, 3], "<= 100"),              # at every rate
    ([1, 1, 5, 1, 5], [3, 3, 3, 3, 3], "none"),                # not at the highest rate
    ([1, 5, 1, 1, 1], [3, 3, 3, 3, 3], "(200, 500]"),          # a dip at 200 Hz: from 500 Hz on
    ([None, 4, 1, 1, 1], [3, 3, 3, 3, 3], "(200, 500]"),       # unknown (crashed) counts as not below
])
def test_the_crossover_is_the_rate_from_which_on_indi_stays_below(indi, ndi, expected):
    assert crossover(RATES, indi, ndi) == expected
    assert crossover(RATES[::-1], indi[::-1], ndi[::-1]) == expected          # order of the grid irrelevant


def test_the_fitted_exponent_of_a_power_law():
    a, se, n = fit_exponent(RATES, [3.0 * r ** -0.5 for r in RATES])
    assert a == pytest.approx(-0.5, abs=1e-12) and se == pytest.approx(0.0, abs=1e-9) and n == 5
    a, se, n = fit_exponent(RATES, [2.0, None, 2.0, float("nan"), 2.0])
    assert a == pytest.approx(0.0, abs=1e-12) and n == 3
    assert fit_exponent(RATES, [1.0, None, None, None, 2.0]) == (None, None, 2)


def _gains_folder(path, rows):
    from sitl.campaign.results import ResultStore
    cfg = lambda rate: json.dumps({"scenario": {"scenario": {"control_rate_hz": rate}}})
    ResultStore(path).write_part([{"run_id": f"{path.name}{i}", "status": "ok", "scenario": s, "controller_type": t,
                                   "factor.variant": v, "config_json": cfg(rate), "tune.held": True,
                                   "tune.ks.p": k, "tune.ks.q": k, "tune.ks.r": k, "tune.ks.T": k, "tune.flights": 9}
                                  for i, (v, rate, s, t, k) in enumerate(rows)], {})


def test_the_rate_tables_take_several_gains_folders_and_refuse_one_search_twice(tmp_path):
    """sec4_rate_gains and sec4_rate_gains_washout are read together (each search under its
    variant, rate, case and law); the same search in two folders is an error naming the folder."""
    from sitl.campaign.rate import _gain_rows
    from flightstack.schema import ParamError
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    _gains_folder(a, [("paper, wash-out 20 Hz", 500.0, "sim_fault50", "indi-smc", 52.0)])
    _gains_folder(b, [("paper, wash-out 0.04 x rate", 1000.0, "sim_fault50", "indi-smc", 3.0)])
    _gains_folder(c, [("paper, wash-out 20 Hz", 500.0, "sim_fault50", "indi-smc", 50.0)])
    g = _gain_rows([str(a), str(b)])
    assert g[("paper, wash-out 20 Hz", 500.0, "sim_fault50", "indi")]["ks"] == [52.0] * 4
    assert g[("paper, wash-out 0.04 x rate", 1000.0, "sim_fault50", "indi")]["ks"] == [3.0] * 4
    with pytest.raises(ParamError, match=str(c)):
        _gain_rows([str(a), str(c)])
