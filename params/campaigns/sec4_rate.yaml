# The paper's sampling-rate argument (Theorem 2 and Remark 4: eps_indi's bound shrinks with the
# sampling interval, eps_ndi's does not), measured: the three Sec. 4 cases flown at control rates
# from 100 Hz to 4 kHz by INDI-SMC/SMDO with diag(2, 2, 0.5, 1) and NDI-SMC/SMDO with the paper's
# gains of each case, under the paper's setup and under the four changes the Sec. 4 ablation found
# (hover aerodynamics, no spin-up torque, no rotor lag, undelayed Omega_dot_0).
# The plant: the smallest whole multiple of the control rate at least 4 times it and at least the
# paper's 2 kHz (100, 200 Hz -> 2 kHz; 300 Hz -> 2.1 kHz; 500 Hz -> 2 kHz; 1, 2, 4 kHz -> 4, 8,
# 16 kHz). The only rate-dependent setting of the Sec. 4 runs (ideal sensors) is INDI's wash-out
# filter: held at the paper's 20 Hz, and scaled as a user keeps a filter's cut-off a fixed fraction
# of the sampling rate (0.04 x rate: 4 Hz at 100 Hz, 20 Hz at 500 Hz, 160 Hz at 4 kHz). The SMDO's
# time constants tau_s and the gains are continuous-time and held; the sliding band (3 K_s dt)
# follows dt by definition. Under the four changes Omega_dot_0 is undelayed: no filter.
# 3 variants x 7 rates x 3 cases x 4 controllers = 252 runs (the 500 Hz runs of the fixed and the
# scaled wash-out are the same runs, and those of "paper" are the Sec. 4 table's).
# Run:    sitl campaign sec4_rate --out runs/campaigns/sec4_rate --workers 1
# Tables: python -m sitl.campaign.rate runs/campaigns/sec4_rate runs/campaigns/sec4_rate_gains
campaign:
  description: "Sec. 4 at control rates 100 Hz - 4 kHz: the true eps_indi and eps_ndi, sliding, crashes"
  scenario: sim_fault50
  worst_count: 0
factors:
  variant:
    - {label: "paper, wash-out 20 Hz", set: {}}
    - {label: "paper, wash-out 0.04 x rate", set: {washout_cutoff_per_rate: 0.04}}
    - {label: "four changes",
       set: {plant_aerodynamics: hover, spin_up_torque: false, actuator_time_constant_s: 0.0,
             angular_acceleration: ideal}}
  control_rate_hz: [100.0, 200.0, 300.0, 500.0, 1000.0, 2000.0, 4000.0]
  plant_rate_multiple: 4
  scenario: [sim_nofault, sim_fault25, sim_fault50]
  controller:
    - {controller: indi_smc, label: "INDI-SMC/SMDO"}
    - {controller: ndi_smc, label: "NDI-SMC/SMDO, no-fault K_s"}
    - {controller: ndi_smc, ks: [50.0, 40.0, 4.0, 10.0], label: "NDI-SMC/SMDO, paper's 25 % K_s"}
    - {controller: ndi_smc, ks: [150.0, 90.0, 5.0, 12.0], label: "NDI-SMC/SMDO, paper's 50 % K_s"}
