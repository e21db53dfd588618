# How the Omega_dot_0 / u0 source changes INDI-SMC/SMDO in the Sec. 4 scenarios (README, "Wash-out").
study:
  description: "INDI-SMC/SMDO, paper's K_s, with ideal and wash-out (3.2 to 50 Hz) angular acceleration"
runs:
  - {scenario: sim_nofault, controller: indi_smc, angular_acceleration: ideal, label: "ideal"}
  - {scenario: sim_nofault, controller: indi_smc, washout_cutoff_hz: 3.2, label: "wash-out 3.2 Hz"}
  - {scenario: sim_nofault, controller: indi_smc, washout_cutoff_hz: 10.0, label: "wash-out 10 Hz"}
  - {scenario: sim_nofault, controller: indi_smc, washout_cutoff_hz: 20.0, label: "wash-out 20 Hz"}
  - {scenario: sim_nofault, controller: indi_smc, washout_cutoff_hz: 50.0, label: "wash-out 50 Hz"}
  - {scenario: sim_fault50, controller: indi_smc, angular_acceleration: ideal, label: "ideal"}
  - {scenario: sim_fault50, controller: indi_smc, washout_cutoff_hz: 3.2, label: "wash-out 3.2 Hz"}
  - {scenario: sim_fault50, controller: indi_smc, washout_cutoff_hz: 10.0, label: "wash-out 10 Hz"}
  - {scenario: sim_fault50, controller: indi_smc, washout_cutoff_hz: 20.0, label: "wash-out 20 Hz"}
  - {scenario: sim_fault50, controller: indi_smc, washout_cutoff_hz: 50.0, label: "wash-out 50 Hz"}
