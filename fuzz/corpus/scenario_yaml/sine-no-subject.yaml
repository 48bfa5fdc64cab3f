# The paper's sine without a subject (section 4.2, Tables 1 and 2): theta = 10 sin(2 pi f t) deg,
# phi = 10 cos(2 pi f t) deg with f = 0.1 Hz (the paper prints 10 Hz, which no valve-driven muscle can follow; see
# docs/experiments.md). The trajectory starts at phi = 10 deg, so a 2-s minimum-jerk approach from the home pose
# comes first and is not evaluated; then 4 whole periods (40 s) are evaluated.
#   softankle simulate scenarios/sine-no-subject.yaml --controller abs-smc --out out/sine
name: sine-no-subject
description: the paper's sine, f = 0.1 Hz, no subject; 2-s approach, 4 evaluated periods
duration_s: 42
seed: 1
trajectory:
  kind: sine
  amplitude_deg: [10.0, 10.0]
  frequency_hz: 0.1
  approach_s: 2.0         # minimum-jerk approach from the home pose, not evaluated [s]
evaluate_from_s: 2.0
