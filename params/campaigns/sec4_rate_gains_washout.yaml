# The gains search of sec4_rate_gains.yaml with INDI's wash-out scaled with the control rate
# (0.04 x rate: 4 Hz at 100 Hz, 20 Hz at 500 Hz, 160 Hz at 4 kHz), as sec4_rate.yaml's second
# variant. INDI-SMC/SMDO only: NDI-SMC/SMDO does not use the filtered angular acceleration (its
# flights under both wash-outs are the same: every window of sec4_rate's NDI runs identical), and
# the 500 Hz searches are sec4_rate_gains's (20 Hz). 5 rates x 3 cases = 15 searches.
# Run:    sitl campaign sec4_rate_gains_washout --out runs/campaigns/sec4_rate_gains_washout --workers 1
campaign:
  description: "Sec. 4 gains search against the control rate, INDI's wash-out 0.04 x rate"
  scenario: sim_fault50
  mode: tune
factors:
  variant:
    - {label: "paper, wash-out 0.04 x rate", set: {washout_cutoff_per_rate: 0.04}}
  control_rate_hz: [100.0, 200.0, 1000.0, 2000.0, 4000.0]
  plant_rate_multiple: 4
  scenario: [sim_nofault, sim_fault25, sim_fault50]
  controller:
    - {controller: indi_smc, label: "INDI-SMC/SMDO"}
tune:
  channels: "p,q,r,T"
  max_lost_s: 0.1
  tolerance: 0.2
  max_flights: 30
