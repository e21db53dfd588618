"""Outer loops of Sec. 3.2: attitude NDI through R_theta^-1 (Eq. 32), and height.

Attitude: ``v_att = theta_c_dot + K_att (theta_c - theta)``, ``Omega_c = R_theta^-1(theta) v_att``
(ZYX Euler angles; the yaw error is wrapped to [-pi, pi]).

Height (corrected as in paper_errata.md): ``a_zc = -h_c_ddot - K_d (h_c_dot - h_dot) - K_p (h_c - h)``,
``T_c/m = (g - a_zc) / (cos(theta) cos(phi))``, the cosine product bounded below by
``min_tilt_cos`` and ``T_c/m`` by zero.

Horizontal position (for the ground-station modes; the paper: "the position control of quadrotors can be designed in
the same way"): a PD law on the mocap position in NED, ``a_c = K_p,xy (p_c - p) + K_d,xy (v_c - v)
+ a_ff`` (the velocity error bounded by ``max_speed``), turned into the heading frame and into
tilt commands for the attitude loop: ``theta_c = -atan(a_fwd / g)``, ``phi_c = atan(a_right cos(theta_c)
/ g)``, each bounded by ``max_tilt``.
"""
from __future__ import annotations

import math

from numba import njit

__all__ = ["wrap_pi", "euler_rates_to_body_rates", "attitude_rate_command", "height_thrust_command",
           "position_tilt_command"]


@njit(cache=True)
def wrap_pi(a):
    """Angle wrapped to [-pi, pi), rad."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def euler_rates_to_body_rates(euler, euler_rate, out):
    """``out = R_theta^-1(theta) theta_dot`` (Eq. 32 inverted), ZYX angles, rad and rad/s."""
    sphi, cphi = math.sin(euler[0]), math.cos(euler[0])
    sth, cth = math.sin(euler[1]), math.cos(euler[1])
    out[0] = euler_rate[0] - sth * euler_rate[2]
    out[1] = cphi * euler_rate[1] + sphi * cth * euler_rate[2]
    out[2] = -sphi * euler_rate[1] + cphi * cth * euler_rate[2]


@njit(cache=True)
def attitude_rate_command(euler, euler_c, euler_rate_c, k_att, omega_c):
    """Body-rate command ``Omega_c`` (3,), rad/s, of the attitude NDI loop."""
    v = euler_rate_c.copy()
    for i in range(3):
        v[i] += k_att[i] * wrap_pi(euler_c[i] - euler[i])
    euler_rates_to_body_rates(euler, v, omega_c)


@njit(cache=True)
def height_thrust_command(h, h_dot, h_c, h_c_dot, h_c_ddot, euler, k_p, k_d, g, min_tilt_cos):
    """Specific thrust command ``T_c/m``, m/s^2, of the height loop (NED: a_z = -h_ddot)."""
    a_zc = -h_c_ddot - k_d * (h_c_dot - h_dot) - k_p * (h_c - h)
    tilt = max(math.cos(euler[0]) * math.cos(euler[1]), min_tilt_cos)
    return max((g - a_zc) / tilt, 0.0)


@njit(cache=True)
def position_tilt_command(p, v, p_c, v_c, a_ff, psi, k_p, k_d, max_speed, max_tilt, g):
    """(phi_c, theta_c), rad: the tilt that accelerates the vehicle towards ``p_c`` (NED, m).

    Parameters
    ----------
    p, v : (3,) position (m) and velocity (m/s), NED; only x, y are used
    p_c, v_c, a_ff : (3,) position, velocity and acceleration setpoints, NED
    psi : heading, rad; k_p : 1/s^2; k_d : 1/s; max_speed : m/s; max_tilt : rad; g : m/s^2
    """
    ax = 0.0
    ay = 0.0
    for i in range(2):
        # the position error asks for a velocity of at most max_speed, the D term tracks it
        v_want = v_c[i] + min(max(k_p / max(k_d, 1e-9) * (p_c[i] - p[i]), -max_speed), max_speed)
        a = k_d * (v_want - v[i]) + a_ff[i]
        if i == 0:
            ax = a
        else:
            ay = a
    c, s = math.cos(psi), math.sin(psi)
    a_fwd = c * ax + s * ay
    a_right = -s * ax + c * ay
    theta_c = min(max(-math.atan(a_fwd / g), -max_tilt), max_tilt)
    phi_c = min(max(math.atan(a_right * math.cos(theta_c) / g), -max_tilt), max_tilt)
    return phi_c, theta_c
