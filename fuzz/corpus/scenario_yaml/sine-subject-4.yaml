# The paper's robustness test (section 4.3, Tables 4 and 5) with subject 4 of Table 3 strapped on: the same sine as
# sine-no-subject.yaml; passive training (the subject relaxes: the passive ankle impedance, drawn from the seed, and
# the foot's mass are the disturbance).
#   softankle simulate scenarios/sine-subject-4.yaml --controller abs-smc --out out/subject-4
name: sine-subject-4
description: the paper's sine, f = 0.1 Hz, subject 4 (passive); 2-s approach, 4 evaluated periods
duration_s: 42
seed: 1
subject:
  id: 4
trajectory:
  kind: sine
  amplitude_deg: [10.0, 10.0]
  frequency_hz: 0.1
  approach_s: 2.0
evaluate_from_s: 2.0
