# The robot: geometry, mass properties, muscles, valves, unmodelled effects, sensors and the integrator.
# Every key is required (there are no hidden defaults); units are in the key names; docs/configuration.md gives
# each key's accepted range. These values are the defaults of docs/model.md.

geometry:
  # b'_i: where wire i is attached to the moving platform, moving frame (origin O' = Hooke joint centre) [mm].
  # Paper reading: b'_1 = [h1, 0, 0], b'_2,3 = [-h2 cos(alpha), +-h2 sin(alpha), 0], h1 = 70, h2 = 80, alpha = 50 deg.
  platform_points_mm:
    - [70.0, 0.0, 0.0]
    - [-51.42300877492315, 61.28355544951824, 0.0]
    - [-51.42300877492315, -61.28355544951824, 0.0]
  # B_i: the hole through which wire i leaves the fixed platform, fixed frame (origin O, Z up, X toward the toe) [mm].
  # B_1 = [H1, 0, 0], B_2,3 = [-H2 cos(beta), +-H2 sin(beta), 0], H1 = 50, H2 = 60, beta = 80 deg.
  base_points_mm:
    - [50.0, 0.0, 0.0]
    - [-10.418890660015824, 59.088465180732484, 0.0]
    - [-10.418890660015824, -59.088465180732484, 0.0]
  # P = O' - O: the Hooke joint's centre in the fixed frame [mm]; its height must be > 0.
  joint_centre_mm: [0.0, 0.0, 200.0]

body:  # moving platform + footplate + force/torque sensor, without a foot; rotates about O'
  mass_kg: 1.5                  # mass [kg]
  com_mm: [0.0, 0.0, 30.0]      # centre of mass r'_c, moving frame [mm]
  inertia_kg_m2:                # inertia about O', moving frame, symmetric positive definite [kg m^2]
    - [0.012, 0.0, 0.0]
    - [0.0, 0.015, 0.0]
    - [0.0, 0.0, 0.020]

muscle:  # one FESTO MAS-20-400N pneumatic muscle per wire (all three alike)
  model: sarosi                 # static force law: sarosi, tondu-lopez or chou-hannaford
  nominal_length_mm: 400.0      # L_n, relaxed length at zero pressure [mm]
  home_contraction: 0.10        # contraction at the home pose (installation pre-contraction), fraction [-]
  max_contraction: 0.25         # catalogue maximum contraction, fraction [-]
  max_pressure_bar: 6.0         # highest working pressure [bar]
  rated_force_n: 1500.0         # catalogue force rating, bounds the force allocator [N]
  sarosi:  # F = (a p + b) e^(c k) + d p k + e p + f, with p in bar, k (contraction) in %, F in N
    a: -4.35573                 # [N/bar]
    b: 281.2237                 # [N]
    c: -0.32866                 # [1/%]
    d: -9.27035                 # [N/(bar %)]
    e: 302.20107                # [N/bar]
    f: -263.69185               # [N]
  tondu_lopez:  # F = pi r0^2 p [a (1 - k kappa)^2 - b], a = 3/tan^2(alpha0), b = 1/sin^2(alpha0)
    r0_mm: 10.0                 # initial inner radius [mm]
    alpha0_deg: 24.0            # initial braid angle (fitted to Sarosi's law, docs/actuators.md) [deg]
    k: 1.30                     # empirical contraction correction [-]
  chou_hannaford:  # F = p b^2 (3 cos^2(theta) - 1) / (4 pi n^2), cos(theta) = L / b, L = L_n (1 - kappa)
    thread_length_mm: 500.0     # b, effective length of one braid thread (fitted), >= nominal_length_mm [mm]
    turns: 2.54                 # n, effective turns of one thread around the tube (fitted) [-]

# Per-muscle strength factor, muscles 1..3 (the true robot's spread is set in truth.yaml) [-].
muscle_force_scale: [1.0, 1.0, 1.0]

valve:  # SMC ITV2050-212N electro-pneumatic regulator and the muscle volume behind it
  voltage_min_v: 0.0            # lowest command [V]
  voltage_max_v: 5.0            # highest command [V]
  pressure_at_min_bar: 0.05     # output pressure at voltage_min_v (linear map) [bar]
  pressure_at_max_bar: 9.0      # output pressure at voltage_max_v (linear map) [bar]
  supply_pressure_bar: 7.0      # supply pressure [bar]
  muscle_clamp_bar: 6.0         # relief on the muscle side [bar]
  # First order plus dead time, interpolated linearly in pressure and held beyond the ends:
  table_pressure_bar: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]             # table pressures, strictly increasing [bar]
  time_constant_s: [0.043, 0.045, 0.060, 0.066, 0.094, 0.131]     # time constant at each pressure [s]
  dead_time_s: [0.038, 0.035, 0.032, 0.030, 0.023, 0.023]         # dead time at each pressure [s]
  time_constant_scale: 1.0      # multiplies the time constants (the true robot's is set in truth.yaml) [-]
  linearity_fs: 0.01            # catalogue linearity error, +- fraction of full scale [-]
  hysteresis_fs: 0.005          # catalogue hysteresis, fraction of full scale [-]
  repeatability_fs: 0.005       # catalogue repeatability, +- fraction of full scale [-]

effects:  # unmodelled effects of the simulated robot (the plant); each can be switched off
  hysteresis: true              # muscle force hysteresis on/off
  hysteresis_band: 0.03         # half-width of the hysteresis force band, fraction of the static force [-]
  hysteresis_width: 0.005       # contraction over which the band is crossed, fraction [-]
  muscle_damping: true          # muscle damping on/off
  muscle_damping_ns_per_m: 150.0      # force per contraction speed of the muscle [N s/m]
  pulley_friction: true         # capstan friction over the fixed pulleys on/off
  pulley_mu: 0.1                # capstan friction coefficient [-]
  pulley_wrap_deg: 90.0         # wrap angle of the wire over each pulley [deg]
  pulley_velocity_scale_mm_s: 10.0    # wire speed that smooths the friction direction [mm/s]
  joint_friction: true          # Hooke joint friction on/off
  joint_viscous_nms_per_rad: [0.05, 0.05]   # viscous friction about [theta, phi] [N m s/rad]
  joint_coulomb_nm: [0.05, 0.05]            # Coulomb friction about [theta, phi] [N m]
  joint_velocity_scale_rad_s: 0.01    # joint speed that smooths the Coulomb sign [rad/s]
  valve_accuracy: true          # the regulator's catalogue linearity/hysteresis/repeatability errors on/off

sensors:
  goniometer_noise_deg: 0.02    # SG110 goniometer noise, standard deviation [deg]
  goniometer_bits: 12           # goniometer converter resolution [bits]
  goniometer_range_deg: 90.0    # goniometer converter range, +- [deg]
  displacement_noise_mm: 0.02   # MLO-POT-225 displacement transducer noise, standard deviation [mm]
  displacement_stroke_mm: 225.0 # displacement transducer stroke [mm]
  displacement_bits: 16         # displacement converter resolution [bits]
  force_noise_n: 0.05           # ATI Mini85 force channels noise, standard deviation [N]
  torque_noise_nm: 0.0025       # ATI Mini85 torque channels noise, standard deviation [N m]
  pressure_noise_bar: 0.005     # pressure monitor noise, standard deviation [bar]

integrator:
  control_period_s: 0.001       # control period, zero-order hold of the commands [s]
  substeps: 2                   # RK4 steps per control period; control_period_s / substeps <= 0.5 ms [-]
