# Identification protocol (docs/identification.md): the valves' dead time and time constant at each pressure band.
# The three muscles are stepped together, each level held 1.5 s (more than ten time constants of the slowest band):
# muscles 2 and 3 through 1 -> 4 bar and back, muscle 1 (the toe side, whose wire has the longer lever) at 1.22 times
# their pressure, the ratio that about balances the platform, so that it stays within a few degrees of home while
# the valves together see steps into and out of every band from 1 to 4.9 bar.
#   Records: u1..u3_V (the command), p1..p3_bar (the pressure monitors), 1 kHz.
#   Takes 15 s. Safety: the supervisor's limits stay as configured.
#   softankle simulate scenarios/ident-valve-steps.yaml --out out/ident-valve-steps
name: ident-valve-steps
description: the three muscles stepped together, 1-4 bar (muscle 1 at 1.22 times that), 1.5 s per level (valve dead time and lag)
duration_s: 15
seed: 1
open_loop:
  mode: pressure
  muscles:
    - kind: steps
      initial: 1.22
      steps:
        - {t_s: 1.0, value: 2.44}
        - {t_s: 2.5, value: 3.66}
        - {t_s: 4.0, value: 4.88}
        - {t_s: 5.5, value: 3.66}
        - {t_s: 7.0, value: 2.44}
        - {t_s: 8.5, value: 1.22}
        - {t_s: 10.0, value: 1.83}
        - {t_s: 11.5, value: 3.05}
        - {t_s: 13.0, value: 1.22}
    - &steps
      kind: steps
      initial: 1.0
      steps:
        - {t_s: 1.0, value: 2.0}
        - {t_s: 2.5, value: 3.0}
        - {t_s: 4.0, value: 4.0}
        - {t_s: 5.5, value: 3.0}
        - {t_s: 7.0, value: 2.0}
        - {t_s: 8.5, value: 1.0}
        - {t_s: 10.0, value: 1.5}
        - {t_s: 11.5, value: 2.5}
        - {t_s: 13.0, value: 1.0}
    - *steps
