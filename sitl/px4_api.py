"""The plant as a simulator of PX4's simulator MAVLink API: ``sitl run SCENARIO --api px4
[--bind HOST:4560]``.

A TCP server (PX4 SITL built without a simulator of its own, ``flightstack run --simulator
px4://HOST:4560``, or any autopilot of the API connects); MAVLink 2; the autopilot speaks first
(HEARTBEAT). The plant, its wind and faults and the scenario's IMU and mocap models are those of
:class:`sitl.plant_process.PlantProcess` (this class is one, on another link); the barometer,
magnetometer and GPS PX4 needs are ``sitl.sensors.px4_sensors`` (``params/sensors/px4_api.yaml``),
about the scenario's ``home``.

Per tick, in this order (HIL_SENSOR last, as the own protocol):
  ODOMETRY (331)              each mocap pose the Wi-Fi relay delivers now (vision): ``frame_id``
                              MAV_FRAME_LOCAL_NED, ``child_frame_id`` MAV_FRAME_BODY_FRD, x, y, z m,
                              q (w, x, y, z) body -> NED, velocity unknown (NaN), ``time_usec`` the
                              capture time, ``estimator_type`` MAV_ESTIMATOR_TYPE_MOCAP
  HIL_GPS (113)               at the GPS rate: lat, lon degE7, alt mm AMSL, eph/epv cm, vel, vn, ve,
                              vd cm/s, cog cdeg (65535: unknown), fix 3D, satellites
  HIL_STATE_QUATERNION (115)  the truth (``flightstack.mavlink.messages.hil_state_values`` about home)
  HIL_SENSOR (107)            the IMU sample (accel m/s^2, gyro rad/s, body FRD: fields 0b111111
                              every tick), the magnetometer (gauss, 0b111000000) and the barometer
                              (abs_pressure hPa, pressure_alt m, temperature degC: 0b1101000000000)
                              when they have a sample; ``time_usec`` the tick's simulated time
Answers taken: HIL_ACTUATOR_CONTROLS, ``controls[j]`` driving the rotor that the airframe's
``simulator_api.px4_motor_rotors[j]`` names at ``w_zero + c (w_full - w_zero)`` (clipped to the
rotor's speed range); armed in ``mode``, as the own protocol (before the first armed answer the
plant keeps its initial command); MAV_CMD_INJECT_FAILURE as the own protocol. Lockstep (default):
the plant steps only after the answer with the tick's ``time_usec``; real time as the own protocol.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from flightstack.mavlink.messages import IMU_ACCEL, IMU_GYRO
from flightstack.mavlink.protocol import layout
from flightstack.mavlink.tcp import MavTcp
from flightstack.mavlink.protocol import mavlink
from flightstack.schema import load, resolve
from flightstack.px4_sim_link import FIELDS_ACCEL, FIELDS_GYRO, px4_motor_map

from sitl import plant_process
from sitl.plant_input import ActuatorInput
from sitl.plant_process import PlantProcess
from sitl.sensors.base import TrueState
from sitl.sensors.px4_sensors import PX4_SENSORS_SCHEMA, Barometer, Gps, Magnetometer

__all__ = ["Px4ApiPlant", "Px4ActuatorInput", "Px4TickMessages", "main_run", "add_api_options", "FIELDS_MAG", "FIELDS_BARO", "DEFAULT_BIND"]

FIELDS_MAG = 0b111000000
FIELDS_BARO = 0b1101000000000        # abs_pressure, pressure_alt, temperature
DEFAULT_BIND = ("127.0.0.1", 4560)
_CONTROLS = layout(mavlink.MAVLink_hil_actuator_controls_message).index
_C0, _C_MODE, _C_TIME = _CONTROLS["controls"].start, _CONTROLS["mode"].start, _CONTROLS["time_usec"].start
_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_NAN21 = [math.nan] + [0.0] * 20


class Px4TickMessages:
    """The packets of every tick on PX4's simulator API (module docstring).

    Parameters
    ----------
    codec : the link's Codec; x, plant_out : the plant's state and output (updated in place)
    sensors : ``sitl.sensors.suite.Sensors`` (the IMU and the mocap relay are used)
    api_sensors : validated ``params/sensors/px4_api.yaml``; home : (lat deg, lon deg, alt m);
    seed : the scenario's seed (the three models' streams are spawned from it, apart from the
        suite's)
    """

    def __init__(self, codec, x, plant_out, sensors, api_sensors: dict, home: tuple, seed: int):
        self.codec, self.x = codec, x
        self.truth = TrueState(x, plant_out)
        self._imu, self._mocap_link = sensors.imu, sensors.mocap_link
        s_baro, s_mag, s_gps = np.random.SeedSequence([seed, 4560]).spawn(3)
        self.baro = Barometer(api_sensors["barometer"], home[2], np.random.default_rng(s_baro))
        self.mag = Magnetometer(api_sensors["magnetometer"], np.random.default_rng(s_mag))
        self.gps = Gps(api_sensors["gps"], home, np.random.default_rng(s_gps))
        self.lat0, self.lon0, self.alt0 = home
        self._mag = np.zeros(3)
        self._baro = (1013.25, 0.0, 20.0)

    def _latlon_e7(self, n_m: float, e_m: float):
        lat = self.lat0 + math.degrees(n_m / 6378137.0)
        lon = self.lon0 + math.degrees(e_m / (6378137.0 * math.cos(math.radians(self.lat0))))
        return int(round(lat * 1e7)), int(round(lon * 1e7))

    def packets(self, t_s: float, t_us: int) -> list:
        truth, enc = self.truth, self.codec.encode
        pkts = []
        for cap_us, q, p in self._mocap_link.step(t_s, truth):
            pkts.append(enc(mavlink.MAVLink_odometry_message(
                int(cap_us), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, float(p[0]), float(p[1]),
                float(p[2]), [float(v) for v in q], math.nan, math.nan, math.nan, math.nan, math.nan, math.nan,
                _NAN21, _NAN21, 0, mavlink.MAV_ESTIMATOR_TYPE_MOCAP, 100)))
        for g in self.gps.step(t_s, truth):
            pkts.append(enc(mavlink.MAVLink_hil_gps_message(
                t_us, g["fix_type"], g["lat"], g["lon"], g["alt"], g["eph"], g["epv"], g["vel"], g["vn"], g["ve"],
                g["vd"], g["cog"], g["satellites_visible"])))
        pos, vel, rates = truth.position_ned_m, truth.velocity_ned_m_s, truth.rates_rad_s
        lat, lon = self._latlon_e7(pos[0], pos[1])
        sf = truth.specific_force_m_s2
        mg = [int(max(-32768, min(32767, round(v / 9.80665 * 1000.0)))) for v in sf]
        pkts.append(enc(mavlink.MAVLink_hil_state_quaternion_message(
            t_us, [float(v) for v in truth.q], float(rates[0]), float(rates[1]), float(rates[2]), lat, lon,
            int(round((self.alt0 - pos[2]) * 1000.0)), int(round(vel[0] * 100)), int(round(vel[1] * 100)),
            int(round(vel[2] * 100)), 0, 0, mg[0], mg[1], mg[2])))
        imu = self._imu.step(t_s, truth)[0]
        gyro, acc = imu[IMU_GYRO], imu[IMU_ACCEL]
        fields = FIELDS_ACCEL | FIELDS_GYRO
        for m in self.mag.step(t_s, truth):
            self._mag = m
            fields |= FIELDS_MAG
        for b in self.baro.step(t_s, truth):
            self._baro = b
            fields |= FIELDS_BARO
        p_hpa, p_alt, temp = self._baro
        pkts.append(enc(mavlink.MAVLink_hil_sensor_message(
            t_us, float(acc[0]), float(acc[1]), float(acc[2]), float(gyro[0]), float(gyro[1]), float(gyro[2]),
            float(self._mag[0]), float(self._mag[1]), float(self._mag[2]), float(p_hpa), 0.0, float(p_alt),
            float(temp), fields, 0)))
        return pkts


class Px4ActuatorInput(ActuatorInput):
    """HIL_ACTUATOR_CONTROLS on PX4's simulator API to the rotor command in force (module
    docstring: the API's output order and scaling), as the own protocol's arming rules.

    Parameters
    ----------
    w_cmd, w_min, w_max : as :class:`sitl.plant_input.ActuatorInput`
    motor_map : ``(motor_rotor, w_zero, w_full)`` of ``flightstack.px4_sim_link.px4_motor_map``:
        the rotor of output ``j``, and the speeds, rad/s, of control 0 and 1
    """

    def __init__(self, w_cmd, w_min: float, w_max: float, motor_map):
        super().__init__(w_cmd, w_min, w_max)
        self.motor_rotor, self.w_zero, self.w_full = motor_map

    def apply(self, values, t_us: int) -> bool:
        """HIL_ACTUATOR_CONTROLS values: the rotor command in force unless refused (a control not
        finite) or disarmed; True if they answer ``t_us`` (us)."""
        c = values[_C0:_C0 + 4]
        self.commands += 1                     # the real-time ESC watch sees the stream (EscWatch)
        if not np.all(np.isfinite(c)):
            self.rejected_values += 1
            return False
        w_min, w_max = self.w_min, self.w_max
        if int(values[_C_MODE]) & _ARMED:
            for j in range(4):
                w = self.w_zero + min(max(float(c[j]), 0.0), 1.0) * (self.w_full - self.w_zero)
                self.w_cmd[self.motor_rotor[j]] = min(max(w, w_min), w_max)
            self.engaged[0] = 1.0
        elif self.engaged[0] != 0.0:
            self.w_cmd[:] = w_min
        return values[_C_TIME] == t_us


class Px4ApiPlant(PlantProcess):
    """The plant on PX4's simulator API (a TCP server). Parameters as :class:`PlantProcess`, and
    ``api_sensors``: name or path of the barometer/magnetometer/GPS file (default ``px4_api``).
    ``signing_key`` must be None (the API is unsigned). Its ``actuators`` are a
    :class:`Px4ActuatorInput` (the airframe's ``simulator_api`` motor map)."""

    def __init__(self, scenario, sensors, bind, log_dir, realtime=False, stack_system_id=1, signing_key=None,
                 progress=None, paced=False, api_sensors=None):
        if signing_key is not None:
            raise ValueError("--signing-key: PX4's simulator API is unsigned")
        path = resolve(api_sensors or "px4_api", "sensors")
        self.api_sensors = load(path, PX4_SENSORS_SCHEMA)
        self._bind = bind or DEFAULT_BIND
        super().__init__(scenario, sensors, self._bind, log_dir, realtime, stack_system_id, None, progress, paced)
        self._closed_said = False

    def _open_link(self, bind, stack_system_id: int, signing_key):
        return MavTcp(listen=bind, system_id=self.SYSTEM_ID, component_id=mavlink.MAV_COMP_ID_AUTOPILOT1,
                      accept_system=stack_system_id, tlog=self.tlog, clock_us=self.clock.stamp_us,
                      hot_types=("HIL_ACTUATOR_CONTROLS",))

    def _tick_messages(self):
        home = self.sc.data["home"]
        return Px4TickMessages(self.link.codec, self.sim.x, self.sim.out, self.sensors, self.api_sensors,
                               (home["lat_deg"], home["lon_deg"], home["alt_m"]), self.sc.data["scenario"]["seed"])

    def _actuator_input(self):
        plant = self.sim.plant
        return Px4ActuatorInput(self.sim.w_cmd, plant.w_min, plant.w_max,
                                px4_motor_map(self.sc.airframe, f"{self.sc.path} (airframe)"))

    def _receive_answer(self, t_us: int) -> bool:
        if self.link.closed:
            self._connection_closed()
            return False
        return super()._receive_answer(t_us)

    def _handle(self, msgs, t_us: int) -> bool:
        if self.link.closed:
            self._connection_closed()
        return super()._handle(msgs, t_us)

    def _connection_closed(self) -> None:
        self.running = False
        if not self.stop_reason:
            self.stop_reason = f"autopilot closed the connection ({self.link.close_reason})"
        if not self._closed_said:
            self._closed_said = True
            print(f"sitl: {self.stop_reason} at t = {self.k * self.sim.dt_s:.3f} s; stopping", file=sys.stderr,
                  flush=True)


def add_api_options(r) -> None:
    """``--api`` and ``--api-sensors`` on ``sitl run``'s parser."""
    r.add_argument("--api", choices=("own", "px4"), default="own",
                   help="the link: own (MAVLink/UDP, the default) or px4 (PX4's simulator MAVLink API, a TCP server "
                        "for PX4 SITL or flightstack run --simulator px4://HOST:PORT; docs/px4_api.md)")
    r.add_argument("--api-sensors", metavar="NAME|FILE",
                   help="--api px4: barometer, magnetometer and GPS models (default params/sensors/px4_api.yaml)")


def main_run(args) -> int:
    """``sitl run SCENARIO --api px4`` (the options of ``sitl.plant_process.add_run_parser``)."""
    return plant_process.main_run(args, Px4ApiPlant, "%s:%d" % DEFAULT_BIND, api_sensors=args.api_sensors)
