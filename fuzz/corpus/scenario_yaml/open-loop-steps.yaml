# Open-loop response of the simulated robot: the muscles' pressures are stepped and ramped while no controller
# acts. Shows the valve dead time and lag, the muscles' static balance and the platform's motion.
name: open-loop-steps
description: pressure steps on muscle 1 (plantarflexion), then a ramp on muscle 2 (inversion), muscle 3 constant
duration_s: 12
seed: 1
open_loop:
  mode: pressure          # profiles in bar (voltage: in V, 0-5)
  muscles:
    - kind: steps          # muscle 1: toe side
      initial: 1.0
      steps:
        - {t_s: 1.0, value: 1.6}
        - {t_s: 4.0, value: 0.8}
        - {t_s: 7.0, value: 1.0}
    - kind: ramp           # muscle 2
      start_s: 7.0
      end_s: 10.0
      from: 1.3
      to: 1.8
    - kind: constant       # muscle 3
      value: 1.3
