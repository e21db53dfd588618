"""flightlab: the Python API of the INDI-SMC/SMDO flight stack and its Bebop 2 simulator.

Fly, study, tune, run campaigns and analyse flights and tlogs from Python (a notebook, a script)
with the same code the command lines ``sitl`` and ``fsa`` run::

    import flightlab as fl

    a = fl.fly("sim_fault50")                                   # in process, 12 s simulated
    b = fl.fly("sim_fault50", controller_overrides={"inner_loop": {"k_s": [4.0, 4.0, 1.0, 1.0]}})
    a.metrics["sliding_lost_s"], b.metrics["sliding_lost_s"]    # s off the band per channel
    ax = a.history["s_q"].plot(label="K_s,q = 2")               # DataFrame indexed by t_s
    b.history["s_q"].plot(ax=ax, label="K_s,q = 4", legend=True)

Where it lives: this package is the top layer (the import-linter contract in ``pyproject.toml``:
``flightlab`` above ``sitl`` above ``tools`` above ``flightstack``). It holds no implementation,
only the one namespace a user imports; the functions live in the layer they belong to
(``sitl.api``: flying, studies, campaigns, the gains search; ``tools.flight``: the flight object
and the analysis), so that the command lines, which are inside those layers, call the same
functions.

Errors: every user mistake raises one documented exception with the file or key in its message:
:class:`ParamError` (an unknown scenario, controller, study or campaign; a refused override or
``ks``; a bad file), :class:`TlogError` (a missing file or one that is not a tlog; a damaged or
truncated tlog is read with a :class:`FlightLogWarning`).

Importing ``flightlab`` compiles no kernel and opens no socket: the numba kernels compile (or load
from their cache) on the first flight; :mod:`flightlab.kernels` holds the controller's kernels for
a simulator of one's own.
"""
from __future__ import annotations

from flightstack.mavlink.tlog import TlogError
from flightstack.schema import ParamError
from sitl.api import (Campaign, Study, bound, campaign, campaign_results, claims, fly, load_controller,
                      load_scenario, merge_overrides, save, study, tune)
from tools.flight import Flight, FlightLogWarning, SIGNAL_UNITS, analyze, compare, gains, load_history, read_tlog

__all__ = [
    # flying and its configuration
    "fly", "load_scenario", "load_controller", "merge_overrides", "save", "Flight", "load_history",
    # many flights
    "study", "Study", "campaign", "campaign_results", "Campaign", "tune", "claims", "bound",
    # analysis (a simulated flight or a tlog)
    "read_tlog", "analyze", "compare", "gains", "SIGNAL_UNITS",
    # errors
    "ParamError", "TlogError", "FlightLogWarning",
]
