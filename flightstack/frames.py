"""Frames, rotations and units, in one place.

Frames: NED (north, east, down) for the world, FRD (forward, right, down) for the body.
Quaternions are (w, x, y, z), body FRD -> NED; Euler angles are ZYX (phi roll, theta pitch,
psi yaw), rad. The compiled functions write into arrays the caller owns (no allocation in a
tick); :func:`quat_to_euler_array` is the vectorised form for whole logs.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["RPM_TO_RAD_S", "RAD_S_TO_RPM", "quat_to_euler", "quat_to_euler_array", "euler_to_quat", "quat_to_dcm",
           "quat_multiply", "rotation_vector_to_quat"]

RPM_TO_RAD_S = 2.0 * math.pi / 60.0      #: rotor speed: revolutions per minute -> rad/s
RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)    #: rad/s -> revolutions per minute


@njit(cache=True, error_model="numpy")
def quat_to_euler(q, out):
    """ZYX Euler angles (phi, theta, psi), rad, of the unit quaternion ``q`` (4,) into ``out`` (3,)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[0] = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = 2 * (w * y - z * x)
    out[1] = math.asin(min(1.0, max(-1.0, s)))
    out[2] = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def quat_to_euler_array(q: np.ndarray) -> np.ndarray:
    """(n, 3) ZYX Euler angles, rad, of (n, 4) quaternions (the formulas of :func:`quat_to_euler`)."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    out = np.empty((q.shape[0], 3))
    out[:, 0] = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    out[:, 1] = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    out[:, 2] = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return out


def euler_to_quat(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z), body FRD -> NED, of ZYX Euler angles, rad."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


@njit(cache=True, error_model="numpy")
def quat_to_dcm(q, R):
    """The rotation matrix ``R`` (3, 3), body FRD -> NED, of the unit quaternion ``q``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def quat_multiply(a, b, out):
    """The Hamilton product ``a * b`` of two quaternions (4,) into ``out`` (4,): rotation ``b``
    (in the frame ``a`` rotates to) after ``a``."""
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]


@njit(cache=True)
def rotation_vector_to_quat(rx, ry, rz, out):
    """The unit quaternion (4,) of the rotation vector (rx, ry, rz), rad, into ``out``
    (first order below 1e-12 rad, then normalised)."""
    ang = math.sqrt(rx * rx + ry * ry + rz * rz)
    if ang < 1e-12:
        out[0] = 1.0
        out[1] = 0.5 * rx
        out[2] = 0.5 * ry
        out[3] = 0.5 * rz
    else:
        s = math.sin(0.5 * ang) / ang
        out[0] = math.cos(0.5 * ang)
        out[1] = rx * s
        out[2] = ry * s
        out[3] = rz * s
    n = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    out[:] /= n
