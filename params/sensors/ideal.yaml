# Ideal sensors and link: exact IMU at every tick, mocap without latency, noise or loss, ESC every tick.
sensors:
  description: ideal sensors, perfect link (for the bridge-equivalence test)
imu:
  gyro_noise_density: 0.0
  gyro_bias_sigma: 0.0
  gyro_bias_walk: 0.0
  gyro_range: 100.0
  accel_noise_density: 0.0
  accel_bias_sigma: 0.0
  accel_bias_walk: 0.0
  accel_range: 1000.0
  bandwidth_hz: 256.0
  quantization_bits: 0
mocap:
  rate_hz: 120.0
  latency_s: 0.0
  position_noise_m: 0.0
  attitude_noise_rad: 0.0
wifi:
  latency_s: 0.0
  jitter_s: 0.0
  loss: 0.0
  burst_mean_s: 0.0
  burst_gap_mean_s: 1.0
  reorder: 0.0
esc:
  rate_hz: 512.0
  delay_s: 0.0
  noise_rel: 0.0
