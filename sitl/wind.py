"""Wind: constant wind, "1-cos" discrete gusts (paper Fig. 3) and Dryden turbulence.

The wind is the velocity of the air relative to the ground in NED axes; the vehicle's airspeed
is its ground velocity minus the wind (paper Sec. 4). A whole flight's wind is sampled once on
the plant's integration grid (:func:`wind_on_grid`), so a run is deterministic for a seed.
"""
from __future__ import annotations

import numpy as np
from scipy import signal

__all__ = ["one_minus_cos_gust", "dryden_turbulence", "wind_on_grid"]

_AXIS = {"x": 0, "y": 1, "z": 2}


def one_minus_cos_gust(t_s: np.ndarray, peak_m_s: float, start_s: float, length_s: float) -> np.ndarray:
    """The "1-cos" gust: ``peak/2 (1 - cos(2 pi (t - start)/length))`` on [start, start+length].

    Zero outside; continuous with a continuous first derivative; peak value at mid-gust.
    """
    t = np.asarray(t_s, dtype=float)
    tau = (t - start_s) / length_s
    inside = (tau >= 0.0) & (tau <= 1.0)
    return np.where(inside, 0.5 * peak_m_s * (1.0 - np.cos(2.0 * np.pi * tau)), 0.0)


def dryden_turbulence(n: int, dt_s: float, sigma_m_s, length_m, speed_m_s: float,
                      rng: np.random.Generator) -> np.ndarray:
    """Dryden turbulence (MIL-F-8785C forms), (n, 3) velocities u, v, w in m/s.

    Longitudinal ``H_u = sigma_u sqrt(2 L_u / (pi V)) / (1 + L_u/V s)``; lateral and vertical
    ``H = sigma sqrt(L / (pi V)) (1 + sqrt(3) L/V s) / (1 + L/V s)^2``, driven by unit white
    noise and discretised with the bilinear transform. Each component's standard deviation
    tends to ``sigma`` over a long record. Axes are taken as NED x, y, z (the turbulence is
    frozen in the air mass; the vehicle's own heading does not rotate it).
    """
    out = np.empty((n, 3))
    # White noise of unit one-sided PSD (the MIL-F-8785C spectra Phi(omega) are one-sided,
    # int_0^inf Phi d omega = sigma^2): its autocorrelation is pi delta(t), so a sample held
    # for dt has variance pi / dt. (With variance 1 / dt the output std is sigma / sqrt(pi).)
    noise_scale = np.sqrt(np.pi / dt_s)
    white = rng.standard_normal((n, 3)) * noise_scale
    for k in range(3):
        sig, L, V = float(sigma_m_s[k]), float(length_m[k]), speed_m_s
        T = L / V
        if k == 0:
            num = [sig * np.sqrt(2.0 * L / (np.pi * V))]
            den = [T, 1.0]
        else:
            g = sig * np.sqrt(L / (np.pi * V))
            num = [g * np.sqrt(3.0) * T, g]
            den = [T * T, 2.0 * T, 1.0]
        b, a = signal.bilinear(num, den, fs=1.0 / dt_s)
        # start from the stationary distribution: run the filter over a lead-in of 5 T
        lead = int(min(5.0 * T / dt_s, 200000))
        pre = rng.standard_normal(lead) * noise_scale
        zi = signal.lfilter_zi(b, a) * 0.0
        _, zi = signal.lfilter(b, a, pre, zi=zi)
        out[:, k], _ = signal.lfilter(b, a, white[:, k], zi=zi)
    return out


def wind_on_grid(t_s: np.ndarray, wind: dict, rng: np.random.Generator) -> np.ndarray:
    """The scenario's wind (validated ``wind`` section) at the times ``t_s``, (n, 3) NED, m/s."""
    t = np.asarray(t_s, dtype=float)
    out = np.tile(np.asarray(wind["constant_ned_m_s"], dtype=float), (t.size, 1))
    for g in wind["gusts"]:
        out[:, _AXIS[g["axis"]]] += one_minus_cos_gust(t, g["peak_m_s"], g["start_s"], g["length_s"])
    d = wind["dryden"]
    if d["enabled"] and t.size > 1:
        out += dryden_turbulence(t.size, float(t[1] - t[0]), d["sigma_m_s"], d["length_m"],
                                 d["reference_speed_m_s"], rng)
    return out
