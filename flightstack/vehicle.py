"""The vehicle as the outside sees it: its HEARTBEAT, its events, and a read-only view of its state.

- :func:`heartbeat_message`: HEARTBEAT of a quadrotor in the modes' state (plant and ground-station
  links);
- :class:`FlightEvents`: what a pilot must know, sent as STATUSTEXT on every link and kept with its
  flight time for the run summary (the newest :data:`MAX_EVENTS`; the flight log has them all);
  refusals of ground-station input said at most :data:`REFUSAL_TEXTS_PER_S` a second;
- :class:`VehicleView`: what a ground station reports (attitude, position, commands, health and
  the pre-arm checks, home, the landed state, the FCS record), read from a
  :class:`flightstack.flight_loop.FlightLoop` and never written.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from flightstack.control.setpoints import SP_EULER
from flightstack.control.controller import OUTPUT_FIELDS
from flightstack.estimation.measurement import MEAS_EULER, MEAS_RATES, MEAS_ROTOR_SPEEDS
from flightstack.mavlink.messages import statustext_messages
from flightstack.mavlink.protocol import mavlink
from flightstack.modes import FAILSAFE

__all__ = ["MAX_EVENTS", "REFUSAL_TEXTS_BURST", "REFUSAL_TEXTS_PER_S", "heartbeat_message", "FlightEvents",
           "VehicleView"]

#: events kept for the run summary (the newest; the older ones are counted, their STATUSTEXT is in
#: the flight log)
MAX_EVENTS = 1000
#: refusals said as STATUSTEXT: a burst of this many, then this many per second of flight time
#: (the rest counted: a flood of bad input does not become a flood of STATUSTEXT on every link)
REFUSAL_TEXTS_BURST = 20
REFUSAL_TEXTS_PER_S = 10.0

_OMEGA_C = OUTPUT_FIELDS["omega_c"].columns
_THRUST_C = OUTPUT_FIELDS["thrust_c"].columns.start
_W_CMD = OUTPUT_FIELDS["w_cmd"].columns


def heartbeat_message(modes):
    """HEARTBEAT of the vehicle in the state of ``modes`` (``flightstack.modes.Modes``): armed
    flag, ``custom_mode`` = the flight mode, system status CRITICAL in FAILSAFE, else ACTIVE when
    armed, STANDBY when not."""
    armed = modes.armed
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    status = mavlink.MAV_STATE_CRITICAL if modes.mode == FAILSAFE else (
        mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY)
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC,
                                             base, modes.mode, status, 3)


class FlightEvents:
    """The flight's events: ``{"t_s", "text"}`` in :attr:`events` (the newest :data:`MAX_EVENTS`;
    :attr:`dropped` counts the older ones), each sent as STATUSTEXT on every attached link (the
    plant link first: its tlog is the flight log). Refusals (:meth:`refuse`) are rate-limited on
    flight time; :attr:`refusals_unsaid` counts those not said."""

    def __init__(self):
        self.events: deque = deque(maxlen=MAX_EVENTS)
        self.recorded = 0                   # events ever recorded
        self.refusals_unsaid = 0
        self._tokens = float(REFUSAL_TEXTS_BURST)
        self._tokens_t = 0.0
        self._links: list = []
        self._flight_log = None

    @property
    def dropped(self) -> int:
        """Events no longer in :attr:`events` (the oldest)."""
        return self.recorded - len(self.events)

    def _record(self, text: str, t_s: float) -> None:
        self.events.append({"t_s": round(t_s, 6), "text": text})
        self.recorded += 1

    def attach(self, link, flight_log: bool = False) -> None:
        """Send every STATUSTEXT on ``link`` too (anything with ``send(msg)``); ``flight_log``:
        the link whose ``log_only(msg)`` writes the flight log."""
        self._links.append(link)
        if flight_log:
            self._flight_log = link

    def say(self, severity: int, text: str, t_s: float) -> None:
        """A STATUSTEXT (MAV_SEVERITY_*) on every link, kept as the event at flight time ``t_s``."""
        self._record(text, t_s)
        for msg in statustext_messages(severity, text):
            for link in self._links:
                link.send(msg)

    def note(self, text: str, t_s: float, logged=None) -> None:
        """An event for the run summary only (no STATUSTEXT); ``logged``: a message written to the
        flight log with it."""
        if logged is not None and self._flight_log is not None:
            self._flight_log.log_only(logged)
        self._record(text, t_s)

    def refuse(self, text: str, t_s: float) -> bool:
        """A refusal of ground-station input: said as a WARNING (:meth:`say`) while the budget
        lasts (:data:`REFUSAL_TEXTS_BURST`, refilled at :data:`REFUSAL_TEXTS_PER_S` per second of
        flight time ``t_s``), else only counted. Returns whether it was said."""
        self._tokens = min(float(REFUSAL_TEXTS_BURST),
                           self._tokens + max(t_s - self._tokens_t, 0.0) * REFUSAL_TEXTS_PER_S)
        self._tokens_t = t_s
        if self._tokens < 1.0:
            self.refusals_unsaid += 1
            return False
        self._tokens -= 1.0
        self.say(mavlink.MAV_SEVERITY_WARNING, text, t_s)
        return True


class VehicleView:
    """The vehicle's state as a ground station reports it, read-only.

    Parameters
    ----------
    loop : the ``FlightLoop`` (its ``meas``, ``setpoint``, ``ins``, ``estimation``, ``controller``,
        ``modes``, ``tick_log.record``, ``plant`` and ``settings`` are read)
    """

    def __init__(self, loop):
        self._loop = loop
        self._meas = loop.meas
        self._ins = loop.ins
        self._estimation = loop.estimation
        self._output = loop.controller.output
        self.modes = loop.modes
        #: the tick's FCS record (``flightstack.mavlink.fcs.FcsRecord``)
        self.record = loop.tick_log.record
        #: tick period, s
        self.period_s = loop.dt
        self.gravity_m_s2 = loop.gravity
        #: rotor-speed limits (w_min, w_max), rad/s
        self.rotor_speed_range = (loop.plant.actuator_out.w_min, loop.plant.actuator_out.w_max)

    def heartbeat(self):
        return heartbeat_message(self.modes)

    @property
    def lockstep(self) -> bool:
        """True when the flight's clock is the plant's (every sample answered before it steps)."""
        return self._loop.plant.lockstep

    @property
    def measurement(self) -> np.ndarray:
        """The tick's measurement vector (``flightstack.control.controller`` MEAS_*), for the
        modes' commands."""
        return self._meas

    @property
    def euler_rad(self) -> np.ndarray:
        """Estimated phi, theta, psi, rad."""
        return self._meas[MEAS_EULER]

    @property
    def body_rates_rad_s(self) -> np.ndarray:
        """Gyro rates p, q, r less the estimated bias, rad/s (FRD)."""
        return self._meas[MEAS_RATES]

    @property
    def quaternion(self) -> np.ndarray:
        """Estimated attitude, body to NED, scalar first."""
        return self._ins.q

    @property
    def position_ned_m(self) -> np.ndarray:
        return self._ins.p

    @property
    def velocity_ned_m_s(self) -> np.ndarray:
        return self._ins.v

    @property
    def rotor_speeds_rad_s(self) -> np.ndarray:
        """The tick's rotor speeds (ESC telemetry or the actuator model), rad/s."""
        return self._meas[MEAS_ROTOR_SPEEDS]

    @property
    def attitude_command_rad(self) -> np.ndarray:
        """The tick's attitude setpoint phi_c, theta_c, psi_c, rad."""
        return self._loop.setpoint[SP_EULER]

    @property
    def position_setpoint(self):
        """The position controller's target ``(p_c NED m, psi_c rad, height_held)`` or None
        (``flightstack.modes.Modes.position_setpoint``)."""
        return self.modes.position_setpoint

    @property
    def rate_command_rad_s(self) -> np.ndarray:
        """The controller's body-rate command Omega_c, rad/s."""
        return self._output[_OMEGA_C]

    @property
    def thrust_command_m_s2(self) -> float:
        """The controller's specific thrust command T_c/m, m/s^2."""
        return float(self._output[_THRUST_C])

    @property
    def rotor_speed_commands_rad_s(self) -> np.ndarray:
        """The controller's rotor-speed commands, rad/s."""
        return self._output[_W_CMD]

    def health(self) -> dict:
        """Pre-arm health: position fix, mocap fresh, ESC telemetry fresh (booleans)."""
        return self._loop.health()

    def prearm_failure(self) -> str:
        """Why arming would be refused now ('' if the pre-arm checks pass: ``Modes.prearm_failure``)."""
        return self.modes.prearm_failure(self._loop.health(), self._meas, self._ins.v)

    @property
    def home_ned_m(self):
        """Home, NED m (the first fix's position, then every arming's), or None before the first fix."""
        home = self.modes.home
        return None if home is None else home.ned_m

    @property
    def home_count(self) -> int:
        """How many times home was set."""
        home = self.modes.home
        return 0 if home is None else home.count

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE (``Modes.landed_state``)."""
        return self.modes.landed_state

    def mocap_age_s(self, t_s: float) -> float:
        """Age at flight time ``t_s`` of the newest mocap pose used, s (inf: none yet)."""
        last = self._estimation.last_mocap_t
        return math.inf if last is None else t_s - last

    @property
    def esc_telemetry_lost(self) -> bool:
        """True while the rotor speeds come from the actuator model for want of ESC telemetry."""
        return self._estimation.esc_fallback
