# The gains search for the paper's three Sec. 4 cases: the smallest K_s per channel that keeps
# every sliding variable on its band (each off it at most 0.1 s, no crash), within 5 %, for
# INDI-SMC/SMDO and NDI-SMC/SMDO, beside the paper's diag(2, 2, 0.5, 1) (INDI, all cases) and
# diag(4, 5, 3, 8), diag(50, 40, 4, 10), diag(150, 90, 5, 12) (NDI), and the ratio NDI/INDI.
# 3 x 2 = 6 searches, each starting from the controller file's gains.
# Run:    sitl campaign sec4_gains --out runs/campaigns/sec4_gains
campaign:
  description: "Sec. 4 gains search: the smallest switching gains, INDI-SMC/SMDO against NDI-SMC/SMDO"
  scenario: sim_fault50
  mode: tune
factors:
  scenario: [sim_nofault, sim_fault25, sim_fault50]
  controller:
    - {controller: indi_smc, label: "INDI-SMC/SMDO"}
    - {controller: ndi_smc, label: "NDI-SMC/SMDO"}
tune:
  channels: "p,q,r,T"
  max_lost_s: 0.1
  tolerance: 0.05
