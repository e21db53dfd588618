"""The parameter-file parts the post-flight analysis owns, and its view of a scenario file.

A scenario file has three readers: the autopilot (its sections,
``flightstack.schema.SCENARIO_AUTOPILOT_SCHEMA``), the simulated world (``sitl.schemas``, which
composes the whole scenario schema) and the analysis. The analysis reads the control rate and the
airframe (the autopilot's parts) and the two sections defined here: ``faults``, the scripted rotor
faults (the world applies them; the post-fault window starts at the first), and ``metrics``, what
a flight is judged by (the post-fault window, the sliding band, the crash criteria). They are
defined on the analysis's side because the analysis may not import the simulator, which composes
them. Also here: the study's sliding-held criterion, which the analysis applies.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from flightstack.config import Scenario, airframe_path, load_airframe
from flightstack.schema import SCENARIO_AUTOPILOT_SCHEMA, Array, Float, Int, ListOf, load, resolve

__all__ = ["FAULTS_SCHEMA", "METRICS_SCHEMA", "SLIDING_HELD_MAX_LOST_S", "SCENARIO_ANALYSIS_SCHEMA",
           "JudgedScenario", "load_scenario"]

_FAULT = {
    "rotor": Int(1, 4, doc="rotor number (1 front-left, 2 front-right, 3 rear-right, 4 rear-left)"),
    "effectiveness": Float(0.0, 1.0, doc="mu_i: thrust and torque scale from time_s on"),
    "time_s": Float(0.0, 1e5, "s", "fault time t_f"),
}
FAULTS_SCHEMA = ListOf(_FAULT, default=[])
METRICS_SCHEMA = {
    "post_fault_from_s": Float(0.0, 1e5, "s", "start of the post-fault window (default: first fault)", default=None),
    "sliding_band_factor": Float(0.1, 1e3, "", "|s_i| band = factor x K_s,i x control period", default=3.0),
    "sliding_band_sensitivity": Array((3,), 0.1, 1e3, "", "band factors the time off the band is also measured "
                                      "with (metrics sliding_lost_s_by_band)", default=np.array([3.0, 10.0, 30.0])),
    "crash_tilt_deg": Float(1.0, 180.0, "deg", default=80.0),
    "crash_height_error_m": Float(0.1, 1e4, "m", default=5.0),
    "crash_touchdown_speed_m_s": Float(0.01, 100.0, "m/s", "ground contact faster than this is a crash", default=1.0),
}
SLIDING_HELD_MAX_LOST_S = Float(0.0, 1e4, "s", "sliding counts as held if no channel is off its band longer",
                                default=0.1)

SCENARIO_ANALYSIS_SCHEMA = {
    "scenario": SCENARIO_AUTOPILOT_SCHEMA["scenario"],
    "airframe": SCENARIO_AUTOPILOT_SCHEMA["airframe"],
    "faults": FAULTS_SCHEMA,
    "metrics": METRICS_SCHEMA,
}


class JudgedScenario(Scenario):
    """A scenario with its ``faults`` and ``metrics`` sections (the analysis's and the world's
    views of a scenario file)."""

    @property
    def fault_time_s(self) -> float | None:
        """Start of the post-fault window, s: the metrics override, else the first fault."""
        m = self.data["metrics"]["post_fault_from_s"]
        if m is not None:
            return m
        faults = self.data["faults"]
        return min(f["time_s"] for f in faults) if faults else None


def load_scenario(name_or_path: str | Path) -> JudgedScenario:
    """The analysis's sections of a scenario (a path, or a name in ``params/scenarios``),
    validated, and its airframe; the other sections are not read."""
    path = resolve(name_or_path, "scenarios")
    data = load(path, SCENARIO_ANALYSIS_SCHEMA, shared=("scenario",))
    return JudgedScenario(name=path.stem, path=path, data=data, airframe=load_airframe(airframe_path(data["airframe"], path)))
