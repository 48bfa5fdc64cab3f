# A grid of BS-SMC's and ABS-SMC's gains k1 and h on the paper's sine without subject, two seeds: 32 tasks, about
# 2 s on 2 cores (docs/studies.md).
#   softankle study run studies/gains-grid.yaml --out results/gains-grid
name: gains-grid
description: k1 and h of both sliding-mode controllers on the sine without subject
scenarios: [sine-no-subject]
controllers: [bs-smc, abs-smc]
grid:
  - key: controller.gains.k1
    values: [[4, 4], [6, 6], [8, 8], [12, 12]]
  - key: controller.gains.h
    range: {from: 60, to: 120, count: 2, repeat: 2}
seeds: [1, 2]
metrics: [angle_rmsd_deg, angle_me_deg, actuator_rmsd_mm]
