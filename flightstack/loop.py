"""The fixed-rate loop: periodic tasks at declared rates, and the two clocks behind one API.

Paparazzi-like: a base rate (``PERIODIC_FREQUENCY``, 512 Hz) and tasks whose rates divide it;
tick ``k`` runs every task with ``k % (base / rate) == 0`` in declaration order.
:class:`LockstepClock` takes its time from HIL_SENSOR (the plant owns time);
:class:`WallClock` schedules ticks on ``time.perf_counter`` and measures period jitter,
overruns (a tick's work longer than its period) and missed deadlines (a tick started a whole
period late). Both meters keep a :class:`DurationHistogram`, not a list per tick: their memory
does not grow with the length of the flight.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Task", "Scheduler", "LockstepClock", "WallClock", "PeriodMeter", "DurationHistogram", "SPIN_BEFORE_S"]

#: how long before a due time a real-time loop stops sleeping and polls (the operating system's
#: wake-up from a sleep is late by up to about this much)
SPIN_BEFORE_S = 1e-3


class DurationHistogram:
    """Counts of durations (us) in bins of 1 us up to :attr:`LINEAR_US`, then 1 % wide (to
    :attr:`TOP_US`, the last bin holding everything longer): percentiles to within a bin, the
    largest value exact, fixed memory (about 2,400 counters) however long the flight."""

    LINEAR_US = 1000.0
    GROWTH = 1.01
    TOP_US = 1e9

    def __init__(self):
        self._log_g = math.log(self.GROWTH)
        n_log = int(math.ceil(math.log(self.TOP_US / self.LINEAR_US) / self._log_g))
        self.counts = np.zeros(int(self.LINEAR_US) + n_log + 1, dtype=np.int64)
        self.n = 0
        self.max_us = 0.0

    def _bin(self, us: float) -> int:
        if us < self.LINEAR_US:
            return int(us) if us > 0.0 else 0
        return min(int(self.LINEAR_US) + int(math.log(us / self.LINEAR_US) / self._log_g), len(self.counts) - 1)

    def _lower_us(self, b: int) -> float:
        if b < self.LINEAR_US:
            return float(b)
        return self.LINEAR_US * self.GROWTH ** (b - int(self.LINEAR_US))

    def add(self, us: float) -> None:
        self.counts[self._bin(us)] += 1
        self.n += 1
        if us > self.max_us:
            self.max_us = us

    def percentile(self, q: float) -> float | None:
        """The ``q``-th percentile (0..100), us: the middle of its bin (at most the largest
        value); None before the first value."""
        if self.n == 0:
            return None
        if q >= 100.0:
            return float(self.max_us)
        b = int(np.searchsorted(np.cumsum(self.counts), q / 100.0 * self.n, side="left"))
        b = min(b, len(self.counts) - 1)
        return min(0.5 * (self._lower_us(b) + self._lower_us(b + 1)), self.max_us)


@dataclass
class Task:
    name: str
    rate_hz: float
    fn: object
    divider: int = 1


@dataclass
class Scheduler:
    """Periodic tasks at declared rates on a base rate."""

    base_rate_hz: float
    tasks: list = field(default_factory=list)
    tick: int = 0

    def add(self, name: str, rate_hz: float, fn) -> None:
        div = self.base_rate_hz / rate_hz
        if rate_hz <= 0 or abs(div - round(div)) > 1e-9:
            raise ValueError(f"task {name!r}: rate {rate_hz} Hz must divide the base rate {self.base_rate_hz} Hz")
        self.tasks.append(Task(name, rate_hz, fn, int(round(div))))

    def run_tick(self, t_s: float) -> None:
        for task in self.tasks:
            if self.tick % task.divider == 0:
                task.fn(t_s)
        self.tick += 1


class LockstepClock:
    """Time set by the plant (HIL_SENSOR ``time_usec``)."""

    def __init__(self, epoch_unix_s: float):
        self.epoch_us = int(round(epoch_unix_s * 1e6))
        self.t_us = 0

    def set(self, t_us: int) -> None:
        self.t_us = int(t_us)

    def now_s(self) -> float:
        return self.t_us * 1e-6

    def stamp_us(self) -> int:
        """Log stamp: a fixed epoch plus simulated time, so lockstep logs are reproducible."""
        return self.epoch_us + self.t_us


class WallClock:
    """Wall-clock tick scheduling with jitter statistics."""

    def __init__(self, rate_hz: float, spin_s: float = SPIN_BEFORE_S):
        self.period = 1.0 / rate_hz
        self.spin = spin_s
        self.t0 = None
        self.k = 0
        self.late_us = DurationHistogram()   # lateness of every tick start but the first
        self.overruns = 0
        self.missed = 0
        self._work_start = None

    def stamp_us(self) -> int:
        return int(time.time() * 1e6)

    def now_s(self) -> float:
        return 0.0 if self.t0 is None else time.perf_counter() - self.t0

    def wait_next(self) -> float:
        """Sleep until the next tick; return its scheduled time (s since start)."""
        now = time.perf_counter()
        if self.t0 is None:
            self.t0 = now
        else:
            if self._work_start is not None and now - self._work_start > self.period:
                self.overruns += 1
            self.k += 1
        target = self.t0 + self.k * self.period
        if now > target + self.period:          # a whole period late: deadline missed, skip ahead
            self.missed += 1
            self.k = int((now - self.t0) / self.period)
            target = self.t0 + self.k * self.period
        while True:
            now = time.perf_counter()
            rest = target - now
            if rest <= 0:
                break
            if rest > self.spin:
                time.sleep(rest - self.spin)
            else:
                os.sched_yield()      # polling, but kernel work queued on this CPU (the network's) runs
        if self._work_start is not None:
            self.late_us.add((now - target) * 1e6)
        self._work_start = now
        return self.k * self.period

    def jitter_us(self) -> dict:
        """Lateness of tick starts against the schedule: p50, p99, max (us)."""
        h = self.late_us
        if h.n == 0:
            return {"p50": None, "p99": None, "max": None, "ticks": 0}
        return {"p50": h.percentile(50), "p99": h.percentile(99), "max": float(h.max_us), "ticks": int(h.n)}


class PeriodMeter:
    """Period jitter and deadlines of a loop driven by external events (the IMU in real time).

    ``start()`` at the beginning and ``end()`` at the end of every tick. Jitter is the deviation
    of the interval between tick starts from the nominal period; a tick whose work outlasts the
    period is an overrun; an interval longer than 1.5 periods is counted as a late tick
    (``missed_deadlines`` in :meth:`stats`; the flight stack also counts samples it skipped).
    """

    def __init__(self, rate_hz: float):
        self.period = 1.0 / rate_hz
        self.deviation_us = DurationHistogram()   # |interval - period| of every interval
        self.ticks = 0
        self.late = 0                             # intervals longer than 1.5 periods
        self.overruns = 0
        self._t = None

    def start(self) -> float:
        t = time.perf_counter()
        if self._t is not None:
            interval = t - self._t
            self.deviation_us.add(abs(interval - self.period) * 1e6)
            if interval > 1.5 * self.period:
                self.late += 1
        self._t = t
        self.ticks += 1
        return t

    def end(self) -> None:
        if self._t is not None and time.perf_counter() - self._t > self.period:
            self.overruns += 1

    def stats(self) -> dict:
        h = self.deviation_us
        if h.n == 0:
            return {"p50": None, "p99": None, "max": None, "ticks": 0, "missed_deadlines": 0}
        return {"p50": h.percentile(50), "p99": h.percentile(99), "max": float(h.max_us), "ticks": self.ticks,
                "missed_deadlines": self.late}
