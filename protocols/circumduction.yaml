# Passive circumduction: both axes at once, an ellipse through 80 % of the patient's four limits
# (keys as in passive-rom.yaml).
name: circumduction
description: Passive circumduction through 80 % of the patient's limits
kind: passive-rom
controller: abs-smc-bounded
motion:
  axis: circumduction
  waveform: sine
  range_fraction: 0.8
  peak_speed_deg_s: 12
  repetitions: 3
  warm_up:
    repetitions: 1
    range_fraction: 0.5
