# How the simulated robot's true parameters differ from the nominal ones the controller uses (docs/model.md
# section 8). Every key is required; docs/configuration.md gives each key's accepted range.

mass_scale: 1.15                  # true mass and inertia = nominal x this [-]
muscle_force_scale: 0.90          # true muscle force = nominal x this [-]
valve_time_constant_scale: 1.25   # true valve time constants = nominal x this [-]
com_offset_mm: [5.0, 0.0, 0.0]    # true centre of mass = nominal + this, moving frame [mm]
muscle_spread: 0.03               # seeded per-muscle strength spread, +- fraction [-]
unmodelled_effects: true          # the true robot has every effect of robot.yaml's effects; the nominal none
