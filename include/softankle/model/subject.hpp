#pragma once
// The human subject strapped to the platform (docs/model.md section 6): the foot's mass properties from Winter's
// anthropometric tables, the passive ankle impedance with stiffening toward the range ends, the misalignment of
// the ankle's axes relative to the Hooke joint, and voluntary/involuntary torque profiles.
//
// Axes: theta (about X, toward the toe) positive = inversion of a right foot; phi (about Y, to the subject's left)
// positive = plantarflexion (the toe goes down).
#include <cstdint>
#include <string>
#include <vector>

#include "softankle/core/fastmath.hpp"
#include "softankle/core/types.hpp"
#include "softankle/model/params.hpp"

namespace softankle::model {

/// Range of motion of the ankle [rad]; the safety limits sit inside it.
struct RangeOfMotion {
  double inversion_rad = deg2rad(35.0);      ///< theta upper limit
  double eversion_rad = deg2rad(15.0);       ///< -theta lower limit (stored positive)
  double plantarflexion_rad = deg2rad(50.0); ///< phi upper limit
  double dorsiflexion_rad = deg2rad(20.0);   ///< -phi lower limit (stored positive)
  Vec2 lower() const { return {-eversion_rad, -dorsiflexion_rad}; }
  Vec2 upper() const { return {inversion_rad, plantarflexion_rad}; }
};

/// Passive ankle impedance per axis [theta, phi].
struct Impedance {
  Vec2 stiffness{15.0, 35.0};        ///< K [N m/rad]
  Vec2 damping{0.3, 0.3};            ///< B [N m s/rad]
  Vec2 end_stiffness{150.0, 350.0};  ///< slope of the stiffening at the range ends [N m/rad]
  double end_width_rad = deg2rad(3.0);  ///< e-folding width of the stiffening (docs/subject.md) [rad]
  Vec2 neutral{0.0, 0.0};            ///< angle of zero passive torque [rad]
};

enum class TorqueProfileKind { kNone, kConstant, kSpasm, kTremor };

/// A torque the subject applies on top of the passive impedance (ankle axes, [theta, phi]).
struct TorqueProfile {
  TorqueProfileKind kind = TorqueProfileKind::kNone;
  Vec2 amplitude_nm{0.0, 0.0};  ///< constant value, spasm step height, or tremor amplitude [N m]
  double start_s = 0.0;         ///< onset [s]
  double duration_s = 0.5;      ///< length of the window (spasm length); <= 0 means until the end [s]
  double frequency_hz = 6.0;    ///< tremor frequency [Hz]
};

/// A subject of the paper's Table 3 plus the impedance drawn for them.
struct Subject {
  int id = 0;                   ///< 1..5 for the paper's subjects, 0 = custom
  std::string gender = "male";
  int age_years = 23;
  double height_m = 1.75;
  double weight_kg = 65.0;
  Impedance impedance;
  RangeOfMotion rom;
  Vec3 ankle_offset{0.0, 0.0, 0.010};  ///< ankle axes' intersection minus O', moving frame (misalignment) [m]
  double tissue_stiffness_n_per_m = 4000.0;  ///< strap/soft tissue stiffness resisting misaligned motion [N/m]
  double tissue_damping_ns_per_m = 20.0;     ///< [N s/m]
  /// Foot placement: the heel-to-ankle distance as a fraction of foot length, and the ankle's height above O'.
  double ankle_from_heel_fraction = 0.25;
  double sole_below_ankle_m = 0.07;   ///< sole (footplate top) below the ankle axis [m]
  TorqueProfile torque;
};

/// Ranges from which each subject's impedance is drawn (seeded) and the reference body mass for scaling.
struct ImpedanceRanges {
  double dp_stiffness_min = 20.0, dp_stiffness_max = 50.0;  ///< dorsi/plantarflexion K [N m/rad]
  double ie_stiffness_ratio = 0.5;                          ///< inversion/eversion K / dorsi/plantar K [-]
  double damping_min = 0.1, damping_max = 0.5;              ///< [N m s/rad]
  double end_stiffness_ratio = 10.0;                        ///< end slope / K [-]
  double reference_weight_kg = 65.0;                        ///< stiffness scales with weight / this
};

/// Anthropometric ratios of the foot segment (docs/subject.md).
inline constexpr double kFootMassFraction = 0.0145;    ///< foot mass / body mass (Winter) [-]
inline constexpr double kFootLengthFraction = 0.152;   ///< foot length / body height (Winter) [-]
inline constexpr double kFootGyrationFraction = 0.475; ///< radius of gyration about the centre of mass / length,
                                                       ///< about the two axes across the foot (Winter) [-]
/// Radius of gyration about the foot's long axis / length (de Leva's longitudinal value; Winter gives none) [-].
inline constexpr double kFootLongAxisGyrationFraction = 0.124;

/// Where the foot sits in the moving frame (about O', X toward the toe, Z up) [m].
struct FootGeometry {
  double length_m = 0.0;   ///< heel to toe
  Vec3 ankle;              ///< intersection of the ankle's axes (= subject.ankle_offset)
  Vec3 heel;               ///< back of the heel, on the sole
  Vec3 toe;                ///< tip of the toe, on the sole
  Vec3 com;                ///< centre of mass: mid-foot along X, halfway between sole and ankle along Z
};
FootGeometry foot_geometry(const Subject& subject) noexcept;

/// The five subjects of the paper's Table 3 (ids 1..5), with the default impedance (not yet drawn).
std::vector<Subject> paper_subjects();

/// Winter's foot segment: mass 0.0145 W, length 0.152 H, centre of mass at mid-foot, radius of gyration 0.475 of
/// the length about the centre of mass. Returned about O' in the moving frame, with the foot on the footplate
/// and its ankle at subject.ankle_offset.
/// About the long axis (X) the radius of gyration is kFootLongAxisGyrationFraction x length.
RigidBody foot_body(const Subject& subject) noexcept;

/// Foot mass [kg] by Winter's tables (0.0145 x body weight).
double foot_mass_kg(const Subject& subject) noexcept;

/// Draws the impedance of a subject deterministically from the ranges: the same (seed, subject id) always gives
/// the same values; stiffness is scaled with weight / reference weight. Draw order from
/// Rng(Rng::derive(seed, id)): dorsi/plantar K, then damping theta, then damping phi. The end width and the
/// neutral are kept from subject.impedance.
Impedance draw_impedance(const ImpedanceRanges& ranges, const Subject& subject, std::uint64_t seed);

/// Passive torque of the ankle on the foot at angles q, rates qd, about the ankle's axes [N m].
/// Includes linear stiffness and damping and the exponential stiffening toward the range ends:
///   tau = -K (q - n) - B qd + s(q) - s(n),   s(q) = K_end w [exp((lo - q)/w) - exp((q - hi)/w)]
/// per axis (lo, hi from rom, w = end_width_rad), so that the torque is zero at the neutral n and its slope at a
/// range end is -(K + K_end) (to within exp(-(hi - lo)/w)).
Vec2 passive_torque(const Impedance& imp, const RangeOfMotion& rom, const Vec2& q, const Vec2& qd) noexcept;
/// The stiffening term at the neutral angle, which passive_torque subtracts so that the torque is zero there.
Vec2 passive_neutral_offset(const Impedance& imp, const RangeOfMotion& rom) noexcept;
/// What passive_torque() can compute once per subject: the neutral offset and exp((lo - hi)/w) per axis (the
/// product of the two end exponentials, so that the hot path needs one exponential per axis).
struct PassiveConstants {
  Vec2 neutral_offset = Vec2::Zero();
  Vec2 end_product = Vec2::Zero();
};
PassiveConstants passive_constants(const Impedance& imp, const RangeOfMotion& rom) noexcept;
/// passive_torque() with its constants computed beforehand (the plant's hot path; inline, below).
inline Vec2 passive_torque(const Impedance& imp, const RangeOfMotion& rom, const Vec2& q, const Vec2& qd,
                           const PassiveConstants& constants) noexcept;

/// d(passive torque)/dq per axis (the diagonal of the stiffness Jacobian, always <= 0) [N m/rad].
Vec2 passive_stiffness(const Impedance& imp, const RangeOfMotion& rom, const Vec2& q) noexcept;

/// The voluntary/involuntary torque of the profile at time t [N m]. Every kind acts in the window
/// [start, start + duration) (duration <= 0: from start on): constant and spasm give amplitude there (a step),
/// tremor gives amplitude sin(2 pi f (t - start)); zero outside the window and for kNone.
Vec2 profile_torque(const TorqueProfile& profile, double t) noexcept;

const char* to_string(TorqueProfileKind k) noexcept;
/// "none", "constant", "spasm", "tremor"; false (out untouched) for anything else.
bool parse_torque_profile_kind(const std::string& name, TorqueProfileKind* out);

namespace detail {
/// Exponential stiffening of one axis, s(q) = K_end w [exp((lo - q)/w) - exp((q - hi)/w)], where
/// end_product = exp((lo - hi)/w) (so that exp((q - hi)/w) = end_product / exp((lo - q)/w): one exponential per
/// call where that quotient is representable).
inline double end_torque(double k_end, double w, double lo, double hi, double q, double end_product) noexcept {
  const double inv_w = 1.0 / w;
  const double a = exp_inline((lo - q) * inv_w);
  const double b = (a > 1e-200 && a < 1e200 && end_product > 0.0) ? end_product / a : exp_inline((q - hi) * inv_w);
  return k_end * w * (a - b);
}
}  // namespace detail

inline Vec2 passive_torque(const Impedance& imp, const RangeOfMotion& rom, const Vec2& q, const Vec2& qd,
                           const PassiveConstants& constants) noexcept {
  const Vec2 lo = rom.lower();
  const Vec2 hi = rom.upper();
  const double w = imp.end_width_rad;
  Vec2 tau;
  for (int i = 0; i < 2; ++i) {
    tau[i] = -imp.stiffness[i] * (q[i] - imp.neutral[i]) - imp.damping[i] * qd[i] +
             detail::end_torque(imp.end_stiffness[i], w, lo[i], hi[i], q[i], constants.end_product[i]) -
             constants.neutral_offset[i];
  }
  return tau;
}

}  // namespace softankle::model
