"""Attitude, position and velocity from the IMU and delayed, lossy motion-capture poses.

Propagation, every tick: the attitude quaternion (body FRD -> NED) integrates the bias-corrected
gyro; position and velocity integrate the accelerometer's specific force rotated to NED plus
gravity.

Correction, per mocap pose stamped with its capture time ``t_m`` (earlier than now: camera and
radio latency): a ring buffer keeps the estimate of every tick of the last ``history_s``; the
error is taken against the buffered estimate at ``t_m``, and the correction is applied at
``t_m`` and carried forward to every newer buffered tick and to the present. For position and
velocity the correction ``(dp, dv)`` at ``t_m`` propagates exactly as ``(dp + dv (t - t_m), dv)``
(the dynamics are linear in them), as re-propagating the stored IMU samples would; for the
attitude a small world-frame rotation commutes with the gyro integration to first order, and its
effect on the specific force already integrated into velocity is not re-applied. The history
before the first fix is discarded (a pose older than it is refused). Gains per pose (complementary
filter / alpha-beta): attitude ``K_att``, gyro bias ``K_b``, position ``K_p``, velocity ``K_v``.
The first pose initialises the estimate outright.

Height fixes (:meth:`Ins.height_fix`: a downward range sensor, ``flightstack.aiding``) correct the
height and the climb rate the same way (delayed, carried forward, the position and velocity
gains) while the mocap is lost: when no pose captured within the last ``history_s`` (the span
over which a pose can still correct the estimate) has been taken.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from flightstack.estimation.measurement import (MEAS_EULER, MEAS_HEIGHT, MEAS_HEIGHT_RATE, MEAS_RATES,
                                                MEAS_ROTOR_SPEEDS, MEAS_THRUST_PER_MASS)
from flightstack.frames import quat_multiply, quat_to_euler, rotation_vector_to_quat
from flightstack.jit import bound_kernel

__all__ = ["Ins", "fill_measurement"]


@njit(cache=True)
def _propagate(q, p, v, bg, gyro, accel, dt, g):
    """One tick of strapdown integration (in place)."""
    dq = np.empty(4)
    rotation_vector_to_quat((gyro[0] - bg[0]) * dt, (gyro[1] - bg[1]) * dt, (gyro[2] - bg[2]) * dt, dq)
    w, x, y, z = q[0], q[1], q[2], q[3]
    # specific force to NED with the attitude at the start of the tick
    fx, fy, fz = accel[0], accel[1], accel[2]
    ax = (1 - 2 * (y * y + z * z)) * fx + 2 * (x * y - w * z) * fy + 2 * (x * z + w * y) * fz
    ay = 2 * (x * y + w * z) * fx + (1 - 2 * (x * x + z * z)) * fy + 2 * (y * z - w * x) * fz
    az = 2 * (x * z - w * y) * fx + 2 * (y * z + w * x) * fy + (1 - 2 * (x * x + y * y)) * fz + g
    p[0] += v[0] * dt + 0.5 * ax * dt * dt
    p[1] += v[1] * dt + 0.5 * ay * dt * dt
    p[2] += v[2] * dt + 0.5 * az * dt * dt
    v[0] += ax * dt
    v[1] += ay * dt
    v[2] += az * dt
    qn = np.empty(4)
    quat_multiply(q, dq, qn)
    q[:] = qn


@njit(cache=True)
def _propagate_buffered(q, p, v, bg, gyro, accel, dt, g, t_s, head, ht, hq, hp, hv):
    """:func:`_propagate`, then the estimate of tick ``t_s`` into history row ``head``."""
    _propagate(q, p, v, bg, gyro, accel, dt, g)
    ht[head] = t_s
    hq[head] = q
    hp[head] = p
    hv[head] = v


@njit(cache=True)
def _newest_at_or_before(ht, head, n, t_s):
    """Index of the newest buffered tick not after ``t_s``, or -1 (none, or not yet filled)."""
    j = head
    for _ in range(n):
        if ht[j] <= t_s + 1e-9:
            return j if math.isfinite(ht[j]) else -1
        j = (j - 1) % n
    return -1


@njit(cache=True)
def _correct(hq, hp, hv, ht, j_from, n_hist, head, q, p, v, bg, t_now, q_m, p_m, k_att, k_b, k_p, k_v, first):
    """Apply a mocap pose measured at buffered index ``j_from`` (see module docstring)."""
    # attitude error (world frame) e = q_m * conj(q_j)
    qj = hq[j_from]
    qc = np.array([qj[0], -qj[1], -qj[2], -qj[3]])
    e = np.empty(4)
    quat_multiply(q_m, qc, e)
    if e[0] < 0.0:
        e[:] = -e
    sa = math.sqrt(e[1] ** 2 + e[2] ** 2 + e[3] ** 2)
    ang = 2.0 * math.atan2(sa, e[0])
    scale = ang / sa if sa > 1e-12 else 2.0
    rx, ry, rz = e[1] * scale, e[2] * scale, e[3] * scale
    ka = 1.0 if first else k_att
    corr = np.empty(4)
    rotation_vector_to_quat(ka * rx, ka * ry, ka * rz, corr)
    tmp = np.empty(4)
    ep = p_m - hp[j_from]
    kp = 1.0 if first else k_p
    kv = 0.0 if first else k_v
    tj = ht[j_from]
    # carry the correction to the newer buffered ticks and the present
    n = (head - j_from) % n_hist
    for s in range(n + 1):
        i = (j_from + s) % n_hist
        quat_multiply(corr, hq[i], tmp)
        hq[i] = tmp
        dt = ht[i] - tj
        for a in range(3):
            hp[i, a] += kp * ep[a] + kv * ep[a] * dt
            hv[i, a] += kv * ep[a]
    quat_multiply(corr, q, tmp)
    q[:] = tmp
    dtn = t_now - tj
    for a in range(3):
        p[a] += kp * ep[a] + kv * ep[a] * dtn
        v[a] += kv * ep[a]
    if first:
        v[:] = 0.0
    else:
        # bias: world-frame attitude error to body axes, integral correction
        w, x, y, z = q[0], q[1], q[2], q[3]
        bx = (1 - 2 * (y * y + z * z)) * rx + 2 * (x * y + w * z) * ry + 2 * (x * z - w * y) * rz
        by = 2 * (x * y - w * z) * rx + (1 - 2 * (x * x + z * z)) * ry + 2 * (y * z + w * x) * rz
        bz = 2 * (x * z + w * y) * rx + 2 * (y * z - w * x) * ry + (1 - 2 * (x * x + y * y)) * rz
        bg[0] -= k_b * bx
        bg[1] -= k_b * by
        bg[2] -= k_b * bz


@njit(cache=True)
def _correct_down(hp, hv, ht, j_from, n_hist, head, p, v, t_now, down_m, k_p, k_v):
    """Apply a height fix (NED down ``down_m``, m) measured at buffered index ``j_from``: the
    position and velocity corrections of :func:`_correct`, down axis only, carried forward."""
    e = down_m - hp[j_from, 2]
    tj = ht[j_from]
    n = (head - j_from) % n_hist
    for s in range(n + 1):
        i = (j_from + s) % n_hist
        hp[i, 2] += k_p * e + k_v * e * (ht[i] - tj)
        hv[i, 2] += k_v * e
    p[2] += k_p * e + k_v * e * (t_now - tj)
    v[2] += k_v * e


class Ins:
    """Strapdown INS with delayed mocap correction.

    Why this class is large: the estimate (``q``, ``p``, ``v``, the gyro bias), the ring buffer of
    past estimates a delayed pose corrects (``ht``, ``hq``, ``hp``, ``hv``, ``head``, ``n``) and the
    compiled kernels bound to those arrays (they take them one by one, no object) are one state.

    Parameters
    ----------
    cfg : validated ``estimator`` section of a flight-stack file
    dt_s : tick period, s; gravity : m/s^2
    """

    def __init__(self, cfg: dict, dt_s: float, gravity: float):
        self.cfg, self.dt, self.g = cfg, dt_s, gravity
        n = max(4, int(round(cfg["history_s"] / dt_s)))
        self.n = n
        self.ht = np.full(n, -np.inf)
        self.hq = np.zeros((n, 4))
        self.hq[:, 0] = 1.0
        self.hp = np.zeros((n, 3))
        self.hv = np.zeros((n, 3))
        self.head = n - 1
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.gyro_bias = np.zeros(3)
        self.initialised = False
        self.t = 0.0
        self.rejected_old = 0
        self.last_pose_s = -np.inf          # capture time of the newest pose taken, s
        self.height_fixes = 0
        self._propagate = bound_kernel(_propagate_buffered, self.q, self.p, self.v, self.gyro_bias, np.zeros(3),
                                       np.zeros(3), self.dt, self.g, 0.0, 0, self.ht, self.hq, self.hp, self.hv)
        self._find = bound_kernel(_newest_at_or_before, self.ht, 0, n, 0.0)
        self._gains = (cfg["mocap_attitude_gain"], cfg["gyro_bias_gain"], cfg["mocap_position_gain"],
                       cfg["mocap_velocity_gain"])
        self._correct = bound_kernel(_correct, self.hq, self.hp, self.hv, self.ht, 0, n, 0, self.q, self.p, self.v,
                                     self.gyro_bias, 0.0, np.zeros(4), np.zeros(3), *self._gains, False)
        self._correct_down = None           # compiled at the first height fix

    def propagate(self, t_s: float, gyro: np.ndarray, accel: np.ndarray) -> None:
        """Integrate one IMU sample taken at ``t_s`` over the tick, then buffer the estimate.
        ``gyro`` rad/s, ``accel`` m/s^2: (3,) C-contiguous float64, body FRD."""
        self.t = t_s
        self.head = (self.head + 1) % self.n
        self._propagate(self.q, self.p, self.v, self.gyro_bias, gyro, accel, self.dt, self.g, t_s, self.head,
                        self.ht, self.hq, self.hp, self.hv)

    def mocap(self, t_capture_s: float, q_m: np.ndarray, p_m: np.ndarray) -> bool:
        """Correct with a pose captured at ``t_capture_s`` (``q_m`` (4,), ``p_m`` (3,): C-contiguous
        float64); False if older than the history."""
        j = self._find(self.ht, self.head, self.n, t_capture_s)   # the buffered tick closest to
        if j < 0:                                                  # (not after) the capture time
            self.rejected_old += 1
            return False
        first = not self.initialised
        self._correct(self.hq, self.hp, self.hv, self.ht, j, self.n, self.head, self.q, self.p, self.v,
                      self.gyro_bias, self.t, q_m, p_m, *self._gains, first)
        if first:
            # the estimate before the first fix is meaningless: forget it, so that a pose captured
            # earlier but delivered later is refused instead of compared with it
            keep = (self.head - j) % self.n + 1
            for s in range(keep, self.n):
                self.ht[(j - (s - keep) - 1) % self.n] = -np.inf
        self.initialised = True
        self.last_pose_s = max(self.last_pose_s, t_capture_s)
        return True

    def height_fix(self, t_capture_s: float, height_m: float) -> bool:
        """Correct the height with a fix ``height_m`` (m, up) taken at ``t_capture_s`` while the
        mocap is lost (module docstring); False (nothing done) while a pose of the last
        ``history_s`` is in, before the first fix, or for a fix older than the history."""
        if not self.initialised or self.t - self.last_pose_s <= self.cfg["history_s"]:
            return False
        j = self._find(self.ht, self.head, self.n, t_capture_s)
        if j < 0:
            self.rejected_old += 1
            return False
        if self._correct_down is None:
            self._correct_down = bound_kernel(_correct_down, self.hp, self.hv, self.ht, 0, self.n, 0, self.p, self.v,
                                              0.0, 0.0, 0.0, 0.0)
        self._correct_down(self.hp, self.hv, self.ht, j, self.n, self.head, self.p, self.v, self.t, -height_m,
                           self._gains[2], self._gains[3])
        self.height_fixes += 1
        return True


@njit(cache=True)
def fill_measurement(q, p, v, gyro, gyro_bias, accel, rotor_speeds, meas):
    """The controller's measurement vector (``flightstack.control.controller`` layout) from the INS estimate.

    Rates: bias-corrected gyro; Euler angles (ZYX) of ``q``; height and height rate from NED
    position and velocity; T/m from the accelerometer (-f_z); the rotor speeds given.
    """
    for i in range(3):
        meas[MEAS_RATES.start + i] = gyro[i] - gyro_bias[i]
    quat_to_euler(q, meas[MEAS_EULER])
    meas[MEAS_HEIGHT] = -p[2]
    meas[MEAS_HEIGHT_RATE] = -v[2]
    meas[MEAS_THRUST_PER_MASS] = -accel[2]
    for i in range(4):
        meas[MEAS_ROTOR_SPEEDS.start + i] = rotor_speeds[i]
