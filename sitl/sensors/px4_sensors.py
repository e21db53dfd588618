"""The sensors a PX4 autopilot needs beside the IMU and the pose: barometer, magnetometer, GPS
(``sitl.px4_api`` sends them in HIL_SENSOR and HIL_GPS). Self-contained: each follows
:class:`sitl.sensors.base.SensorModel` (``rate_hz``, ``rng``, ``step``, ``prepare``), reads the
truth it needs and its section of ``params/sensors/px4_api.yaml`` (schema :data:`PX4_SENSORS_SCHEMA`),
and draws from its own seeded stream.

- :class:`Barometer`: the International Standard Atmosphere's pressure at the home altitude plus
  the height, white noise (hPa), a constant temperature; delivers (abs_pressure hPa,
  pressure_alt m, temperature degC).
- :class:`Magnetometer`: the earth's field at home (NED, gauss, from declination, inclination
  and strength) in body FRD, white noise; delivers (3,) gauss.
- :class:`Gps`: position about home on a flat earth (lat, lon degE7, alt mm AMSL) and NED
  velocity (cm/s) with white noise; delivers the HIL_GPS field dict.
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.schema import Float, Int, Str

from sitl.sensors.base import NOTHING, TrueState

__all__ = ["PX4_SENSORS_SCHEMA", "Barometer", "Magnetometer", "Gps", "isa_pressure_hpa", "isa_altitude_m"]

_R_EARTH = 6378137.0
_P0_HPA, _T0_K, _LAPSE_K_M, _G, _R_AIR = 1013.25, 288.15, 0.0065, 9.80665, 287.053


def isa_pressure_hpa(alt_m: float) -> float:
    """Static pressure of the International Standard Atmosphere (troposphere) at ``alt_m``, hPa."""
    return _P0_HPA * (1.0 - _LAPSE_K_M * alt_m / _T0_K) ** (_G / (_R_AIR * _LAPSE_K_M))


def isa_altitude_m(p_hpa: float) -> float:
    """The inverse of :func:`isa_pressure_hpa` (the pressure altitude), m."""
    return _T0_K / _LAPSE_K_M * (1.0 - (p_hpa / _P0_HPA) ** (_R_AIR * _LAPSE_K_M / _G))


class _Periodic:
    """A sample at the first tick at or after each multiple of ``1 / rate_hz``."""

    def __init__(self, rate_hz: float, rng: np.random.Generator):
        self.rate_hz, self.rng = rate_hz, rng
        self._next_s = 0.0

    def _due(self, t_s: float) -> bool:
        if t_s + 1e-9 < self._next_s:
            return False
        self._next_s += 1.0 / self.rate_hz
        if self._next_s <= t_s:                     # never fall behind by more than one sample
            self._next_s = t_s + 1.0 / self.rate_hz
        return True

    def prepare(self) -> None:
        """Nothing ahead."""


class Barometer(_Periodic):
    """Reads the height; delivers (abs_pressure hPa, pressure_alt m, temperature degC) at ``rate_hz``.

    Parameters: the ``barometer`` section, the home altitude (m AMSL), an RNG."""

    def __init__(self, cfg: dict, home_alt_m: float, rng: np.random.Generator):
        super().__init__(cfg["rate_hz"], rng)
        self.cfg, self.home_alt_m = cfg, home_alt_m

    def step(self, t_s: float, truth: TrueState):
        if not self._due(t_s):
            return NOTHING
        alt = self.home_alt_m - float(truth.position_ned_m[2])
        p = isa_pressure_hpa(alt) + self.rng.standard_normal() * self.cfg["noise_hpa"]
        return ((p, isa_altitude_m(p), self.cfg["temperature_c"]),)


class Magnetometer(_Periodic):
    """Reads the attitude; delivers the field in body FRD (3,), gauss, at ``rate_hz``.

    Parameters: the ``magnetometer`` section, an RNG."""

    def __init__(self, cfg: dict, rng: np.random.Generator):
        super().__init__(cfg["rate_hz"], rng)
        self.cfg = cfg
        dec, inc = math.radians(cfg["declination_deg"]), math.radians(cfg["inclination_deg"])
        b = cfg["strength_gauss"]
        self.field_ned = np.array([b * math.cos(inc) * math.cos(dec), b * math.cos(inc) * math.sin(dec),
                                   b * math.sin(inc)])

    def step(self, t_s: float, truth: TrueState):
        if not self._due(t_s):
            return NOTHING
        w, x, y, z = truth.q
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])   # body -> NED
        return (R.T @ self.field_ned + self.rng.standard_normal(3) * self.cfg["noise_gauss"],)


class Gps(_Periodic):
    """Reads position and velocity; delivers the HIL_GPS fields (dict) at ``rate_hz``.

    Parameters: the ``gps`` section, home (lat deg, lon deg, alt m AMSL), an RNG."""

    def __init__(self, cfg: dict, home: tuple, rng: np.random.Generator):
        super().__init__(cfg["rate_hz"], rng)
        self.cfg = cfg
        self.lat0, self.lon0, self.alt0 = home

    def step(self, t_s: float, truth: TrueState):
        if not self._due(t_s):
            return NOTHING
        c = self.cfg
        p = truth.position_ned_m + self.rng.standard_normal(3) * np.array([c["horizontal_noise_m"]] * 2
                                                                         + [c["vertical_noise_m"]])
        v = truth.velocity_ned_m_s + self.rng.standard_normal(3) * c["velocity_noise_m_s"]
        lat = self.lat0 + math.degrees(p[0] / _R_EARTH)
        lon = self.lon0 + math.degrees(p[1] / (_R_EARTH * math.cos(math.radians(self.lat0))))
        speed = math.hypot(v[0], v[1])
        cog = (math.degrees(math.atan2(v[1], v[0])) % 360.0) if speed > 0.05 else None
        return ({"lat": int(round(lat * 1e7)), "lon": int(round(lon * 1e7)),
                 "alt": int(round((self.alt0 - p[2]) * 1000.0)),
                 "eph": int(round(c["horizontal_noise_m"] * 100)) or 1,
                 "epv": int(round(c["vertical_noise_m"] * 100)) or 1,
                 "vel": int(round(speed * 100)), "vn": int(round(v[0] * 100)), "ve": int(round(v[1] * 100)),
                 "vd": int(round(v[2] * 100)), "cog": 65535 if cog is None else int(round(cog * 100)) % 36000,
                 "fix_type": 3, "satellites_visible": c["satellites"]},)


PX4_SENSORS_SCHEMA = {
    "description": Str(default=""),
    "barometer": {
        "rate_hz": Float(1.0, 1000.0, "Hz", default=50.0),
        "noise_hpa": Float(0.0, 10.0, "hPa", "white noise per sample", default=0.01),
        "temperature_c": Float(-60.0, 60.0, "degC", default=20.0),
    },
    "magnetometer": {
        "rate_hz": Float(1.0, 1000.0, "Hz", default=100.0),
        "noise_gauss": Float(0.0, 1.0, "gauss", "white noise per sample and axis", default=0.002),
        "declination_deg": Float(-180.0, 180.0, "deg", "of the home position", default=2.0),
        "inclination_deg": Float(-90.0, 90.0, "deg", "of the home position (down positive)", default=67.0),
        "strength_gauss": Float(0.05, 1.0, "gauss", default=0.49),
    },
    "gps": {
        "rate_hz": Float(0.5, 100.0, "Hz", default=10.0),
        "horizontal_noise_m": Float(0.0, 100.0, "m", default=0.3),
        "vertical_noise_m": Float(0.0, 100.0, "m", default=0.5),
        "velocity_noise_m_s": Float(0.0, 10.0, "m/s", default=0.05),
        "satellites": Int(0, 255, default=12),
    },
}
