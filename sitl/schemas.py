"""The simulated world's parameter files: its sections of a scenario, the whole scenario schema,
the sensors and the studies (machinery: ``flightstack.schema``).

A scenario file has three readers. The whole schema, :data:`SCENARIO_SCHEMA`, is composed here
from the autopilot's sections (``flightstack.schema.SCENARIO_AUTOPILOT_SCHEMA``: the run's
duration and control rate, airframe, controller, stack, model uncertainty, commands), the
analysis's (``tools.schemas``: faults, metrics) and the world's below (plant rate, seed, initial
height, sensors, what the plant models, wind); the plant and ``sitl fly`` validate the whole file
with it.
"""
from __future__ import annotations

import numpy as np

from flightstack.schema import SCENARIO_AUTOPILOT_SCHEMA, Array, Bool, Float, Int, ListOf, Str
from sitl.sensors.suite import OPTIONAL_SENSORS
from tools.schemas import FAULTS_SCHEMA, METRICS_SCHEMA, SLIDING_HELD_MAX_LOST_S

__all__ = ["SCENARIO_SCHEMA", "SENSORS_SCHEMA", "STUDY_SCHEMA"]

_AUTOPILOT = SCENARIO_AUTOPILOT_SCHEMA
_GUST = {
    "axis": Str(("x", "y", "z"), "NED axis"),
    "peak_m_s": Float(-50.0, 50.0, "m/s"),
    "start_s": Float(0.0, 1e5, "s"),
    "length_s": Float(1e-3, 1e3, "s", "duration of the 1-cos gust"),
}
SCENARIO_SCHEMA = {
    "scenario": {
        **_AUTOPILOT["scenario"],
        "plant_rate_hz": Float(1000.0, 100000.0, "Hz", "integration rate (RK4); a multiple of the control rate"),
        "seed": Int(0, 2**31 - 1, default=0),
        "initial_height_m": Float(0.0, 1000.0, "m", "0: start resting on the ground; > 0: start in trimmed hover at this height", default=0.0),
    },
    "airframe": _AUTOPILOT["airframe"],
    "controller": _AUTOPILOT["controller"],
    "sensors": Str(doc="sensor and link emulation in params/sensors (MAVLink runs)", default="ideal"),
    "stack": _AUTOPILOT["stack"],
    "model_uncertainty": _AUTOPILOT["model_uncertainty"],
    "commands": _AUTOPILOT["commands"],
    "plant": {          # what the plant models (sitl.vehicle); the defaults are the identified Bebop 2
        "aerodynamics": Str(("identified", "hover", "physics"),
                            "identified: the Sun & de Visser model (the airframe's aero_model); hover: the controllers' "
                            "simplified model (Eq. 34: T_i = mu_i k w_i^2, |N_i| = mu_i lambda w_i^2 with the airframe's "
                            "simple_model, no other aerodynamic force or moment); physics: hover plus RotorPy's rotor "
                            "drag, induced inflow, translational lift, flapping moment and frame drag (the airframe's "
                            "aero_physics, sitl.aero_physics)", default="identified"),
        "rotor_inplane_moments": Bool("the identified model's rotor in-plane moments L_i, M_i (k6, k7 terms)",
                                      default=True),
        "gyroscopic_moment": Bool("the rotors' gyroscopic moment -Omega x h_r", default=True),
        "spin_up_torque": Bool("the rotors' spin-up torque -Izz_r sum(s_i dw_i/dt)", default=True),
    },
    "wind": {
        "constant_ned_m_s": Array((3,), -50.0, 50.0, "m/s", default=np.zeros(3)),
        "gusts": ListOf(_GUST, default=[]),
        "dryden": {
            "enabled": Bool(default=False),
            "sigma_m_s": Array((3,), 0.0, 20.0, "m/s", "turbulence intensities u, v, w", default=np.array([1.0, 1.0, 0.5])),
            "length_m": Array((3,), 1.0, 1e4, "m", "scale lengths L_u, L_v, L_w", default=np.array([200.0, 200.0, 50.0])),
            "reference_speed_m_s": Float(0.1, 100.0, "m/s", "speed that turns spatial into temporal frequency", default=5.0),
        },
    },
    "faults": FAULTS_SCHEMA,
    "metrics": METRICS_SCHEMA,
    # where NED's origin is on the earth: the home of PX4's simulator API (sitl.px4_api: GPS,
    # barometer, magnetometer, HIL_STATE_QUATERNION); the default is the TU Delft CyberZoo
    "home": {
        "lat_deg": Float(-90.0, 90.0, "deg", "latitude of the NED origin", default=51.99),
        "lon_deg": Float(-180.0, 180.0, "deg", "longitude of the NED origin", default=4.377),
        "alt_m": Float(-500.0, 9000.0, "m", "altitude of the NED origin (the floor) above mean sea level",
                       default=0.0),
    },
}

_STUDY_RUN = {
    "scenario": Str(doc="scenario name or path"),
    "controller": Str(doc="controller name or path"),
    "ks": Array((4,), 0.0, 1e4, doc="K_s override", default=None),
    "angular_acceleration": Str(("washout", "ideal", "washout_unsynchronised"),
                                "override of estimation.angular_acceleration", default=None),
    "transport": Str(("inprocess", "mavlink"), "in one process, or plant and stack as two MAVLink processes", default="inprocess"),
    "sensors": Str(doc="sensors name or path for MAVLink runs (default: the scenario's)", default=None),
    "mocap_loss": Float(0.0, 1.0, "", "override of wifi.loss (MAVLink runs)", default=None),
    "mocap_burst_s": Float(0.0, 100.0, "s", "override of wifi.burst_mean_s (MAVLink runs)", default=None),
    "mocap_burst_gap_s": Float(0.001, 1e5, "s", "override of wifi.burst_gap_mean_s (MAVLink runs)", default=None),
    "washout_cutoff_hz": Float(0.1, 200.0, "Hz", "override of estimation.washout_cutoff_hz", default=None),
    "label": Str(default=""),
}
_PAPER_GAIN = {
    "name": Str(doc="the name the claims read it by (sitl.study)"),
    "scenario": Str(doc="the case it is the paper's gain for (none: every case)", default=None),
    "ks": Array((4,), 0.0, 1e4, "rad/s^2 | m/s^2", "K_s, channels p, q, r, T/m"),
}
STUDY_SCHEMA = {
    "study": {
        "description": Str(default=""),
        "sliding_held_max_lost_s": SLIDING_HELD_MAX_LOST_S,
        "claims": Str(("sec4", "sec5", "none"), "which of the paper's claims to check", default="sec4"),
    },
    # the paper's gains, written once in the study file that flies them: its claims read them
    # (sitl.study.paper_gains), its runs name them (YAML aliases)
    "paper_gains": ListOf(_PAPER_GAIN, default=[]),
    "runs": ListOf(_STUDY_RUN),
}

SENSORS_SCHEMA = {
    "sensors": {"description": Str(default="")},
    "imu": {
        "gyro_noise_density": Float(0.0, 1.0, "rad/s/sqrt(Hz)", "white noise density (MPU-6050: 0.005 deg/s/sqrt(Hz))"),
        "gyro_bias_sigma": Float(0.0, 1.0, "rad/s", "std of the constant bias drawn at start"),
        "gyro_bias_walk": Float(0.0, 1.0, "rad/s/sqrt(s)", "bias random walk"),
        "gyro_range": Float(0.1, 100.0, "rad/s", "full scale (MPU-6050 1000 deg/s = 17.45 rad/s)"),
        "accel_noise_density": Float(0.0, 10.0, "m/s^2/sqrt(Hz)", "white noise density (400 ug/sqrt(Hz))"),
        "accel_bias_sigma": Float(0.0, 10.0, "m/s^2", "std of the constant bias drawn at start"),
        "accel_bias_walk": Float(0.0, 10.0, "m/s^2/sqrt(s)", "bias random walk"),
        "accel_range": Float(1.0, 1000.0, "m/s^2", "full scale (8 g)"),
        "bandwidth_hz": Float(1.0, 10000.0, "Hz", "noise bandwidth of one sample (DLPF)"),
        "quantization_bits": Int(0, 32, doc="ADC bits over +-range; 0 = no quantization"),
    },
    "mocap": {
        "rate_hz": Float(1.0, 10000.0, "Hz", "OptiTrack frame rate (paper: 120 Hz)"),
        "latency_s": Float(0.0, 1.0, "s", "camera + NatNet latency before the radio (5.6 + 0.2 ms)"),
        "position_noise_m": Float(0.0, 1.0, "m"),
        "attitude_noise_rad": Float(0.0, 1.0, "rad"),
    },
    "wifi": {
        "latency_s": Float(0.0, 1.0, "s", "base one-way latency"),
        "jitter_s": Float(0.0, 1.0, "s", "mean of the exponential extra delay"),
        "loss": Float(0.0, 1.0, "", "independent loss probability per packet"),
        "burst_mean_s": Float(0.0, 100.0, "s", "mean duration of a loss burst (0: no bursts)"),
        "burst_gap_mean_s": Float(0.001, 1e5, "s", "mean time between bursts"),
        "reorder": Float(0.0, 1.0, "", "probability that a packet is held back one frame period"),
        "outages": ListOf({"start_s": Float(0.0, 1e5, "s"), "end_s": Float(0.0, 1e5, "s")},
                          "windows in which every packet is lost", default=[]),
    },
    "esc": {
        "rate_hz": Float(0.0, 10000.0, "Hz", "ESC_STATUS rate (0: no telemetry)"),
        "delay_s": Float(0.0, 1.0, "s"),
        "noise_rel": Float(0.0, 1.0, "", "relative white noise of the rotor speed"),
        "command_timeout_s": Float(0.001, 10.0, "s",
                                   "real time: the ESCs' lost-command timeout; no HIL_ACTUATOR_CONTROLS for this long "
                                   "after the stream began sends every rotor to idle (docs/reliability.md)",
                                   default=0.1),
        "stop_after_s": Float(0.1, 60.0, "s",
                              "the plant stops when the flight stack has been silent this long (both modes)",
                              default=5.0),
    },
    # the sensors a file may switch on, each section its model's schema (sitl.sensors.suite)
    **{name: model.SCHEMA for name, model in OPTIONAL_SENSORS.items()},
}
