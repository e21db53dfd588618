"""The plant's messages of one tick, built from what its sensors deliver and from the truth.

One datagram per tick, in this order: what every model of ``Sensors.message_models`` delivers
now, each encoded by its model (ATT_POS_MOCAP for every mocap pose the Wi-Fi relay delivers,
ESC_TELEMETRY_1_TO_4 for every ESC measurement that arrives, then the optional sensors', e.g.
the sonar's DISTANCE_SENSOR), HIL_STATE_QUATERNION (the truth) and HIL_SENSOR (the IMU sample)
last. The message conventions are the MAVLink layer's
(``flightstack.mavlink.messages``); the plant's state layout is ``sitl.vehicle``'s.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from flightstack.jit import bound_kernel
from flightstack.mavlink.protocol import layout
from flightstack.mavlink.messages import IMU_SIZE, hil_sensor_values, hil_state_values
from flightstack.mavlink.protocol import mavlink
from flightstack.mavlink.wire import encode_into

from sitl.sensors.base import TrueState
from sitl.vehicle import X_POSITION, X_QUATERNION, X_RATES, X_VELOCITY
from sitl.sensors.suite import Sensors

__all__ = ["TickMessages"]

_TRUTH = layout(mavlink.MAVLink_hil_state_quaternion_message)
_SENSOR = layout(mavlink.MAVLink_hil_sensor_message)
_TRUTH_TABLE, _TRUTH_SIZE, _TRUTH_ID, _TRUTH_EXTRA = _TRUTH.table, _TRUTH.size, _TRUTH.msg_id, _TRUTH.crc_extra
_SENSOR_TABLE, _SENSOR_SIZE, _SENSOR_ID, _SENSOR_EXTRA = _SENSOR.table, _SENSOR.size, _SENSOR.msg_id, _SENSOR.crc_extra


@njit(cache=True)
def _tick_packets(t_us, x, specific_force, imu, truth_values, sensor_values, buf, seq, system, component):
    """The two messages of every tick: HIL_STATE_QUATERNION (the truth: the plant state ``x``,
    ``sitl.vehicle`` layout, and the specific force, m/s^2, body FRD) and HIL_SENSOR (the IMU
    sample ``imu``) values, and, with ``seq`` >= 0 (``Codec.kernel_sequence``), both packets at
    ``buf`` (sequence numbers ``seq``, ``seq + 1``). Returns the ends of the two packets."""
    hil_state_values(t_us, x[X_POSITION], x[X_VELOCITY], x[X_QUATERNION], x[X_RATES], specific_force, truth_values)
    hil_sensor_values(t_us, imu, sensor_values)
    if seq < 0:
        return 0, 0
    n1 = encode_into(buf, _TRUTH_TABLE, truth_values, _TRUTH_SIZE, seq, system, component, _TRUTH_ID, _TRUTH_EXTRA)
    n2 = encode_into(buf[n1:], _SENSOR_TABLE, sensor_values, _SENSOR_SIZE, (seq + 1) & 0xFF, system, component,
                     _SENSOR_ID, _SENSOR_EXTRA)
    return n1, n1 + n2


class TickMessages:
    """The packets of every tick of a flight.

    Parameters
    ----------
    codec : the plant link's ``flightstack.mavlink.codec.Codec`` (sequence numbers, signing)
    x, plant_out : the plant's state (``sitl.vehicle`` layout) and ``advance`` output, updated
        in place by the plant
    sensors : sitl.sensors.suite.Sensors
    """

    def __init__(self, codec, x: np.ndarray, plant_out: np.ndarray, sensors: Sensors):
        self.codec, self.x, self.sensors = codec, x, sensors
        self.truth = TrueState(x, plant_out)
        self._specific_force = self.truth.specific_force_m_s2
        self._message_models, self._imu = sensors.message_models, sensors.imu
        self._truth_values, self._sensor_values = np.zeros(_TRUTH.n_values), np.zeros(_SENSOR.n_values)
        self._txbuf = np.zeros(512, dtype=np.uint8)
        self._tick_packets = bound_kernel(_tick_packets, 0, x, self._specific_force, np.zeros(IMU_SIZE),
                                          self._truth_values, self._sensor_values, self._txbuf, 0, 0, 0)

    def packets(self, t_s: float, t_us: int) -> list:
        """The packets of tick ``t_s`` (``t_us``, us), in datagram order; steps every sensor model."""
        truth, codec = self.truth, self.codec
        pkts = []
        for model in self._message_models:
            for delivery in model.step(t_s, truth):
                pkts.append(model.encode(delivery, codec))
        imu = self._imu.step(t_s, truth)[0]
        seq = codec.kernel_sequence(2)
        n1, n2 = self._tick_packets(t_us, self.x, self._specific_force, imu, self._truth_values, self._sensor_values,
                                    self._txbuf, seq, codec.system_id, codec.component_id)
        if seq >= 0:
            pkts += (self._txbuf[:n1].tobytes(), self._txbuf[n1:n2].tobytes())
        else:                                         # a signed link: packed and signed by the codec
            pkts += (self.codec.encode_array(_TRUTH, self._truth_values),
                     self.codec.encode_array(_SENSOR, self._sensor_values))
        return pkts
