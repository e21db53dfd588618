# Why Sec. 5 does not fully reproduce: the paper's two flight tests (no fault; rotor 3 damaged,
# 45 % effectiveness remaining) flown over MAVLink with the emulated sensors, one change at a time
# to the sensors, the link, the plant and the manoeuvre, by the four flight-test controllers of the
# Sec. 5 study (INDI-SMC/SMDO diag(20, 20, 1, 1); NDI-SMC/SMDO with INDI's gains, HG diag(20, 50,
# 20, 10), VHG diag(80, 100, 20, 10)). `sitl campaign claims DIR` judges the seven Sec. 5 claims
# per variant, with the band at 3, 10 and 30 K_s dt and the allowance at 0.1, 0.5 and 1 s.
# "mocap loss ideal" is the Wi-Fi's loss and bursts off (the mocap frames are what the link
# carries); "Wi-Fi ideal" also removes its latency, jitter and reordering.
# 18 variants x 2 flights x 4 controllers = 144 two-process runs (VHG without fault is not a claim's
# run; it is flown since a grid has it).
# Run:    sitl campaign sec5_ablation --out runs/campaigns/sec5_ablation --workers 1
# Claims: sitl campaign claims runs/campaigns/sec5_ablation
campaign:
  description: "Sec. 5 ablation over MAVLink: sensors, link, plant and manoeuvre switched one at a time"
  scenario: flight_fault55
  transport: mavlink
  worst_count: 0
factors:
  variant:
    - {label: "paper", set: {}}
    - {label: "IMU noise off", set: {sensors_set: {imu: {gyro_noise_density: 0.0, accel_noise_density: 0.0}}}}
    - {label: "IMU bias walk off", set: {sensors_set: {imu: {gyro_bias_walk: 0.0, accel_bias_walk: 0.0}}}}
    - {label: "IMU quantisation off", set: {sensors_set: {imu: {quantization_bits: 0}}}}
    - {label: "IMU noise + quantisation off",
       set: {sensors_set: {imu: {gyro_noise_density: 0.0, accel_noise_density: 0.0, quantization_bits: 0}}}}
    - {label: "mocap latency 0", set: {sensors_set: {mocap: {latency_s: 0.0}}}}
    - {label: "mocap at 512 Hz", set: {sensors_set: {mocap: {rate_hz: 512.0}}}}
    - {label: "mocap loss 0", set: {sensors_set: {wifi: {loss: 0.0, burst_mean_s: 0.0}}}}
    - {label: "Wi-Fi ideal",
       set: {sensors_set: {wifi: {latency_s: 0.0, jitter_s: 0.0, loss: 0.0, burst_mean_s: 0.0, reorder: 0.0}}}}
    - {label: "ESC telemetry ideal", set: {sensors_set: {esc: {rate_hz: 512.0, delay_s: 0.0, noise_rel: 0.0}}}}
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
