# The Sec. 5 damaged-rotor flight over MAVLink (emulated sensors) under both readings of the
# paper's "55 % loss" of rotor 3's effectiveness: 45 % remaining (the scenario's, flown in
# sec5_ablation's "paper" variant) and 55 % remaining, by the four flight-test controllers.
# 4 two-process runs.
# Run:    sitl campaign sec5_severity --out runs/campaigns/sec5_severity --workers 1
campaign:
  description: "Sec. 5 damaged-rotor flight with 55 % effectiveness remaining"
  scenario: flight_fault55
  transport: mavlink
  worst_count: 0
factors:
  fault_mu: [0.55]
  controller:
    - {controller: flight_indi_smc, label: "INDI-S/S"}
    - {controller: flight_ndi_smc, ks: [20.0, 20.0, 1.0, 1.0], label: "NDI-S/S"}
    - {controller: flight_ndi_smc, label: "NDI-S/S-HG"}
    - {controller: flight_ndi_smc, ks: [80.0, 100.0, 20.0, 10.0], label: "NDI-S/S-VHG"}
