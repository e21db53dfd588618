# The paper's flight-test sensors (Sec. 5.1): MPU-6050 IMU, OptiTrack at 120 Hz over Wi-Fi, ESC rpm.
# Figures from ../shared/reference/indi_practice.md; Wi-Fi figures are defensible defaults.
sensors:
  description: Bebop 2 in the TU Delft CyberZoo
imu:
  gyro_noise_density: 8.7e-5        # 0.005 deg/s/sqrt(Hz)
  gyro_bias_sigma: 0.01             # rad/s left after the stack's ground calibration (~0.6 deg/s)
  gyro_bias_walk: 1.0e-4            # rad/s/sqrt(s)
  gyro_range: 17.45                 # 1000 deg/s
  accel_noise_density: 3.9e-3       # 400 ug/sqrt(Hz)
  accel_bias_sigma: 0.05            # m/s^2 after calibration
  accel_bias_walk: 1.0e-4
  accel_range: 78.5                 # 8 g
  bandwidth_hz: 256.0               # DLPF 256 Hz
  quantization_bits: 16
mocap:
  rate_hz: 120.0                    # paper Sec. 5.1
  latency_s: 0.0058                 # camera 5.6 ms + NatNet 0.2 ms
  position_noise_m: 2.0e-4
  attitude_noise_rad: 1.0e-3
wifi:
  latency_s: 0.008                  # one way
  jitter_s: 0.003                   # exponential extra delay, mean
  loss: 0.02
  burst_mean_s: 0.05
  burst_gap_mean_s: 10.0
  reorder: 0.01
esc:
  rate_hz: 128.0
  delay_s: 0.002
  noise_rel: 1.0e-3
