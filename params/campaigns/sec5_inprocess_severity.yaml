# The Sec. 5 damaged-rotor flight in process (ideal sensors, 512 Hz) under both readings of the
# paper's "55 % loss": 45 % remaining (the scenario's) and 55 % remaining, by the four flight-test
# controllers and by INDI-SMC/SMDO with K_s,r = 2 and 5.
# 2 severities x 6 controllers = 12 runs.
# Run:    sitl campaign sec5_inprocess_severity --out runs/campaigns/sec5_inprocess_severity --workers 1
campaign:
  description: "Sec. 5 damaged-rotor flight in process: 45 % vs 55 % remaining, INDI's K_s,r"
  scenario: flight_fault55
  worst_count: 0
factors:
  fault_mu: [0.45, 0.55]
  controller:
    - {controller: flight_indi_smc, label: "INDI-S/S"}
    - {controller: flight_indi_smc, ks: [20.0, 20.0, 2.0, 1.0], label: "INDI-S/S, K_s,r 2"}
    - {controller: flight_indi_smc, ks: [20.0, 20.0, 5.0, 1.0], label: "INDI-S/S, K_s,r 5"}
    - {controller: flight_ndi_smc, ks: [20.0, 20.0, 1.0, 1.0], label: "NDI-S/S"}
    - {controller: flight_ndi_smc, label: "NDI-S/S-HG"}
    - {controller: flight_ndi_smc, ks: [80.0, 100.0, 20.0, 10.0], label: "NDI-S/S-VHG"}
