# The smallest holding switching gains (the gains search, sitl tune) of both controllers in the
# Sec. 4 50 % case against the control rate, under the paper's setup (wash-out held at 20 Hz)
# and under the four changes of the Sec. 4 ablation; the plant as in sec4_rate.yaml (at least 4x
# the control rate and at least 2 kHz). Cut for the machine (shared, 2 cores): the 50 % case only,
# five rates 100 Hz - 2 kHz (4 kHz costs as much as all the others together), the fixed wash-out
# only, the search's tolerance 20 % (the bracket [fails_below, ks] is reported) and at most 30
# flights per search. 2 variants x 5 rates x 2 controllers = 20 searches, each from the controller
# file's gains.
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
  control_rate_hz: [100.0, 200.0, 500.0, 1000.0, 2000.0]
  plant_rate_multiple: 4
  scenario: [sim_fault50]
  controller:
    - {controller: indi_smc, label: "INDI-SMC/SMDO"}
    - {controller: ndi_smc, label: "NDI-SMC/SMDO"}
tune:
  channels: "p,q,r,T"
  max_lost_s: 0.1
  tolerance: 0.2
  max_flights: 30
