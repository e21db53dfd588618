"""Time histories: one schema for the in-process runner and (later) for tlogs.

A :class:`History` is a mapping of named arrays, one row per control tick, plus metadata.
Saved as ``history.npz`` (``numpy.load``-able; every array under its name, the metadata as
JSON text under ``meta_json``). Field names carry their units (``_rad``, ``_m_s``); the
controller fields are those of ``flightstack.control.controller.OUTPUT_FIELDS``.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["History", "save_history", "load_history"]


@dataclass
class History:
    """Named time histories ``data`` (arrays with a first axis of ticks) and ``meta``."""

    data: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    @property
    def t(self) -> np.ndarray:
        return self.data["t_s"]


def save_history(path: str | Path, hist: History) -> Path:
    """Write ``hist`` to ``path`` (.npz)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:                 # write aside, then rename: never a half file
        np.savez_compressed(f, meta_json=np.array(json.dumps(hist.meta)), **hist.data)
    os.replace(tmp, path)
    return path


def load_history(path: str | Path) -> History:
    """Read a history written by :func:`save_history`."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta_json"]))
        data = {k: z[k] for k in z.files if k != "meta_json"}
    return History(data=data, meta=meta)
