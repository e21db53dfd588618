# hummingbird: the Sec. 4 case hummingbird_sim_nofault.yaml (same commands, gusts, I_bar = 0.7 I, physics
# aerodynamics) at the flight stack's loop rate, 512 Hz (the stack refuses another: sitl fly --mavlink
# hummingbird_sim_nofault stops with "key 'scenario.control_rate_hz': expected the flight stack's loop rate"),
# with the airframe's own controller file. Only the two rates and the controller differ; as mav_check.yaml
# is to sim_fault50.yaml for the Bebop 2. Flown in both transports:
#   sitl fly hummingbird_mav_nofault
#   sitl fly --mavlink hummingbird_mav_nofault --gcs HOST:PORT
scenario:
  description: "AscTec Hummingbird: Sec. 4 no-fault case at the stack's 512 Hz, for sitl fly --mavlink"
  duration_s: 12.0
  control_rate_hz: 512.0          # the flight stack's loop (Paparazzi PERIODIC_FREQUENCY); Sec. 4 has 500
  plant_rate_hz: 2048.0           # RK4, 4 steps per control tick
  seed: 1
airframe: hummingbird
plant:
  aerodynamics: physics   # RotorPy's model family with the airframe's aero_physics
controller: indi_smc_hummingbird   # the airframe's tuned K_s
model_uncertainty:
  inertia_scale: 0.7              # paper Sec. 4: I_bar = 70 % of I_v
commands:
  height_m: 1.0                   # paper Sec. 4: h_c = 1 m, from h(0) = 0 on the ground
  doublets:                       # phase-shifted sigmoid doublets, one set before, one after t = 5 s
    - {axis: roll,  amplitude_deg: 10.0, start_s: 1.0, half_period_s: 1.5, transition_s: 0.1}
    - {axis: pitch, amplitude_deg: 10.0, start_s: 1.5, half_period_s: 1.5, transition_s: 0.1}
    - {axis: yaw,   amplitude_deg: 10.0, start_s: 2.0, half_period_s: 1.5, transition_s: 0.1}
    - {axis: roll,  amplitude_deg: 10.0, start_s: 6.0, half_period_s: 1.5, transition_s: 0.1}
    - {axis: pitch, amplitude_deg: 10.0, start_s: 6.5, half_period_s: 1.5, transition_s: 0.1}
    - {axis: yaw,   amplitude_deg: 10.0, start_s: 7.0, half_period_s: 1.5, transition_s: 0.1}
wind:
  gusts:                          # paper Fig. 3: 1-cos gusts along inertial x and y, 3 m/s peak
    - {axis: x, peak_m_s: 3.0, start_s: 2.0, length_s: 3.0}
    - {axis: y, peak_m_s: 3.0, start_s: 6.0, length_s: 3.0}
faults: []
metrics:
  post_fault_from_s: 5.0        # same window as the fault cases, for comparison
  sliding_band_factor: 3.0
