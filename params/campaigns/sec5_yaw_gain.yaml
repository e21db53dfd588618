# INDI-SMC/SMDO's yaw switching gain K_s,r in the Sec. 5 flight tests over MAVLink (emulated
# sensors): the paper's 1 against 1.5, 2, 5, in both flights, the other gains the paper's (20, 20, ., 1).
# 2 flights x 4 gains = 8 two-process runs (K_s,r = 1: the same runs as sec5_ablation's "paper").
# Run:    sitl campaign sec5_yaw_gain --out runs/campaigns/sec5_yaw_gain --workers 1
campaign:
  description: "Sec. 5 flight tests: INDI-SMC/SMDO's K_s,r"
  scenario: flight_fault55
  transport: mavlink
  worst_count: 0
factors:
  scenario: [flight_nofault, flight_fault55]
  controller:
    - {controller: flight_indi_smc, label: "INDI-S/S"}
    - {controller: flight_indi_smc, ks: [20.0, 20.0, 1.5, 1.0], label: "INDI-S/S, K_s,r 1.5"}
    - {controller: flight_indi_smc, ks: [20.0, 20.0, 2.0, 1.0], label: "INDI-S/S, K_s,r 2"}
    - {controller: flight_indi_smc, ks: [20.0, 20.0, 5.0, 1.0], label: "INDI-S/S, K_s,r 5"}
