# Plain INDI: Eq. (19) without SMC/SMDO (du = G_bar^-1 (y_c_dot + K_c e - y_dot_0)).
controller:
  type: indi
  description: plain INDI rate and thrust control
inner_loop:
  k_c: [8.0, 8.0, 6.0, 0.0]
  rate_command_derivative: backward_difference
outer_loop:
  k_att: [2.0, 2.0, 1.0]
  k_p: 10.0
  k_d: 5.0
  min_tilt_cos: 0.5
estimation:
  angular_acceleration: washout
  washout_cutoff_hz: 20.0
