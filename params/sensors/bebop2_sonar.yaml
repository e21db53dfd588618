# The flight-test sensors of bebop2_flight.yaml and the Bebop 2's downward sonar (sitl/sensors/sonar.py:
# 100 Hz, 1 cm noise, 0.1 to 7 m, 20 ms latency, from Paparazzi's Bebop sonar driver and simulator).
sensors:
  description: Bebop 2 in the TU Delft CyberZoo, with its downward sonar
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
sonar:
  enabled: true
  rate_hz: 100.0                    # Paparazzi sonar_bebop.c: one echo every 10 ms
  noise_m: 0.01                     # Paparazzi NPS_SONAR_NOISE_STD_DEV
  min_range_m: 0.1                  # sonar_bebop.c: Bound(distance, 0.1, 7.0)
  max_range_m: 7.0
  latency_s: 0.02                   # 5-sample median filter at 100 Hz
