"""The plant's sensors of one flight, each with its own seeded stream."""
from __future__ import annotations

import numpy as np

from sitl.sensors.esc import Esc
from sitl.sensors.imu import Imu
from sitl.sensors.mocap import Mocap
from sitl.sensors.wifi import WifiLink

__all__ = ["Sensors"]


class Sensors:
    """The sensors of a flight: the IMU, the mocap and its Wi-Fi relay, the ESC telemetry.

    The streams are spawned from the scenario's seed (``SeedSequence(seed).spawn(4)``: IMU,
    mocap, Wi-Fi, ESC), so that each model's draws depend on nothing but its own use.

    Parameters
    ----------
    cfg : a validated sensors file (``sitl.config.load_sensors``)
    dt_s : the tick period, s (the IMU samples every tick)
    seed : the scenario's seed

    Attributes
    ----------
    imu, mocap, esc : the models; mocap_link : the Wi-Fi relay of the mocap poses, the model the
        plant steps for them
    models : the models the plant steps every tick (``mocap_link``, ``esc``, ``imu``)
    """

    def __init__(self, cfg: dict, dt_s: float, seed: int):
        s_imu, s_mocap, s_wifi, s_esc = np.random.SeedSequence(seed).spawn(4)
        self.imu = Imu(cfg["imu"], dt_s, np.random.default_rng(s_imu))
        self.mocap = Mocap(cfg["mocap"], np.random.default_rng(s_mocap))
        self.mocap_link = WifiLink(cfg["wifi"], cfg["mocap"]["rate_hz"], np.random.default_rng(s_wifi),
                                   source=self.mocap)
        self.esc = Esc(cfg["esc"], np.random.default_rng(s_esc))
        self.models = (self.mocap_link, self.esc, self.imu)

    def prepare(self) -> None:
        """The models' work ahead (``SensorModel.prepare``), after a tick's messages are sent: the
        IMU's, the one model with work ahead (the others have none)."""
        self.imu.prepare()
