# BS-SMC: the paper's backstepping sliding-mode controller (Ai et al. 2018, eq. 6-17), as implemented in
# src/control/smc.cpp and described in docs/controllers.md:
#   e1 = q - q_d,  s = (k1 + c1) e1 + e1',  tau = M (q_d'' - (k1 + c1) e1' - h (s + beta sw(s))) + C q' + G
# with the controller's NOMINAL model M, C, G. Gains are per axis [theta, phi].
# Loading checks the paper's eq. (47): c1 > 0, k1 > 0, h > 0, beta >= 0, det B = h (c1 + k1) - 1/4 > 0;
# `softankle gains-check config/controllers/bs-smc.yaml` lists each condition and its value.
controller: bs-smc
gains:
  # Calibrated on the default simulated robot (docs/calibration.md, scripts/calibrate.py): with these values BS-SMC's
  # errors on the paper's sine are of the size of the paper's BS-SMC rows. The surface s = 0 gives
  # e1' = -(k1 + c1) e1, a 0.1 s time constant, about the valve + muscle lag. Only k1 + c1 enters the law; the split
  # matters for the Lyapunov proof (eq. 47) only.
  c1: [4.0, 4.0]        # [1/s]
  k1: [6.0, 6.0]        # [1/s]
  # Reaching rate of s' = -h (s + beta sw(s)). The controller's stiffness is M h (k1 + c1) ~ 20 N m/rad on the
  # nominal inertia: the platform's small inertia needs a large h for the torque to matter against the muscles'
  # friction and hysteresis. det B = h (c1 + k1) - 1/4 = 1199.75 > 0.
  h: [120.0, 120.0]     # [1/s]
  # Switching acceleration h beta = 360 rad/s^2 (a switching torque M h beta ~ 4-5 N m): the sgn term is what
  # makes BS-SMC chatter around the desired trajectory, as the paper reports.
  beta: [3.0, 3.0]      # [rad/s]
switching:
  function: sign        # sign (the paper's) | sat | tanh
  # Phi [rad/s] of sat / tanh: >= 2 h beta dt (0.6 rad/s at 1 kHz) keeps the layer's linear gain h beta / Phi
  # stable in discrete time; below it the layer chatters like sgn. The error inside it is up to Phi / (k1 + c1).
  boundary_layer: [0.3, 0.3]
velocity:
  filter: low-pass      # low-pass (filtered difference) | tracking-differentiator
  cutoff_hz: 30.0       # [Hz] well above the 0.1 Hz motion, below the 12-bit goniometer's quantisation noise
allocation:
  pretension_n: 60.0    # F_min, smallest wire force [N]
  pressure_min_bar: 0.05  # the regulator's lowest output [bar]
  pressure_max_bar: 6.0   # the muscle's rating [bar]
