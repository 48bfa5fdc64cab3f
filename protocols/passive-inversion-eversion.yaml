# Passive inversion/eversion cycling within the patient's limits (keys as in passive-rom.yaml).
name: passive-inversion-eversion
description: Passive inversion/eversion cycling to 80 % of the patient's limits, sine, 0.5 s at each end
kind: passive-rom
controller: abs-smc-bounded
motion:
  axis: inversion-eversion
  waveform: sine
  range_fraction: 0.8
  peak_speed_deg_s: 10
  repetitions: 5
  hold_s: 0.5
