# INDI-SMC/SMDO, Eq. (19), with the paper's Sec. 4 (simulation) gains.
controller:
  type: indi-smc
  description: INDI-based SMC driven by SMDO, paper Sec. 4 gains
inner_loop:
  k_c: [8.0, 8.0, 6.0, 0.0]          # K_c of Eq. (3) for p, q, r; thrust channel 0 (sigma_T = e_T, see README)
  k_sigma: [0.5, 0.5, 0.5, 1.0]      # K_sigma (Sec. 4)
  k_s: [2.0, 2.0, 0.5, 1.0]          # K_s (Sec. 4.2): fixed for all fault cases
  tau_s: [0.05, 0.05, 0.08, 0.05]    # SMDO low-pass time constants, s (Sec. 4)
  rate_command_derivative: backward_difference
outer_loop:
  k_att: [2.0, 2.0, 1.0]
  k_p: 10.0
  k_d: 5.0
  min_tilt_cos: 0.5
estimation:
  angular_acceleration: washout      # Omega_dot_0 / u0 through the wash-out filter (see README)
  washout_cutoff_hz: 20.0
