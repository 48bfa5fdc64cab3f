#pragma once
// A patient as the clinic sees them (docs/sessions.md): a pseudonymous code, body measures, the foot being trained,
// the passive range of motion measured in anatomical terms and the therapist's limits for this patient. Everything
// a user reads or types is anatomical and in degrees; the robot's theta/phi and their signs appear only in
// to_robot_rom() and to_robot()/to_anatomical(), which follow docs/model.md (right foot: theta > 0 inversion, phi > 0
// plantarflexion) and mirror theta for a left foot.
#include <optional>
#include <string>
#include <vector>

#include "softankle/core/error.hpp"
#include "softankle/core/types.hpp"
#include "softankle/model/subject.hpp"

namespace softankle::session {

enum class Side { kRight, kLeft };
const char* to_string(Side s) noexcept;  ///< "right", "left"
/// "right" / "left"; false (out untouched) for anything else.
bool parse_side(const std::string& text, Side* out);

/// The four directions of the ankle's motion, each a positive angle from neutral [deg].
struct AnatomicalRange {
  double dorsiflexion_deg = 20.0;    ///< toe up
  double plantarflexion_deg = 50.0;  ///< toe down
  double inversion_deg = 35.0;       ///< sole turned inward
  double eversion_deg = 15.0;        ///< sole turned outward
  /// In the order dorsiflexion, plantarflexion, inversion, eversion (the order of direction_names()).
  double& operator[](int i);
  double operator[](int i) const;
};
/// "dorsiflexion", "plantarflexion", "inversion", "eversion".
const std::vector<std::string>& direction_names();

/// A pose in anatomical terms: plantarflexion > 0 (dorsiflexion < 0), inversion > 0 (eversion < 0) [deg].
struct AnatomicalPose {
  double plantarflexion_deg = 0.0;
  double inversion_deg = 0.0;
};

/// Robot angles [theta, phi] of an anatomical pose of the patient's foot, and back [rad].
Vec2 to_robot(Side side, const AnatomicalPose& pose) noexcept;
AnatomicalPose to_anatomical(Side side, const Vec2& q_rad) noexcept;
/// The robot's range of motion (theta/phi limits) of an anatomical range of the patient's foot, and back.
model::RangeOfMotion to_robot_rom(Side side, const AnatomicalRange& range) noexcept;
AnatomicalRange to_anatomical(Side side, const model::RangeOfMotion& rom) noexcept;

/// What the robot itself allows, whoever is on it: the patient's limits are held inside these.
struct RobotLimits {
  /// The platform's useful reach from neutral, either foot (symmetric in theta): where the most contracted muscle
  /// reaches about 16-19 % of the MAS-20's 25 % (softankle ik: 15.6 % at 25 deg dorsiflexion, 18.9 % at 30 deg
  /// plantarflexion, 16.3 % at 25 deg inversion), beyond which its force falls toward nothing [deg].
  AnatomicalRange range{25.0, 30.0, 25.0, 25.0};
  double peak_speed_deg_s = 60.0;                  ///< below the supervisor's reference speed limit [deg/s]
  double peak_assistance_nm = 30.0;                ///< what the muscles can add about either axis [N m]
  double peak_interaction_nm = 40.0;               ///< the supervisor's interaction-torque budget at most [N m]
};

/// The therapist's limits for this patient: within the measured range of motion and the robot's limits.
struct PatientLimits {
  /// Each direction <= the measured ROM's and the robot's reach; the default is default_limit() of the default ROM.
  AnatomicalRange range{16.0, 30.0, 25.0, 12.0};
  double peak_speed_deg_s = 30.0;       ///< fastest desired motion of the ankle, either axis [deg/s]
  double peak_assistance_nm = 10.0;     ///< most torque the robot may add in active training [N m]
  /// The supervisor's interaction-torque budget for this patient: |F/T torque| (or the observer's |tau_d_hat|)
  /// above it stops the session (docs/safety.md, torque-budget). The passive torque of a healthy ankle near its
  /// range ends is 10-20 N m, so 25 by default [N m].
  double peak_interaction_nm = 25.0;
};

struct Patient {
  std::int64_t id = 0;                  ///< the database's (0 until stored)
  std::string code;                     ///< pseudonymous, 1-32 of A-Z a-z 0-9 - _ (no name is required)
  Side side = Side::kRight;             ///< the foot on the platform
  double mass_kg = 70.0;                ///< body mass [kg]
  double height_m = 1.70;               ///< body height [m]
  double foot_length_m = 0.0;           ///< heel to toe [m]; 0 when added = 0.152 x height (Winter)
  AnatomicalRange rom;                  ///< passive range of motion as measured [deg]
  PatientLimits limits;                 ///< the therapist's
  std::string notes;
  std::string created_at, updated_at;   ///< ISO 8601 UTC, set by the database
};

/// Values to set on a patient: the command line's options (`patient add|edit`) and the console's fields, one for one
/// (--mass-kg and mass_kg, --limit-inversion-deg and limit_inversion_deg, ...). What is not given stays as it is.
struct PatientChanges {
  std::optional<Side> side;
  std::optional<double> mass_kg, height_m, foot_length_m;
  std::optional<double> rom[4];    ///< in direction_names()' order [deg]
  std::optional<double> limit[4];  ///< [deg]
  std::optional<double> peak_speed_deg_s, peak_assistance_nm, peak_interaction_nm;
  std::optional<std::string> notes;
  /// Applies what is given to p. A ROM given without its limit moves the limit with it when the limit was the
  /// default of the old ROM; `adding`: every limit not given is default_limit() of the ROM.
  void apply(Patient* p, bool adding, const RobotLimits& robot = {}) const;
};

/// Every problem of a patient's values at once (keys named as the command line's options: "--mass-kg",
/// "--limit-inversion-deg", ...), each with the value and the accepted range; the limits are checked against the
/// patient's ROM and the robot's limits. Throws softankle::Error when there is any.
void validate(const Patient& p, const RobotLimits& robot = {});
/// The therapist's limit in a direction when none is given: 80 % of the measured ROM (a cautious start that the
/// therapist widens), within the robot's reach, to 0.1 deg [deg].
double default_limit(double rom_deg, double reach_deg) noexcept;
/// A patient code is 1-32 characters of A-Z a-z 0-9 - _.
bool valid_code(const std::string& code) noexcept;

/// The robot's range of motion for a session with this patient: the therapist's range (already within the ROM and
/// the robot's reach).
model::RangeOfMotion session_rom(const Patient& p) noexcept;

}  // namespace softankle::session
