"""Whole-flight arrays a block of rows at a time: bounded temporaries on long logs, with the
numbers of the one-pass numpy expressions they replace.

A 2-hour 512 Hz log has 3.7 million ticks: one float64 copy of a 4-vector signal is 118 MB, and
an expression such as ``np.nanmean(np.diff(x.astype(float), axis=0) ** 2, axis=0)`` makes four of
them. Here the rows are taken :data:`BLOCK_ROWS` at a time (2 MB of float64 4-vectors):

- :func:`row_blocks`: the rows of an array, or those of a mask, in order;
- :func:`max_abs`, :func:`count_nonzero`: per column, exact in any order;
- :func:`sum_rows`: the sum over the rows of (n, k) arrays, k >= 2, continued from block to block
  in numpy's own order for ``np.sum(x, axis=0)`` of a C-ordered array (row after row: the running
  sum plus the next row), so bit for bit the one-pass sum (``tests/test_metrics.py`` checks it
  against numpy on random data). A single column numpy sums pairwise instead: :func:`sum_rows`
  does not take one.
"""
from __future__ import annotations

import numpy as np

__all__ = ["row_blocks", "max_abs", "count_nonzero", "sum_rows", "BLOCK_ROWS"]

BLOCK_ROWS = 1 << 16          #: rows a pass


def row_blocks(x: np.ndarray, rows: np.ndarray | None = None, block: int = BLOCK_ROWS):
    """The rows of ``x`` in order (those where the mask ``rows`` is true, default all), as
    arrays of at most ``block`` rows (views of ``x`` without a mask); empty blocks left out."""
    n = len(x)
    for a in range(0, n, block):
        part = x[a:a + block] if rows is None else x[a:a + block][rows[a:a + block]]
        if len(part):
            yield part


def max_abs(x: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray | None:
    """``np.abs(x[rows]).max(axis=0)`` (NaN propagates), a block at a time; None without a row."""
    best = None
    for part in row_blocks(x, rows):
        m = np.abs(part).max(axis=0)
        best = m if best is None else np.maximum(best, m)
    return best


def count_nonzero(x: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """``np.count_nonzero(x[rows], axis=0)``, a block at a time."""
    out = np.zeros(np.shape(x)[1:], np.int64)
    for part in row_blocks(x, rows):
        out += np.count_nonzero(part, axis=0)
    return out


def sum_rows(blocks) -> np.ndarray | None:
    """``np.sum(np.concatenate(blocks), axis=0)`` of float (m_j, k) blocks, k >= 2, bit for bit
    (module docstring): each block is summed after the running sum as its first row. None
    without a row."""
    acc = None
    for b in blocks:
        if b.ndim != 2 or b.shape[1] < 2:
            raise ValueError("sum_rows takes (m, k) blocks with k >= 2 (numpy sums one column pairwise)")
        if not len(b):
            continue
        acc = np.sum(np.ascontiguousarray(b), axis=0) if acc is None else np.sum(np.concatenate([acc[None, :], b]),
                                                                                 axis=0)
    return acc
