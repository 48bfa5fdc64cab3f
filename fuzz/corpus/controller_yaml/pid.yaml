# Baseline: joint-space PID through the same allocation and pressure mapping as the sliding-mode controllers
# (src/control/pid.cpp, docs/controllers.md):  tau = Kp e + Ki int(e) + Kd e' + G(q),  e = q_d - q.
# Anti-windup: the integrator is held while the allocation cannot deliver the torque in the direction the error
# pushes, and Ki int(e) is clamped to integral_limit_nm.
controller: pid
gains:                  # per axis [theta, phi]
  # Without a model of the disturbance the PID must hold it by stiffness: the ~3.5 N m budget of bs-smc.yaml over
  # ~4 deg (0.07 rad) gives Kp = 50 N m/rad, below the muscles' own stiffness at constant pressure (~80 N m/rad),
  # which holds the platform while the valves lag. The integral (corner Ki/Kp = 2 rad/s) removes the static part;
  # Kd is about half the muscles' damping (~2 N m s/rad).
  kp: [50.0, 50.0]      # [N m/rad]
  ki: [100.0, 100.0]    # [N m/(rad s)]
  kd: [1.0, 1.0]        # [N m s/rad]
  integral_limit_nm: [5.0, 5.0]  # |Ki int(e)| <= this [N m]: above the disturbance budget
gravity_compensation: true  # add the nominal G(q)
velocity:
  filter: low-pass
  cutoff_hz: 30.0       # [Hz]
allocation:
  pretension_n: 60.0    # [N]
  pressure_min_bar: 0.05  # [bar]
  pressure_max_bar: 6.0   # [bar]
# Optional: an `observer:` section (xi1, xi2, bound_nm as in abs-smc.yaml) makes the PID subtract its estimate.
