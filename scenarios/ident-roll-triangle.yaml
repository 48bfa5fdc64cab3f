# Identification protocol (docs/identification.md): slow triangle sweeps of muscle 2 (a heel-side muscle) and then
# of muscle 3 against the two others held constant, for the muscles' strengths relative to each other and their
# hysteresis about the roll axis (theta), which the toe-side sweeps of ident-static-triangle hardly move: the
# platform rolls one way, then the other, slowly enough to be in quasi-static balance.
#   Records: p1..p3_bar, theta/phi_deg, x1..x3_mm, 1 kHz.
#   Takes 42 s. Safety: each peak is 0.4 bar over the others' 1.3 bar, a tilt of a few degrees; each ramp takes
#   5 s, far slower than the platform's speed limit allows.
#   softankle simulate scenarios/ident-roll-triangle.yaml --out out/ident-roll-triangle
name: ident-roll-triangle
description: muscle 2 swept 1.3 -> 1.7 -> 1.3 -> 1.5 -> 1.3 bar, then muscle 3 the same, 5 s per ramp (roll)
duration_s: 42
seed: 1
open_loop:
  mode: pressure
  muscles:
    - {kind: constant, value: 1.5}
    - {kind: triangle, base: 1.3, peaks: [1.7, 1.5], start_s: 1.0, ramp_s: 5.0}
    - {kind: triangle, base: 1.3, peaks: [1.7, 1.5], start_s: 21.0, ramp_s: 5.0}
