parameters:
  - {key: truth.mass_scale, from: 1.0, to: 1.3, source: x}
  - {key: robot.effects.joint_coulomb_nm, from: 0.02, to: 0.2, scale: log, repeat: 2, unit: N m, source: y}
