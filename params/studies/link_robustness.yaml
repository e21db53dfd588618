# INDI-SMC/SMDO, damaged rotor, over MAVLink: mocap loss of 0, 10, 30, 50 (and 90) % and 200 ms (and 1 s) loss bursts.
study:
  description: "Link robustness: mocap loss and loss bursts on the Wi-Fi relay"
  claims: none
runs:
  - {scenario: flight_fault55, controller: flight_indi_smc, transport: mavlink, mocap_loss: 0.0, mocap_burst_s: 0.0, label: "loss 0 %"}
  - {scenario: flight_fault55, controller: flight_indi_smc, transport: mavlink, mocap_loss: 0.1, mocap_burst_s: 0.0, label: "loss 10 %"}
  - {scenario: flight_fault55, controller: flight_indi_smc, transport: mavlink, mocap_loss: 0.3, mocap_burst_s: 0.0, label: "loss 30 %"}
  - {scenario: flight_fault55, controller: flight_indi_smc, transport: mavlink, mocap_loss: 0.5, mocap_burst_s: 0.0, label: "loss 50 %"}
  - {scenario: flight_fault55, controller: flight_indi_smc, transport: mavlink, mocap_loss: 0.0, mocap_burst_s: 0.2, mocap_burst_gap_s: 1.0, label: "200 ms bursts, 1 s apart"}
  - {scenario: flight_fault55, controller: flight_indi_smc, transport: mavlink, mocap_loss: 0.0, mocap_burst_s: 1.0, mocap_burst_gap_s: 4.0, label: "1 s bursts, 4 s apart"}
  - {scenario: flight_fault55, controller: flight_indi_smc, transport: mavlink, mocap_loss: 0.9, mocap_burst_s: 0.0, label: "loss 90 %"}
