# The paper's sudden external resistance (section 4.4, Table 6): theta = 0, phi = 10 cos(2 pi f t) deg, f = 0.1 Hz,
# four cycles after a 2-s approach. In each cycle a force acts at the toe end of the platform (r' = [0.12, 0, 0] m,
# moving frame) along Z, from the crest of phi_d on (t = 2 + 10 k s): phase i none, ii 10 N for 2 s, iii 30 N for
# 2 s, iv 30 N for 3 s. After the crest phi_d falls, so the toe rises (z_toe = -0.12 sin phi); the force points
# down (-Z) to hold it back. No subject.
#   softankle simulate scenarios/disturbance.yaml --controller abs-smc --out out/disturbance
name: disturbance
description: 'disturbance-test sine, f = 0.1 Hz, toe resistance: i none, ii 10 N 2 s, iii 30 N 2 s, iv 30 N 3 s'
duration_s: 42
seed: 1
trajectory:
  kind: disturbance-sine
  amplitude_deg: 10.0
  frequency_hz: 0.1
  approach_s: 2.0
evaluate_from_s: 2.0
resistance:
  # phase i (2-12 s): none
  - {start_s: 12.0, duration_s: 2.0, force_n: [0.0, 0.0, -10.0], point_m: [0.12, 0.0, 0.0]}  # phase ii
  - {start_s: 22.0, duration_s: 2.0, force_n: [0.0, 0.0, -30.0], point_m: [0.12, 0.0, 0.0]}  # phase iii
  - {start_s: 32.0, duration_s: 3.0, force_n: [0.0, 0.0, -30.0], point_m: [0.12, 0.0, 0.0]}  # phase iv
