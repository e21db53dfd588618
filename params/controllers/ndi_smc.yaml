# NDI-SMC/SMDO, Eq. (10), with the paper's Sec. 4 (simulation) gains for the fault-free case.
controller:
  type: ndi-smc
  description: NDI-based SMC driven by SMDO, paper Sec. 4.1 fault-free gains
inner_loop:
  k_c: [8.0, 8.0, 6.0, 0.0]
  k_sigma: [0.5, 0.5, 0.5, 1.0]
  k_s: [4.0, 5.0, 3.0, 8.0]          # Sec. 4.1, no fault (the fault cases' gains: params/studies/sec4.yaml)
  tau_s: [0.05, 0.05, 0.08, 0.05]
  rate_command_derivative: backward_difference
outer_loop:
  k_att: [2.0, 2.0, 1.0]
  k_p: 10.0
  k_d: 5.0
  min_tilt_cos: 0.5
estimation:
  angular_acceleration: washout      # NDI does not use Omega_dot_0 or u0; kept for the logs
  washout_cutoff_hz: 20.0
