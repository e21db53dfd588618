# The fault envelope: which rotor faults each controller survives, with light turbulence.
# Every rotor, its effectiveness mu from 0 to 1 in steps of 0.05, three turbulence (gust) seeds,
# with INDI-SMC/SMDO, NDI-SMC/SMDO with the paper's 50 % gains and plain INDI:
# 4 x 21 x 3 x 3 = 756 runs of the Sec. 4 flight (sim_fault50: gusts, I_bar = 0.7 I, fault at 5 s).
# Run:    sitl campaign fault_envelope --out runs/campaigns/fault_envelope
# Report: sitl campaign report runs/campaigns/fault_envelope   (envelope_<controller>.png heatmaps)
campaign:
  description: "Fault envelope: rotor x severity -> survival, sliding held, post-fault RMS error"
  scenario: sim_fault50
  worst_metric: rms_error_post_fault_deg
  worst_count: 5
overrides:
  scenario:
    wind:
      dryden:                        # the gust seeds: Dryden turbulence on top of the paper's 1-cos gusts
        enabled: true
        sigma_m_s: [0.5, 0.5, 0.25]
factors:
  fault_rotor: [1, 2, 3, 4]
  fault_mu: {start: 0.0, stop: 1.0, step: 0.05}
  seed: [1, 2, 3]                    # scenario.seed: the turbulence realisation
  controller:                        # varies fastest: every case is flown by the three in turn
    - {controller: indi_smc, label: "INDI-SMC/SMDO"}
    - {controller: ndi_smc, ks: [150.0, 90.0, 5.0, 12.0], label: "NDI-SMC/SMDO (paper's 50 % K_s)"}
    - {controller: indi, label: "INDI"}
