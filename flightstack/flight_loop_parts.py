"""The parts of the flight loop (``flightstack.flight_loop.FlightLoop``) that hold state of their
own: the estimator's side of the tick, the watch over the run, and the tick's log.

The tick reads and writes their fields directly (through locals, no call per tick); their
methods are the rare changes (a sensor lost or back, a stall, the end of the run, a failed disk).
"""
from __future__ import annotations

from collections import deque

import numpy as np

from flightstack.estimation.ins import Ins, fill_measurement
from flightstack.estimation.measurement import MEAS_SIZE
from flightstack.jit import bound_kernel
from flightstack.loop import PeriodMeter
from flightstack.mavlink.fcs import FcsRecord
from flightstack.mavlink.protocol import mavlink
from flightstack.runtime import console
from flightstack.vehicle import MAX_EVENTS

__all__ = ["Estimation", "LoopWatch", "TickLog"]


class Estimation:
    """The estimator's side of the tick: the INS, the newest mocap fix it took, where the rotor
    speeds come from (ESC telemetry, else the first-order actuator model), and the measurement
    vector the tick fills from them for the controller and the modes.

    The tick (``flight_loop.FlightLoop.control_task``) propagates :attr:`ins`, feeds it the mocap and
    aiding samples and fills :attr:`meas` itself (no call through this object per tick); the
    changes of the rotor-speed source are said here.

    Parameters
    ----------
    ins : the estimator (``flightstack.estimation.ins.Ins``)
    plant : ``flightstack.plant_link.PlantLink`` (its gyro and accelerometer arrays, FRD, are bound
        into the measurement kernel)

    Attributes
    ----------
    ins : the INS (position/velocity NED m, m/s; attitude body to NED)
    meas : (MEAS_SIZE,) the tick's measurement vector (``flightstack.control.controller`` MEAS_*)
    fill_measurement : the bound ``fill_measurement`` kernel writing :attr:`meas`
    last_mocap_t : flight time of the newest mocap pose the INS took, s (None: none yet)
    esc_fallback : True while the rotor speeds come from the actuator model for want of ESC
        telemetry
    """

    def __init__(self, ins: Ins, plant):
        self.ins = ins
        self.meas = np.zeros(MEAS_SIZE)
        self.last_mocap_t = None
        self.esc_fallback = False
        self.fill_measurement = bound_kernel(fill_measurement, ins.q, ins.p, ins.v, plant.gyro, ins.gyro_bias,
                                             plant.accel, np.zeros(4), self.meas)

    def warm_up(self, dt_s: float, gravity: float) -> None:
        """Compile (or load from numba's cache) the INS and measurement kernels on a scratch INS
        (tick ``dt_s``, s; ``gravity``, m/s^2)."""
        scratch = Ins(self.ins.cfg, dt_s, gravity)
        scratch.propagate(0.0, np.zeros(3), np.array([0.0, 0.0, -gravity]))
        scratch.mocap(0.0, np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))
        scratch.mocap(0.0, np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))
        fill_measurement(scratch.q, scratch.p, scratch.v, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(4),
                         np.zeros(MEAS_SIZE))

    def mocap_fresh(self, t_s: float, timeout_s: float) -> bool:
        """Whether a mocap pose at most ``timeout_s`` old at flight time ``t_s`` (s) was taken."""
        return self.last_mocap_t is not None and t_s - self.last_mocap_t <= timeout_s

    def esc_lost(self, say) -> None:
        """ESC telemetry silent: the actuator model gives the rotor speeds (said as a WARNING)."""
        self.esc_fallback = True
        say(mavlink.MAV_SEVERITY_WARNING, "no ESC telemetry: actuator model for u0")

    def esc_back(self, say) -> None:
        """ESC telemetry fresh again (said as a NOTICE)."""
        self.esc_fallback = False
        say(mavlink.MAV_SEVERITY_NOTICE, "ESC telemetry back")


class LoopWatch:
    """How the loop's run ends, and how it kept time: the stop flag and its reason, the real-time
    stalls (passes of the loop more than ``failsafe.stall_s`` apart) and the period meter.

    Parameters
    ----------
    rate_hz : the loop rate, Hz (the period meter's nominal period)

    Attributes
    ----------
    running : False once the loop is to end at its next check
    stop_reason : why it ended ("end of flight", "signal SIG...", "plant silent for ... s")
    stalls : real time: ``{"t_s", "length_s"}`` (flight time and length, s) of the newest
        ``MAX_EVENTS`` stalls
    meter : ``flightstack.loop.PeriodMeter`` (real time: jitter, overruns, late ticks)
    """

    def __init__(self, rate_hz: float):
        self.running = True
        self.stop_reason = ""
        self.stalls: deque = deque(maxlen=MAX_EVENTS)
        self.meter = PeriodMeter(rate_hz)

    def stop(self, reason: str) -> None:
        """End the loop at its next check."""
        self.running = False
        self.stop_reason = reason

    def plant_silent(self, timeout_s: float) -> None:
        """No sample from the plant for ``timeout_s``, s: stop (said on stderr)."""
        self.stop(f"plant silent for {timeout_s:g} s")
        console(f"flightstack: {self.stop_reason}; stopping")

    def stalled(self, t_s: float, length_s: float, say) -> None:
        """Real time: the loop did not run for ``length_s``, s, at flight time ``t_s``, s (the process
        stopped, starved or swapped out): an event with its length (``say``), on stderr too."""
        self.stalls.append({"t_s": round(t_s, 6), "length_s": round(length_s, 6)})
        say(mavlink.MAV_SEVERITY_CRITICAL, f"STALL: loop stalled {length_s * 1e3:.0f} ms")
        console(f"flightstack: loop stalled for {length_s * 1e3:.0f} ms at t = {t_s:.3f} s")


class TickLog:
    """What the flight log gets from the loop: the tick's FCS record, the position target at
    ``POSITION_TARGET_RATE_HZ``, and whether the log's disk failed (said once).

    Attributes
    ----------
    record : the tick's ``FcsRecord`` (filled and logged every tick)
    next_target_s : flight time when POSITION_TARGET_LOCAL_NED is next logged, s
    logging_off : the flight log's disk failed (said once)
    """

    def __init__(self):
        self.record = FcsRecord()
        self.next_target_s = 0.0
        self.logging_off = False

    def check_disk(self, tlog, say) -> None:
        """If the flight log ``tlog`` (``TlogWriter``) failed, say it once (``say``, and stderr)."""
        if tlog.error and not self.logging_off:
            self.logging_off = True
            say(mavlink.MAV_SEVERITY_WARNING, "logging off: flight log write failed")
            console(f"flightstack: {tlog.error}; the flight goes on")
