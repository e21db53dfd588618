# NDI-SMC/SMDO, paper Sec. 5 high-gain (HG) flight-test gains.
controller:
  type: ndi-smc
  description: NDI-SMC/SMDO, paper Sec. 5 high-gain (HG) flight-test gains
inner_loop:
  k_c: [8.0, 8.0, 6.0, 0.0]
  k_sigma: [0.5, 0.5, 0.5, 1.0]      # as in simulation (Sec. 5.1)
  k_s: [20.0, 50.0, 20.0, 10.0]        # Sec. 5.2 'NDI-S/S-HG' (the very high gain: params/studies/sec5.yaml)
  tau_s: [0.1, 0.1, 0.17, 0.1]       # Sec. 5.1: larger than in simulation against sensor noise
  rate_command_derivative: backward_difference
outer_loop:
  k_att: [2.0, 2.0, 1.0]
  k_p: 10.0
  k_d: 5.0
  min_tilt_cos: 0.5
estimation:
  angular_acceleration: washout
  washout_cutoff_hz: 10.0            # flight: noisy gyro, and margin for a weakened rotor (README)
