# What remains of INDI-SMC/SMDO's s_r loss (Sec. 5 flight tests over MAVLink) with the IMU noise
# off: the two emulated-sensor properties that "ideal sensors and link" removes and no single
# variant of sec5_ablation does (the IMU's constant bias, the mocap's pose noise), each removed on
# top of "IMU noise off". Nothing else changed (scenarios, gains, thresholds as in sec5_ablation).
# 2 variants x 2 flights = 4 two-process runs.
# Run:    sitl campaign sec5_ablation_indi_residual --out runs/campaigns/sec5_ablation_indi_residual --workers 1 --no-figures
# Claims: sitl campaign claims runs/campaigns/sec5_ablation_indi_residual  (only C1 is judged)
campaign:
  description: "Sec. 5 over MAVLink, INDI-SMC/SMDO: IMU noise off plus the IMU bias or the mocap noise off"
  scenario: flight_fault55
  transport: mavlink
  worst_count: 0
factors:
  variant:
    - {label: "IMU noise + constant bias off",
       set: {sensors_set: {imu: {gyro_noise_density: 0.0, accel_noise_density: 0.0, gyro_bias_sigma: 0.0,
                                 accel_bias_sigma: 0.0}}}}
    - {label: "IMU noise + mocap noise off",
       set: {sensors_set: {imu: {gyro_noise_density: 0.0, accel_noise_density: 0.0},
                           mocap: {position_noise_m: 0.0, attitude_noise_rad: 0.0}}}}
  scenario: [flight_nofault, flight_fault55]
  controller:
    - {controller: flight_indi_smc, label: "INDI-S/S"}
