"""Wind model (sitl.wind): "1-cos" gusts, constant wind on the NED axes, Dryden turbulence.

Expected values come from the definitions (paper Sec. 4 and Fig. 3; MIL-F-8785C Dryden forms),
not from previous runs.
"""
import math

import numpy as np
import pytest

from flightstack import schema
from sitl.schemas import SCENARIO_SCHEMA
from sitl.wind import dryden_turbulence, one_minus_cos_gust, wind_on_grid

GUSTS = [(3.0, 2.0, 3.0), (-1.5, 0.0, 0.8), (10.0, 5.5, 12.0)]   # (peak m/s, start s, length s)


def wind_section(**over):
    """A validated scenario ``wind`` section (defaults filled by the schema)."""
    return schema.validate(over, SCENARIO_SCHEMA["wind"], "<test>", "wind.")


# ------------------------------------------------------------------------------------------------
# "1-cos" gust
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("peak, start, length", GUSTS)
def test_gust_is_zero_outside_its_window(peak, start, length):
    before = np.linspace(start - 10.0, start - 1e-9, 500)
    after = np.linspace(start + length + 1e-9, start + length + 10.0, 500)
    assert np.all(one_minus_cos_gust(before, peak, start, length) == 0.0)
    assert np.all(one_minus_cos_gust(after, peak, start, length) == 0.0)
    inside = np.linspace(start + 1e-6, start + length - 1e-6, 500)
    g = one_minus_cos_gust(inside, peak, start, length)
    assert np.all(np.sign(g) == np.sign(peak))


@pytest.mark.parametrize("peak, start, length", GUSTS)
def test_gust_peaks_at_mid_gust_and_is_symmetric(peak, start, length):
    mid = start + 0.5 * length
    assert one_minus_cos_gust(np.array([mid]), peak, start, length)[0] == pytest.approx(peak, rel=1e-14)
    t = np.linspace(start, start + length, 10001)            # odd count: mid is a grid point
    g = one_minus_cos_gust(t, peak, start, length)
    assert t[np.argmax(np.abs(g))] == pytest.approx(mid, abs=1e-12)
    assert np.max(np.abs(g)) == pytest.approx(abs(peak), rel=1e-14)
    s = np.linspace(0.0, length, 777)
    np.testing.assert_allclose(one_minus_cos_gust(start + s, peak, start, length),
                               one_minus_cos_gust(start + length - s, peak, start, length),
                               rtol=0, atol=1e-12 * abs(peak))
    # mean over the window of (1 - cos)/2 is 1/2: area = peak * length / 2
    area = np.sum(0.5 * (g[1:] + g[:-1]) * np.diff(t))
    assert area == pytest.approx(0.5 * peak * length, rel=1e-7)


@pytest.mark.parametrize("peak, start, length", GUSTS)
@pytest.mark.parametrize("edge", ["start", "end"])
def test_gust_value_and_slope_are_continuous_at_the_edges(peak, start, length, edge):
    te = start if edge == "start" else start + length
    g = lambda t: one_minus_cos_gust(np.array([t]), peak, start, length)[0]  # noqa: E731
    assert g(te) == pytest.approx(0.0, abs=1e-12 * abs(peak))
    # the one-sided difference quotients agree up to the second-derivative bound
    # |g''| <= peak/2 (2 pi / length)^2, and the jump vanishes as h -> 0
    g2 = 0.5 * abs(peak) * (2.0 * math.pi / length) ** 2
    jumps = []
    for h in (1e-2 * length, 1e-3 * length, 1e-4 * length):
        left = (g(te) - g(te - h)) / h
        right = (g(te + h) - g(te)) / h
        jumps.append(abs(right - left))
        assert jumps[-1] <= g2 * h * (1.0 + 1e-6) + 1e-9
    assert jumps[0] > 5.0 * jumps[1] > 25.0 * jumps[2]
    # by contrast the gust's largest slope, peak pi / length, is far from 0
    tq = start + 0.25 * length
    h = 1e-6 * length
    assert abs((g(tq + h) - g(tq - h)) / (2 * h)) == pytest.approx(abs(peak) * math.pi / length, rel=1e-6)


# ------------------------------------------------------------------------------------------------
# wind on the integration grid
# ------------------------------------------------------------------------------------------------
def test_wind_on_grid_puts_constant_wind_and_gusts_on_their_axes():
    gusts = [{"axis": "x", "peak_m_s": 3.0, "start_s": 1.0, "length_s": 2.0},
             {"axis": "y", "peak_m_s": -2.0, "start_s": 2.5, "length_s": 1.0},
             {"axis": "z", "peak_m_s": 0.5, "start_s": 0.5, "length_s": 4.0},
             {"axis": "x", "peak_m_s": 1.0, "start_s": 2.0, "length_s": 2.0}]   # overlaps the first
    const = np.array([1.0, -0.5, 0.2])
    wind = wind_section(constant_ned_m_s=const.tolist(), gusts=gusts)
    t = np.arange(0.0, 5.0, 1e-3)
    out = wind_on_grid(t, wind, np.random.default_rng(0))
    assert out.shape == (t.size, 3)
    expected = np.tile(const, (t.size, 1))
    for gst, axis in zip(gusts, [0, 1, 2, 0]):
        expected[:, axis] += one_minus_cos_gust(t, gst["peak_m_s"], gst["start_s"], gst["length_s"])
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)
    # superposition: at t = 2 s the first x gust is at its peak (3) and the second starts (0)
    i = int(round(2.0 / 1e-3))
    assert out[i, 0] == pytest.approx(1.0 + 3.0, abs=1e-12)
    assert out[0] == pytest.approx(const, abs=1e-12)                 # before any gust
    np.testing.assert_allclose(out[-1], const, atol=1e-12)           # after all of them


@pytest.mark.parametrize("name", ["sim_nofault", "sim_fault25", "sim_fault50"])
def test_sec4_scenarios_have_the_paper_gusts(name):
    """Paper Sec. 4, Fig. 3: gusts along inertial x and y, peak 3 m/s (and no vertical wind)."""
    sc = schema.load(schema.resolve(name, "scenarios"), SCENARIO_SCHEMA)
    t = np.arange(0.0, sc["scenario"]["duration_s"], 1.0 / sc["scenario"]["plant_rate_hz"])
    out = wind_on_grid(t, sc["wind"], np.random.default_rng(sc["scenario"]["seed"]))
    np.testing.assert_allclose(np.max(np.abs(out[:, 0:2]), axis=0), [3.0, 3.0], rtol=1e-6)
    np.testing.assert_array_equal(out[:, 2], 0.0)


# ------------------------------------------------------------------------------------------------
# Dryden turbulence
# ------------------------------------------------------------------------------------------------
# Scale lengths are chosen so that L / V (the correlation time) is ~1 s: over a 2000 s record the
# sample standard deviation then scatters by ~2 %, so the 15 % band tests the model, not luck.
# (With the defaults L = 200 m, V = 5 m/s, L/V = 40 s and a 2000 s record scatters by ~15 %.)
SIGMA = np.array([1.2, 0.8, 0.5])
LENGTH = np.array([10.0, 10.0, 5.0])
SPEED = 10.0
DT = 0.01
N = 200_000                     # 2000 s at 100 Hz


@pytest.fixture(scope="module")
def record():
    return dryden_turbulence(N, DT, SIGMA, LENGTH, SPEED, np.random.default_rng(12345))


def test_dryden_standard_deviation_is_sigma(record):
    """MIL-F-8785C: sigma is the rms of each component (its spectrum integrates to sigma^2)."""
    assert record.shape == (N, 3)
    np.testing.assert_allclose(record.std(axis=0), SIGMA, rtol=0.15)
    assert np.all(np.abs(record.mean(axis=0)) < 0.15 * SIGMA)      # zero-mean turbulence


def test_dryden_correlation_follows_the_dryden_forms(record):
    """Autocorrelation at lag T = L/V: exp(-1) for the longitudinal form sigma^2 exp(-tau/T),
    exp(-1)/2 for the lateral/vertical form sigma^2 (1 - tau/(2T)) exp(-tau/T)."""
    expected = [math.exp(-1.0), 0.5 * math.exp(-1.0), 0.5 * math.exp(-1.0)]
    for k in range(3):
        lag = int(round(LENGTH[k] / SPEED / DT))
        x = record[:, k] - record[:, k].mean()
        rho = np.dot(x[:-lag], x[lag:]) / (N - lag) / x.var()
        assert rho == pytest.approx(expected[k], abs=0.07), k


def test_dryden_is_linear_in_sigma_and_seeded():
    a = dryden_turbulence(5000, DT, SIGMA, LENGTH, SPEED, np.random.default_rng(7))
    b = dryden_turbulence(5000, DT, SIGMA, LENGTH, SPEED, np.random.default_rng(7))
    c = dryden_turbulence(5000, DT, 2.0 * SIGMA, LENGTH, SPEED, np.random.default_rng(7))
    d = dryden_turbulence(5000, DT, SIGMA, LENGTH, SPEED, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)                               # same seed, same record
    np.testing.assert_allclose(c, 2.0 * a, rtol=1e-12, atol=1e-15)    # the filters are linear
    assert np.max(np.abs(a - d)) > 0.1 * SIGMA.min()                  # another seed differs


def test_wind_on_grid_with_dryden_adds_turbulence_to_the_mean_wind():
    const = [2.0, -1.0, 0.0]
    dry = {"enabled": True, "sigma_m_s": SIGMA.tolist(), "length_m": LENGTH.tolist(),
           "reference_speed_m_s": SPEED}
    wind = wind_section(constant_ned_m_s=const, dryden=dry)
    t = np.arange(0.0, 1000.0, DT)
    out = wind_on_grid(t, wind, np.random.default_rng(3))
    again = wind_on_grid(t, wind, np.random.default_rng(3))
    np.testing.assert_array_equal(out, again)
    np.testing.assert_allclose(out.mean(axis=0), const, atol=0.15 * SIGMA.max())
    np.testing.assert_allclose(out.std(axis=0), SIGMA, rtol=0.15)
    off = wind_on_grid(t, wind_section(constant_ned_m_s=const), np.random.default_rng(3))
    np.testing.assert_array_equal(off, np.tile(const, (t.size, 1)))   # disabled: no turbulence
