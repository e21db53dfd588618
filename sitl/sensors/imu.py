"""An MPU-6050-like IMU: gyro and accelerometer with noise, bias, bias drift, quantisation, range.

One sample per call (the plant samples at the stack's loop rate, 512 Hz). White noise of
density ``N`` over the noise bandwidth ``B`` has standard deviation ``N sqrt(B)`` per sample;
the bias is drawn once (``*_bias_sigma``) and then random-walks (``*_bias_walk``, per
sqrt(s)); values are clipped to the full scale and rounded to ``range / 2^(bits-1)``.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from flightstack.jit import bound_kernel
from flightstack.mavlink.messages import IMU_ACCEL, IMU_GYRO, IMU_SIZE

from sitl.sensors.base import TrueState
from sitl.sensors.noise import NormalBlocks

__all__ = ["Imu"]

_GYRO, _ACCEL = IMU_GYRO.start, IMU_ACCEL.start


class Imu:
    """A :class:`sitl.sensors.base.SensorModel`: reads the body rates and the specific force;
    delivers one sample every tick (``rate_hz`` the tick rate): the IMU sample of
    ``flightstack.mavlink.messages`` (``IMU_GYRO`` rad/s, ``IMU_ACCEL`` m/s^2, body FRD).

    Parameters: the validated ``imu`` section of a sensors file, the sample period, an RNG.
    """

    def __init__(self, cfg: dict, dt_s: float, rng: np.random.Generator):
        self.cfg, self.dt, self.rng = cfg, dt_s, rng
        self.rate_hz = 1.0 / dt_s
        self.gyro_bias = rng.standard_normal(3) * cfg["gyro_bias_sigma"]
        self.accel_bias = rng.standard_normal(3) * cfg["accel_bias_sigma"]
        bw = np.sqrt(cfg["bandwidth_hz"])
        self.gyro_sigma = cfg["gyro_noise_density"] * bw
        self.accel_sigma = cfg["accel_noise_density"] * bw
        bits = cfg["quantization_bits"]
        self.gyro_lsb = cfg["gyro_range"] / 2 ** (bits - 1) if bits else 0.0
        self.accel_lsb = cfg["accel_range"] / 2 ** (bits - 1) if bits else 0.0
        self._lsb_or_zero, self._full_scale = np.empty(IMU_SIZE), np.empty(IMU_SIZE)   # per value of the sample
        self._lsb_or_zero[IMU_GYRO], self._lsb_or_zero[IMU_ACCEL] = self.gyro_lsb, self.accel_lsb
        self._full_scale[IMU_GYRO], self._full_scale[IMU_ACCEL] = cfg["gyro_range"], cfg["accel_range"]
        sq = np.sqrt(dt_s)
        self._gyro_walk = cfg["gyro_bias_walk"] * sq
        self._accel_walk = cfg["accel_bias_walk"] * sq
        self._out = np.zeros(IMU_SIZE)
        self._delivery = (self._out,)
        # per sample: gyro noise, accel noise, gyro walk, accel walk (3 each)
        self._draws = NormalBlocks(rng, 12, 512)
        self._kernel = bound_kernel(_imu_sample, np.zeros(3), np.zeros(3), np.zeros(12), self.gyro_bias,
                                    self.accel_bias, self._gyro_walk, self._accel_walk, self.gyro_sigma,
                                    self.accel_sigma, self._full_scale, self._lsb_or_zero, self._out)

    def prepare(self) -> None:
        """Draw the next block of noise now if this one is used up (:meth:`NormalBlocks.prepare`):
        a loop calls it where time is not critical, so that no sample waits for a block."""
        self._draws.prepare()

    def step(self, t_s: float, truth: TrueState) -> tuple:
        """The sample of tick ``t_s``: ``(sample,)`` (see :meth:`sample`)."""
        self.sample(truth.rates_rad_s, truth.specific_force_m_s2)
        return self._delivery

    def sample(self, rates_rad_s: np.ndarray, specific_force_m_s2: np.ndarray) -> np.ndarray:
        """[gyro x, y, z (rad/s), accel x, y, z (m/s^2)], body FRD, from the true rates and
        specific force ((3,) float64 C-contiguous arrays each): (6,), overwritten by the next call."""
        self._kernel(rates_rad_s, specific_force_m_s2, self._draws.next(), self.gyro_bias, self.accel_bias,
                    self._gyro_walk, self._accel_walk, self.gyro_sigma, self.accel_sigma, self._full_scale,
                    self._lsb_or_zero, self._out)
        return self._out


@njit(cache=True)
def _imu_sample(rates, sf, z, gyro_bias, accel_bias, gyro_walk, accel_walk, gyro_sigma, accel_sigma,
                full_scale, lsb, out):
    """Bias walk, white noise, range clip and quantisation of one sample (in place into ``out``)."""
    for i in range(3):
        gyro_bias[i] += z[6 + i] * gyro_walk
        accel_bias[i] += z[9 + i] * accel_walk
        out[_GYRO + i] = rates[i] + gyro_bias[i] + z[i] * gyro_sigma
        out[_ACCEL + i] = sf[i] + accel_bias[i] + z[3 + i] * accel_sigma
    for i in range(IMU_SIZE):
        v = min(max(out[i], -full_scale[i]), full_scale[i])
        if lsb[i] > 0.0:
            v = np.round(v / lsb[i]) * lsb[i]
        out[i] = v
