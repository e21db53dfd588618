# Flight-stack settings of the RotorPy peer flight (docs/px4_api.md): default.yaml at 256 Hz.
stack:
  description: 256 Hz loop for the RotorPy peer flight (RotorPy steps at the loop rate; PX4 SITL runs its IMU at 250 Hz)
  loop_rate_hz: 256.0
  system_id: 1
  plant_system_id: 100
  realtime_poll_s: 0.0005          # real time: poll for the IMU sample from this long before it is due
estimator:
  mocap_attitude_gain: 0.2
  mocap_position_gain: 0.3
  mocap_velocity_gain: 6.0
  gyro_bias_gain: 0.01
  history_s: 0.5
  actuator_model_gain: 0.075       # 1 - exp(-dt / tau): RotorPy tau_m 0.05 s at 256 Hz
  esc_timeout_s: 0.1
failsafe:
  mocap_timeout_s: 0.5
  descent_rate_m_s: 1.5
  landed_thrust_ratio: 0.6
  landed_time_s: 0.25
  landing_margin_s: 1.0
  imu_timeout_s: 0.05
  plant_timeout_s: 3.0
