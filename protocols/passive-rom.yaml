# Passive range-of-motion cycling of dorsi/plantarflexion within the patient's limits (docs/sessions.md).
# The robot moves the relaxed foot from neutral to each end and back, resting at the ends. Every angle is relative
# to the therapist's limits for the patient (softankle patient show CODE), so one file serves every patient.
name: passive-rom
description: Passive dorsi/plantarflexion cycling to 90 % of the patient's limits, minimum-jerk, 1 s at each end
kind: passive-rom            # passive-rom | paper-sine
controller: abs-smc-bounded  # config/controllers/<name>.yaml: abs-smc-bounded, abs-smc, bs-smc or pid (abs-smc
                             # raises its switching gain for as long as it runs: after about 90 s of this path the
                             # supervisor stops it for command-rate; docs/controllers.md, "Long sessions")
approach_s: 3.0              # minimum-jerk from the resting pose to neutral before the exercise [s] (0.5 to 30)
seed: 1                      # the simulated robot's and patient's noise [-]
motion:
  axis: dorsi-plantarflexion # dorsi-plantarflexion | inversion-eversion | circumduction (both, an ellipse)
  waveform: minimum-jerk     # minimum-jerk | sine (circumduction: sine only)
  range_fraction: 0.9        # of the therapist's limit in each direction moved [-] (0.1 to 1)
  peak_speed_deg_s: 15       # fastest motion [deg/s] (1 to 60, at most the patient's peak speed; absent: that)
  repetitions: 5             # full cycles after the warm-up [-] (1 to 500)
  hold_s: 1.0                # rest at each end [s] (0 to 30)
  warm_up:
    repetitions: 1           # cycles before, at reduced range [-] (0 to 20)
    range_fraction: 0.5      # of the exercise's range [-] (0.1 to 1)
