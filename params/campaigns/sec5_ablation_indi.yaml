# The sensor and link half of sec5_ablation (same variants, same scenarios, unchanged), flown by
# INDI-SMC/SMDO only: which emulated sensor or link property makes INDI's s_r leave its band for
# ~0.8 s in both flight tests. Written because the full 144-run grid takes ~90 min at one worker
# on a shared machine (38 s per two-process run); this subset is its INDI rows of variants 1-12.
# 12 variants x 2 flights = 24 two-process runs.
# Run:    sitl campaign sec5_ablation_indi --out runs/campaigns/sec5_ablation_indi --workers 1 --no-figures
# Claims: sitl campaign claims runs/campaigns/sec5_ablation_indi  (only C1, INDI's, is judged)
campaign:
  description: "Sec. 5 ablation over MAVLink, INDI-SMC/SMDO only: sensors and link switched one at a time"
  scenario: flight_fault55
  transport: mavlink
  worst_count: 0
factors:
  variant:
    - {label: "paper", set: {}}
    - {label: "IMU noise + quantisation off",
       set: {sensors_set: {imu: {gyro_noise_density: 0.0, accel_noise_density: 0.0, quantization_bits: 0}}}}
    - {label: "ideal sensors and link", set: {sensors_set: {
        imu: {gyro_noise_density: 0.0, gyro_bias_sigma: 0.0, gyro_bias_walk: 0.0, accel_noise_density: 0.0,
              accel_bias_sigma: 0.0, accel_bias_walk: 0.0, quantization_bits: 0},
        mocap: {latency_s: 0.0, position_noise_m: 0.0, attitude_noise_rad: 0.0},
        wifi: {latency_s: 0.0, jitter_s: 0.0, loss: 0.0, burst_mean_s: 0.0, reorder: 0.0},
        esc: {rate_hz: 512.0, delay_s: 0.0, noise_rel: 0.0}}}}
    - {label: "IMU noise off", set: {sensors_set: {imu: {gyro_noise_density: 0.0, accel_noise_density: 0.0}}}}
    - {label: "IMU quantisation off", set: {sensors_set: {imu: {quantization_bits: 0}}}}
    - {label: "IMU bias walk off", set: {sensors_set: {imu: {gyro_bias_walk: 0.0, accel_bias_walk: 0.0}}}}
    - {label: "ESC telemetry ideal", set: {sensors_set: {esc: {rate_hz: 512.0, delay_s: 0.0, noise_rel: 0.0}}}}
    - {label: "Wi-Fi ideal",
       set: {sensors_set: {wifi: {latency_s: 0.0, jitter_s: 0.0, loss: 0.0, burst_mean_s: 0.0, reorder: 0.0}}}}
    - {label: "mocap latency 0", set: {sensors_set: {mocap: {latency_s: 0.0}}}}
    - {label: "mocap at 512 Hz", set: {sensors_set: {mocap: {rate_hz: 512.0}}}}
    - {label: "mocap loss 0", set: {sensors_set: {wifi: {loss: 0.0, burst_mean_s: 0.0}}}}
    - {label: "ESC telemetry absent", set: {sensors_set: {esc: {rate_hz: 0.0}}}}
  scenario: [flight_nofault, flight_fault55]
  controller:
    - {controller: flight_indi_smc, label: "INDI-S/S"}
