# Identification protocol (docs/identification.md): a pseudo-random binary sequence on each valve for the valves'
# dynamics over a broad band (flat spectrum up to about 0.44 / bit_s = 9 Hz), the three muscles with different
# sequences, muscles 2 and 3 about 3 bar and muscle 1 about 3.66 bar (1.22 times: the platform about balanced). Fit data for the valve model; ident-valve-steps.yaml is its validation set (and back).
#   Records: u1..u3_V, p1..p3_bar, 1 kHz.
#   Takes 25 s. Safety: 0.4 bar between the levels keeps the platform within a few degrees and well under its speed
#   limit; the supervisor's limits stay as configured.
#   softankle simulate scenarios/ident-valve-prbs.yaml --out out/ident-valve-prbs
name: ident-valve-prbs
description: a PRBS of +-0.2 bar on each valve (about 3.66, 3, 3 bar), 50-ms bits, three sequences (valve dynamics, broadband)
duration_s: 25
seed: 1
open_loop:
  mode: pressure
  muscles:
    - {kind: prbs, initial: 3.66, low: 3.46, high: 3.86, start_s: 2.0, end_s: 24.0, bit_s: 0.05, seed: 1}
    - {kind: prbs, initial: 3.0, low: 2.8, high: 3.2, start_s: 2.0, end_s: 24.0, bit_s: 0.05, seed: 170}
    - {kind: prbs, initial: 3.0, low: 2.8, high: 3.2, start_s: 2.0, end_s: 24.0, bit_s: 0.05, seed: 341}
