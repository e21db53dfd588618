# Parrot Bebop 2: physical parameters and the TU Delft identified aerodynamic model.
# Figures copied from ../shared/reference/bebop2.yaml (Sun & de Visser, IEEE RA-L 4(4), 2019;
# public repository SihaoSun/INDI_Quadrotor_FTC). Equations: ../shared/reference/bebop2_model.md.
# Body axes FRD (x forward, y right, z down); rotor 1 front-left, 2 front-right, 3 rear-right,
# 4 rear-left.
airframe:
  mass_kg: 0.374
  inertia_kgm2:
    - [0.0014476067249728415, 0.0, 2.30441852439024e-05]
    - [0.0, 0.0012553745877489874, 0.0]
    - [2.30441852439024e-05, 0.0, 0.0025202784367571356]
  arm_l_m: 0.0875
  arm_b_m: 0.115
  rotor_radius_m: 0.075
  rotor_inertia_kgm2: [4.2e-06, 4.2e-06, 8e-06]
  rotor_positions_m:
    - [0.0875, -0.115, 0.0]
    - [0.0875, 0.115, 0.0]
    - [-0.0875, 0.115, 0.0]
    - [-0.0875, -0.115, 0.0]
  spin_sign: [-1.0, 1.0, -1.0, 1.0]
simple_model:               # the hover-point constant model a controller may assume
  thrust_coeff_k: 1.9035e-6          # N/(rad/s)^2
  torque_coeff_lambda: 1.9202951e-8  # N m/(rad/s)^2
  rate_damping_Nms: [5.0e-5, 5.0e-5, 1.0e-4]
actuator:
  time_constant_s: 0.02          # paper Sec. 4 (the Delft simulator uses 1/30 s)
  rate_limit_rad_s2: 5.0e4
  min_speed_rpm: 3000.0          # paper Sec. 4
  max_speed_rpm: 12000.0
environment:
  gravity_m_s2: 9.8124           # the Delft simulator's value of g
aero_model:
  air_density_kg_m3: 1.225
  advance_ratio_clip: 0.6
  k_Ct0: [0.015608699335679425, -0.05520371220700299, 0.6837373947178054, -2.2386746543744325, 3.048755195449667, -1.515139462876388, -0.014452997585238964, 0.4566417275560483, -0.5245122910494263, 0.23311292320225827, -0.025847908175511535, 0.040081035350267295, -0.011555207086648811, -0.0022312195771809176, -0.022536635249275513, 0.0033603579143813935]
  k_Cq0: [-0.0022666283737348665, -0.0011272325229483371, 0.003675581253186437, -0.10084483009293548, 0.22598950398682635, -0.14625704645524937, -0.003048801105198974, -0.0074756001696528445, -0.11112951725382153, 0.12154218606659822, 0.0033562635661743183, 0.0036340289707626175, -0.007288006635076341, 0.001162956896826625, 0.002573435720419922, -0.0006805636399206653]
  k_T0: [0.8383, -2.8537]
  k_X0: [0.030010201085253096, -0.08918912219939815]
  k_Y0: [-0.5093209290197456, 0.3996645185328367]
  k4: -3.9621480670528505e-05
  k5: 2.2925907776961882e-05
  k6: 4.644494696553352e-06
  k7: -9.661055904284853e-07
  k_L0: [0.011744348774819557, -0.0004978305666045501, 0.016876894655524964, -0.026481727161199176, 0.06243491361926504, -0.04568881839515291]
  k_M0: [-0.08462585146227124, 0.27646286183395224, 0.10188252424024791, -0.19418572213526053, 0.036284183800335434, 0.01978677636257569]
  k_N0: [-0.030729246620140552, 0.07590854115923071, -0.013399020881700217, -0.04506676950468942, 0.015521950307307686, -0.005721966106984812]
simulator_api:              # PX4's simulator MAVLink API (docs/px4_api.md)
  # PX4 quad X outputs 1 front right, 2 rear left, 3 front left, 4 rear right = rotors 2, 4, 1, 3 here
  px4_motor_rotors: [2, 4, 1, 3]
  px4_control_zero_rpm: 0.0      # as Gazebo and RotorPy: omega = control * max speed
  px4_control_full_rpm: 12000.0
