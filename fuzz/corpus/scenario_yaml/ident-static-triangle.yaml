# Identification protocol (docs/identification.md): slow triangle sweeps of muscle 1 (the toe side) against muscles
# 2 and 3 held at 1.3 bar, for the muscles' static force map and their hysteresis: the platform tilts slowly enough
# that it is in quasi-static balance, so the pressures and the angle give the force-contraction law; the largest
# peak traces the major loop, the smaller ones minor loops.
#   Records: p1..p3_bar, theta/phi_deg, x1..x3_mm (contractions), 1 kHz.
#   Takes 62 s. Safety: the peaks stay below the pressure that swings the platform near its limits; each ramp takes
#   10 s, about 100 times slower than the platform's speed limit allows.
#   softankle simulate scenarios/ident-static-triangle.yaml --out out/ident-static-triangle
name: ident-static-triangle
description: muscle 1 swept 1.0 -> 1.8 -> 1.0 -> 1.5 -> 1.0 -> 1.25 -> 1.0 bar, 10 s per ramp (static map, hysteresis)
duration_s: 62
seed: 1
open_loop:
  mode: pressure
  muscles:
    - {kind: triangle, base: 1.0, peaks: [1.8, 1.5, 1.25], start_s: 1.0, ramp_s: 10.0}
    - {kind: constant, value: 1.3}
    - {kind: constant, value: 1.3}
