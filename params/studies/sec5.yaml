# The paper's Sec. 5 flight tests, flown as two MAVLink processes with the emulated sensors,
# and the link-robustness runs (INDI-SMC/SMDO, rotor damaged, mocap loss and loss bursts).
study:
  description: "Paper Sec. 5 over MAVLink: flight-test gains, with and without the damaged rotor"
  claims: sec5
# The paper's flight-test K_s, written here once: the claims read them (sitl.study: FLIGHT_INDI_KS,
# FLIGHT_NDI_HG, FLIGHT_NDI_VHG) and the runs below fly them (the YAML aliases *name)
paper_gains:
  - {name: indi_smc, ks: &indi_smc [20.0, 20.0, 1.0, 1.0]}           # Sec. 5.2: with and without the damaged rotor
  - {name: ndi_smc_high, ks: &ndi_hg [20.0, 50.0, 20.0, 10.0]}        # 'NDI-S/S-HG'
  - {name: ndi_smc_very_high, ks: &ndi_vhg [80.0, 100.0, 20.0, 10.0]} # 'NDI-S/S-VHG', damaged rotor
runs:
  - {scenario: flight_nofault, controller: flight_indi_smc, ks: *indi_smc, transport: mavlink, label: "INDI-S/S"}
  - {scenario: flight_nofault, controller: flight_ndi_smc, ks: *indi_smc, transport: mavlink, label: "NDI-S/S"}
  - {scenario: flight_nofault, controller: flight_ndi_smc, ks: *ndi_hg, transport: mavlink, label: "NDI-S/S-HG"}
  - {scenario: flight_fault55, controller: flight_indi_smc, ks: *indi_smc, transport: mavlink, label: "INDI-S/S"}
  - {scenario: flight_fault55, controller: flight_ndi_smc, ks: *indi_smc, transport: mavlink, label: "NDI-S/S"}
  - {scenario: flight_fault55, controller: flight_ndi_smc, ks: *ndi_hg, transport: mavlink, label: "NDI-S/S-HG"}
  - {scenario: flight_fault55, controller: flight_ndi_smc, ks: *ndi_vhg, transport: mavlink, label: "NDI-S/S-VHG"}
