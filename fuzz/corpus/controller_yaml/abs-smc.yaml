# ABS-SMC: the paper's adaptive backstepping sliding-mode controller with a nonlinear disturbance observer
# (Ai et al. 2018, eq. 18-31, 39), as implemented in src/control/smc.cpp and described in docs/controllers.md:
#   tau = M (q_d'' - (k1 + c1) e1' - h (s + beta_hat sw(s))) + C q' + G - tau_d_hat,   h beta_hat = delta_hat
# It shares BS-SMC's gains (keep gains, switching, velocity and allocation equal to bs-smc.yaml) and adds the
# observer and the adaptive switching gain. Loading checks the paper's eq. (47) and the observer/adaptation gains.
controller: abs-smc
gains:
  c1: [4.0, 4.0]        # [1/s]   (as bs-smc.yaml)
  k1: [6.0, 6.0]        # [1/s]
  h: [120.0, 120.0]     # [1/s]
  beta: [3.0, 3.0]      # [rad/s] unused while an adaptive law runs (beta_hat = delta_hat / h replaces it)
switching:
  function: sign        # sign | sat | tanh
  boundary_layer: [0.3, 0.3]  # Phi [rad/s]
velocity:
  filter: low-pass
  cutoff_hz: 30.0       # [Hz]
allocation:
  pretension_n: 60.0    # [N]
  pressure_min_bar: 0.05  # [bar]
  pressure_max_bar: 6.0   # [bar]
observer:
  # Estimation error decays at the rates of xi2 M^-1: 0.19 / 0.012 = 0.24 / 0.015 = 16 rad/s for the robot alone at
  # home (slower with a foot): the bandwidth of the actuator itself (valve + muscle time constant ~60 ms at 3 bar),
  # so that the observer follows what the muscles can change and no faster. Chosen from that physics, not tuned to
  # a result: ABS-SMC's figures are a prediction (docs/calibration.md).
  xi1: [0.0, 0.0]       # [N m/rad] shifts the internal state only (no effect on the error dynamics)
  xi2: [0.19, 0.24]     # [N m s/rad]
  bound_nm: [20.0, 20.0]  # |tau_d_hat| bound [N m]: the size of a spasm (15-20 N m); hitting it is flagged
adaptive:
  law: paper            # paper (delta_hat' = gamma ||s||_1, grows only) | bounded | none
  # The paper's law: delta_hat = h beta_hat starts at 0 and grows by gamma ||s||_1 per second (eq. 39, 42). A
  # sustained 1 deg error (||s||_1 ~ 0.1 rad/s) adds 10 rad/s^2 in 10 s. Velocity noise alone (sigma ~0.07 rad/s per
  # axis at 30 Hz, ||s||_1 ~ 0.12 rad/s) adds ~1.2 rad/s^2 per second: the paper's law winds up slowly over long
  # runs; the bounded law does not.
  gamma: 10.0           # [1/s^2]
  initial_delta: 0.0    # delta_hat(0) [rad/s^2] (the paper's integral from zero)
  # Used by the bounded law only:
  max_delta: 720.0      # upper bound [rad/s^2] (2 x BS-SMC's h beta)
  dead_zone: 0.15       # no growth while ||s||_1 <= this [rad/s] (above the ~0.12 rad/s of velocity noise)
  leakage: 0.05         # sigma [1/s]: pulls delta_hat back to initial_delta over ~20 s
  freeze_when_saturated: true  # hold delta_hat while a force or pressure limit is active
