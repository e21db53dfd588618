# AscTec Hummingbird: the paper's Sec. 4 case sim_nofault (same commands, gusts, I_bar = 0.7 I and fault) on
# this airframe with the physics-based aerodynamics. Made from sim_nofault.yaml: only the airframe
# and plant.aerodynamics differ.
# Paper Sec. 4 simulation: model uncertainty (I_bar = 0.7 I), "1-cos" gusts, no fault.
scenario:
  description: "AscTec Hummingbird: Sec. 4 simulation, no fault"
  duration_s: 12.0
  control_rate_hz: 500.0          # paper Sec. 4
  plant_rate_hz: 2000.0           # RK4 step 0.5 ms, 4 steps per control tick
  seed: 1
airframe: hummingbird
plant:
  aerodynamics: physics   # RotorPy's model family with the airframe's aero_physics
controller: indi_smc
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
