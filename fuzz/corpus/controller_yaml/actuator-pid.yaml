# Baseline: one PID per muscle on the actuator position (src/control/pid.cpp, docs/controllers.md). The desired
# positions come from the inverse kinematics of the reference; the PID output is a pressure change around the
# pressures that hold the desired pose against the nominal gravity with the pretension:
#   p_i = p_ff,i(q_d) + Kp e_i + Ki int(e_i) + Kd e_i',   e_i = x_d,i - x_i  (x_i > 0: muscle i contracts)
# Anti-windup: an integrator is held while its pressure is clipped in the direction its error pushes, and
# Ki int(e) is clamped to integral_limit_bar.
controller: actuator-pid
gains:                  # per muscle [1, 2, 3]
  # At constant pressure a muscle near the home pose is a ~5.5 N/mm spring (Sarosi's fit; ~80 N m/rad about the
  # joint for the three). Kp = 0.05 bar/mm asks ~10 N/mm more (force slope ~2 N/kPa): a static loop gain of ~2,
  # which the ~0.1 s valve+muscle lag tolerates; Kd damps the stiff muscle-platform mode (~120 rad/s).
  kp_bar_per_mm: [0.05, 0.05, 0.05]       # [bar/mm]      (5e6 Pa/m)
  ki_bar_per_mm_s: [0.25, 0.25, 0.25]     # [bar/(mm s)]  integral corner at 5 rad/s
  kd_bar_s_per_mm: [0.001, 0.001, 0.001]  # [bar s/mm]    damping of the stiff muscle-platform mode
  integral_limit_bar: [1.0, 1.0, 1.0]     # |Ki int(e)| <= this [bar]
velocity:               # of the actuator positions, for the derivative
  filter: low-pass
  cutoff_hz: 30.0       # [Hz]
allocation:             # of the feed-forward pressures
  pretension_n: 60.0    # [N]
  pressure_min_bar: 0.05  # [bar]
  pressure_max_bar: 6.0   # [bar]
