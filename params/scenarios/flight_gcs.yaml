# A flight from a ground station: the Sec. 5 vehicle, sensors and INDI-SMC/SMDO gains, on the
# ground and disarmed at start; no scripted faults (inject them with MAV_CMD_INJECT_FAILURE).
# MISSION, if a ground station selects it, flies the pitch doublet from that moment.
scenario:
  description: "Sec. 5 vehicle flown from a ground station (start disarmed on the ground)"
  duration_s: 120.0
  control_rate_hz: 512.0
  plant_rate_hz: 2048.0
  seed: 1
  initial_height_m: 0.0
airframe: bebop2
controller: flight_indi_smc
sensors: bebop2_flight
stack: gcs
model_uncertainty:
  inertia_scale: 1.0
commands:
  height_m: 1.0
  doublets:
    - {axis: pitch, amplitude_deg: 10.0, start_s: 1.0, half_period_s: 2.0, transition_s: 0.15}
wind:
  gusts: []
faults: []
metrics:
  post_fault_from_s: 1.0
  crash_touchdown_speed_m_s: 2.0
