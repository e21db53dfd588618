"""The plant's sensors of one flight, each with its own seeded stream.

The models the plant steps are :attr:`Sensors.message_models` (each a
``sitl.sensors.base.SensorModel`` that also encodes what it delivers, ``encode``), in datagram
order, and the IMU, whose sample ends every tick's datagram. :data:`OPTIONAL_SENSORS` are the
sensors a sensors file may switch on (its section of that name, ``enabled``; the schema is the
model's ``SCHEMA``, ``sitl.schemas``): a new sensor is its module and its entry there.
"""
from __future__ import annotations

import numpy as np

from sitl.sensors.esc import Esc
from sitl.sensors.imu import Imu
from sitl.sensors.mocap import Mocap
from sitl.sensors.sonar import Sonar
from sitl.sensors.wifi import WifiLink

__all__ = ["Sensors", "OPTIONAL_SENSORS"]

#: sensors-file section -> model class (``Model(cfg_section, dt_s, rng)``), in datagram order
#: after the mocap poses and the ESC telemetry
OPTIONAL_SENSORS = {"sonar": Sonar}


class Sensors:
    """The sensors of a flight: the IMU, the mocap and its Wi-Fi relay, the ESC telemetry.

    The streams are spawned from the scenario's seed (``SeedSequence(seed).spawn(...)``: IMU,
    mocap, Wi-Fi, ESC, then one per entry of :data:`OPTIONAL_SENSORS`), so that each model's draws
    depend on nothing but its own use (and a sensor switched on shifts no other's).

    Parameters
    ----------
    cfg : a validated sensors file (``sitl.config.load_sensors``)
    dt_s : the tick period, s (the IMU samples every tick)
    seed : the scenario's seed

    Attributes
    ----------
    imu, mocap, esc : the models; mocap_link : the Wi-Fi relay of the mocap poses, the model the
        plant steps for them
    message_models : the models stepped every tick whose deliveries are messages of their own,
        in datagram order (``mocap_link``, ``esc``, the optional sensors switched on)
    models : every model the plant steps (``message_models``, then ``imu``)
    """

    def __init__(self, cfg: dict, dt_s: float, seed: int):
        s_imu, s_mocap, s_wifi, s_esc, *s_optional = np.random.SeedSequence(seed).spawn(4 + len(OPTIONAL_SENSORS))
        self.imu = Imu(cfg["imu"], dt_s, np.random.default_rng(s_imu))
        self.mocap = Mocap(cfg["mocap"], np.random.default_rng(s_mocap))
        self.mocap_link = WifiLink(cfg["wifi"], cfg["mocap"]["rate_hz"], np.random.default_rng(s_wifi),
                                   source=self.mocap)
        self.esc = Esc(cfg["esc"], np.random.default_rng(s_esc))
        optional = tuple(model(cfg[name], dt_s, np.random.default_rng(ss))
                         for (name, model), ss in zip(OPTIONAL_SENSORS.items(), s_optional) if cfg[name]["enabled"])
        self.message_models = (self.mocap_link, self.esc, *optional)
        self.models = (*self.message_models, self.imu)
        self._ahead = tuple(m.prepare for m in self.models)

    def prepare(self) -> None:
        """Every model's work ahead (``SensorModel.prepare``), after a tick's messages are sent."""
        for prepare in self._ahead:
            prepare()
