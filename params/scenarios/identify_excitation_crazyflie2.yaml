# Per-axis excitation for `fsa identify` (control effectiveness from a log, Smeur et al. 2016):
# in hover at 1 m, a climb of 0.5 m (collective), then fast roll, pitch and yaw doublets one axis at
# a time, twice. Flown over MAVLink so that the log is the stack's tlog:
#   sitl fly --mavlink identify_excitation_crazyflie2 --gcs none --out runs/identify_crazyflie2
#   fsa identify runs/identify_crazyflie2/flightstack.tlog
scenario:
  description: "per-axis excitation for fsa identify (Crazyflie 2.0, physics aerodynamics)"
  duration_s: 8.0
  control_rate_hz: 512.0
  plant_rate_hz: 2048.0
  seed: 1
  initial_height_m: 1.0
airframe: crazyflie2
plant:
  aerodynamics: physics
controller: indi_smc
sensors: ideal
stack: default
model_uncertainty:
  inertia_scale: 1.0
commands:
  height_m: 1.5
  doublets:
    - {axis: roll,  amplitude_deg: 8.0,  start_s: 1.0, half_period_s: 0.3, transition_s: 0.03}
    - {axis: pitch, amplitude_deg: 8.0,  start_s: 2.0, half_period_s: 0.3, transition_s: 0.03}
    - {axis: yaw,   amplitude_deg: 15.0, start_s: 3.0, half_period_s: 0.3, transition_s: 0.03}
    - {axis: roll,  amplitude_deg: -8.0, start_s: 4.5, half_period_s: 0.3, transition_s: 0.03}
    - {axis: pitch, amplitude_deg: -8.0, start_s: 5.5, half_period_s: 0.3, transition_s: 0.03}
    - {axis: yaw,   amplitude_deg: -15.0, start_s: 6.5, half_period_s: 0.3, transition_s: 0.03}
wind:
  gusts: []
faults: []
metrics:
  post_fault_from_s: 4.0
  sliding_band_factor: 3.0
