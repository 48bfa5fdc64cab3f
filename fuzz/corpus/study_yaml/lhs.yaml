name: lhs
scenarios: [step]
controllers: [bs-smc]
seeds: [1]
sample:
  method: latin-hypercube
  count: 10
  seed: 3
  parameters:
    - {key: truth.mass_scale, from: 1.0, to: 2.0}
    - {key: controller.gains.k1, from: 4, to: 8, repeat: 2}
