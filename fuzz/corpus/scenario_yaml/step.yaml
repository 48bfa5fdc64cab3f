# The paper's step response (section 4.1): the platform holds the home pose for 10 s, then the desired pose jumps
# to theta = 10 deg, phi = 10 deg; the run ends at 20 s. `softankle reproduce` builds the same run in code
# (experiment::make_scenario) and a test checks that the two agree.
#   softankle simulate scenarios/step.yaml --controller bs-smc --out out/step
name: step
description: step from the home pose to theta = phi = 10 deg at t = 10 s (paper section 4.1, Figure 5)
duration_s: 20
seed: 1
trajectory:
  kind: step
  from_deg: [0.0, 0.0]
  to_deg: [10.0, 10.0]
  step_time_s: 10.0       # the desired pose jumps here [s]
evaluate_from_s: 10.0     # tracking metrics from the step on (the step figures are computed by `reproduce`)
