# Bitcraze Crazyflie 2.0 (27-30 g nano quadrotor).
# Source: RotorPy 3.0.0, rotorpy/vehicles/crazyflie_params.py (Folk, Paulos, Kumar: "RotorPy: A
# Python-based multirotor simulator with aerodynamics for education and research", 2023), whose
# rotor figures are J. Foerster, "System Identification of the Crazyflie 2.0 Nano Quadrocopter",
# BSc thesis, ETH Zurich, 2015; further sources named there: bitcraze.io "measuring propeller rpm
# part 3", wiki.bitcraze.io misc:investigations:thrust, Eschmann et al. 2024 (arXiv 2404.07837).
# RotorPy's notes: k_eta inferred from 14.5 g of thrust at 2500 rad/s; "k_drag is mostly made up".
#
# Frames: RotorPy's body axes are FLU (x forward, y left, z up) in an ENU world; this project's are
# FRD in NED. The map is C = diag(1, -1, -1) (a half turn about x): a hub at (x, y, z) FLU is at
# (x, -y, -z) FRD; the inertia becomes C I C (products Ixy, Ixz change sign; all are 0 here).
# Rotors: RotorPy's numbering kept. RotorPy r1 = d(+0.707, +0.707) FLU: front-left; r2 front-right;
# r3 rear-right; r4 rear-left (the Bebop 2's numbering). Spin: RotorPy's rotor_directions
# [1, -1, 1, -1] give each rotor's reaction torque +k_m w^2 about z up (FLU) for +1, i.e.
# -k_m w^2 about z down (FRD): a rotor turning clockwise seen from above, spin_sign +1 here
# (N_i = -SN_i lambda w_i^2). So spin_sign = rotor_directions: rotors 1 and 3 clockwise, 2 and 4
# counter-clockwise seen from above.
# Not given by RotorPy (estimates, marked): rotor radius, rotor inertia (RotorPy models neither the
# gyroscopic moment nor the spin-up torque), the rotor acceleration limit (RotorPy's motor is a pure
# first-order lag; the limit here is set so that it never binds: > (w_max - w_min) / tau).
airframe:
  mass_kg: 0.03                      # RotorPy 'mass'
  inertia_kgm2:                      # RotorPy Ixx, Iyy, Izz (products 0)
    - [1.43e-5, 0.0, 0.0]
    - [0.0, 1.43e-5, 0.0]
    - [0.0, 0.0, 2.89e-5]
  rotor_radius_m: 0.0225             # estimate: the 45 mm propeller of the Crazyflie 2.0
  rotor_inertia_kgm2: [3.0e-8, 3.0e-8, 6.0e-8]   # estimate: a 0.33 g, 45 mm blade as a thin rod
  rotor_positions_m:                 # RotorPy d = 0.043 m at 45 deg, mapped FLU -> FRD (y -> -y)
    - [0.030405591590739998, -0.030405591590739998, 0.0]   # 1 front-left
    - [0.030405591590739998, 0.030405591590739998, 0.0]    # 2 front-right
    - [-0.030405591590739998, 0.030405591590739998, 0.0]   # 3 rear-right
    - [-0.030405591590739998, -0.030405591590739998, 0.0]  # 4 rear-left
  spin_sign: [1.0, -1.0, 1.0, -1.0]  # = RotorPy rotor_directions (see above)
simple_model:
  thrust_coeff_k: 2.3e-8             # RotorPy k_eta, N/(rad/s)^2 (Foerster 2015)
  torque_coeff_lambda: 7.8e-10       # RotorPy k_m, N m/(rad/s)^2 (Foerster 2015)
  rate_damping_Nms: [0.0, 0.0, 0.0]
actuator:
  time_constant_s: 0.072             # RotorPy tau_m
  rate_limit_rad_s2: 5.0e4           # estimate, never binding: (2500 - 0) / 0.072 = 3.5e4
  min_speed_rpm: 0.0                 # RotorPy rotor_speed_min 0 rad/s
  max_speed_rpm: 23873.241463784303  # RotorPy rotor_speed_max 2500 rad/s
environment:
  gravity_m_s2: 9.81                 # RotorPy's g
aero_physics:                        # RotorPy's aerodynamic coefficients (plant.aerodynamics: physics)
  rotor_drag_k_d: 10.2506e-7         # RotorPy k_d
  induced_inflow_k_z: 7.553e-7       # RotorPy k_z
  translational_lift_k_h: 0.0        # RotorPy k_h
  flapping_k_flap: 0.0               # RotorPy k_flap
  frame_drag_c_d: [0.0, 0.0, 0.0]    # RotorPy c_Dx, c_Dy, c_Dz
