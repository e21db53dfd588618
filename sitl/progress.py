"""A flight's progress, shared by the plant process and the process that launched it.

One 16-byte file that both map into memory (so the plant's per-tick write is a memory store, not
a system call):

- offset 0, int64: the simulated time (us) of the tick the plant is flying, written by the plant
  at the start of every tick; -1 until the first tick;
- offset 8, int64: how far a *paced* lockstep plant may fly (us): it starts no tick later than
  this, and waits until the launcher moves it on. A test that drives a flight from outside
  (a ground station reacting to telemetry, a signal sent at a moment of the flight) paces it so
  that the flight never runs more than a set amount of simulated time ahead of the test's last
  look, however fast the machine or slow the test.
"""
from __future__ import annotations

import mmap
import os

import numpy as np

__all__ = ["ProgressFile", "SIM_US", "ALLOWED_US"]

_SIZE = 16
#: the file's two int64 values (module docstring)
SIM_US, ALLOWED_US = 0, 1


class ProgressFile:
    """The progress file at ``path``; ``create`` makes it (not started, nothing allowed yet)."""

    def __init__(self, path, create: bool = False):
        self.path = os.fspath(path)
        if create:
            with open(self.path, "wb") as f:
                f.write(np.array([-1, 0], dtype="<i8").tobytes())
        fd = os.open(self.path, os.O_RDWR)
        try:
            self._map = mmap.mmap(fd, _SIZE)
        finally:
            os.close(fd)
        self.values = np.ndarray((2,), dtype="<i8", buffer=self._map)   # SIM_US, ALLOWED_US

    @property
    def sim_s(self) -> float:
        """The simulated time of the tick being flown, s (-1e-6 before the first tick)."""
        return float(self.values[SIM_US]) * 1e-6

    def allow(self, t_s: float) -> None:
        """Let a paced plant fly up to simulated time ``t_s`` (never back)."""
        self.values[ALLOWED_US] = max(int(self.values[ALLOWED_US]), int(round(t_s * 1e6)))

    def close(self) -> None:
        self.values = None
        self._map.close()
