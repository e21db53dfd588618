"""Setpoints: the paper's smoothly combined sigmoid doublets and the height command.

A doublet of amplitude ``A`` starting at ``t0`` with half period ``T`` is

    theta_c(t) = A [S((t - t0)/w) - 2 S((t - t0 - T)/w) + S((t - t0 - 2T)/w)],  S(x) = 1/(1 + e^-x)

(up, down through zero to -A, back to zero), with an analytic derivative. Several doublets on
one axis add. The height command is ``h_c`` from t = 0 (paper Sec. 4: a 1 m step), or rises to it
as ``h_c (1 - cos(pi t / T)) / 2`` over ``T = height_rise_s`` (a gentle take-off).
"""
from __future__ import annotations

import numpy as np

__all__ = ["AXES", "SP_EULER", "SP_EULER_RATE", "SP_YAW", "SP_HEIGHT", "SP_HEIGHT_RATE", "SP_HEIGHT_ACCEL",
           "SETPOINT_SIZE", "sigmoid_doublet", "setpoints_on_grid"]

AXES = {"roll": 0, "pitch": 1, "yaw": 2}       #: a doublet's axis -> its place in SP_EULER
# the setpoint vector (float64): attitude and height commands and their derivatives
SP_EULER = slice(0, 3)          #: phi_c, theta_c, psi_c, rad (ZYX)
SP_EULER_RATE = slice(3, 6)     #: their time derivatives, rad/s
SP_YAW = 2                      #: psi_c
SP_HEIGHT = 6                   #: h_c, m (up)
SP_HEIGHT_RATE = 7              #: h_c dot, m/s
SP_HEIGHT_ACCEL = 8             #: h_c ddot, m/s^2
SETPOINT_SIZE = 9


def _sig(x):
    return 0.5 * (1.0 + np.tanh(0.5 * x))   # = 1/(1+exp(-x)), overflow-free


def sigmoid_doublet(t_s, amplitude, start_s, half_period_s, transition_s):
    """Value and time derivative of one sigmoid doublet at ``t_s`` (array), in the amplitude's unit."""
    t = np.asarray(t_s, dtype=float)
    w = transition_s
    val = np.zeros_like(t)
    der = np.zeros_like(t)
    for k, c in ((0, 1.0), (1, -2.0), (2, 1.0)):
        x = (t - start_s - k * half_period_s) / w
        s = _sig(x)
        val += c * s
        der += c * s * (1.0 - s) / w
    return amplitude * val, amplitude * der


def setpoints_on_grid(t_s: np.ndarray, commands: dict) -> np.ndarray:
    """Setpoint vectors (n, SETPOINT_SIZE) at the times ``t_s`` for a validated ``commands`` section."""
    t = np.asarray(t_s, dtype=float)
    out = np.zeros((t.size, SETPOINT_SIZE))
    for d in commands["doublets"]:
        ax = AXES[d["axis"]]
        v, dv = sigmoid_doublet(t, np.deg2rad(d["amplitude_deg"]), d["start_s"], d["half_period_s"],
                                d["transition_s"])
        out[:, SP_EULER.start + ax] += v
        out[:, SP_EULER_RATE.start + ax] += dv
    h, rise = commands["height_m"], commands.get("height_rise_s", 0.0)
    if rise > 0.0:
        tau = np.clip(t / rise, 0.0, 1.0)
        inside = (t >= 0.0) & (t < rise)
        w = np.pi / rise
        out[:, SP_HEIGHT] = 0.5 * h * (1.0 - np.cos(np.pi * tau))
        out[:, SP_HEIGHT_RATE] = np.where(inside, 0.5 * h * w * np.sin(np.pi * tau), 0.0)
        out[:, SP_HEIGHT_ACCEL] = np.where(inside, 0.5 * h * w * w * np.cos(np.pi * tau), 0.0)
    else:
        out[:, SP_HEIGHT] = h
    return out
