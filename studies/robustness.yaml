# `softankle robustness`: BS-SMC and ABS-SMC on the paper's sine without and with each of its five subjects, over a
# Latin-hypercube sample of the true robot's and the patients' unknowns, two seeds each: 6 scenarios x 2 controllers
# x 16 samples x 2 seeds = 384 runs (docs/studies.md, "Robustness").
#   softankle robustness --out results/robustness
# The robot's unknowns are the calibration's: `uncertainty: shipped` draws config/uncertainty.yaml's eight parameters
# over the ranges `softankle calibrate` draws from (each range's source is in that file). Then two the calibration
# does not draw (docs/studies.md says why each):
#   truth.muscle_spread             0 to 0.06      per-muscle strength spread (shipped 0.03)
#   subjects.impedance_ranges.*     lowest passive stiffness 10-30 and highest 40-80 N m/rad (the paper's range
#                                   20-50 widened), highest damping 0.3-1.0 N m s/rad (0.5 in subjects.yaml)
name: robustness
description: BS-SMC and ABS-SMC over sampled true robots and patients, Table 7's figures
scenarios: [sine-no-subject, sine-subject-1, sine-subject-2, sine-subject-3, sine-subject-4, sine-subject-5]
controllers: [bs-smc, abs-smc]
sample:
  method: latin-hypercube
  count: 16
  seed: 2018
  uncertainty: shipped
  parameters:
    - {key: truth.muscle_spread, from: 0.0, to: 0.06}
    - {key: subjects.impedance_ranges.dp_stiffness_min_nm_per_rad, from: 10.0, to: 30.0}
    - {key: subjects.impedance_ranges.dp_stiffness_max_nm_per_rad, from: 40.0, to: 80.0}
    - {key: subjects.impedance_ranges.damping_max_nms_per_rad, from: 0.3, to: 1.0}
seeds: [1, 2]
metrics: [angle_me_deg, angle_ae_deg, angle_rmsd_deg, angle_me_pct, angle_ae_pct, desired_range_deg, samples]
