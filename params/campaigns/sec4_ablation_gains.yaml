# The smallest switching gains of both controllers (the gains search, sitl tune) in the paper's
# three Sec. 4 cases, under the paper's setup and under the changes the ablation
# (sec4_ablation.yaml) found to reproduce claims: the hover aerodynamics (NDI's claims in the
# no-fault and 25 % cases), and the hover aerodynamics without spin-up torque and rotor lag with
# an undelayed Omega_dot_0 (INDI's fixed-gain claim as well), without the hover aerodynamics, and
# the latter with the exact inertia. Each search starts from the controller file's gains:
# 5 variants x 3 cases x 2 controllers = 30 searches.
# Run:    sitl campaign sec4_ablation_gains --out runs/campaigns/sec4_ablation_gains --workers 2
campaign:
  description: "Sec. 4 gains search under the paper's setup and the ablation's reproducing changes"
  scenario: sim_fault50
  mode: tune
factors:
  variant:
    - {label: "paper", set: {}}
    - {label: "hover aerodynamics", set: {plant_aerodynamics: hover}}
    - {label: "no spin-up + no lag + undelayed",
       set: {spin_up_torque: false, actuator_time_constant_s: 0.0, angular_acceleration: ideal}}
    - {label: "hover aero + no spin-up + no lag + undelayed",
       set: {plant_aerodynamics: hover, spin_up_torque: false, actuator_time_constant_s: 0.0,
             angular_acceleration: ideal}}
    - {label: "hover aero + no spin-up + no lag + undelayed + exact inertia",
       set: {plant_aerodynamics: hover, spin_up_torque: false, actuator_time_constant_s: 0.0,
             angular_acceleration: ideal, inertia_scale: 1.0}}
  scenario: [sim_nofault, sim_fault25, sim_fault50]
  controller:
    - {controller: indi_smc, label: "INDI-SMC/SMDO"}
    - {controller: ndi_smc, label: "NDI-SMC/SMDO"}
tune:
  channels: "p,q,r,T"
  max_lost_s: 0.1
  tolerance: 0.05
