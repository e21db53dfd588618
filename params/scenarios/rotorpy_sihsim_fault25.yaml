# The peer flight over PX4's simulator API (docs/px4_api.md): RotorPy 3's PX4Multirotor flying PX4's
# SIH quad X (1 kg, RotorPy's px4_sihsim_quadx parameters), this project's INDI-SMC/SMDO as its
# autopilot (flightstack run --simulator px4://...; tests/rotorpy_px4.py drives RotorPy). From
# trimmed hover at 1 m: the Sec. 5 pitch doublet, then rotor 1 (front right, PX4 numbering) loses
# a quarter of its effectiveness at 8 s, applied inside RotorPy: rotorpy_sihsim.yaml with the
# loss this airframe's margins allow (`sitl airframe check px4_sihsim_quadx`: 191 rad/s left at
# 75 %, 10 rad/s at 50 %). The plant-side keys (plant_rate_hz, wind,
# sensors) are this project's plant's: they apply only if the scenario is flown on it.
scenario:
  description: "RotorPy PX4Multirotor (PX4 SIH quad X): pitch doublet, rotor 1 at 75 % from 8 s"
  duration_s: 14.0
  control_rate_hz: 256.0          # RotorPy steps at the loop rate (pure Python: about real time)
  plant_rate_hz: 1024.0
  seed: 0
  initial_height_m: 1.0
airframe: px4_sihsim_quadx
controller: indi_smc_px4_sihsim_quadx   # gains from `sitl tune` on this airframe (px4_sihsim_quadx_sim_*; docs/airframes.md)
sensors: ideal
stack: rotorpy
model_uncertainty:
  inertia_scale: 1.0
commands:
  height_m: 1.0
  doublets:
    - {axis: pitch, amplitude_deg: 10.0, start_s: 2.0, half_period_s: 2.0, transition_s: 0.15}
faults:
  - {rotor: 1, effectiveness: 0.75, time_s: 8.0}
plant:                            # on this project's plant (sitl run): RotorPy's physics model
  aerodynamics: physics
metrics:
  post_fault_from_s: 8.0
