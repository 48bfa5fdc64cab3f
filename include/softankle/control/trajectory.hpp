#pragma once
// Desired trajectories of the platform (docs/trajectories.md): hold, step, sines (the paper's sine and its
// disturbance-test sine among them), rehabilitation exercises (dorsi/plantarflexion, inversion/eversion,
// circumduction) and sampled trajectories read from CSV files; any of them can be preceded by a minimum-jerk
// approach from a start pose. A Trajectory is an immutable value: built (and validated) by the factory functions,
// which throw Error, then evaluated in the loop by evaluate(), which is noexcept and allocates nothing.
//
// Axes as in model::RangeOfMotion: q = [theta, phi], theta positive = inversion, phi positive = plantarflexion.
// Time t [s] runs from 0 at the start of the approach (or of the trajectory itself when there is none).
#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "softankle/control/controller.hpp"
#include "softankle/core/error.hpp"
#include "softankle/core/types.hpp"
#include "softankle/model/subject.hpp"

namespace softankle::control {

// Errors: softankle::Error (core/error.hpp), one Problem per thing that is wrong: `file` the CSV file (or the name
// given to from_csv_text; "" for parameter problems), `line` its 1-based row, `key` the column ("t_s", "theta_deg",
// "phi_deg") or the parameter ("SineParams.frequency_hz[1]"), `issue` what is wrong.

// ---------------------------------------------------------------------------------------------------------------
// Parameters of each kind (plain structs; every field's unit in its name or comment)

/// Constant pose.
struct HoldParams {
  Vec2 q_rad = Vec2::Zero();  ///< the pose [rad]
  double duration_s = 10.0;   ///< > 0 [s]
};

/// A true step in q: q = q0 for t < t_step, q1 for t >= t_step; qd = qdd = 0 everywhere (the paper's experiment:
/// the desired pose jumps). Paper: q0 = 0, q1 = (10, 10) deg, t_step = 10 s, run to 20 s (the defaults).
struct StepParams {
  Vec2 q0_rad = Vec2::Zero();                          ///< pose before the step [rad]
  Vec2 q1_rad{deg2rad(10.0), deg2rad(10.0)};           ///< pose from the step on [rad]
  double t_step_s = 10.0;                              ///< instant of the step, in [0, duration] [s]
  double duration_s = 20.0;                            ///< > 0 [s]
};

/// General per-axis sine: q_i(t) = offset_i + amplitude_i sin(2 pi f_i t + phase_i), i = theta, phi.
struct SineParams {
  Vec2 amplitude_rad{deg2rad(10.0), deg2rad(10.0)};  ///< any sign [rad]
  Vec2 frequency_hz{0.1, 0.1};                       ///< >= 0 [Hz]
  Vec2 phase_rad{0.0, kPi / 2.0};                    ///< [rad] (the defaults give the paper's sine)
  Vec2 offset_rad = Vec2::Zero();                    ///< [rad]
  double duration_s = 40.0;                          ///< > 0 [s]
};

/// The paper's sine (section 4.2): theta = A sin(2 pi f t), phi = A cos(2 pi f t). The same parameters give the
/// disturbance-test sine (section 4.4): theta = 0, phi = A cos(2 pi f t).
/// f defaults to 0.1 Hz (the paper prints 10 Hz, which no valve-driven muscle can follow; see EXPERIMENTS.md).
struct PaperSineParams {
  double amplitude_rad = deg2rad(10.0);  ///< A [rad]
  double frequency_hz = 0.1;             ///< f > 0 [Hz]
  double duration_s = 40.0;              ///< > 0 [s]; whole periods (n / f) for the metrics
};

/// Single-axis exercise (dorsi/plantarflexion moves phi, inversion/eversion moves theta):
///   q_axis(t) = centre + amplitude sin(2 pi f t + phase),   the other axis held at other_axis_rad.
/// A range [lo, hi] is centre = (lo + hi) / 2, amplitude = (hi - lo) / 2.
struct AxisExerciseParams {
  double centre_rad = 0.0;               ///< centre of the motion on the moving axis [rad]
  double amplitude_rad = deg2rad(10.0);  ///< >= 0 [rad]
  double frequency_hz = 0.1;             ///< > 0 [Hz]
  double phase_rad = 0.0;                ///< [rad]; 0 starts at the centre moving toward the positive side
  double other_axis_rad = 0.0;           ///< pose of the other axis, held [rad]
  double duration_s = 40.0;              ///< > 0 [s]
};

/// Circumduction: an ellipse in (theta, phi) about a centre,
///   theta = c_theta + s r_theta sin(2 pi f t + phase),   phi = c_phi + r_phi cos(2 pi f t + phase),
/// s = +1 (the paper's sense: from the plantarflexion crest toward inversion) or -1 when reverse (toward eversion).
/// The paper's sine is the circle of radius A about 0 with s = +1.
struct CircumductionParams {
  Vec2 centre_rad = Vec2::Zero();                   ///< [rad]
  Vec2 radius_rad{deg2rad(10.0), deg2rad(10.0)};    ///< semi-axes (theta, phi), >= 0 [rad]
  double frequency_hz = 0.1;                        ///< > 0 [Hz]
  double phase_rad = 0.0;                           ///< [rad]
  bool reverse = false;                             ///< false: the paper's sense; true: the opposite one
  double duration_s = 40.0;                         ///< > 0 [s]
};

/// How a sampled trajectory is interpolated between its samples.
enum class Interpolation : std::uint8_t {
  /// Cubic Hermite through the samples with finite-difference rates at the samples (central inside, one-sided at
  /// the two ends): q and qd continuous, qdd piecewise linear. qd and qdd are the exact derivatives of the cubic.
  kCubicHermite,
  /// Straight lines between samples: qd is the slope of the segment (the forward difference), qdd = 0.
  kLinear,
};

/// Checks applied to a CSV file (defaults in docs/trajectories.md).
struct CsvOptions {
  Interpolation interpolation = Interpolation::kCubicHermite;
  double rom_margin_rad = 0.0;            ///< angles must lie within the range of motion shrunk by this [rad]
  double min_rate_hz = 10.0;              ///< lowest accepted sample rate [Hz]
  double max_rate_hz = 10000.0;           ///< highest accepted sample rate [Hz]
  double rate_tolerance = 0.01;           ///< each time step within this fraction of the file's median step [-]
  double max_speed_rad_s = 2.0;           ///< no jump larger than this x dt between rows [rad/s]
  double max_acceleration_rad_s2 = 40.0;  ///< |second difference| / dt^2 at most this [rad/s^2]
};

enum class TrajectoryKind : std::uint8_t {
  kHold,
  kStep,
  kSine,
  kPaperSine,
  kDisturbanceSine,
  kDorsiPlantarflexion,
  kInversionEversion,
  kCircumduction,
  kSampled,  ///< from CSV or from_samples()
};

/// Each kind's one name (a scenario's `trajectory.kind`, the runs' descriptions): "hold", "step", "sine",
/// "paper-sine", "disturbance-sine", "dorsi-plantarflexion", "inversion-eversion", "circumduction", "sampled".
const char* to_string(TrajectoryKind k) noexcept;
/// The inverse of to_string(); false (out untouched) for anything else.
bool parse_trajectory_kind(std::string_view name, TrajectoryKind* out);
/// Every kind's name, in the order of TrajectoryKind.
std::vector<std::string> trajectory_kind_names();

// ---------------------------------------------------------------------------------------------------------------
// What a run asks for

/// The kinds that share a parameter struct get a type of their own, so that the alternative of a TrajectorySpec
/// names its kind.
struct DisturbanceSineParams : PaperSineParams {};
struct DorsiPlantarflexionParams : AxisExerciseParams {};
struct InversionEversionParams : AxisExerciseParams {};
/// A sampled trajectory read from a CSV file when the run is set up (format in docs/trajectories.md).
struct SampledParams {
  std::string file;                       ///< the CSV file
  Interpolation interpolation = Interpolation::kCubicHermite;
};

/// One kind's parameters, SI units; the alternatives in the order of TrajectoryKind.
using TrajectoryParams = std::variant<HoldParams, StepParams, SineParams, PaperSineParams, DisturbanceSineParams,
                                      DorsiPlantarflexionParams, InversionEversionParams, CircumductionParams,
                                      SampledParams>;

/// A run's desired trajectory as a value (a scenario's `trajectory:` section): the kind's parameters and the
/// minimum-jerk approach to it from the run's initial pose. The parameters' duration_s is the run's: it is set by
/// make_trajectory().
struct TrajectorySpec {
  TrajectoryParams params = SineParams{};
  double approach_s = 2.0;  ///< approach from the initial pose, at rest, to the trajectory's start (0: none) [s]
  TrajectoryKind kind() const noexcept { return static_cast<TrajectoryKind>(params.index()); }
  /// Frequency of a periodic kind [Hz] (0 for the others, and for a sine whose axes differ in frequency).
  double frequency_hz() const noexcept;
  /// Sets the frequency of a periodic kind (both axes of a sine); false (unchanged) for the others.
  bool set_frequency_hz(double f) noexcept;
};


// ---------------------------------------------------------------------------------------------------------------
// The trajectory

/// A desired joint trajectory: an immutable value, cheap to copy (sampled data is shared, never modified).
///
/// Time line: [0, T_a) the minimum-jerk approach (if any), then the trajectory itself on [T_a, T_a + D], evaluated
/// at its own time t - T_a (so the paper's sine is theta = A sin(2 pi f (t - T_a))). Outside [0, duration()] the
/// trajectory holds its first / last pose at rest (qd = qdd = 0): nothing moves beyond what was planned and checked.
/// A NaN time gives the first pose at rest.
class Trajectory {
 public:
  /// Hold at q = 0 for 0 s (an empty trajectory; use the factories).
  Trajectory();

  // --- factories: validate the parameters, throw Error naming each bad field
  static Trajectory hold(const HoldParams& p);
  static Trajectory step(const StepParams& p);
  static Trajectory sine(const SineParams& p);
  /// theta = A sin(2 pi f t), phi = A cos(2 pi f t).
  static Trajectory paper_sine(const PaperSineParams& p);
  /// theta = 0, phi = A cos(2 pi f t).
  static Trajectory disturbance_sine(const PaperSineParams& p);
  /// phi moves: phi = centre + A sin(2 pi f t + phase), theta = other_axis_rad.
  static Trajectory dorsi_plantarflexion(const AxisExerciseParams& p);
  /// theta moves: theta = centre + A sin(2 pi f t + phase), phi = other_axis_rad.
  static Trajectory inversion_eversion(const AxisExerciseParams& p);
  static Trajectory circumduction(const CircumductionParams& p);
  /// Samples at times t_s (strictly increasing, finite, at least 2; the first one is the trajectory's time 0) and
  /// poses q_rad (finite), interpolated as asked. No rate, range or continuity check (from_csv does those).
  static Trajectory from_samples(std::vector<double> t_s, std::vector<Vec2> q_rad,
                                 Interpolation interpolation = Interpolation::kCubicHermite);
  /// Reads a CSV file (format in docs/trajectories.md) and checks it against rom and options: every problem of the
  /// file is reported at once in one Error.
  static Trajectory from_csv(const std::string& path, const model::RangeOfMotion& rom,
                             const CsvOptions& options = {});
  /// The same from text already in memory; name stands for the file in the messages.
  static Trajectory from_csv_text(std::string_view text, std::string_view name, const model::RangeOfMotion& rom,
                                  const CsvOptions& options = {});

  /// This trajectory preceded by an approach of T_approach_s seconds from start_rad (at rest) to the trajectory's
  /// value at its start. The approach is the quintic that starts at rest (qd = qdd = 0) at start_rad and ends with
  /// the trajectory's q, qd and qdd at its start (the minimum-jerk motion with those end conditions: for a target
  /// at rest, the classic 10 s^3 - 15 s^4 + 6 s^5 profile, which does not overshoot; for a moving target it can).
  /// Replaces any previous approach. T_approach_s = 0 removes it; negative or non-finite values throw.
  Trajectory with_approach(const Vec2& start_rad, double T_approach_s) const;

  // --- real-time evaluation
  /// q, qd, qdd at time t [s]. noexcept, allocation-free, for every kind.
  Reference evaluate(double t) const noexcept;
  void evaluate(double t, Reference* out) const noexcept { *out = evaluate(t); }

  // --- queries
  TrajectoryKind kind() const noexcept { return kind_; }
  /// Total length, approach included [s].
  double duration_s() const noexcept { return approach_s_ + duration_; }
  /// Length of the approach (0 if none) [s].
  double approach_s() const noexcept { return approach_s_; }
  /// Start of the evaluated window: the end of the approach [s] (metrics skip what comes before).
  double evaluated_window_start_s() const noexcept { return approach_s_; }
  /// Length of the trajectory itself, approach excluded [s].
  double window_duration_s() const noexcept { return duration_; }
  /// Period of a periodic kind [s] (all moving axes at one frequency f > 0: 1/f); 0 for the others.
  double period_s() const noexcept;
  /// For a step: the instant of the step on the total time line (approach included) [s]; otherwise NaN.
  double step_time_s() const noexcept;
  /// Pose at t = 0 and at t = duration_s() [rad].
  Vec2 start_pose() const noexcept;
  Vec2 end_pose() const noexcept;
  /// Number of samples of a sampled trajectory (0 for the analytic kinds).
  std::size_t sample_count() const noexcept;
  /// One line saying what this is, with its parameters in degrees and hertz (for run outputs).
  std::string describe() const;

 private:
  struct Samples;

  Reference evaluate_window(double tau) const noexcept;  // tau in [0, duration_] (clamped)
  static Trajectory sampled(std::vector<double> t_s, std::vector<Vec2> q_rad, Interpolation interpolation,
                            std::string source);
  static Trajectory sine_family(TrajectoryKind kind, const Vec2& amp, const Vec2& freq, const Vec2& phase,
                                const Vec2& offset, double duration);

  TrajectoryKind kind_ = TrajectoryKind::kHold;
  double duration_ = 0.0;  // window length [s]
  // hold: q0_; step: q0_ before t_step_, q1_ from it on
  Vec2 q0_ = Vec2::Zero();
  Vec2 q1_ = Vec2::Zero();
  double t_step_ = 0.0;
  // sine family: q_i = offset_i + amp_i sin(omega_i t + phase_i)
  Vec2 amp_ = Vec2::Zero();
  Vec2 omega_ = Vec2::Zero();
  Vec2 phase_ = Vec2::Zero();
  Vec2 offset_ = Vec2::Zero();
  // sampled
  std::shared_ptr<const Samples> samples_;
  // approach: q(t) = start + c3 t^3 + c4 t^4 + c5 t^5 per axis on [0, approach_s_)
  double approach_s_ = 0.0;
  Vec2 approach_start_ = Vec2::Zero();
  Vec2 c3_ = Vec2::Zero(), c4_ = Vec2::Zero(), c5_ = Vec2::Zero();
};

/// The trajectory of a run of `duration_s` starting at rest at `start_pose_rad`: the spec's kind over the window
/// after the approach (duration_s - approach_s), preceded by the approach, checked against `rom` (require_safe()).
/// Throws softankle::Error naming each bad parameter.
Trajectory make_trajectory(const TrajectorySpec& spec, const Vec2& start_pose_rad, double duration_s,
                           const model::RangeOfMotion& rom);

/// CSV text of the trajectory sampled at t = k / rate_hz, k = 0, 1, ... up to the last such time not beyond
/// duration_s() (uniform, so that from_csv accepts it), in the format from_csv reads (t_s,theta_deg,phi_deg;
/// shortest round-trip decimal form). Throws Error for a bad rate.
std::string to_csv_text(const Trajectory& trajectory, double rate_hz);
/// Writes to_csv_text() to path; throws Error if the file cannot be written.
void write_csv(const Trajectory& trajectory, const std::string& path, double rate_hz);

/// Onto a moving reference from rest: q = start + s(u) (target.q - start), s = 10u^3 - 15u^4 + 6u^5, u = elapsed /
/// T_s, with qd and qdd the exact derivatives of that product (target.qd and target.qdd enter through it), so that
/// the blend starts at rest at `start` and ends on `target` with its speed and acceleration. `target` itself once
/// elapsed_s >= T_s (or T_s <= 0). noexcept, allocation-free (the loop's re-approach after a re-activation).
Reference blend_from_rest(const Vec2& start, const Reference& target, double elapsed_s, double T_s) noexcept;

// ---------------------------------------------------------------------------------------------------------------
// Checks before a run

/// The first place where a trajectory breaks a limit (or ok).
struct TrajectoryCheck {
  bool ok = true;
  std::string quantity;   ///< "angle", "speed" or "acceleration" ("" when ok)
  std::string limit_name; ///< e.g. "inversion", "max speed"
  double t_s = 0.0;       ///< time of the first violation [s]
  int axis = -1;          ///< 0 = theta, 1 = phi
  double value = 0.0;     ///< the offending value [rad, rad/s or rad/s^2]
  double limit = 0.0;     ///< the limit it exceeds, margin applied, same unit (signed: a lower limit is negative)
  double margin = 0.0;    ///< range-of-motion margin that was applied [rad] (angle checks only)
  /// "ok" or, e.g., "t = 3.2 s: theta = 36.1 deg is beyond the inversion limit 33 deg (range of motion 35 deg,
  /// margin 2 deg)".
  std::string message() const;
  explicit operator bool() const noexcept { return ok; }
};

/// Samples the whole trajectory, approach included, every sample_dt_s from 0 to duration_s() (both ends included)
/// and returns the first sample where an angle leaves [rom.lower() + margin, rom.upper() - margin] (NaN fails).
/// Throws Error for a sample_dt_s that is not > 0 or gives more than 1e8 samples, or a negative margin.
TrajectoryCheck check_range_of_motion(const Trajectory& trajectory, const model::RangeOfMotion& rom,
                                      double margin_rad, double sample_dt_s);

/// Speed and acceleration limits of a reference, per axis.
struct MotionLimits {
  double max_speed_rad_s = 2.0;           ///< |qd_i| at most this [rad/s]
  double max_acceleration_rad_s2 = 40.0;  ///< |qdd_i| at most this [rad/s^2]
};

/// Samples as check_range_of_motion() and returns the first sample where |qd_i| or |qdd_i| exceeds its limit.
/// A step's jump is not a speed (its qd is 0 by definition); the controller and the supervisor deal with it.
TrajectoryCheck check_motion_limits(const Trajectory& trajectory, const MotionLimits& limits, double sample_dt_s);

/// All the checks a run makes before it starts.
struct TrajectoryLimits {
  double rom_margin_rad = 0.0;  ///< [rad]
  MotionLimits motion;
  double sample_dt_s = 1e-3;    ///< [s]
};

/// Runs check_range_of_motion() and check_motion_limits(); throws Error with one problem per failed
/// check (column "trajectory", the check's message() as the issue, the accepted interval in degrees) if any fails.
/// Every run calls this before it starts.
void require_safe(const Trajectory& trajectory, const model::RangeOfMotion& rom, const TrajectoryLimits& limits = {});

}  // namespace softankle::control
