# The training set of `softankle tune bs-smc` (docs/tuning.md): the paper's sine without and with subject 1, on four
# simulated robots drawn as a Latin hypercube over how the true robot differs from the nominal one (heavier, weaker
# muscles, slower valves than the controller's model), one seed: 8 tasks, each a 42-s run.
#   softankle tune bs-smc --study studies/tune-bs-smc.yaml --objective angle_rmsd_deg --evaluations 40
# The held-out comparison runs the same tasks with other seeds (--held-out-seeds, default 101:104).
name: tune-bs-smc
description: BS-SMC's training set, the sine without and with subject 1 on four sampled robots
scenarios: [sine-no-subject, sine-subject-1]
controllers: [bs-smc]
sample:
  method: latin-hypercube
  count: 4
  seed: 7
  parameters:
    - {key: truth.mass_scale, from: 1.0, to: 1.3}
    - {key: truth.muscle_force_scale, from: 0.8, to: 1.0}
    - {key: truth.valve_time_constant_scale, from: 1.0, to: 1.5}
seeds: [1]
