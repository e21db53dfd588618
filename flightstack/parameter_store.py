"""The values in force of the flight stack's two parameter files, and their setters.

One place holds each value the running code reads, and nothing else keeps a copy:

- controller file values live in the controller's :class:`ControllerParams` (arrays written in
  place; scalars by replacing the tuple the controller step receives; the wash-out cut-off by
  recomputing the filter coefficients) and in the loaded controller file dict, so writing the file
  back (:meth:`ParameterStore.save`) gives the values in force;
- flight-stack settings live in the settings dict the stack reads every tick.

MAV_CMD_PREFLIGHT_STORAGE writes the files off the control path (:meth:`ParameterStore.save`):
the values are copied at once and a writer thread formats and writes them (formatting the YAML
alone takes longer than a tick).

A value is addressed as its file (``"controller"`` or ``"stack"``), its dotted key in that file
and, for an array, its index. The MAVLink parameter service (``flightstack.gcs.param_protocol``) and
MAV_CMD_PREFLIGHT_STORAGE (``flightstack.gcs.link``) use it.
"""
from __future__ import annotations

import copy
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

from flightstack.control.tunables import BY_KEY
from flightstack.estimation.washout import butterworth2_coefficients
from flightstack.schema import dump_yaml
from flightstack.runtime import write_text_atomic

__all__ = ["ParameterStore"]



class ParameterStore:
    """The values in force of one flight stack.

    Parameters
    ----------
    controller : the running ``FlightController`` (its ``params`` are the controller's values)
    controller_file : the loaded controller file dict (kept current)
    settings : the loaded flight-stack settings dict (the values in force)
    save_dir : folder :meth:`save` writes to
    """

    def __init__(self, controller, controller_file: dict, settings: dict, save_dir: str | Path):
        self.controller = controller
        self.controller_file = controller_file
        self.settings = settings
        self.save_dir = Path(save_dir)
        self._writer = None                     # the writer thread, started by the first save

    def _write(self, controller_file: dict, settings: dict) -> Path:
        path = self.save_dir / "controller_saved.yaml"
        write_text_atomic(path, dump_yaml(controller_file))
        write_text_atomic(self.save_dir / "flightstack_saved.yaml", dump_yaml(settings))
        return path

    def _section(self, file: str, key: str):
        node = self.controller_file if file == "controller" else self.settings
        *parents, leaf = key.split(".")
        for p in parents:
            node = node[p]
        return node, leaf

    def get(self, file: str, key: str, index: int | None = None) -> float:
        """The value in force (as MAVLink carries it: a float); a controller value where its
        step reads it (``flightstack.control.tunables``: the store of ``key``)."""
        sec, leaf = self._section(file, key)
        if file == "stack":
            return float(sec[leaf])
        t = BY_KEY[key]
        if t.store == "filter":
            return float(sec[leaf])
        value = getattr(self.controller.params, t.field)      # the controller's values are the truth
        if t.store == "array":
            return float(value[index])
        if t.store == "element":
            return float(value[t.element])
        return float(value)

    def set(self, file: str, key: str, index: int | None, value: float) -> None:
        """Write ``value`` where the running code reads it, and into the loaded file dict (no
        checks: the caller has validated it)."""
        sec, leaf = self._section(file, key)
        if file == "stack":                     # an integer setting stays an integer (its file reloads)
            sec[leaf] = int(value) if isinstance(sec[leaf], int) and not isinstance(sec[leaf], bool) else value
            return
        fc = self.controller
        P = fc.params
        t = BY_KEY[key]
        if t.store == "code":
            sec[leaf] = {code: name for name, code in t.codes.items()}[int(value)]
            fc.params = P._replace(**{t.field: int(value)})
        elif t.store == "scalar":
            sec[leaf] = value
            fc.params = P._replace(**{t.field: value})
        elif t.store == "filter":
            sec[leaf] = value
            P.filter_coef[:] = butterworth2_coefficients(value, 1.0 / P.dt)
        elif t.store == "element":
            sec[leaf] = value
            getattr(P, t.field)[t.element] = value
        else:                                   # an array gain: written in place
            arr = getattr(P, t.field)
            arr[index] = value
            sec[leaf] = arr.copy()

    def save(self) -> Future:
        """Write the parameter files with the values in force now: ``controller_saved.yaml`` and
        ``flightstack_saved.yaml`` in :attr:`save_dir` (each loads again with
        ``flightstack.config`` to the same values; each written whole, atomically). The values are
        copied here; the files are formatted and written by a writer thread, one save after the
        other. Returns the write's future: its result the controller file's path, or the
        OSError that stopped it."""
        if self._writer is None:
            self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="param-writer")
        return self._writer.submit(self._write, copy.deepcopy(self.controller_file), copy.deepcopy(self.settings))

    def close(self) -> None:
        """Finish the saves asked for, then stop the writer thread."""
        if self._writer is not None:
            self._writer.shutdown(wait=True)
            self._writer = None
