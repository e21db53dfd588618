# Monte Carlo: 1000 random flights per controller (the same 1000 cases for each): the faulty
# rotor, its severity and time, the gusts (peak, direction, timing), a constant wind, Dryden
# turbulence, the controller's inertia error and the noise seed, all drawn at random.
# 1000 x 3 = 3000 runs of the Sec. 4 flight (12 s).
# Run:    sitl campaign monte_carlo --out runs/campaigns/monte_carlo
# Report: sitl campaign report runs/campaigns/monte_carlo   (survival with Wilson 95 % intervals)
campaign:
  description: "Monte Carlo: survival rate per controller with its 95 % interval, and the worst cases"
  scenario: sim_fault50
  seed: 2024
  samples: 1000
  worst_metric: rms_error_post_fault_deg
  worst_count: 10
factors:
  fault_rotor: {distribution: integers, low: 1, high: 4}
  fault_mu: {distribution: uniform, low: 0.0, high: 1.0}
  fault_time_s: {distribution: uniform, low: 3.0, high: 7.0}
  gust_peak_m_s: {distribution: uniform, low: 0.0, high: 5.0}
  gust_direction_deg: {distribution: uniform, low: 0.0, high: 360.0}
  gust_delay_s: {distribution: uniform, low: -1.0, high: 1.0}
  wind_speed_m_s: {distribution: uniform, low: 0.0, high: 3.0}
  wind_direction_deg: {distribution: uniform, low: 0.0, high: 360.0}
  dryden_sigma_m_s: {distribution: uniform, low: 0.0, high: 1.0}
  inertia_scale: {distribution: uniform, low: 0.5, high: 1.0}
  seed: {distribution: integers, low: 0, high: 1000000}
  controller:
    - {controller: indi_smc, label: "INDI-SMC/SMDO"}
    - {controller: ndi_smc, ks: [150.0, 90.0, 5.0, 12.0], label: "NDI-SMC/SMDO (paper's 50 % K_s)"}
    - {controller: indi, label: "INDI"}
