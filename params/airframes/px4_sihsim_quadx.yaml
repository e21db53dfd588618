# PX4's SIH quad-X preset (airframe 10040_sihsim_quadx, 1 kg), as RotorPy 3.0.0 gives it:
# rotorpy/vehicles/px4_sihsim_quadx_params.py ("aligned with PX4 SIH parameters": SIH_MASS,
# SIH_IXX, SIH_IYY, SIH_IZZ, SIH_T_TAU; k_eta = SIH_T_MAX / w_max^2, k_m = SIH_Q_MAX / w_max^2).
# PX4 SIH itself: PX4-Autopilot src/modules/simulation/simulator_sih (sih.cpp, sih_params.c).
# RotorPy's hubs are at d (+-1, +-1) with d = 0.17 m, i.e. 0.24 m from the centre.
#
# Frames: RotorPy FLU/ENU -> this project's FRD/NED by C = diag(1, -1, -1) (see crazyflie2.yaml):
# hub (x, y, z) FLU -> (x, -y, -z) FRD; inertia C I C (products all 0 here).
# Rotors: PX4's quad-X numbering, as RotorPy keeps it: r1 = d(1, -1) FLU front-right, r2 = d(-1, 1)
# rear-left, r3 = d(1, 1) front-left, r4 = d(-1, -1) rear-right. NOT the Bebop 2's numbering.
# spin_sign = RotorPy rotor_directions [-1, -1, 1, 1]: rotors 1 and 2 counter-clockwise seen from
# above (PX4: motors 1, 2 CCW), 3 and 4 clockwise (reaction torque -lambda w^2 about z down).
# Not given by RotorPy (estimates, marked): rotor radius, rotor acceleration limit (never binding).
# Rotor inertia 0: PX4 SIH and RotorPy model neither the gyroscopic moment nor the spin-up torque.
# Known: at hover each rotor turns at 700 of its 1000 rad/s (thrust-to-weight 2.04); with 50 %
# of one rotor lost, trim needs about 990 rad/s on it (sitl airframe check says so).
airframe:
  mass_kg: 1.0                       # SIH_MASS
  inertia_kgm2:                      # SIH_IXX, SIH_IYY, SIH_IZZ (products 0)
    - [0.025, 0.0, 0.0]
    - [0.0, 0.025, 0.0]
    - [0.0, 0.0, 0.030]
  rotor_radius_m: 0.127              # estimate: a 10 inch propeller
  rotor_inertia_kgm2: [0.0, 0.0, 0.0]   # none: PX4 SIH and RotorPy model no rotor inertia (no gyroscopic
                                      # moment, no spin-up torque); an estimate here (a 10 inch propeller,
                                      # 3e-5 kg m^2) gave this plant a yaw torque neither has (docs/px4_api.md)
  rotor_positions_m:                 # RotorPy d = 0.17 m, mapped FLU -> FRD (y -> -y)
    - [0.17, 0.17, 0.0]              # 1 front-right
    - [-0.17, -0.17, 0.0]            # 2 rear-left
    - [0.17, -0.17, 0.0]             # 3 front-left
    - [-0.17, 0.17, 0.0]             # 4 rear-right
  spin_sign: [-1.0, -1.0, 1.0, 1.0]  # = RotorPy rotor_directions (PX4: 1, 2 CCW; 3, 4 CW)
simple_model:
  thrust_coeff_k: 5.0e-6             # RotorPy k_eta = SIH_T_MAX 5 N / (1000 rad/s)^2
  torque_coeff_lambda: 1.0e-7        # RotorPy k_m = SIH_Q_MAX 0.1 N m / (1000 rad/s)^2
  rate_damping_Nms: [0.0, 0.0, 0.0]
actuator:
  time_constant_s: 0.05              # RotorPy tau_m (SIH_T_TAU)
  rate_limit_rad_s2: 5.0e4           # estimate, never binding: (1000 - 0) / 0.05 = 2e4
  min_speed_rpm: 0.0                 # RotorPy rotor_speed_min 0 rad/s (zero throttle)
  max_speed_rpm: 9549.29658551372    # RotorPy rotor_speed_max 1000 rad/s
environment:
  gravity_m_s2: 9.81                 # RotorPy's g
aero_physics:                        # RotorPy's coefficients: the rotor terms off, frame drag only
  rotor_drag_k_d: 0.0                # RotorPy k_d
  induced_inflow_k_z: 0.0            # RotorPy k_z
  translational_lift_k_h: 0.0        # RotorPy k_h
  flapping_k_flap: 0.0               # RotorPy k_flap
  frame_drag_c_d: [1.0e-2, 1.0e-2, 1.0e-2]   # RotorPy c_Dx, c_Dy, c_Dz
simulator_api:                       # PX4's simulator MAVLink API (docs/px4_api.md)
  px4_motor_rotors: [1, 2, 3, 4]     # this file numbers the rotors as PX4 does (output i = rotor i)
  px4_control_zero_rpm: 0.0          # RotorPy: omega = control * rotor_speed_max
  px4_control_full_rpm: 9549.29658551372   # rotor_speed_max 1000 rad/s
