#pragma once
// The simulated robot (docs/plant.md): the true robot (+ optional subject) with every unmodelled effect, valves with
// dead time, sensors with noise and faults. Fixed-step RK4 with sub-steps under one control period and zero-order
// hold on the valve commands; seeded and bit-deterministic; one step allocates nothing.
#include <array>
#include <cstdint>
#include <optional>

#include "softankle/core/measurements.hpp"
#include "softankle/core/random.hpp"
#include "softankle/model/params.hpp"
#include "softankle/model/subject.hpp"
#include "softankle/model/valve.hpp"
#include "softankle/sim/sensors.hpp"

namespace softankle::control {
class Trajectory;
}

namespace softankle::sim {

/// An external force on the platform, e.g. the hand that holds the toe back (fixed frame force at a platform point).
struct ExternalForce {
  Vec3 point_moving{0.12, 0.0, 0.0};  ///< point of application, moving frame [m]
  Vec3 force_fixed = Vec3::Zero();    ///< [N]
};

/// Plant-level faults (actuation side), switched at run time by a scenario or the fault injector.
struct ActuatorFaults {
  double supply_scale = 1.0;                       ///< supply pressure multiplier (0 = supply lost)
  std::array<double, 3> leak_per_s{0.0, 0.0, 0.0}; ///< extra exhaust rate, dp/dt -= leak * p [1/s]
  std::array<bool, 3> burst{false, false, false};  ///< a burst muscle: no pressure, no force
  std::array<bool, 3> valve_stuck{false, false, false};  ///< the valve holds its last command
};

/// Continuous state integrated by RK4: q, qd, muscle pressures, hysteresis states.
struct PlantContinuous {
  Vec2 q = Vec2::Zero();
  Vec2 qd = Vec2::Zero();
  Vec3 pressure_pa = Vec3::Zero();
  Vec3 hysteresis_z = Vec3::Zero();
};

/// Everything that changes during a run.
struct PlantState {
  double t_s = 0.0;
  std::uint64_t step = 0;
  PlantContinuous x;
  std::array<model::DelayLine, 3> delay;      ///< commanded pressure history of each valve
  Vec3 last_command_pa = Vec3::Zero();        ///< the last regulated pressure (what a stuck valve holds)
  Vec3 repeat_offset_fs = Vec3::Zero();       ///< seeded valve repeatability offsets
  Vec3 valve_play_pa = Vec3::Zero();          ///< each regulator's hysteresis play (model::valve_regulated_command)
  SensorState sensors;
  ActuatorFaults faults;
  ExternalForce external;
  Vec2 human_torque = Vec2::Zero();           ///< the subject's torque on the platform in the last step [N m]
  Vec2 voluntary_torque = Vec2::Zero();       ///< its voluntary part (the patient's effort; in human_torque) [N m]
  Vec2 spastic_torque = Vec2::Zero();         ///< its spastic part (in human_torque) [N m]
  Vec2 motor_noise_nm = Vec2::Zero();         ///< the patient's motor noise over the period that starts now [N m]
  Rng effort_rng{1};                          ///< draws the motor noise (its own stream, seeded by reset())
  Vec3 muscle_force_n = Vec3::Zero();         ///< last muscle forces [N]
  Vec3 wire_tension_n = Vec3::Zero();         ///< last tensions at the platform [N]
  std::uint32_t health_nonfinite = 0;         ///< non-finite derivative events (state reset to last good)
  SensorTruth truth;                          ///< what the sensors see at the present state
};

/// Plant configuration: the true robot, an optional subject, the seed.
struct PlantConfig {
  model::RobotParams robot;                   ///< true parameters (already offset from nominal)
  std::optional<model::Subject> subject;      ///< strapped-on foot, or none
  /// The path the patient tries to follow with their own effort (subject->effort): the run's trajectory, on the
  /// plant's time; it must outlive the plant. Null: no path, the patient applies no voluntary torque.
  const control::Trajectory* patient_path = nullptr;
  std::uint64_t seed = 1;
  bool sensor_noise = true;
  bool platform_mass_includes_foot = false;   ///< internal: set by the constructor
};

/// Derivative of the continuous state, exposed for the integrator tests.
struct PlantInputs {
  Vec3 target_pa = Vec3::Zero();   ///< delayed, clamped valve targets (held over a control period)
  Vec2 profile_torque = Vec2::Zero();
  model::EffortDrive effort;       ///< the patient's drive over the sub-step (used when the effort is on)
  bool actuated = true;            ///< false: no wires (free body), for the energy test
  /// A pose near which the derivative is evaluated (the sub-step's start), with its cosines and sines: the RK4
  /// stages then get their trigonometric functions by the angle-addition formulas with short series instead of
  /// library calls. Any reference is correct (far from it the library is called); the default is q = 0.
  Vec2 pose_ref_q = Vec2::Zero();
  Vec2 pose_ref_cos = Vec2::Ones();
  Vec2 pose_ref_sin = Vec2::Zero();
};

class Plant {
 public:
  explicit Plant(const PlantConfig& cfg);
  /// Puts the platform at rest at q0 with the muscles at the pressures that hold it there with `pretension_n`
  /// in each wire (approximately), histories filled, sensors reseeded.
  void reset(const Vec2& q0 = Vec2::Zero(), double pretension_n = 60.0);
  /// Advances one control period with the valve command held (zero-order hold).
  void step(const ValveCommand& cmd) noexcept;
  /// Samples the sensors at the present state.
  void measure(Measurements* out) noexcept;

  const PlantState& state() const { return state_; }
  PlantState& mutable_state() { return state_; }
  const PlantConfig& config() const { return cfg_; }
  const model::RigidBody& body() const { return body_; }  ///< platform (+ foot) mass properties
  /// Time derivative of the continuous state (pure).
  PlantContinuous derivative(const PlantContinuous& x, const PlantInputs& in, double t) const noexcept;
  /// Total mechanical energy of the moving assembly (kinetic + gravity) [J].
  double mechanical_energy() const;
  /// The truth the sensors see at the present state.
  SensorTruth truth() const noexcept;
  /// Recomputes forces, the subject's torque and the sensor truth after the state was changed from outside.
  /// `pose_ref`: a nearby pose with its cosines and sines (the last sub-step's), or null.
  void update_outputs(const PlantInputs* pose_ref = nullptr) noexcept;

 private:
  struct PoseTerms;  // the pose's trigonometry and rotation products (plant.cpp)
  /// What the derivative needs of the state alone (not of a sub-step's inputs), and what the outputs report.
  struct StateTerms {
    Vec2 tau = Vec2::Zero();   ///< generalised torque of the wires, joint friction, passive impedance, tissue
    Vec2 bias = Vec2::Zero();  ///< C qd + G
    double m00 = 0.0, m01 = 0.0, m11 = 0.0;  ///< M
    Vec3 dz = Vec3::Zero();    ///< hysteresis rates
    Vec3 l = Vec3::Zero(), force = Vec3::Zero(), tension = Vec3::Zero();  ///< wire lengths, muscle forces, tensions
    Vec2 passive = Vec2::Zero(), tissue_torque = Vec2::Zero();
    Vec2 spastic = Vec2::Zero();       ///< the subject's spastic torque (set when the spasticity is on)
    Vec3 tissue_force = Vec3::Zero();  ///< in the fixed frame
  };
  /// The state terms of the present state, kept by update_outputs() as the first RK4 stage of the next period
  /// (first same as last): used when the state and the burst flags are still those it was computed for.
  struct FirstStage {
    bool valid = false;
    PlantContinuous x;
    std::array<bool, 3> burst{};
    StateTerms terms;
    double ct = 1.0, st = 0.0, cp = 1.0, sp = 0.0;
  };
  void state_terms(const PlantContinuous& x, const PoseTerms& pose, bool actuated, StateTerms* out) const noexcept;
  PlantContinuous finish(const PlantContinuous& x, const StateTerms& terms, const PoseTerms& pose,
                         const PlantInputs& in) const noexcept;
  /// The patient's drive at plant time t: the path at t - reaction delay, the feed-forward there, the present noise.
  model::EffortDrive effort_drive(double t) const noexcept;

  PlantConfig cfg_;
  model::RigidBody body_;
  Vec3 home_lengths_;
  model::PassiveConstants passive_;  ///< the subject's passive-torque constants (neutral offset, end product)
  bool effort_on_ = false;      ///< a subject with effort_active() and a path: the voluntary torque is computed
  bool spasticity_on_ = false;  ///< a subject with spasticity_active(): the spastic torque is computed
  model::MotorNoise noise_;     ///< the motor noise's coefficients at the control period
  PlantState state_;
  FirstStage first_;
};

/// The true robot of a run: the nominal robot with the truth offsets applied (mass and inertia scaled, centre of
/// mass shifted, muscle force scaled with a seeded per-muscle spread, valve time constants scaled, unmodelled
/// effects on or off). Deterministic in the seed.
model::RobotParams make_true_robot(const model::RobotParams& nominal, const model::TruthOffsets& offsets,
                                   std::uint64_t seed);
/// The nominal robot the controller uses: every unmodelled effect switched off.
model::RobotParams make_nominal_robot(const model::RobotParams& robot);
/// The effects as the plant takes them: an effect switched off has its coefficients zeroed, so that the model's
/// functions need no flags (identification's platform predictor takes them the same way).
model::EffectsParams effective_effects(model::EffectsParams e);

}  // namespace softankle::sim
