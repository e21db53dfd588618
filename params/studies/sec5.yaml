# The paper's Sec. 5 flight tests, flown as two MAVLink processes with the emulated sensors,
# and the link-robustness runs (INDI-SMC/SMDO, rotor damaged, mocap loss and loss bursts).
study:
  description: "Paper Sec. 5 over MAVLink: flight-test gains, with and without the damaged rotor"
  claims: sec5
runs:
  - {scenario: flight_nofault, controller: flight_indi_smc, transport: mavlink, label: "INDI-S/S"}
  - {scenario: flight_nofault, controller: flight_ndi_smc, ks: [20.0, 20.0, 1.0, 1.0], transport: mavlink, label: "NDI-S/S"}
  - {scenario: flight_nofault, controller: flight_ndi_smc, transport: mavlink, label: "NDI-S/S-HG"}
  - {scenario: flight_fault55, controller: flight_indi_smc, transport: mavlink, label: "INDI-S/S"}
  - {scenario: flight_fault55, controller: flight_ndi_smc, ks: [20.0, 20.0, 1.0, 1.0], transport: mavlink, label: "NDI-S/S"}
  - {scenario: flight_fault55, controller: flight_ndi_smc, transport: mavlink, label: "NDI-S/S-HG"}
  - {scenario: flight_fault55, controller: flight_ndi_smc, ks: [80.0, 100.0, 20.0, 10.0], transport: mavlink, label: "NDI-S/S-VHG"}
