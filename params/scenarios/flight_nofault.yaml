# Paper Sec. 5 flight test: 512 Hz Paparazzi loop, MPU-6050, OptiTrack 120 Hz over Wi-Fi; four intact rotors.
scenario:
  description: "Sec. 5 flight test, four intact rotors"
  duration_s: 12.0
  control_rate_hz: 512.0          # Paparazzi PERIODIC_FREQUENCY
  plant_rate_hz: 2048.0
  seed: 1
  initial_height_m: 1.0           # the manoeuvre starts from hover, as in Figs. 13 and 16
airframe: bebop2
controller: flight_indi_smc
sensors: bebop2_flight
stack: default
model_uncertainty:
  inertia_scale: 1.0              # flight: the estimated inertia; mismatch from aerodynamics and G_m
commands:
  height_m: 1.0
  doublets:                       # a filtered doublet on pitch as in Fig. 13
    - {axis: pitch, amplitude_deg: 10.0, start_s: 2.0, half_period_s: 2.0, transition_s: 0.15}
wind:
  gusts: []                       # indoor flight
faults: []
metrics:
  post_fault_from_s: 1.0          # the manoeuvre window
  crash_touchdown_speed_m_s: 2.0  # a landing at the failsafe descent rate (1.5 m/s) is not a crash
