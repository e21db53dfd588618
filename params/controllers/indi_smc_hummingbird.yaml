# INDI-SMC/SMDO, Eq. (19), for the AscTec Hummingbird (hummingbird.yaml): the Bebop 2's indi_smc.yaml with K_s from
# `sitl tune hummingbird_sim_CASE --max-flights 16` per Sec. 4 case (each search stopped after 16 flights:
# the answer may not be the smallest), fixed for all cases as in the paper (Sec. 4.2): the largest
# per channel of the cases that hold. Tuned K_s per case (p, q, r, T):
#   nofault: 0.5946, 0.5694, 9.515, 5.328
#   fault25: 3.504, 3.357, 24.5, 5.435
#   fault50: 9.546, 19.89, 29.49, 4.679
controller:
  type: indi-smc
  description: INDI-based SMC driven by SMDO, tuned for the AscTec Hummingbird
inner_loop:
  k_c: [8.0, 8.0, 6.0, 0.0]          # K_c of Eq. (3) for p, q, r; thrust channel 0 (sigma_T = e_T, see README)
  k_sigma: [0.5, 0.5, 0.5, 1.0]      # K_sigma (Sec. 4)
  k_s: [9.546, 19.89, 29.49, 5.435]   # K_s: sitl tune, the largest of the cases that hold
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
