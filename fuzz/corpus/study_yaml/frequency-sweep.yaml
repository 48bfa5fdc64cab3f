# The frequency sweep of `softankle sweep` and `reproduce --sweep-frequency` as a study file: the paper's sine
# without subject at each frequency, its 4 evaluated periods kept (the duration 2-s approach + 4 / f), each
# controller, the scenario's seed. The frequency and the duration vary together (one `keys:` axis). The same runs as
#   softankle sweep --frequencies 0.05,0.1,0.2,0.3,0.4,0.5
# bit for bit (tests/experiment/study_report_test.cpp), here resumable, on Slurm if wanted, and with `study report`:
#   softankle study run studies/frequency-sweep.yaml --out results/frequency-sweep
#   softankle study report results/frequency-sweep
name: frequency-sweep
description: the sine without subject from 0.05 to 0.5 Hz, 4 periods each, where tracking breaks down
scenarios: [sine-no-subject]
controllers: [bs-smc, abs-smc]
grid:
  - keys: [scenario.trajectory.frequency_hz, scenario.duration_s]
    values: [[0.05, 82], [0.1, 42], [0.2, 22], [0.3, 15.333333333333334], [0.4, 12], [0.5, 10]]
seeds: [1]
metrics: [angle_me_pct, angle_ae_pct, angle_rmsd_deg, amplitude_ratio, phase_lag_deg]
