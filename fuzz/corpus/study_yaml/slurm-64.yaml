# The Slurm check's study (scripts/slurm-test.sh): 64 short tasks, the same table locally and as a job array.
name: slurm-64
description: 2 controllers x 4 k1 x 8 seeds of an 11-s step
scenarios: [step]
controllers: [bs-smc, abs-smc]
grid:
  - key: controller.gains.k1
    values: [[4, 4], [6, 6], [8, 8], [12, 12]]
  - key: scenario.duration_s
    values: [11]
seeds: {from: 1, count: 8}
