"""MAVSDK-Python (the native binding, 4.x) as a ground station, for the tests that fly the SITL
vehicle through it.

MAVSDK runs its own threads and answers on them; a test's flight callback
(``sitl.launcher.fly_mavlink(..., while_flying=...)``) must return at once for a paced lockstep
flight to go on. So every MAVSDK call that waits for the vehicle (an action, a parameter, a
failure) runs as a *job* on one worker thread (:meth:`MavsdkStation.start`, one at a time, in
order), and the callback looks at its outcome when it is there (:meth:`MavsdkStation.finished`);
telemetry arrives through MAVSDK's subscriptions into :attr:`MavsdkStation.latest` and the
histories. MAVSDK's own time-outs and retries run on the wall clock: they are failure guards of
the client, never what a test waits for.
"""
from __future__ import annotations

import socket
import threading
from concurrent.futures import ThreadPoolExecutor

from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.failure import Failure
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import Telemetry

__all__ = ["MavsdkStation", "HEALTH_FIELDS"]

#: the Health fields a vehicle without magnetometer and GPS can make true
HEALTH_FIELDS = ("is_gyrometer_calibration_ok", "is_accelerometer_calibration_ok", "is_local_position_ok",
                 "is_home_position_ok", "is_armable")
#: telemetry kept as a history of changes (the newest of every subscription is in ``latest``)
_HISTORIES = ("armed", "landed_state", "in_air", "flight_mode")


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class MavsdkStation:
    """MAVSDK listening on ``udpin://127.0.0.1:port`` (give the stack ``--gcs 127.0.0.1:port``).

    Attributes
    ----------
    port : the UDP port MAVSDK listens on
    system : the vehicle as MAVSDK found it (``mavsdk.System``), None before its first heartbeat
    telemetry, action, param, failure : the plugins, once :meth:`ready`
    latest : subscription name -> the newest value
    history : name -> the values in the order they changed (``armed``, ``landed_state``,
        ``in_air``, ``flight_mode``)
    texts : every STATUSTEXT text, in order
    results : job name -> its return value, or the exception it raised
    """

    def __init__(self):
        self.sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        for _ in range(5):                    # a port free a moment ago may be taken: try another
            self.port = _free_udp_port()
            if self.sdk.add_any_connection(f"udpin://127.0.0.1:{self.port}") == ConnectionResult.SUCCESS:
                break
        else:
            raise RuntimeError("MAVSDK found no free UDP port")
        self.system = None
        self.telemetry = self.action = self.param = self.failure = None
        self.latest: dict = {}
        self.history: dict = {name: [] for name in _HISTORIES}
        self.texts: list = []
        self.results: dict = {}
        self._lock = threading.Lock()
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="mavsdk-job")
        self._job = None
        self._waiting = self.sdk.first_autopilot_async(-1.0, self._found)       # no time-out

    def _found(self, system) -> None:
        self.system = system

    def ready(self) -> bool:
        """True once the vehicle was found and the plugins and subscriptions are made."""
        if self.telemetry is None and self.system is not None:
            self.telemetry, self.action = Telemetry(self.system), Action(self.system)
            self.param, self.failure = Param(self.system), Failure(self.system)
            for name in ("attitude_euler", "position_velocity_ned", "armed", "landed_state", "in_air",
                         "flight_mode", "health", "home", "status_text"):
                getattr(self.telemetry, f"subscribe_{name}")(self._keeper(name))
        return self.telemetry is not None

    def _keeper(self, name: str):
        def keep(value, _user_data):
            with self._lock:
                self.latest[name] = value
                if name == "status_text":
                    self.texts.append(value.text)
                elif name in self.history and (not self.history[name] or self.history[name][-1] != value):
                    self.history[name].append(value)
        return keep

    def healthy(self) -> bool:
        """Every field of :data:`HEALTH_FIELDS` true in the newest Health."""
        h = self.latest.get("health")
        return h is not None and all(getattr(h, f) for f in HEALTH_FIELDS)

    # ------------------------------------------------------------------ jobs
    def start(self, name: str, fn, *args) -> None:
        """Run ``fn(*args)`` on the worker thread; its outcome becomes ``results[name]``."""
        assert self._job is None, f"job {self._job[0]!r} still running"
        self._job = (name, self._pool.submit(fn, *args))

    def finished(self, name: str) -> bool:
        """True once job ``name`` has ended (its outcome in :attr:`results`)."""
        if self._job is not None and self._job[0] == name and self._job[1].done():
            job, self._job = self._job[1], None
            self.results[name] = job.exception() if job.exception() is not None else job.result()
        return name in self.results

    @property
    def idle(self) -> bool:
        return self._job is None

    def close(self) -> None:
        self._pool.shutdown(wait=True)
        self.sdk.cancel_first_autopilot(self._waiting)
        self.sdk.destroy()
