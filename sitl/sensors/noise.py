"""White noise for the sensor models, drawn in blocks."""
from __future__ import annotations

import numpy as np

__all__ = ["NormalBlocks"]


class NormalBlocks:
    """Unit normal draws, ``width`` per sample, from ``rng``, drawn ``block`` samples at a time:
    the same stream as one draw of ``width`` per sample, at a fraction of the cost."""

    def __init__(self, rng: np.random.Generator, width: int, block: int):
        self.rng, self.width, self.block = rng, width, block
        self._rows = np.zeros((0, width))
        self._i = 0

    def prepare(self) -> None:
        """Draw the next block now if this one is used up: a loop calls it where time is not
        critical, so that no sample waits for a block."""
        if self._i >= self._rows.shape[0]:
            self._rows = self.rng.standard_normal((self.block, self.width))
            self._i = 0

    def next(self) -> np.ndarray:
        """The draws of the next sample, (width,) (a view: read it before the next call)."""
        i = self._i
        if i >= self._rows.shape[0]:       # prepare() was not called in time
            self.prepare()
            i = 0
        self._i = i + 1
        return self._rows[i]
