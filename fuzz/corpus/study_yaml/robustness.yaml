# `softankle robustness`: BS-SMC and ABS-SMC on the paper's sine without and with each of its five subjects, over a
# Latin-hypercube sample of the true robot's and the patients' unknowns, two seeds each: 6 scenarios x 2 controllers
# x 16 samples x 2 seeds = 384 runs (docs/studies.md, "Robustness").
#   softankle robustness --out results/robustness
# The ranges are the project's assumed plausible ranges of what it does not know about a built robot and a patient
# (docs/studies.md, "Robustness", says why each): centred on the default simulated robot's deviations from the
# nominal model (config/truth.yaml, docs/model.md section 8) or spanning the paper's own values.
#   truth.mass_scale                1.15 +- 0.15   true / nominal mass and inertia
#   truth.muscle_force_scale        0.90 +- 0.10   true / nominal muscle force
#   truth.valve_time_constant_scale 1.25 +- 0.25   true / nominal valve time constants
#   truth.muscle_spread             0 to 0.06      per-muscle strength spread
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
  parameters:
    - {key: truth.mass_scale, from: 1.0, to: 1.3}
    - {key: truth.muscle_force_scale, from: 0.8, to: 1.0}
    - {key: truth.valve_time_constant_scale, from: 1.0, to: 1.5}
    - {key: truth.muscle_spread, from: 0.0, to: 0.06}
    - {key: subjects.impedance_ranges.dp_stiffness_min_nm_per_rad, from: 10.0, to: 30.0}
    - {key: subjects.impedance_ranges.dp_stiffness_max_nm_per_rad, from: 40.0, to: 80.0}
    - {key: subjects.impedance_ranges.damping_max_nms_per_rad, from: 0.3, to: 1.0}
seeds: [1, 2]
metrics: [angle_me_deg, angle_ae_deg, angle_rmsd_deg, angle_me_pct, angle_ae_pct, desired_range_deg, samples]
