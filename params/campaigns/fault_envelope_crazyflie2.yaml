# The fault envelope of the crazyflie2 airframe with its tuned INDI-SMC/SMDO (indi_smc_crazyflie2.yaml):
# every rotor at effectiveness 0, 0.25, 0.5, 0.75, on the Sec. 4 flight crazyflie2_sim_fault50 (gusts,
# I_bar = 0.7 I, fault at 5 s), physics aerodynamics, one gust seed: 4 x 4 = 16 runs.
# Run:    sitl campaign fault_envelope_crazyflie2 --out runs/campaigns/fault_envelope_crazyflie2 --workers 1
# Report: sitl campaign report runs/campaigns/fault_envelope_crazyflie2
campaign:
  description: "Fault envelope of crazyflie2: rotor x severity -> survival (INDI-SMC/SMDO, tuned K_s)"
  scenario: crazyflie2_sim_fault50
  worst_metric: rms_error_post_fault_deg
  worst_count: 3
factors:
  fault_rotor: [1, 2, 3, 4]
  fault_mu: [0.0, 0.25, 0.5, 0.75]
  controller:
    - {controller: indi_smc_crazyflie2, label: "INDI-SMC/SMDO (crazyflie2 K_s)"}
