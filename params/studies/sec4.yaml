# The paper's Sec. 4 simulation study: every scenario with each controller and the paper's gains.
study:
  description: "Paper Sec. 4: NDI- vs INDI-SMC/SMDO under model uncertainty, gusts and rotor-3 faults"
runs:
  - {scenario: sim_nofault, controller: indi_smc, label: "INDI-SMC/SMDO"}
  - {scenario: sim_nofault, controller: ndi_smc, label: "NDI-SMC/SMDO, no-fault K_s"}
  - {scenario: sim_nofault, controller: ndi_smc, ks: [2.0, 2.0, 0.5, 1.0], label: "NDI-SMC/SMDO, INDI's K_s"}
  - {scenario: sim_nofault, controller: indi, label: "INDI"}
  - {scenario: sim_fault25, controller: indi_smc, label: "INDI-SMC/SMDO"}
  - {scenario: sim_fault25, controller: ndi_smc, ks: [50.0, 40.0, 4.0, 10.0], label: "NDI-SMC/SMDO, paper's 25 % K_s"}
  - {scenario: sim_fault25, controller: ndi_smc, label: "NDI-SMC/SMDO, no-fault K_s"}
  - {scenario: sim_fault25, controller: ndi_smc, ks: [2.0, 2.0, 0.5, 1.0], label: "NDI-SMC/SMDO, INDI's K_s"}
  - {scenario: sim_fault25, controller: indi, label: "INDI"}
  - {scenario: sim_fault50, controller: indi_smc, label: "INDI-SMC/SMDO"}
  - {scenario: sim_fault50, controller: ndi_smc, ks: [150.0, 90.0, 5.0, 12.0], label: "NDI-SMC/SMDO, paper's 50 % K_s"}
  - {scenario: sim_fault50, controller: ndi_smc, label: "NDI-SMC/SMDO, no-fault K_s"}
  - {scenario: sim_fault50, controller: ndi_smc, ks: [2.0, 2.0, 0.5, 1.0], label: "NDI-SMC/SMDO, INDI's K_s"}
  - {scenario: sim_fault50, controller: indi, label: "INDI"}
