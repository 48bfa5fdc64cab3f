# Identification protocol (docs/identification.md): slow pressure ramps of muscle 1 against muscles 2 and 3, up and
# down, for the capstans' and the joint's friction: where the platform breaks away and where it stops again, and the
# gap between the up and the down ramp at the same pressure.
#   Records: p1..p3_bar, theta/phi_deg, 1 kHz.
#   Takes 44 s. Safety: 0.5 bar over 20 s is a slow tilt, well inside the platform's range and speed limit.
#   softankle simulate scenarios/ident-friction.yaml --out out/ident-friction
name: ident-friction
description: muscle 1 ramped 1.1 -> 1.6 bar over 20 s and back over 20 s, muscles 2 and 3 at 1.3 bar (friction)
duration_s: 44
seed: 1
open_loop:
  mode: pressure
  muscles:
    - {kind: triangle, base: 1.1, peaks: [1.6], start_s: 2.0, ramp_s: 20.0}
    - {kind: constant, value: 1.3}
    - {kind: constant, value: 1.3}
