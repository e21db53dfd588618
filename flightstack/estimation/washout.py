"""Wash-out filter: angular acceleration from the gyro, and the synchronised rotor input.

Second-order Butterworth low-pass (Q = 1/sqrt(2)), bilinear transform with pre-warping, as in
Paparazzi (``../shared/reference/indi_practice.md``); the angular acceleration is the backward
difference of the filtered rate. The same filter runs on the rotor input ``u = w^2`` and on the
measured specific thrust ``T/m``, so ``Omega_dot_0``, ``T_0/m`` and ``u0`` carry the same delay
(synchronisation).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["butterworth2_coefficients", "filter_reset", "filter_step"]


def butterworth2_coefficients(cutoff_hz: float, sample_hz: float) -> np.ndarray:
    """(5,) array ``[b0, b1, b2, a1, a2]`` of the 2nd-order Butterworth low-pass.

    ``y = b0 x + b1 x[-1] + b2 x[-2] - a1 y[-1] - a2 y[-2]``; equal to
    ``scipy.signal.butter(2, cutoff_hz, fs=sample_hz)``.
    """
    if not 0.0 < cutoff_hz < sample_hz / 2.0:
        raise ValueError(f"cut-off {cutoff_hz} Hz must lie in (0, {sample_hz / 2} Hz)")
    K = math.tan(math.pi * cutoff_hz / sample_hz)
    Q = 1.0 / math.sqrt(2.0)
    poly = K * K + K / Q + 1.0
    b0 = K * K / poly
    return np.array([b0, 2.0 * b0, b0, 2.0 * (K * K - 1.0) / poly, (K * K - K / Q + 1.0) / poly])


@njit(cache=True)
def filter_reset(state, x):
    """Set every channel's filter to steady state at input ``x`` (n,). ``state`` is (n, 4):
    x[-1], x[-2], y[-1], y[-2]."""
    for i in range(x.size):
        state[i, 0] = x[i]
        state[i, 1] = x[i]
        state[i, 2] = x[i]
        state[i, 3] = x[i]


@njit(cache=True)
def filter_step(coef, state, x, y):
    """One tick of the filter bank: inputs ``x`` (n,), outputs ``y`` (n,), ``state`` (n, 4)."""
    b0, b1, b2, a1, a2 = coef[0], coef[1], coef[2], coef[3], coef[4]
    for i in range(x.size):
        yi = b0 * x[i] + b1 * state[i, 0] + b2 * state[i, 1] - a1 * state[i, 2] - a2 * state[i, 3]
        state[i, 1] = state[i, 0]
        state[i, 0] = x[i]
        state[i, 3] = state[i, 2]
        state[i, 2] = yi
        y[i] = yi
