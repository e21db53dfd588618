# The smallest holding switching gains (the gains search, sitl tune) of both controllers in the
# three Sec. 4 cases against the control rate, under the paper's setup (wash-out held at 20 Hz)
# and under the four changes of the Sec. 4 ablation; the plant as in sec4_rate.yaml (at least 4x
# the control rate and at least 2 kHz). The scaled wash-out is sec4_rate_gains_washout.yaml (it
# changes INDI-SMC/SMDO only). Six of sec4_rate's seven rates (300 Hz left out: 200 and 500 Hz
# bracket it); the search's tolerance 20 % (the bracket [fails_below, ks] is reported) and at most
# 30 flights per search. 2 variants x 6 rates x 3 cases x 2 controllers = 72 searches, each from
# the controller file's gains.
# Run:    sitl campaign sec4_rate_gains --out runs/campaigns/sec4_rate_gains --workers 1
campaign:
  description: "Sec. 4 gains search against the control rate, paper's setup and four changes"
  scenario: sim_fault50
  mode: tune
factors:
  variant:
    - {label: "paper, wash-out 20 Hz", set: {}}
    - {label: "four changes",
       set: {plant_aerodynamics: hover, spin_up_torque: false, actuator_time_constant_s: 0.0,
             angular_acceleration: ideal}}
  control_rate_hz: [100.0, 200.0, 500.0, 1000.0, 2000.0, 4000.0]
  plant_rate_multiple: 4
  scenario: [sim_nofault, sim_fault25, sim_fault50]
  controller:
    - {controller: indi_smc, label: "INDI-SMC/SMDO"}
    - {controller: ndi_smc, label: "NDI-SMC/SMDO"}
tune:
  channels: "p,q,r,T"
  max_lost_s: 0.1
  tolerance: 0.2
  max_flights: 30
