# The simulated robot's uncertain parameters: what the project does not know about a built robot, each with its
# plausible range and the range's source (docs/calibration.md, "The uncertain parameters"). `softankle calibrate`
# draws its robots from these ranges (or from another file: --ranges FILE), and a study takes them with
# `sample: {uncertainty: shipped}` (studies/robustness.yaml), so that the calibration and the robustness study share
# one set of ranges. Every range holds the shipped robot's value (config/truth.yaml, robot.yaml's effects).
#   key     an override key (docs/configuration.md, "Overrides")
#   from, to  the range; scale: uniform (the default) or log (uniform in log(value), for a range of a factor 2 or more)
#   repeat  > 1: a list of that many equal values (both joint axes)
# Changing a range changes what `calibrate` draws: regenerate the shipped sample after it
# (softankle calibrate --out config/calibration --overwrite --sets 2000).
parameters:
  - key: truth.mass_scale
    from: 1.0
    to: 1.3
    unit: "-"
    source: >-
      the nominal inertia is the CAD platform's; a built one carries fasteners, padding and the shoe, so it is
      heavier, up to +30 % (shipped 1.15)
  - key: truth.muscle_force_scale
    from: 0.8
    to: 1.05
    unit: "-"
    source: >-
      Sarosi's fit reproduces the MAS-20's catalogue forces within about 10 %; muscles lose force with wear
      (shipped 0.90)
  - key: truth.valve_time_constant_scale
    from: 0.8
    to: 1.6
    unit: "-"
    source: >-
      the catalogue time constant is the regulator's into its test volume; the tubing and the muscle's own volume
      slow it (shipped 1.25)
  - key: robot.effects.hysteresis_band
    from: 0.01
    to: 0.06
    scale: log
    unit: fraction of force
    source: >-
      pneumatic muscles' force hysteresis at fixed contraction: a few % of the force in the measured loops of
      Chou & Hannaford (1996) and Tondu & Lopez (2000) (shipped 0.03)
  - key: robot.effects.muscle_damping_ns_per_m
    from: 50.0
    to: 400.0
    scale: log
    unit: N s/m
    source: >-
      the braided sleeve's viscous loss, of the order of 100 N s/m for a 20-mm muscle; physics, not measured
      here (shipped 150)
  - key: robot.effects.pulley_mu
    from: 0.05
    to: 0.2
    scale: log
    unit: "-"
    source: >-
      the capstan coefficient of a steel wire over a grooved pulley on ball bearings, bearing friction referred to
      the rim (shipped 0.1)
  - key: robot.effects.joint_coulomb_nm
    from: 0.02
    to: 0.2
    scale: log
    repeat: 2
    unit: N m
    source: >-
      a small Hooke joint on ball bearings under the platform's load: 0.02-0.2 N m (shipped 0.05)
  - key: robot.effects.joint_viscous_nms_per_rad
    from: 0.02
    to: 0.2
    scale: log
    repeat: 2
    unit: N m s/rad
    source: >-
      the same joint's viscous friction, lubricated bearings (shipped 0.05)
