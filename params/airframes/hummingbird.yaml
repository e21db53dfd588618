# Ascending Technologies (AscTec) Hummingbird (0.5 kg quadrotor).
# Source: RotorPy 3.0.0, rotorpy/vehicles/hummingbird_params.py (Folk, Paulos, Kumar 2023), whose
# sources are (as RotorPy names them): a University of New Mexico ECE thesis,
# https://digitalrepository.unm.edu/cgi/viewcontent.cgi?article=1189&context=ece_etds, and
# https://ieeexplore.ieee.org/stamp/stamp.jsp?arnumber=7991501. RotorPy's
# note: k_d and k_z are an order of magnitude below the cited 1e-3 ("10^-3 was too large").
#
# Frames: RotorPy FLU/ENU -> this project's FRD/NED by C = diag(1, -1, -1) (see crazyflie2.yaml):
# hub (x, y, z) FLU -> (x, -y, -z) FRD; inertia C I C (products all 0 here).
# Rotors: RotorPy's numbering kept: 1 front-left, 2 front-right, 3 rear-right, 4 rear-left.
# spin_sign = RotorPy rotor_directions [1, -1, 1, -1]: rotors 1 and 3 clockwise seen from above
# (reaction torque -lambda w^2 about z down), 2 and 4 counter-clockwise.
# Not given by RotorPy (estimates, marked): rotor inertia, rotor acceleration limit (set so it never
# binds: > (w_max - w_min) / tau).
airframe:
  mass_kg: 0.5                       # RotorPy 'mass'
  inertia_kgm2:                      # RotorPy Ixx, Iyy, Izz (products 0)
    - [3.65e-3, 0.0, 0.0]
    - [0.0, 3.68e-3, 0.0]
    - [0.0, 0.0, 7.03e-3]
  rotor_radius_m: 0.10               # RotorPy rotor_radius
  rotor_inertia_kgm2: [1.0e-5, 1.0e-5, 2.0e-5]   # estimate: an 8 inch, 6 g propeller as a thin rod
  rotor_positions_m:                 # RotorPy d = 0.17 m at 45 deg, mapped FLU -> FRD (y -> -y)
    - [0.12020815280060002, -0.12020815280060002, 0.0]   # 1 front-left
    - [0.12020815280060002, 0.12020815280060002, 0.0]    # 2 front-right
    - [-0.12020815280060002, 0.12020815280060002, 0.0]   # 3 rear-right
    - [-0.12020815280060002, -0.12020815280060002, 0.0]  # 4 rear-left
  spin_sign: [1.0, -1.0, 1.0, -1.0]  # = RotorPy rotor_directions
simple_model:
  thrust_coeff_k: 5.57e-6            # RotorPy k_eta, N/(rad/s)^2
  torque_coeff_lambda: 1.36e-7       # RotorPy k_m, N m/(rad/s)^2
  rate_damping_Nms: [0.0, 0.0, 0.0]
actuator:
  time_constant_s: 0.005             # RotorPy tau_m
  rate_limit_rad_s2: 5.0e5           # estimate, never binding: (1500 - 0) / 0.005 = 3e5
  min_speed_rpm: 0.0                 # RotorPy rotor_speed_min 0 rad/s
  max_speed_rpm: 14323.94487827058   # RotorPy rotor_speed_max 1500 rad/s
environment:
  gravity_m_s2: 9.81                 # RotorPy's g
aero_physics:                        # RotorPy's aerodynamic coefficients (plant.aerodynamics: physics)
  rotor_drag_k_d: 1.19e-4            # RotorPy k_d
  induced_inflow_k_z: 2.32e-4        # RotorPy k_z
  translational_lift_k_h: 3.39e-3    # RotorPy k_h
  flapping_k_flap: 0.0               # RotorPy k_flap
  frame_drag_c_d: [0.5e-2, 0.5e-2, 1.0e-2]   # RotorPy c_Dx, c_Dy, c_Dz
