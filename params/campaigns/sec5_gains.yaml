# The smallest holding switching gains (the gains search, `sitl tune`, every probe a two-process
# MAVLink flight with the emulated sensors) of the flight-test controllers in the paper's two
# flights: INDI-SMC/SMDO from diag(20, 20, 1, 1), NDI-SMC/SMDO from the HG gains diag(20, 50, 20, 10).
# 2 flights x 2 controllers = 4 searches.
# Run:    sitl campaign sec5_gains --out runs/campaigns/sec5_gains --workers 1
campaign:
  description: "Sec. 5 gains search over MAVLink, both flights"
  scenario: flight_fault55
  transport: mavlink
  mode: tune
factors:
  scenario: [flight_nofault, flight_fault55]
  controller:
    - {controller: flight_indi_smc, label: "INDI-S/S"}
    - {controller: flight_ndi_smc, label: "NDI-S/S"}
tune:
  channels: "p,q,r,T"
  max_lost_s: 0.1
  tolerance: 0.05
  max_flights: 60
