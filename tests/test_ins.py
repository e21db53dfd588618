"""The INS: strapdown propagation and the delayed, out-of-order mocap correction."""
from __future__ import annotations

import numpy as np
import pytest

from flightstack.config import load_stack
from flightstack.estimation.ins import Ins

G = 9.8124
DT = 1.0 / 512


@pytest.fixture
def cfg():
    return load_stack("default")["estimator"]


def _hover(ins, n, t0=0.0):
    """n ticks of a perfect IMU at rest (level hover: specific force -g)."""
    for k in range(n):
        ins.propagate(t0 + (k + 1) * DT, np.zeros(3), np.array([0.0, 0.0, -G]))
    return t0 + n * DT


def test_free_propagation_is_exact_at_rest(cfg):
    ins = Ins(cfg, DT, G)
    ins.mocap(0.0, np.array([1.0, 0, 0, 0]), np.array([1.0, 2.0, -1.0]))    # not yet buffered: refused
    t = _hover(ins, 10)
    assert ins.mocap(t, np.array([1.0, 0, 0, 0]), np.array([1.0, 2.0, -1.0]))
    _hover(ins, 200, t)
    np.testing.assert_allclose(ins.p, [1.0, 2.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(ins.v, 0.0, atol=1e-12)


def test_delayed_pose_is_compared_with_the_estimate_of_its_capture_time(cfg):
    """A constant-velocity truth, poses delivered 12 ms late: the estimate converges to the truth
    of *now*, not of the capture time."""
    ins = Ins(cfg, DT, G)
    v = np.array([1.0, 0.0, 0.0])
    t = 0.0
    first = True
    frames = []
    for k in range(1, 1025):                         # 2 s
        t = k * DT
        ins.propagate(t, np.zeros(3), np.array([0.0, 0.0, -G]))
        if k % 4 == 0:
            frames.append((t, v * t + np.array([0, 0, -1.0])))
        while frames and frames[0][0] <= t - 0.012:
            tc, p = frames.pop(0)
            ins.mocap(tc, np.array([1.0, 0, 0, 0]), p)
            first = False
    assert not first
    np.testing.assert_allclose(ins.p, v * t + np.array([0, 0, -1.0]), atol=2e-3)
    np.testing.assert_allclose(ins.v, v, atol=2e-2)


def test_a_reordered_first_pair_does_not_corrupt_the_estimate(cfg):
    """The later pose arrives first (the fix), the earlier one after it: the earlier one refers to
    history from before the fix and is refused, so the hover estimate stays put."""
    ins = Ins(cfg, DT, G)
    t = _hover(ins, 20)
    p_true = np.array([0.0, 0.0, -1.0])
    assert ins.mocap(t, np.array([1.0, 0, 0, 0]), p_true)            # fix from the later frame
    assert not ins.mocap(t - 8 * DT, np.array([1.0, 0, 0, 0]), p_true)   # older frame: refused
    _hover(ins, 100, t)
    np.testing.assert_allclose(ins.p, p_true, atol=1e-9)
    np.testing.assert_allclose(ins.v, 0.0, atol=1e-9)
    assert ins.rejected_old == 1


def test_gyro_bias_is_estimated(cfg):
    """A constant gyro bias is learnt from the mocap attitude. Per frame the attitude error settles
    at b T / k_att and the bias moves k_b times that, so with the default gains the estimate
    closes on the bias with a time constant of about 20 s: within 10 % after 60 s."""
    ins = Ins(cfg, DT, G)
    bias = np.array([0.01, -0.02, 0.015])
    for k in range(1, 512 * 60):
        t = k * DT
        ins.propagate(t, bias.copy(), np.array([0.0, 0.0, -G]))
        if k % 4 == 0:
            ins.mocap(t, np.array([1.0, 0, 0, 0]), np.array([0, 0, -1.0]))
    np.testing.assert_allclose(ins.gyro_bias, bias, rtol=0.1)
    assert abs(ins.q[0]) > 1 - 1e-6                    # and the attitude stays level
