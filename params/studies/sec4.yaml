# The paper's Sec. 4 simulation study: every scenario with each controller and the paper's gains.
study:
  description: "Paper Sec. 4: NDI- vs INDI-SMC/SMDO under model uncertainty, gusts and rotor-3 faults"
# The paper's K_s, written here once: the claims read them (sitl.study: INDI_KS, PAPER_NDI_KS) and
# the runs below fly them (the YAML aliases *name)
paper_gains:
  - {name: indi_smc, ks: &indi_smc [2.0, 2.0, 0.5, 1.0]}                                 # Sec. 4.2: fixed for all cases
  - {name: ndi_smc, scenario: sim_nofault, ks: &ndi_nofault [4.0, 5.0, 3.0, 8.0]}         # Sec. 4.1, no fault
  - {name: ndi_smc, scenario: sim_fault25, ks: &ndi_fault25 [50.0, 40.0, 4.0, 10.0]}      # Sec. 4.2, 25 % fault
  - {name: ndi_smc, scenario: sim_fault50, ks: &ndi_fault50 [150.0, 90.0, 5.0, 12.0]}     # Sec. 4.2, 50 % fault
runs:
  - {scenario: sim_nofault, controller: indi_smc, ks: *indi_smc, label: "INDI-SMC/SMDO"}
  - {scenario: sim_nofault, controller: ndi_smc, ks: *ndi_nofault, label: "NDI-SMC/SMDO, no-fault K_s"}
  - {scenario: sim_nofault, controller: ndi_smc, ks: *indi_smc, label: "NDI-SMC/SMDO, INDI's K_s"}
  - {scenario: sim_nofault, controller: indi, label: "INDI"}
  - {scenario: sim_fault25, controller: indi_smc, ks: *indi_smc, label: "INDI-SMC/SMDO"}
  - {scenario: sim_fault25, controller: ndi_smc, ks: *ndi_fault25, label: "NDI-SMC/SMDO, paper's 25 % K_s"}
  - {scenario: sim_fault25, controller: ndi_smc, ks: *ndi_nofault, label: "NDI-SMC/SMDO, no-fault K_s"}
  - {scenario: sim_fault25, controller: ndi_smc, ks: *indi_smc, label: "NDI-SMC/SMDO, INDI's K_s"}
  - {scenario: sim_fault25, controller: indi, label: "INDI"}
  - {scenario: sim_fault50, controller: indi_smc, ks: *indi_smc, label: "INDI-SMC/SMDO"}
  - {scenario: sim_fault50, controller: ndi_smc, ks: *ndi_fault50, label: "NDI-SMC/SMDO, paper's 50 % K_s"}
  - {scenario: sim_fault50, controller: ndi_smc, ks: *ndi_nofault, label: "NDI-SMC/SMDO, no-fault K_s"}
  - {scenario: sim_fault50, controller: ndi_smc, ks: *indi_smc, label: "NDI-SMC/SMDO, INDI's K_s"}
  - {scenario: sim_fault50, controller: indi, label: "INDI"}
