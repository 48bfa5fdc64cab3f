# Identification protocol (docs/identification.md): a linear chirp of the three muscles' pressure together, 0.1 to
# 5 Hz over 30 s, +-10 % about 3 bar (muscle 1 about 3.66 bar, 1.22 times, the platform about balanced): the valve + muscle volume's frequency response (gain and phase against frequency),
# which the step and PRBS protocols' fits must reproduce.
#   Records: u1..u3_V, p1..p3_bar, 1 kHz.
#   Takes 34 s. Safety: the muscles move together, the platform stays near home; the supervisor's limits as configured.
#   softankle simulate scenarios/ident-chirp.yaml --out out/ident-chirp
name: ident-chirp
description: a 0.1-5 Hz chirp of +-10 % about 3 bar (muscle 1 3.66) on the three muscles together (valve frequency response)
duration_s: 34
seed: 1
open_loop:
  mode: pressure
  muscles:
    - {kind: chirp, offset: 3.66, amplitude: 0.366, start_s: 2.0, end_s: 32.0, from_hz: 0.1, to_hz: 5.0}
    - &chirp {kind: chirp, offset: 3.0, amplitude: 0.3, start_s: 2.0, end_s: 32.0, from_hz: 0.1, to_hz: 5.0}
    - *chirp
