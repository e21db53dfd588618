# The fault envelope of the px4_sihsim_quadx airframe with its tuned INDI-SMC/SMDO (indi_smc_px4_sihsim_quadx.yaml):
# every rotor at effectiveness 0, 0.25, 0.5, 0.75, on the Sec. 4 flight px4_sihsim_quadx_sim_fault50 (gusts,
# I_bar = 0.7 I, fault at 5 s), physics aerodynamics, one gust seed: 4 x 4 = 16 runs.
# Run:    sitl campaign fault_envelope_px4_sihsim_quadx --out runs/campaigns/fault_envelope_px4_sihsim_quadx --workers 1
# Report: sitl campaign report runs/campaigns/fault_envelope_px4_sihsim_quadx
campaign:
  description: "Fault envelope of px4_sihsim_quadx: rotor x severity -> survival (INDI-SMC/SMDO, tuned K_s)"
  scenario: px4_sihsim_quadx_sim_fault50
  worst_metric: rms_error_post_fault_deg
  worst_count: 3
factors:
  fault_rotor: [1, 2, 3, 4]
  fault_mu: [0.0, 0.25, 0.5, 0.75]
  controller:
    - {controller: indi_smc_px4_sihsim_quadx, label: "INDI-SMC/SMDO (px4_sihsim_quadx K_s)"}
