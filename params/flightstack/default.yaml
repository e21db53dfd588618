# Flight-stack settings for MAVLink runs (estimation, failsafes, loop).
stack:
  description: Paparazzi-like 512 Hz loop on a Bebop 2
  loop_rate_hz: 512.0
  system_id: 1
  plant_system_id: 100
  realtime_poll_s: 0.0005          # real time: poll for the IMU sample from this long before it is due
estimator:
  mocap_attitude_gain: 0.2
  mocap_position_gain: 0.3
  mocap_velocity_gain: 6.0
  gyro_bias_gain: 0.01
  history_s: 0.5
  actuator_model_gain: 0.08
  esc_timeout_s: 0.1
failsafe:
  mocap_timeout_s: 0.5
  descent_rate_m_s: 1.5
  landed_thrust_ratio: 0.6
  landed_time_s: 0.25
  landing_margin_s: 1.0
  imu_timeout_s: 0.05
  plant_timeout_s: 3.0
  stall_s: 0.1                   # real time: a loop gap longer than this is a stall (an event)
