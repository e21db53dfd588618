# INDI-SMC/SMDO, Eq. (19), for the PX4 SIH quad-X (px4_sihsim_quadx.yaml): the Bebop 2's indi_smc.yaml with K_s from
# `sitl tune px4_sihsim_quadx_sim_CASE --max-flights 16` per Sec. 4 case (each search stopped after 16 flights:
# the answer may not be the smallest), fixed for all cases as in the paper (Sec. 4.2): the largest
# per channel of the cases that hold. Tuned K_s per case (p, q, r, T):
#   nofault: 4.555, 4.555, 4.525, 1
#   fault25: 10.35, 11.18, 5.423, 1
#   fault50: none holds up to 10000 (trim needs 990 of 1000 rad/s)
# (tuned with the airframe's rotor inertia 0, as PX4 SIH and RotorPy have it; with the earlier
# estimate of 3e-5 kg m^2 the yaw channel needed 1.25-1.29: the spin-up torque it added helped yaw)
controller:
  type: indi-smc
  description: INDI-based SMC driven by SMDO, tuned for the PX4 SIH quad-X
inner_loop:
  k_c: [8.0, 8.0, 6.0, 0.0]          # K_c of Eq. (3) for p, q, r; thrust channel 0 (sigma_T = e_T, see README)
  k_sigma: [0.5, 0.5, 0.5, 1.0]      # K_sigma (Sec. 4)
  k_s: [10.35, 11.18, 5.423, 1]   # K_s: sitl tune, the largest of the cases that hold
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
