"""The sensor and link models of the flight-test mirror against their statistics (README, "The
flight-test mirror": MPU-6050-like IMU, OptiTrack poses, the Wi-Fi relay, ESC telemetry), in
process, without the UDP plant.

Configurations: ``params/sensors/bebop2_flight.yaml`` as loaded by ``load_sensors``, with single
imperfections switched off (or a value changed) in copies validated by the same schema
(``SENSORS_SCHEMA``), so that each statistic isolates one part of a model.

Tolerance: every estimated statistic is compared with the value the configuration implies within
``Z = 4`` standard errors of its estimator at the sample size used; each test computes that
standard error from the model's own distribution (a standard deviation from n Gaussian samples:
sigma / sqrt(2 n); a fraction from n trials: sqrt(p (1 - p) / n); a mean burst length from n
geometric runs: sqrt(m (m - 1) / n); ...). The seeds are fixed, so the outcome is deterministic;
the 4-SE bound says that the test would pass for almost any seed (a 4-sigma excursion has a
probability of about 6e-5) while a model off by more than a few per cent (quoted per test) fails.
Exact properties (grid, clipping, outages, ordering without reordering) are asserted exactly.
"""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from flightstack.mavlink.messages import esc_rpm
from flightstack.schema import validate
from sitl.config import load_sensors
from sitl.schemas import SENSORS_SCHEMA
from sitl.sensors.base import TrueState
from sitl.sensors.esc import Esc
from sitl.sensors.imu import Imu
from sitl.sensors.mocap import Mocap
from sitl.sensors.suite import Sensors
from sitl.sensors.wifi import WifiLink
from sitl.vehicle import OUT_SIZE

Z = 4.0                       # tolerance in standard errors (module docstring)
DT = 1.0 / 512                # the flight tests' loop rate: one IMU sample per tick
FLIGHT = load_sensors("bebop2_flight")
RATES = np.array([0.3, -0.2, 0.1])              # rad/s, true body rates
FORCE = np.array([0.5, -0.4, -9.81])            # m/s^2, true specific force


def _sensors(**sections) -> dict:
    """The flight sensors with ``sections`` = {section: {key: value}} replaced, validated again."""
    d = copy.deepcopy(FLIGHT)
    for sec, vals in sections.items():
        d[sec].update(vals)
    for sec in ("imu", "mocap", "wifi", "esc"):              # plain numbers for the validator
        d[sec] = {k: (float(v) if isinstance(v, np.floating) else v) for k, v in d[sec].items()}
    return validate(d, SENSORS_SCHEMA, "<test sensors>")


def _imu_errors(cfg: dict, n: int, seed: int, rates=RATES, force=FORCE) -> np.ndarray:
    """(n, 6) IMU output minus the truth [gyro, accel] over n samples."""
    imu = Imu(cfg["imu"], DT, np.random.default_rng(seed))
    truth = np.concatenate([rates, force])
    out = np.empty((n, 6))
    for k in range(n):
        out[k] = imu.sample(rates, force)
    return out - truth


def _sigmas(imu_cfg: dict) -> np.ndarray:
    """Per-axis white-noise standard deviation the README states: density x sqrt(bandwidth)."""
    bw = math.sqrt(imu_cfg["bandwidth_hz"])
    return np.array([imu_cfg["gyro_noise_density"] * bw] * 3 + [imu_cfg["accel_noise_density"] * bw] * 3)


def _lsb(imu_cfg: dict) -> np.ndarray:
    """Per-axis quantisation step: full scale / 2^(bits - 1) (16 bits over +-range)."""
    b = imu_cfg["quantization_bits"]
    return np.array([imu_cfg["gyro_range"] / 2 ** (b - 1)] * 3 + [imu_cfg["accel_range"] / 2 ** (b - 1)] * 3)


NO_BIAS = {"gyro_bias_sigma": 0.0, "accel_bias_sigma": 0.0, "gyro_bias_walk": 0.0, "accel_bias_walk": 0.0}
NO_NOISE = {"gyro_noise_density": 0.0, "accel_noise_density": 0.0}


# --------------------------------------------------------------------------- IMU
def test_imu_white_noise_std_per_axis():
    """White noise only (no bias, no quantisation): per axis zero mean and standard deviation
    N sqrt(B) (gyro 1.39e-3 rad/s, accel 0.0624 m/s^2 at the DLPF's 256 Hz), axes uncorrelated.
    n = 2^17: 4 SE is 0.8 % of sigma."""
    cfg = _sensors(imu={**NO_BIAS, "quantization_bits": 0})
    n = 2 ** 17
    e = _imu_errors(cfg, n, seed=11)
    sig = _sigmas(cfg["imu"])
    assert np.all(np.abs(e.mean(axis=0)) < Z * sig / math.sqrt(n))
    np.testing.assert_array_less(np.abs(e.std(axis=0) / sig - 1.0), Z / math.sqrt(2 * n))
    rho = np.corrcoef(e.T)[np.triu_indices(6, 1)]
    assert np.all(np.abs(rho) < Z / math.sqrt(n))


def test_imu_constant_bias():
    """Bias only: within one IMU the error is the same constant at every sample; across 3000
    IMUs (independent seeds) it is drawn with standard deviation ``*_bias_sigma`` (0.01 rad/s,
    0.05 m/s^2), zero mean. The three axes pooled: 9000 draws, 4 SE is 3 % of sigma."""
    cfg = _sensors(imu={**NO_NOISE, "gyro_bias_walk": 0.0, "accel_bias_walk": 0.0, "quantization_bits": 0})
    m = 3000
    first = np.empty((m, 6))
    for i, ss in enumerate(np.random.SeedSequence(12).spawn(m)):
        e = _imu_errors(cfg, 6, seed=ss)
        np.testing.assert_array_equal(e, np.broadcast_to(e[0], e.shape))       # constant in time
        first[i] = e[0]
    sig = np.array([cfg["imu"]["gyro_bias_sigma"]] * 3 + [cfg["imu"]["accel_bias_sigma"]] * 3)
    z = first / sig
    for block in (z[:, :3], z[:, 3:]):                          # gyro, accel: 3 m unit-variance draws
        k = block.size
        assert abs(block.mean()) < Z / math.sqrt(k)
        assert abs(block.std() - 1.0) < Z / math.sqrt(2 * k)


@pytest.fixture(scope="module")
def walk_path():
    """Bias random walk only: (2^18, 6) errors of one IMU (8.5 min of samples at 512 Hz)."""
    cfg = _sensors(imu={**NO_NOISE, "gyro_bias_sigma": 0.0, "accel_bias_sigma": 0.0, "quantization_bits": 0})
    walk = np.array([cfg["imu"]["gyro_bias_walk"]] * 3 + [cfg["imu"]["accel_bias_walk"]] * 3)
    return _imu_errors(cfg, 2 ** 18, seed=13), walk


@pytest.mark.parametrize("lag", [1, 8, 64, 512])
def test_imu_bias_random_walk_variance_grows_with_time(walk_path, lag):
    """The bias change over a time ``tau = lag dt`` has variance ``walk^2 tau`` (a random walk of
    ``*_bias_walk`` per sqrt(s)): linear in tau from one sample to 1 s. Independent increments,
    so the non-overlapping changes of one long path are independent draws; the six axes pooled.
    4 SE of the variance: 0.5 % (lag 1) to 10 % (lag 512)."""
    e, walk = walk_path
    d = np.diff(e[::lag], axis=0) / (walk * math.sqrt(lag * DT))     # unit variance if the model holds
    var = float(np.mean(d ** 2))
    assert abs(var - 1.0) < Z * math.sqrt(2.0 / d.size)


@pytest.mark.parametrize("bits", [16, 12])
def test_imu_quantisation_on_the_lsb_grid(bits):
    """Every output, with noise, bias and drift on, is an integer number of LSB =
    range / 2^(bits - 1) (16 bits: 5.3e-4 rad/s, 2.4e-3 m/s^2); without noise, a slow ramp of
    the truth comes out rounded to the nearest level (error <= LSB/2) and passes every level."""
    cfg = _sensors(imu={"quantization_bits": bits})
    lsb = _lsb(cfg["imu"])
    e = _imu_errors(cfg, 4000, seed=14)
    out = e + np.concatenate([RATES, FORCE])
    steps = out / lsb
    np.testing.assert_allclose(steps, np.round(steps), rtol=0, atol=1e-6)
    assert np.all(np.ptp(np.round(steps), axis=0) >= 1)          # the noise spans more than one level
    # noise-free ramp over 40 LSB per axis, 1/7 LSB per sample
    clean = _sensors(imu={**NO_BIAS, **NO_NOISE, "quantization_bits": bits})
    imu = Imu(clean["imu"], DT, np.random.default_rng(15))
    k = np.arange(-140, 141)
    truth = np.outer(k / 7.0, lsb) + 0.1 * lsb                   # offset: no value exactly half-way
    got = np.array([imu.sample(row[:3].copy(), row[3:].copy()).copy() for row in truth])
    assert np.all(np.abs(got - truth) <= lsb / 2 + 1e-12)
    levels = np.round(got / lsb)
    assert all(np.array_equal(np.unique(levels[:, i]), np.arange(-20, 21)) for i in range(6))


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_imu_range_clipping(sign):
    """A truth beyond the full scale (2x and 10x: 1000 deg/s, 8 g) reads exactly +-full scale on
    that axis, noise and all; just inside it (0.98 full scale) the reading is not clipped."""
    cfg = _sensors()
    full = np.array([cfg["imu"]["gyro_range"]] * 3 + [cfg["imu"]["accel_range"]] * 3)
    imu = Imu(cfg["imu"], DT, np.random.default_rng(16))
    for scale in (2.0, 10.0):
        v = sign * scale * full
        got = np.array([imu.sample(v[:3].copy(), v[3:].copy()).copy() for _ in range(50)])
        np.testing.assert_allclose(got, np.broadcast_to(sign * full, got.shape), rtol=1e-12)
    clean = _sensors(imu={**NO_BIAS, **NO_NOISE})
    imu = Imu(clean["imu"], DT, np.random.default_rng(17))
    v = sign * 0.98 * full
    got = imu.sample(v[:3].copy(), v[3:].copy())
    assert np.all(np.abs(got - v) <= _lsb(clean["imu"]) / 2 + 1e-12)


# --------------------------------------------------------------------------- Wi-Fi relay
PERIOD = 1.0 / FLIGHT["mocap"]["rate_hz"]                    # the mocap packet rate, 120 Hz
IDEAL_WIFI = {"latency_s": FLIGHT["wifi"]["latency_s"], "jitter_s": 0.0, "loss": 0.0, "burst_mean_s": 0.0,
              "reorder": 0.0}


def _offer(wifi_cfg: dict, n: int, seed: int) -> tuple[np.ndarray, WifiLink]:
    """Offer packets 0..n-1 at the packet rate; the indices in delivery order, and the link."""
    link = WifiLink(_sensors(wifi=wifi_cfg)["wifi"], 1.0 / PERIOD, np.random.default_rng(seed))
    for k in range(n):
        link.send(k * PERIOD, k)
    return np.array(link.deliver(math.inf), dtype=np.int64), link


def _lost_mask(delivered: np.ndarray, n: int) -> np.ndarray:
    lost = np.ones(n, dtype=bool)
    lost[delivered] = False
    return lost


def _runs(mask: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True in ``mask``, the incomplete first and last runs left out."""
    x = np.concatenate([[False], mask, [False]]).astype(np.int8)
    starts, ends = np.flatnonzero(np.diff(x) == 1), np.flatnonzero(np.diff(x) == -1)
    keep = (starts > 0) & (ends < mask.size)
    return (ends - starts)[keep]


@pytest.mark.parametrize("p", [FLIGHT["wifi"]["loss"], 0.3])
def test_wifi_independent_loss_fraction(p):
    """Independent loss only: the lost fraction is ``loss`` (the flight's 2 %, and 30 %), and a
    loss is as likely after a loss as after a delivery (no clustering). n = 2e5 packets: 4 SE is
    6 % of 2 % (1.4 % of 30 %); 4 SE of the conditional fraction is 45 % of 2 % (2.5 % of 30 %)."""
    n = 200_000
    delivered, link = _offer({**IDEAL_WIFI, "loss": p}, n, seed=21)
    lost = _lost_mask(delivered, n)
    assert link.sent == n and link.lost == np.count_nonzero(lost) == n - delivered.size
    assert abs(lost.mean() - p) < Z * math.sqrt(p * (1 - p) / n)
    after = lost[1:][lost[:-1]]                              # the packet after each loss
    assert abs(after.mean() - p) < Z * math.sqrt(p * (1 - p) / after.size)


@pytest.mark.parametrize("burst_s, gap_s", [(FLIGHT["wifi"]["burst_mean_s"], 0.5), (0.2, 1.0)])
def test_wifi_gilbert_elliott_bursts(burst_s, gap_s):
    """Bursts only (no independent loss): a run of lost packets lasts ``burst_mean_s`` on
    average (the flight's 50 ms = 6 packets, and 200 ms), a run of delivered packets
    ``burst_gap_mean_s``, and the lost fraction is burst / (burst + gap). Both runs are
    geometric; n = 4e5 packets, about 6000 and 2800 bursts: 4 SE of the mean burst is 5-7 %, of
    the mean gap 5-8 %, of the fraction (renewal-reward variance) 6-9 %. (The flight's own gap,
    10 s, gives only about 1 burst per 1200 packets: shortened here to have many.)"""
    n = 400_000
    delivered, link = _offer({**IDEAL_WIFI, "burst_mean_s": burst_s, "burst_gap_mean_s": gap_s}, n, seed=22)
    lost = _lost_mask(delivered, n)
    mb, mg = burst_s / PERIOD, gap_s / PERIOD                    # mean run lengths, packets
    bursts, gaps = _runs(lost), _runs(~lost)
    assert abs(bursts.mean() - mb) < Z * math.sqrt((mb * mb - mb) / bursts.size)
    assert abs(gaps.mean() - mg) < Z * math.sqrt((mg * mg - mg) / gaps.size)
    f = mb / (mb + mg)
    cycles = n / (mb + mg)
    var_f = ((1 - f) ** 2 * (mb * mb - mb) + f ** 2 * (mg * mg - mg)) / (cycles * (mb + mg) ** 2)
    assert abs(lost.mean() - f) < Z * math.sqrt(var_f)


def _arrival(link: WifiLink, t0: float) -> float:
    """Arrival time of the one packet in flight, found by bisection on ``waiting`` (to 1e-12 s)."""
    lo, hi = t0, t0 + 1.0
    assert link.waiting(hi) and not link.waiting(lo - 1e-9)
    while hi - lo > 1e-12:
        mid = 0.5 * (lo + hi)
        if link.waiting(mid):
            hi = mid
        else:
            lo = mid
    return hi


@pytest.mark.parametrize("jitter", [FLIGHT["wifi"]["jitter_s"], 0.0])
def test_wifi_latency_and_jitter(jitter):
    """Delay = latency + Exp(jitter): never below the latency (8 ms), mean latency + jitter
    (11 ms in flight), standard deviation the jitter (3 ms), the smallest of n close to the
    latency; without jitter every delay is the latency. n = 20000: 4 SE of the mean is 2.8 % of
    the jitter, of the standard deviation (exponential: SE sqrt(2/n) jitter) 4 %."""
    lat = FLIGHT["wifi"]["latency_s"]
    link = WifiLink(_sensors(wifi={**IDEAL_WIFI, "jitter_s": jitter})["wifi"], 1.0 / PERIOD,
                    np.random.default_rng(23))
    n = 20_000
    delays = np.empty(n)
    for k in range(n):
        t = k * PERIOD
        link.send(t, k)
        a = _arrival(link, t)
        assert link.deliver(a) == [k]
        delays[k] = a - t
    assert delays.min() >= lat - 1e-9
    if jitter == 0.0:
        np.testing.assert_allclose(delays, lat, rtol=0, atol=1e-9)
        return
    assert abs(delays.mean() - (lat + jitter)) < Z * jitter / math.sqrt(n)
    assert abs(delays.std() - jitter) < Z * math.sqrt(2.0 / n) * jitter
    assert delays.min() - lat < 10 * jitter / n               # P(min - lat > x) = exp(-n x / jitter)


def _out_of_order_rate(reorder: float, jitter: float) -> float:
    """P(packet k is delivered after packet k + 1), periodic packets, no loss: packet k is held
    back one period with probability r (h_k), and D_k = Exp(jitter) i.i.d.; k arrives after k + 1
    iff D_k + P h_k > D_k+1 + P + P h_k+1, and D_k - D_k+1 is Laplace(jitter)."""
    r = reorder
    if jitter == 0.0:
        return r * (1 - r)                         # only a held-back packet before a punctual one
    e1, e2 = math.exp(-PERIOD / jitter), math.exp(-2 * PERIOD / jitter)
    return r * (1 - r) * 0.5 + (r * r + (1 - r) ** 2) * 0.5 * e1 + r * (1 - r) * 0.5 * e2


@pytest.mark.parametrize("reorder, jitter", [(0.2, 0.0), (FLIGHT["wifi"]["reorder"], 0.0), (0.0, 0.003),
                                             (FLIGHT["wifi"]["reorder"], FLIGHT["wifi"]["jitter_s"])],
                         ids=["reorder-0.2", "reorder-flight", "jitter-only", "flight"])
def test_wifi_reordering_when_allowed(reorder, jitter):
    """With ``reorder`` (a packet held back one period arrives after its successor) or jitter
    (which alone reorders), the fraction of packets delivered after their successor is the
    model's (:func:`_out_of_order_rate`: r (1 - r) without jitter; 3.1 % from the flight's
    3 ms jitter alone at 120 Hz). n = 1e5; neighbouring pairs share a packet, which here makes
    the count's variance smaller than the binomial one used for the 4-SE tolerance (3-13 %)."""
    n = 100_000
    delivered, _ = _offer({**IDEAL_WIFI, "reorder": reorder, "jitter_s": jitter}, n, seed=24)
    assert delivered.size == n
    pos = np.empty(n, dtype=np.int64)
    pos[delivered] = np.arange(n)
    rate = np.count_nonzero(pos[:-1] > pos[1:]) / (n - 1)
    p = _out_of_order_rate(reorder, jitter)
    assert abs(rate - p) < Z * math.sqrt(p * (1 - p) / (n - 1))


@pytest.mark.parametrize("wifi", [IDEAL_WIFI, {**FLIGHT["wifi"], "jitter_s": 0.0, "reorder": 0.0, "loss": 0.3}],
                         ids=["no-loss", "flight-bursts-and-30%-loss"])
def test_wifi_never_reorders_when_not_allowed(wifi):
    """Without reordering and without jitter, packets arrive in the order they were offered,
    whatever is lost (bursts, 30 % loss): the delivered indices strictly increase."""
    delivered, _ = _offer(wifi, 50_000, seed=25)
    assert delivered.size > 10_000 and np.all(np.diff(delivered) > 0)


OUTAGES = [{"start_s": 1.0, "end_s": 1.5}, {"start_s": 2.0, "end_s": 2.25}]


@pytest.mark.parametrize("wifi", [IDEAL_WIFI, dict(FLIGHT["wifi"])], ids=["ideal", "flight"])
def test_wifi_outage_windows(wifi):
    """In an outage window [start, end) every packet offered is lost; with an otherwise ideal
    link every packet outside is delivered, so nothing arrives between start + latency and
    end + latency (the windows apply where the packet is offered: one already in flight at the
    start still arrives). With the flight's link the windows still deliver nothing."""
    n = 3 * 120
    delivered, link = _offer({**wifi, "outages": OUTAGES}, n, seed=26)
    t = np.arange(n) * PERIOD
    inside = np.zeros(n, dtype=bool)
    for o in OUTAGES:
        inside |= (t >= o["start_s"]) & (t < o["end_s"])
    assert np.count_nonzero(inside) == 60 + 30
    lost = _lost_mask(delivered, n)
    assert np.all(lost[inside])
    if wifi is IDEAL_WIFI:
        np.testing.assert_array_equal(lost, inside)
        assert link.lost == np.count_nonzero(inside)
        arrivals = t[delivered] + wifi["latency_s"]
        for o in OUTAGES:
            lat = wifi["latency_s"]
            assert not np.any((arrivals >= o["start_s"] + lat) & (arrivals < o["end_s"] + lat))


# --------------------------------------------------------------------------- OptiTrack
def _x(euler=(0.3, -0.2, 1.0), pos=(1.0, -2.0, -1.0)) -> np.ndarray:
    """A plant state (``sitl.vehicle`` layout, 17 values) at the given ZYX attitude and position."""
    phi, th, psi = (a / 2 for a in euler)
    q = np.array([
        math.cos(phi) * math.cos(th) * math.cos(psi) + math.sin(phi) * math.sin(th) * math.sin(psi),
        math.sin(phi) * math.cos(th) * math.cos(psi) - math.cos(phi) * math.sin(th) * math.sin(psi),
        math.cos(phi) * math.sin(th) * math.cos(psi) + math.sin(phi) * math.cos(th) * math.sin(psi),
        math.cos(phi) * math.cos(th) * math.sin(psi) - math.sin(phi) * math.sin(th) * math.cos(psi)])
    x = np.zeros(17)
    x[0:3], x[6:10] = pos, q
    return x


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w0, x0, y0, z0 = a.T
    w1, x1, y1, z1 = b.T
    return np.stack([w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1, w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
                     w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1, w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1], axis=-1)


def test_mocap_frames_on_the_camera_grid():
    """At the 512 Hz tick rate a 120 Hz camera captures frame j at the first tick at or after
    j / 120 s, once: 1200 frames in 10 s, at ticks ceil(j 512 / 120)."""
    cam = Mocap(FLIGHT["mocap"], np.random.default_rng(31))
    x = _x()
    ticks = [k for k in range(5120) if cam.capture(k * DT, x[6:10], x[0:3]) is not None]
    j = np.arange(1200)
    np.testing.assert_array_equal(ticks, np.ceil(j * 512 / 120 - 1e-9).astype(int))


def test_mocap_pose_noise():
    """Each pose: the true position plus N(0, position_noise_m^2) per axis (0.2 mm), and the true
    attitude turned by a body-frame rotation vector of N(0, attitude_noise_rad^2) components
    (1 mrad), a unit quaternion; zero mean, uncorrelated components. n = 30000 frames: 4 SE of
    each standard deviation is 1.6 %."""
    cfg = FLIGHT["mocap"]
    cam = Mocap(cfg, np.random.default_rng(32))
    x = _x()
    n = 30_000
    qs, ps = np.empty((n, 4)), np.empty((n, 3))
    for j in range(n):
        q, p = cam.capture(j / cfg["rate_hz"], x[6:10], x[0:3])
        qs[j], ps[j] = q, p
    np.testing.assert_allclose(np.linalg.norm(qs, axis=1), 1.0, rtol=0, atol=1e-12)
    dq = _qmul(np.broadcast_to(x[6:10] * [1, -1, -1, -1], qs.shape), qs)        # q_true^-1 q_measured
    dq *= np.sign(dq[:, :1])
    v = np.linalg.norm(dq[:, 1:], axis=1, keepdims=True)
    rot = 2.0 * np.arctan2(v, dq[:, :1]) * dq[:, 1:] / v                         # body-frame rotation vector
    for err, sig in ((ps - x[0:3], cfg["position_noise_m"]), (rot, cfg["attitude_noise_rad"])):
        assert np.all(np.abs(err.mean(axis=0)) < Z * sig / math.sqrt(n))
        np.testing.assert_array_less(np.abs(err.std(axis=0) / sig - 1.0), Z / math.sqrt(2 * n))
        rho = np.corrcoef(err.T)[np.triu_indices(3, 1)]
        assert np.all(np.abs(rho) < Z / math.sqrt(n))


# --------------------------------------------------------------------------- ESC telemetry
RPM = 60.0 / (2.0 * math.pi)


def test_esc_noise():
    """Measured rotor speeds: the true speed times (1 + N(0, noise_rel^2)), in whole rpm: per
    rotor the mean is the true speed and the standard deviation sqrt((noise_rel w)^2 + 1/12) rpm
    (the rounding's 1/12 rpm^2; 6.7 rpm at hover). n = 20000 samples: 4 SE of the standard
    deviation is 2 %."""
    cfg = FLIGHT["esc"]
    esc = Esc(cfg, np.random.default_rng(41))
    w = np.array([400.0, 700.0, 1000.0, 1250.0])
    n = 20_000
    rpm = []
    for k in range(n + 1):
        rpm += [esc_rpm(m) for m in esc.measure(k / cfg["rate_hz"], w)]   # one sample per step, delivered a step later
    rpm = np.array(rpm)
    assert rpm.shape == (n, 4) and np.all(rpm == np.round(rpm))
    sd = np.sqrt((cfg["noise_rel"] * w * RPM) ** 2 + 1.0 / 12.0)
    assert np.all(np.abs(rpm.mean(axis=0) - w * RPM) < Z * sd / math.sqrt(n))
    np.testing.assert_array_less(np.abs(rpm.std(axis=0) / sd - 1.0), Z / math.sqrt(2 * n))


@pytest.mark.parametrize("grid_s", [1e-5, DT], ids=["fine-grid", "plant-ticks-512Hz"])
def test_esc_rate_and_delay(grid_s):
    """Sampled at ``rate_hz`` (128 Hz: at the first tick at or after j / 128 s) and delivered
    ``delay_s`` (2 ms) later, at the first tick at or after it (on the plant's 512 Hz ticks: 2
    ticks, 3.9 ms), with the speed of the capture time: the rotors ramp at 5000 rad/s^2, so
    a measurement of the delivery time would be 2 ms x 5000 = 10 rad/s (95 rpm) off."""
    cfg = {**FLIGHT["esc"], "noise_rel": 0.0}
    esc = Esc(cfg, np.random.default_rng(42))
    w0, slope, t_end = np.array([300.0, 400.0, 500.0, 600.0]), 5000.0, 0.5
    got = []
    for k in range(int(round(t_end / grid_s))):
        t = k * grid_s
        got += [(t, esc_rpm(m)) for m in esc.measure(t, w0 + slope * t)]
    j = np.arange(int(t_end * cfg["rate_hz"]) + 2)
    cap = np.ceil(j / cfg["rate_hz"] / grid_s - 1e-6) * grid_s         # the capture ticks
    due = np.ceil((cap + cfg["delay_s"]) / grid_s - 1e-6) * grid_s      # the delivery ticks
    n = np.count_nonzero(due < t_end - grid_s / 2)                      # delivered before the end
    assert len(got) == n >= 62
    np.testing.assert_allclose([t for t, _ in got], due[:n], rtol=0, atol=1e-9)
    rpm = np.array([r for _, r in got])
    np.testing.assert_allclose(rpm, np.rint((w0 + slope * cap[:n, None]) * RPM), rtol=0, atol=1.0)


def test_esc_without_telemetry():
    """``rate_hz`` 0: no ESC telemetry at all (the stack then falls back to its actuator model)."""
    esc = Esc({**FLIGHT["esc"], "rate_hz": 0.0}, np.random.default_rng(43))
    assert not any(esc.measure(k * DT, np.full(4, 700.0)) for k in range(1000))


# --------------------------------------------------------------------------- one interface
def _fly_sensors(cfg: dict, ticks: int = 512, seed: int = 7) -> dict:
    """Step the flight's sensor models (``Sensors``) ``ticks`` ticks on a slowly turning, climbing
    truth; their deliveries per model, copied."""
    sensors = Sensors(cfg, DT, seed)
    x, out = _x(), np.zeros(OUT_SIZE)
    x[13:17] = [600.0, 610.0, 620.0, 630.0]
    out[3:6] = FORCE
    truth = TrueState(x, out)
    got = {id(m): [] for m in sensors.models}
    for k in range(ticks):
        x[2] = -0.001 * k
        x[10:13] = RATES * math.cos(0.01 * k)
        for m in sensors.models:
            got[id(m)] += [copy.deepcopy(d) for d in m.step(k * DT, truth)]
        sensors.prepare()
    return {"imu": got[id(sensors.imu)], "mocap": got[id(sensors.mocap_link)], "esc": got[id(sensors.esc)],
            "models": sensors.models}


def test_every_model_is_stepped_alike_and_draws_from_its_own_stream():
    """The flight's models (``sitl.sensors.suite.Sensors``) share one interface: a rate, an own
    stream, ``step(t_s, truth)`` returning the deliveries of the tick, ``prepare()``. Over 1 s at
    512 Hz the IMU delivers every tick, the mocap poses come over the relay at most at 120 Hz
    (the flight's link loses some), the ESC measurements at 128 Hz (the last ones still in
    their 2 ms delay). A model's deliveries depend on its own settings and stream only: the IMU
    samples and the poses are the same bits with and without ESC noise, the ESC's are not."""
    a = _fly_sensors(FLIGHT)
    models = a["models"]
    assert len({id(m.rng) for m in models}) == len(models)
    for m in models:
        assert m.rate_hz > 0 and isinstance(m.rng, np.random.Generator) and m.prepare() is None
    assert len(a["imu"]) == 512 and all(s.shape == (6,) for s in a["imu"])
    assert 100 <= len(a["mocap"]) <= 120
    assert all(len(p) == 3 and p[1].shape == (4,) and p[2].shape == (3,) for p in a["mocap"])
    assert len(a["esc"]) in (127, 128) and all(w.shape == (4,) for w in a["esc"])
    b = _fly_sensors(_sensors(esc={"noise_rel": 0.0}))
    np.testing.assert_array_equal(np.array(a["imu"]), np.array(b["imu"]))
    assert [p[0] for p in a["mocap"]] == [p[0] for p in b["mocap"]]
    np.testing.assert_array_equal(np.array([np.r_[p[1], p[2]] for p in a["mocap"]]),
                                  np.array([np.r_[p[1], p[2]] for p in b["mocap"]]))
    np.testing.assert_array_equal(np.array(b["esc"]), np.array([[600.0, 610.0, 620.0, 630.0]] * len(b["esc"])))
    assert not np.array_equal(np.array(a["esc"]), np.array(b["esc"]))
