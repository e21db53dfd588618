# A short MAVLink check flight: Sec. 4 conditions at the flight stack's 512 Hz, ideal sensors.
scenario:
  description: "bridge check: sim_fault50 conditions, 512 Hz, ideal sensors and link"
  duration_s: 8.0
  control_rate_hz: 512.0
  plant_rate_hz: 2048.0
  seed: 1
airframe: bebop2
controller: indi_smc
sensors: ideal
stack: default
model_uncertainty:
  inertia_scale: 0.7
commands:
  height_m: 1.0
  doublets:
    - {axis: roll,  amplitude_deg: 10.0, start_s: 1.0, half_period_s: 1.5, transition_s: 0.1}
    - {axis: pitch, amplitude_deg: 10.0, start_s: 1.5, half_period_s: 1.5, transition_s: 0.1}
    - {axis: yaw,   amplitude_deg: 10.0, start_s: 2.0, half_period_s: 1.5, transition_s: 0.1}
wind:
  gusts:
    - {axis: x, peak_m_s: 3.0, start_s: 2.0, length_s: 3.0}
faults:
  - {rotor: 3, effectiveness: 0.5, time_s: 5.0}
