"""The Bebop 2's downward sonar (ultrasonic range to the floor), sent as DISTANCE_SENSOR.

What it emulates, and where the numbers come from (defaults of the ``sonar`` section of a
sensors file; the shipped flight files leave it off):

- rate 100 Hz: Paparazzi's Bebop sonar driver reads one echo every 10 ms
  (``sw/airborne/modules/sonar/sonar_bebop.c``, ``usleep(10000)``), as its simulator does
  (``sw/simulator/nps/nps_sensor_sonar.c``, ``NPS_SONAR_DT`` 0.01 s);
- noise 0.01 m (one standard deviation, white): ``NPS_SONAR_NOISE_STD_DEV`` of that simulator;
- range 0.1 to 7 m: the bounds ``sonar_bebop.c`` puts on its simulated reading
  (``Bound(distance, 0.1, 7.0)``); a range outside is no reading (``current_distance`` UINT16_MAX,
  MAVLink's "unknown");
- latency 0.02 s: the driver's 5-sample median filter (``init_median_filter_f(&sonar_filt, 5)``)
  lags two samples of 10 ms;
- resolution 1 cm: DISTANCE_SENSOR carries whole centimetres (the echo's own resolution,
  340 m/s / (2 x 160 kHz) = 1.1 mm, is finer).

The sonar looks along the body z axis (FRD, down): over a flat floor at NED z = 0 it reads
``h / cos(tilt)`` with ``h`` the height and ``cos(tilt) = R_33`` of the attitude.

A :class:`sitl.sensors.base.SensorModel` that also encodes what it delivers
(:meth:`Sonar.encode`): DISTANCE_SENSOR, ``time_boot_ms`` the sample time of the flight, type
MAV_DISTANCE_SENSOR_ULTRASOUND, orientation MAV_SENSOR_ROTATION_PITCH_270 (facing down),
``covariance`` the noise variance in cm^2. The flight stack's use: ``flightstack.aiding``.
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.mavlink.protocol import mavlink
from flightstack.schema import Bool, Float

from sitl.sensors.base import NOTHING, TrueState

__all__ = ["Sonar"]

_UNKNOWN_CM = 65535          # DISTANCE_SENSOR current_distance: no reading
class Sonar:
    """The downward sonar (module docstring): reads the height and attitude; samples at
    ``rate_hz`` on the tick grid and delivers ``(t_sample_s, range_m)`` (``nan``: out of range)
    at the first tick at or after ``latency_s`` past its sample.

    Parameters: the validated ``sonar`` section of a sensors file (:attr:`SCHEMA`), the tick
    period (unused), an RNG.
    """

    #: the ``sonar`` section of a sensors file (the defaults' sources: the module docstring)
    SCHEMA = {
        "enabled": Bool("emulate the downward sonar (off: the plant sends no DISTANCE_SENSOR)", default=False),
        "rate_hz": Float(0.1, 1000.0, "Hz", "echo rate (Paparazzi sonar_bebop.c: 100 Hz)", default=100.0),
        "noise_m": Float(0.0, 1.0, "m", "white range noise, one std (Paparazzi NPS_SONAR_NOISE_STD_DEV)",
                         default=0.01),
        "min_range_m": Float(0.0, 10.0, "m", "shortest range read (sonar_bebop.c: 0.1 m)", default=0.1),
        "max_range_m": Float(0.1, 50.0, "m", "longest range read (sonar_bebop.c: 7 m)", default=7.0),
        "latency_s": Float(0.0, 1.0, "s", "from the echo to the message (5-sample median at 100 Hz)", default=0.02),
    }

    def __init__(self, cfg: dict, dt_s: float, rng: np.random.Generator):
        self.rng = rng
        self.rate_hz, self.noise, self.latency = cfg["rate_hz"], cfg["noise_m"], cfg["latency_s"]
        self.min_range, self.max_range = cfg["min_range_m"], cfg["max_range_m"]
        self._queue: list = []
        self._next = 0
        self._min_cm, self._max_cm = int(round(self.min_range * 100)), int(round(self.max_range * 100))
        self._covariance = min(254, int(round((self.noise * 100.0) ** 2)))

    def prepare(self) -> None:
        """Nothing to do ahead (one normal draw a sample)."""

    def range_m(self, truth: TrueState) -> float:
        """The true range along body z to the floor (NED z = 0), m; inf when the sonar faces away."""
        q = truth.q
        cos_tilt = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])
        height = -truth.position_ned_m[2]
        return height / cos_tilt if cos_tilt > 1e-6 else math.inf

    def step(self, t_s: float, truth: TrueState):
        """Sample if due at tick ``t_s``; the readings that arrive by ``t_s``, oldest first."""
        if t_s * self.rate_hz + 1e-9 >= self._next:
            self._next = int(math.floor(t_s * self.rate_hz + 1e-9)) + 1
            r = self.range_m(truth) + (self.rng.standard_normal() * self.noise if self.noise else 0.0)
            self._queue.append((t_s + self.latency, t_s, r if self.min_range <= r <= self.max_range else math.nan))
        if not self._queue or self._queue[0][0] > t_s + 1e-12:
            return NOTHING
        out = []
        while self._queue and self._queue[0][0] <= t_s + 1e-12:
            out.append(self._queue.pop(0)[1:])
        return out

    def encode(self, reading, codec) -> bytes:
        """The DISTANCE_SENSOR packet of a reading ``(t_sample_s, range_m)``."""
        t_s, r = reading
        cm = _UNKNOWN_CM if math.isnan(r) else int(round(r * 100.0))
        return codec.encode(mavlink.MAVLink_distance_sensor_message(
            int(round(t_s * 1000.0)), self._min_cm, self._max_cm, cm, mavlink.MAV_DISTANCE_SENSOR_ULTRASOUND, 0,
            mavlink.MAV_SENSOR_ROTATION_PITCH_270, self._covariance))
