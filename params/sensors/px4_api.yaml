# The sensors PX4's simulator API adds to the plant's own (sitl run --api px4): barometer and
# magnetometer in HIL_SENSOR, GPS as HIL_GPS. Models: sitl/sensors/px4_sensors.py. The IMU and the
# mocap pose (sent as ODOMETRY, vision) are the scenario's sensors file's.
description: barometer, magnetometer and GPS for a PX4 autopilot (typical MEMS and u-blox figures)
barometer:
  rate_hz: 50.0
  noise_hpa: 0.01          # about 8 cm of altitude
  temperature_c: 20.0
magnetometer:
  rate_hz: 100.0
  noise_gauss: 0.002
  declination_deg: 2.0     # Delft, 2026 (WMM, rounded)
  inclination_deg: 67.0
  strength_gauss: 0.49
gps:
  rate_hz: 10.0
  horizontal_noise_m: 0.3
  vertical_noise_m: 0.5
  velocity_noise_m_s: 0.05
  satellites: 12
