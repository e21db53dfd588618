# The Sec. 5 flight tests in process (ideal sensors and link, 512 Hz, the flight scenarios and gains):
# what the plant and the manoeuvre do without the emulated sensors, one change at a time, by the
# four flight-test controllers. The sensor and link variants need the MAVLink transport
# (sec5_ablation.yaml). `sitl campaign claims DIR` judges the seven Sec. 5 claims per variant.
# 7 variants x 2 flights x 4 controllers = 56 runs.
# Run:    sitl campaign sec5_inprocess --out runs/campaigns/sec5_inprocess --workers 1
campaign:
  description: "Sec. 5 flight tests in process: plant and manoeuvre switched one at a time"
  scenario: flight_fault55
  worst_count: 0
factors:
  variant:
    - {label: "paper (ideal sensors)", set: {}}
    - {label: "no rotor lag", set: {actuator_time_constant_s: 0.0}}
    - {label: "hover aerodynamics", set: {plant_aerodynamics: hover}}
    - {label: "doublet 5 deg", set: {doublet_amplitude_deg: 5.0}}
    - {label: "doublet 20 deg", set: {doublet_amplitude_deg: 20.0}}
    - {label: "doublet transition 0.05 s", set: {doublet_transition_s: 0.05}}
    - {label: "doublet transition 0.5 s", set: {doublet_transition_s: 0.5}}
  scenario: [flight_nofault, flight_fault55]
  controller:
    - {controller: flight_indi_smc, label: "INDI-S/S"}
    - {controller: flight_ndi_smc, ks: [20.0, 20.0, 1.0, 1.0], label: "NDI-S/S"}
    - {controller: flight_ndi_smc, label: "NDI-S/S-HG"}
    - {controller: flight_ndi_smc, ks: [80.0, 100.0, 20.0, 10.0], label: "NDI-S/S-VHG"}
