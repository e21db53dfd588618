# Why Sec. 4 does not reproduce: the paper's three Sec. 4 cases flown again with one change at a
# time to the plant, the filters and the manoeuvres (and the combinations the explanations name),
# each by INDI-SMC/SMDO with diag(2, 2, 0.5, 1) and NDI-SMC/SMDO with the paper's gains of each
# case (and with INDI's gains, for the claim that they do not hold after the 50 % fault).
# Every run records the crash, the time off the band per channel (with the band at 3, 10 and 30
# K_s dt), the true perturbation max |eps| before and after the fault, max |nu_eq| and the RMS
# errors; `sitl campaign claims DIR` judges the paper's eight claims on every variant, also with
# the allowance at 0.1, 0.5 and 1 s. A variant lists only what it changes (the paper's value of a
# switch is the "paper" variant: a variant that restated it would be the same run).
# 42 variants x 3 cases x 5 controllers = 630 runs.
# Run:    sitl campaign sec4_ablation --out runs/campaigns/sec4_ablation --workers 2
# Claims: sitl campaign claims runs/campaigns/sec4_ablation
campaign:
  description: "Sec. 4 ablation: plant, filters and manoeuvres switched one at a time, the claims judged on each"
  scenario: sim_fault50
  worst_count: 0
factors:
  variant:
    - {label: "paper", set: {}}
    # the plant: the controllers' simplified model, or one of its effects removed
    - {label: "simplified plant", set: {plant_model: simplified}}
    - {label: "hover aerodynamics", set: {plant_aerodynamics: hover}}
    - {label: "no rotor in-plane moments", set: {rotor_inplane_moments: false}}
    - {label: "no gyroscopic moment", set: {gyroscopic_moment: false}}
    - {label: "no spin-up torque", set: {spin_up_torque: false}}
    - {label: "no rotor lag", set: {actuator_time_constant_s: 0.0}}
    # the model error and the environment
    - {label: "exact inertia", set: {inertia_scale: 1.0}}
    - {label: "no gusts", set: {gust_peak_m_s: 0.0}}
    - {label: "doublets 0 deg", set: {doublet_amplitude_deg: 0.0}}
    - {label: "doublets 5 deg", set: {doublet_amplitude_deg: 5.0}}
    - {label: "doublets 20 deg", set: {doublet_amplitude_deg: 20.0}}
    # INDI's measurements and the rate
    - {label: "wash-out 5 Hz", set: {washout_cutoff_hz: 5.0}}
    - {label: "wash-out 10 Hz", set: {washout_cutoff_hz: 10.0}}
    - {label: "wash-out 40 Hz", set: {washout_cutoff_hz: 40.0}}
    - {label: "undelayed Omega_dot_0", set: {angular_acceleration: ideal}}
    - {label: "no input synchronisation", set: {angular_acceleration: washout_unsynchronised}}
    - {label: "1000 Hz control", set: {control_rate_hz: 1000.0}}
    # the combinations the explanations name
    - {label: "simplified plant + undelayed", set: {plant_model: simplified, angular_acceleration: ideal}}
    - {label: "no spin-up + undelayed", set: {spin_up_torque: false, angular_acceleration: ideal}}
    - {label: "no spin-up + no lag + undelayed",
       set: {spin_up_torque: false, actuator_time_constant_s: 0.0, angular_acceleration: ideal}}
    - {label: "exact inertia + no spin-up", set: {inertia_scale: 1.0, spin_up_torque: false}}
    - {label: "exact inertia + wash-out 10 Hz", set: {inertia_scale: 1.0, washout_cutoff_hz: 10.0}}
    - {label: "no gusts + doublets 0 deg", set: {gust_peak_m_s: 0.0, doublet_amplitude_deg: 0.0}}
    - {label: "no in-plane moments + no gusts", set: {rotor_inplane_moments: false, gust_peak_m_s: 0.0}}
    - {label: "simplified plant + no lag", set: {plant_model: simplified, actuator_time_constant_s: 0.0}}
    - {label: "simplified plant + no lag + undelayed",
       set: {plant_model: simplified, actuator_time_constant_s: 0.0, angular_acceleration: ideal}}
    - {label: "simplified plant + undelayed + 1000 Hz",
       set: {plant_model: simplified, angular_acceleration: ideal, control_rate_hz: 1000.0}}
    - {label: "simplified plant + no lag + undelayed + 1000 Hz",
       set: {plant_model: simplified, actuator_time_constant_s: 0.0, angular_acceleration: ideal,
             control_rate_hz: 1000.0}}
    - {label: "simplified plant + no lag + undelayed + doublets 0 deg",
       set: {plant_model: simplified, actuator_time_constant_s: 0.0, angular_acceleration: ideal,
             doublet_amplitude_deg: 0.0}}
    - {label: "hover aero + no gusts + doublets 0 deg",
       set: {plant_aerodynamics: hover, gust_peak_m_s: 0.0, doublet_amplitude_deg: 0.0}}
    - {label: "simplified plant + exact inertia + no lag + undelayed",
       set: {plant_model: simplified, inertia_scale: 1.0, actuator_time_constant_s: 0.0,
             angular_acceleration: ideal}}
    - {label: "no in-plane moments + no gusts + doublets 5 deg",
       set: {rotor_inplane_moments: false, gust_peak_m_s: 0.0, doublet_amplitude_deg: 5.0}}
    # which part of the simplified plant INDI needs with rotors without lag and an undelayed Omega_dot_0
    - {label: "no lag + undelayed", set: {actuator_time_constant_s: 0.0, angular_acceleration: ideal}}
    - {label: "no spin-up + no lag", set: {spin_up_torque: false, actuator_time_constant_s: 0.0}}
    - {label: "hover aero + no spin-up + no lag + undelayed",
       set: {plant_aerodynamics: hover, spin_up_torque: false, actuator_time_constant_s: 0.0,
             angular_acceleration: ideal}}
    - {label: "no gyro + no spin-up + no lag + undelayed",
       set: {gyroscopic_moment: false, spin_up_torque: false, actuator_time_constant_s: 0.0,
             angular_acceleration: ideal}}
    - {label: "no in-plane + no spin-up + no lag + undelayed",
       set: {rotor_inplane_moments: false, spin_up_torque: false, actuator_time_constant_s: 0.0,
             angular_acceleration: ideal}}
    # the smallest set: hover aerodynamics, no spin-up torque, no rotor lag, undelayed Omega_dot_0,
    # each of the four put back in turn, and the set with the exact inertia added
    - {label: "hover aero + no lag + undelayed",
       set: {plant_aerodynamics: hover, actuator_time_constant_s: 0.0, angular_acceleration: ideal}}
    - {label: "hover aero + no spin-up + undelayed",
       set: {plant_aerodynamics: hover, spin_up_torque: false, angular_acceleration: ideal}}
    - {label: "hover aero + no spin-up + no lag",
       set: {plant_aerodynamics: hover, spin_up_torque: false, actuator_time_constant_s: 0.0}}
    - {label: "hover aero + no spin-up + no lag + undelayed + exact inertia",
       set: {plant_aerodynamics: hover, spin_up_torque: false, actuator_time_constant_s: 0.0,
             angular_acceleration: ideal, inertia_scale: 1.0}}
  scenario: [sim_nofault, sim_fault25, sim_fault50]
  controller:
    - {controller: indi_smc, label: "INDI-SMC/SMDO"}
    - {controller: ndi_smc, label: "NDI-SMC/SMDO, no-fault K_s"}
    - {controller: ndi_smc, ks: [50.0, 40.0, 4.0, 10.0], label: "NDI-SMC/SMDO, paper's 25 % K_s"}
    - {controller: ndi_smc, ks: [150.0, 90.0, 5.0, 12.0], label: "NDI-SMC/SMDO, paper's 50 % K_s"}
    - {controller: ndi_smc, ks: [2.0, 2.0, 0.5, 1.0], label: "NDI-SMC/SMDO, INDI's K_s"}
