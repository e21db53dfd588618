"""An MPU-6050-like IMU: gyro and accelerometer with noise, bias, bias drift, quantisation, range.

One sample per call (the plant samples at the stack's loop rate, 512 Hz). White noise of
density ``N`` over the noise bandwidth ``B`` has standard deviation ``N sqrt(B)`` per sample;
the bias is drawn once (``*_bias_sigma``) and then random-walks (``*_bias_walk``, per
sqrt(s)); values are clipped to the full scale and rounded to ``range / 2^(bits-1)``.
"""
from __future__ import annotations

import numpy as np

__all__ = ["Imu"]


class Imu:
    """Parameters: the validated ``imu`` section of a sensors file, the sample period, an RNG."""

    def __init__(self, cfg: dict, dt_s: float, rng: np.random.Generator):
        self.cfg, self.dt, self.rng = cfg, dt_s, rng
        self.gyro_bias = rng.standard_normal(3) * cfg["gyro_bias_sigma"]
        self.accel_bias = rng.standard_normal(3) * cfg["accel_bias_sigma"]
        bw = np.sqrt(cfg["bandwidth_hz"])
        self.gyro_sigma = cfg["gyro_noise_density"] * bw
        self.accel_sigma = cfg["accel_noise_density"] * bw
        bits = cfg["quantization_bits"]
        self.gyro_lsb = cfg["gyro_range"] / 2 ** (bits - 1) if bits else 0.0
        self.accel_lsb = cfg["accel_range"] / 2 ** (bits - 1) if bits else 0.0

    @staticmethod
    def _finish(x, full_scale, lsb):
        x = np.clip(x, -full_scale, full_scale)
        return np.round(x / lsb) * lsb if lsb else x

    def sample(self, rates_rad_s: np.ndarray, specific_force_m_s2: np.ndarray):
        """(gyro rad/s, accel m/s^2), body FRD, from the true rates and specific force."""
        c, r, sq = self.cfg, self.rng, np.sqrt(self.dt)
        if c["gyro_bias_walk"]:
            self.gyro_bias += r.standard_normal(3) * c["gyro_bias_walk"] * sq
        if c["accel_bias_walk"]:
            self.accel_bias += r.standard_normal(3) * c["accel_bias_walk"] * sq
        g = rates_rad_s + self.gyro_bias
        a = specific_force_m_s2 + self.accel_bias
        if self.gyro_sigma:
            g = g + r.standard_normal(3) * self.gyro_sigma
        if self.accel_sigma:
            a = a + r.standard_normal(3) * self.accel_sigma
        return self._finish(g, c["gyro_range"], self.gyro_lsb), self._finish(a, c["accel_range"], self.accel_lsb)
