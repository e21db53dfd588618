# The second half of sec5_ablation.yaml (the same factors, scenarios, controllers and values; its
# variants from "ESC telemetry absent" on: the ESC telemetry absent, all sensors and the link ideal,
# the plant (no rotor lag, hover aerodynamics) and the manoeuvre (doublet amplitude and transition)),
# so that the grid can be flown in two sittings on a shared machine: sec5_ablation_indi.yaml and the
# first ten variants of sec5_ablation.yaml were flown first (docs/sampling_rate.md).
# 8 variants x 2 flights x 4 controllers = 64 two-process runs.
# Run:    sitl campaign sec5_ablation_rest --out runs/campaigns/sec5_ablation_rest --workers 1
# Claims: sitl campaign claims runs/campaigns/sec5_ablation_rest
campaign:
  description: "Sec. 5 ablation over MAVLink, its second half: ESC absent, ideal sensors, the plant and the manoeuvre"
  scenario: flight_fault55
  transport: mavlink
  worst_count: 0
factors:
  variant:
    - {label: "ESC telemetry absent", set: {sensors_set: {esc: {rate_hz: 0.0}}}}
    - {label: "ideal sensors and link", set: {sensors_set: {
        imu: {gyro_noise_density: 0.0, gyro_bias_sigma: 0.0, gyro_bias_walk: 0.0, accel_noise_density: 0.0,
              accel_bias_sigma: 0.0, accel_bias_walk: 0.0, quantization_bits: 0},
        mocap: {latency_s: 0.0, position_noise_m: 0.0, attitude_noise_rad: 0.0},
        wifi: {latency_s: 0.0, jitter_s: 0.0, loss: 0.0, burst_mean_s: 0.0, reorder: 0.0},
        esc: {rate_hz: 512.0, delay_s: 0.0, noise_rel: 0.0}}}}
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
