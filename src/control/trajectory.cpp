#include "softankle/control/trajectory.hpp"

#include "softankle/core/input_file.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <type_traits>
#include <utility>
#include <variant>

namespace softankle::control {

// ---------------------------------------------------------------------------------------------------------------
// Errors

// ---------------------------------------------------------------------------------------------------------------
// Helpers

namespace {

/// Short number for messages: up to 6 significant digits.
std::string num(double x) { return fmt::format("{:.6g}", x); }
std::string deg(double rad) { return num(rad2deg(rad)); }
std::string pose_deg(const Vec2& q) { return fmt::format("({}, {}) deg", deg(q[0]), deg(q[1])); }

constexpr const char* kAxisName[2] = {"theta", "phi"};

/// Collects parameter problems and throws them together.
class Problems {
 public:
  explicit Problems(std::string prefix) : prefix_(std::move(prefix)) {}
  void add(const std::string& field, const std::string& value, const std::string& issue,
           const std::string& expected) {
    list_.push_back({"", prefix_ + field, value, expected, 0, issue});
  }
  /// x finite and (x > 0 if positive, x >= 0 if non_negative).
  void finite(const std::string& field, double x, const char* unit) {
    if (!std::isfinite(x)) add(field, num(x), "not a finite number", fmt::format("a finite number [{}]", unit));
  }
  void positive(const std::string& field, double x, const char* unit) {
    if (!(x > 0.0 && std::isfinite(x)))
      add(field, num(x), "must be positive and finite", fmt::format("a finite number > 0 [{}]", unit));
  }
  void non_negative(const std::string& field, double x, const char* unit) {
    if (!(x >= 0.0 && std::isfinite(x)))
      add(field, num(x), "must be non-negative and finite", fmt::format("a finite number >= 0 [{}]", unit));
  }
  void finite2(const std::string& field, const Vec2& v, const char* unit) {
    for (int i = 0; i < 2; ++i) finite(fmt::format("{}[{}]", field, i), v[i], unit);
  }
  void non_negative2(const std::string& field, const Vec2& v, const char* unit) {
    for (int i = 0; i < 2; ++i) non_negative(fmt::format("{}[{}]", field, i), v[i], unit);
  }
  void throw_if_any() {
    if (!list_.empty()) throw Error(std::move(list_));
  }

 private:
  std::string prefix_;
  std::vector<Problem> list_;
};

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// Kinds

namespace {
// The one table of the kinds' names, in the order of TrajectoryKind (and of TrajectoryParams' alternatives).
constexpr std::pair<TrajectoryKind, const char*> kKindNames[] = {
    {TrajectoryKind::kHold, "hold"},
    {TrajectoryKind::kStep, "step"},
    {TrajectoryKind::kSine, "sine"},
    {TrajectoryKind::kPaperSine, "paper-sine"},
    {TrajectoryKind::kDisturbanceSine, "disturbance-sine"},
    {TrajectoryKind::kDorsiPlantarflexion, "dorsi-plantarflexion"},
    {TrajectoryKind::kInversionEversion, "inversion-eversion"},
    {TrajectoryKind::kCircumduction, "circumduction"},
    {TrajectoryKind::kSampled, "sampled"},
};
constexpr bool table_in_order() {
  for (std::size_t i = 0; i < std::size(kKindNames); ++i) {
    if (static_cast<std::size_t>(kKindNames[i].first) != i) return false;
  }
  return std::size(kKindNames) == std::variant_size_v<TrajectoryParams>;
}
static_assert(table_in_order(), "kKindNames, TrajectoryKind and TrajectoryParams list the kinds in one order");
static_assert(std::is_same_v<std::variant_alternative_t<static_cast<std::size_t>(TrajectoryKind::kSampled),
                                                        TrajectoryParams>,
                             SampledParams>);
}  // namespace

const char* to_string(TrajectoryKind k) noexcept {
  const auto i = static_cast<std::size_t>(k);
  return i < std::size(kKindNames) ? kKindNames[i].second : "unknown";
}

bool parse_trajectory_kind(std::string_view name, TrajectoryKind* out) {
  for (const auto& [kind, text] : kKindNames) {
    if (name == text) {
      *out = kind;
      return true;
    }
  }
  return false;
}

std::vector<std::string> trajectory_kind_names() {
  std::vector<std::string> v;
  for (const auto& kv : kKindNames) v.emplace_back(kv.second);
  return v;
}

double TrajectorySpec::frequency_hz() const noexcept {
  return std::visit(
      [](const auto& p) -> double {
        using P = std::decay_t<decltype(p)>;
        if constexpr (std::is_same_v<P, SineParams>) {
          return p.frequency_hz[0] == p.frequency_hz[1] ? p.frequency_hz[0] : 0.0;
        } else if constexpr (std::is_base_of_v<PaperSineParams, P> || std::is_base_of_v<AxisExerciseParams, P> ||
                             std::is_same_v<P, CircumductionParams>) {
          return p.frequency_hz;
        } else {
          return 0.0;
        }
      },
      params);
}

bool TrajectorySpec::set_frequency_hz(double f) noexcept {
  return std::visit(
      [f](auto& p) -> bool {
        using P = std::decay_t<decltype(p)>;
        if constexpr (std::is_same_v<P, SineParams>) {
          p.frequency_hz = Vec2::Constant(f);
          return true;
        } else if constexpr (std::is_base_of_v<PaperSineParams, P> || std::is_base_of_v<AxisExerciseParams, P> ||
                             std::is_same_v<P, CircumductionParams>) {
          p.frequency_hz = f;
          return true;
        } else {
          return false;
        }
      },
      params);
}

Trajectory make_trajectory(const TrajectorySpec& spec, const Vec2& start_pose_rad, double duration_s,
                           const model::RangeOfMotion& rom) {
  const double window = std::max(1e-3, duration_s - spec.approach_s);
  Trajectory tr = std::visit(
      [&](auto p) -> Trajectory {
        using P = std::decay_t<decltype(p)>;
        if constexpr (std::is_same_v<P, SampledParams>) {
          CsvOptions o;
          o.interpolation = p.interpolation;
          return Trajectory::from_csv(p.file, rom, o);
        } else {
          p.duration_s = window;
          if constexpr (std::is_same_v<P, HoldParams>) return Trajectory::hold(p);
          if constexpr (std::is_same_v<P, StepParams>) return Trajectory::step(p);
          if constexpr (std::is_same_v<P, SineParams>) return Trajectory::sine(p);
          if constexpr (std::is_same_v<P, PaperSineParams>) return Trajectory::paper_sine(p);
          if constexpr (std::is_same_v<P, DisturbanceSineParams>) return Trajectory::disturbance_sine(p);
          if constexpr (std::is_same_v<P, DorsiPlantarflexionParams>) return Trajectory::dorsi_plantarflexion(p);
          if constexpr (std::is_same_v<P, InversionEversionParams>) return Trajectory::inversion_eversion(p);
          if constexpr (std::is_same_v<P, CircumductionParams>) return Trajectory::circumduction(p);
        }
      },
      spec.params);
  if (spec.approach_s > 0.0) tr = tr.with_approach(start_pose_rad, spec.approach_s);
  require_safe(tr, rom);
  return tr;
}

// ---------------------------------------------------------------------------------------------------------------
// Sampled data

struct Trajectory::Samples {
  std::vector<double> t;   // relative to the first sample [s], strictly increasing, t[0] = 0
  std::vector<Vec2> q;     // [rad]
  std::vector<Vec2> m;     // finite-difference rates at the samples [rad/s] (cubic Hermite)
  Interpolation interpolation = Interpolation::kCubicHermite;
  std::string source;      // file name, or "" for from_samples()
};

// ---------------------------------------------------------------------------------------------------------------
// Factories

Trajectory::Trajectory() = default;

Trajectory Trajectory::hold(const HoldParams& p) {
  Problems pr("HoldParams.");
  pr.finite2("q_rad", p.q_rad, "rad");
  pr.positive("duration_s", p.duration_s, "s");
  pr.throw_if_any();
  Trajectory tr;
  tr.kind_ = TrajectoryKind::kHold;
  tr.q0_ = tr.q1_ = p.q_rad;
  tr.duration_ = p.duration_s;
  return tr;
}

Trajectory Trajectory::step(const StepParams& p) {
  Problems pr("StepParams.");
  pr.finite2("q0_rad", p.q0_rad, "rad");
  pr.finite2("q1_rad", p.q1_rad, "rad");
  pr.positive("duration_s", p.duration_s, "s");
  if (!(0.0 <= p.t_step_s && p.t_step_s <= p.duration_s))
    pr.add("t_step_s", num(p.t_step_s), "the step must lie within the trajectory",
           fmt::format("a time in [0, duration_s = {}] s", num(p.duration_s)));
  pr.throw_if_any();
  Trajectory tr;
  tr.kind_ = TrajectoryKind::kStep;
  tr.q0_ = p.q0_rad;
  tr.q1_ = p.q1_rad;
  tr.t_step_ = p.t_step_s;
  tr.duration_ = p.duration_s;
  return tr;
}

Trajectory Trajectory::sine_family(TrajectoryKind kind, const Vec2& amp, const Vec2& freq, const Vec2& phase,
                                   const Vec2& offset, double duration) {
  Trajectory tr;
  tr.kind_ = kind;
  tr.amp_ = amp;
  tr.omega_ = 2.0 * kPi * freq;
  tr.phase_ = phase;
  tr.offset_ = offset;
  tr.duration_ = duration;
  return tr;
}

Trajectory Trajectory::sine(const SineParams& p) {
  Problems pr("SineParams.");
  pr.finite2("amplitude_rad", p.amplitude_rad, "rad");
  pr.non_negative2("frequency_hz", p.frequency_hz, "Hz");
  pr.finite2("phase_rad", p.phase_rad, "rad");
  pr.finite2("offset_rad", p.offset_rad, "rad");
  pr.positive("duration_s", p.duration_s, "s");
  pr.throw_if_any();
  return sine_family(TrajectoryKind::kSine, p.amplitude_rad, p.frequency_hz, p.phase_rad, p.offset_rad,
                     p.duration_s);
}

namespace {
void check_paper(const PaperSineParams& p, const char* prefix) {
  Problems pr(prefix);
  pr.finite("amplitude_rad", p.amplitude_rad, "rad");
  pr.positive("frequency_hz", p.frequency_hz, "Hz");
  pr.positive("duration_s", p.duration_s, "s");
  pr.throw_if_any();
}
void check_axis_exercise(const AxisExerciseParams& p) {
  Problems pr("AxisExerciseParams.");
  pr.finite("centre_rad", p.centre_rad, "rad");
  pr.non_negative("amplitude_rad", p.amplitude_rad, "rad");
  pr.positive("frequency_hz", p.frequency_hz, "Hz");
  pr.finite("phase_rad", p.phase_rad, "rad");
  pr.finite("other_axis_rad", p.other_axis_rad, "rad");
  pr.positive("duration_s", p.duration_s, "s");
  pr.throw_if_any();
}
}  // namespace

Trajectory Trajectory::paper_sine(const PaperSineParams& p) {
  check_paper(p, "PaperSineParams.");
  const double a = p.amplitude_rad;
  const double f = p.frequency_hz;
  return sine_family(TrajectoryKind::kPaperSine, Vec2(a, a), Vec2(f, f), Vec2(0.0, kPi / 2.0), Vec2::Zero(),
                     p.duration_s);
}

Trajectory Trajectory::disturbance_sine(const PaperSineParams& p) {
  check_paper(p, "PaperSineParams.");
  const double f = p.frequency_hz;
  return sine_family(TrajectoryKind::kDisturbanceSine, Vec2(0.0, p.amplitude_rad), Vec2(f, f),
                     Vec2(0.0, kPi / 2.0), Vec2::Zero(), p.duration_s);
}

Trajectory Trajectory::dorsi_plantarflexion(const AxisExerciseParams& p) {
  check_axis_exercise(p);
  const double f = p.frequency_hz;
  return sine_family(TrajectoryKind::kDorsiPlantarflexion, Vec2(0.0, p.amplitude_rad), Vec2(f, f),
                     Vec2(0.0, p.phase_rad), Vec2(p.other_axis_rad, p.centre_rad), p.duration_s);
}

Trajectory Trajectory::inversion_eversion(const AxisExerciseParams& p) {
  check_axis_exercise(p);
  const double f = p.frequency_hz;
  return sine_family(TrajectoryKind::kInversionEversion, Vec2(p.amplitude_rad, 0.0), Vec2(f, f),
                     Vec2(p.phase_rad, 0.0), Vec2(p.centre_rad, p.other_axis_rad), p.duration_s);
}

Trajectory Trajectory::circumduction(const CircumductionParams& p) {
  Problems pr("CircumductionParams.");
  pr.finite2("centre_rad", p.centre_rad, "rad");
  pr.non_negative2("radius_rad", p.radius_rad, "rad");
  pr.positive("frequency_hz", p.frequency_hz, "Hz");
  pr.finite("phase_rad", p.phase_rad, "rad");
  pr.positive("duration_s", p.duration_s, "s");
  pr.throw_if_any();
  const double s = p.reverse ? -1.0 : 1.0;
  const double f = p.frequency_hz;
  return sine_family(TrajectoryKind::kCircumduction, Vec2(s * p.radius_rad[0], p.radius_rad[1]), Vec2(f, f),
                     Vec2(p.phase_rad, p.phase_rad + kPi / 2.0), p.centre_rad, p.duration_s);
}

Trajectory Trajectory::from_samples(std::vector<double> t_s, std::vector<Vec2> q_rad, Interpolation interpolation) {
  return sampled(std::move(t_s), std::move(q_rad), interpolation, "");
}

Trajectory Trajectory::sampled(std::vector<double> t_s, std::vector<Vec2> q_rad, Interpolation interpolation,
                               std::string source) {
  Problems pr("samples.");
  if (t_s.size() != q_rad.size())
    pr.add("size", fmt::format("{} times, {} poses", t_s.size(), q_rad.size()), "sizes differ",
           "as many poses as times");
  if (t_s.size() < 2) pr.add("size", fmt::format("{}", t_s.size()), "too few samples", "at least 2 samples");
  pr.throw_if_any();
  for (std::size_t i = 0; i < t_s.size(); ++i) {
    if (!std::isfinite(t_s[i])) pr.add(fmt::format("t_s[{}]", i), num(t_s[i]), "not finite", "a finite time [s]");
    if (!q_rad[i].allFinite())
      pr.add(fmt::format("q_rad[{}]", i), pose_deg(q_rad[i]), "not finite", "finite angles [rad]");
    if (i > 0 && !(t_s[i] > t_s[i - 1]))
      pr.add(fmt::format("t_s[{}]", i), num(t_s[i]), "time not strictly increasing",
             fmt::format("a time > t_s[{}] = {} s", i - 1, num(t_s[i - 1])));
  }
  pr.throw_if_any();

  auto s = std::make_shared<Samples>();
  const double t0 = t_s.front();
  for (double& t : t_s) t -= t0;
  const std::size_t n = t_s.size();
  s->m.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t a = (i == 0) ? 0 : i - 1;
    const std::size_t b = (i + 1 == n) ? n - 1 : i + 1;
    s->m[i] = (q_rad[b] - q_rad[a]) / (t_s[b] - t_s[a]);
  }
  s->t = std::move(t_s);
  s->q = std::move(q_rad);
  s->interpolation = interpolation;
  s->source = std::move(source);

  Trajectory tr;
  tr.kind_ = TrajectoryKind::kSampled;
  tr.duration_ = s->t.back();
  tr.samples_ = std::move(s);
  return tr;
}

Reference blend_from_rest(const Vec2& start, const Reference& target, double elapsed_s, double T_s) noexcept {
  if (!(T_s > 0.0) || !(elapsed_s < T_s)) return target;
  const double u = std::max(0.0, elapsed_s) / T_s;
  const double sb = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
  const double sd = 30.0 * u * u * (1.0 - u) * (1.0 - u) / T_s;
  const double sdd = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (T_s * T_s);
  const Vec2 d = target.q - start;
  Reference r;
  r.q = start + sb * d;
  r.qd = sb * target.qd + sd * d;
  r.qdd = sb * target.qdd + 2.0 * sd * target.qd + sdd * d;
  return r;
}

Trajectory Trajectory::with_approach(const Vec2& start_rad, double T_approach_s) const {
  Problems pr("approach.");
  pr.finite2("start_rad", start_rad, "rad");
  pr.non_negative("T_approach_s", T_approach_s, "s");
  pr.throw_if_any();
  Trajectory tr = *this;
  tr.approach_s_ = T_approach_s;
  tr.approach_start_ = start_rad;
  tr.c3_ = tr.c4_ = tr.c5_ = Vec2::Zero();
  if (T_approach_s == 0.0) return tr;
  // Quintic q(t) = p0 + c3 t^3 + c4 t^4 + c5 t^5 with q(0) = p0, qd(0) = qdd(0) = 0 and q, qd, qdd at t = T equal
  // to the trajectory's at its start (h = p1 - p0, v1, a1):
  //   c3 = (20 h - 8 v1 T + a1 T^2) / (2 T^3)
  //   c4 = (-30 h + 14 v1 T - 2 a1 T^2) / (2 T^4)
  //   c5 = (12 h - 6 v1 T + a1 T^2) / (2 T^5)
  const Reference b = evaluate_window(0.0);
  const double T = T_approach_s;
  const Vec2 h = b.q - start_rad;
  tr.c3_ = (20.0 * h - 8.0 * T * b.qd + T * T * b.qdd) / (2.0 * T * T * T);
  tr.c4_ = (-30.0 * h + 14.0 * T * b.qd - 2.0 * T * T * b.qdd) / (2.0 * T * T * T * T);
  tr.c5_ = (12.0 * h - 6.0 * T * b.qd + T * T * b.qdd) / (2.0 * T * T * T * T * T);
  return tr;
}

// ---------------------------------------------------------------------------------------------------------------
// Evaluation

Reference Trajectory::evaluate_window(double tau) const noexcept {
  tau = std::clamp(tau, 0.0, duration_);
  Reference r;
  switch (kind_) {
    case TrajectoryKind::kHold:
      r.q = q0_;
      break;
    case TrajectoryKind::kStep:
      r.q = (tau < t_step_) ? q0_ : q1_;
      break;
    case TrajectoryKind::kSine:
    case TrajectoryKind::kPaperSine:
    case TrajectoryKind::kDisturbanceSine:
    case TrajectoryKind::kDorsiPlantarflexion:
    case TrajectoryKind::kInversionEversion:
    case TrajectoryKind::kCircumduction:
      for (int i = 0; i < 2; ++i) {
        const double arg = omega_[i] * tau + phase_[i];
        const double s = std::sin(arg);
        const double c = std::cos(arg);
        r.q[i] = offset_[i] + amp_[i] * s;
        r.qd[i] = amp_[i] * omega_[i] * c;
        r.qdd[i] = -amp_[i] * omega_[i] * omega_[i] * s;
      }
      break;
    case TrajectoryKind::kSampled: {
      const Samples& sm = *samples_;
      const std::size_t n = sm.t.size();
      const auto it = std::upper_bound(sm.t.begin(), sm.t.end(), tau);
      std::size_t i = static_cast<std::size_t>(it - sm.t.begin());
      i = (i == 0) ? 0 : i - 1;
      if (i > n - 2) i = n - 2;
      const double h = sm.t[i + 1] - sm.t[i];
      const double u = (tau - sm.t[i]) / h;
      const Vec2& p0 = sm.q[i];
      const Vec2& p1 = sm.q[i + 1];
      if (sm.interpolation == Interpolation::kLinear) {
        r.qd = (p1 - p0) / h;
        r.q = p0 + (tau - sm.t[i]) * r.qd;
      } else {
        const Vec2 m0 = h * sm.m[i];
        const Vec2 m1 = h * sm.m[i + 1];
        const double u2 = u * u;
        const double u3 = u2 * u;
        r.q = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1;
        r.qd = ((6 * u2 - 6 * u) * p0 + (3 * u2 - 4 * u + 1) * m0 + (-6 * u2 + 6 * u) * p1 + (3 * u2 - 2 * u) * m1) / h;
        r.qdd = ((12 * u - 6) * p0 + (6 * u - 4) * m0 + (-12 * u + 6) * p1 + (6 * u - 2) * m1) / (h * h);
      }
      break;
    }
  }
  return r;
}

Reference Trajectory::evaluate(double t) const noexcept {
  if (!(t >= 0.0)) {  // before the start, or NaN: the first pose at rest
    Reference r;
    r.q = start_pose();
    return r;
  }
  if (t > duration_s()) {
    Reference r;
    r.q = end_pose();
    return r;
  }
  if (t < approach_s_) {
    Reference r;
    const double t2 = t * t;
    const double t3 = t2 * t;
    r.q = approach_start_ + t3 * c3_ + (t3 * t) * c4_ + (t3 * t2) * c5_;
    r.qd = (3.0 * t2) * c3_ + (4.0 * t3) * c4_ + (5.0 * t3 * t) * c5_;
    r.qdd = (6.0 * t) * c3_ + (12.0 * t2) * c4_ + (20.0 * t3) * c5_;
    return r;
  }
  return evaluate_window(t - approach_s_);
}

// ---------------------------------------------------------------------------------------------------------------
// Queries

double Trajectory::period_s() const noexcept {
  switch (kind_) {
    case TrajectoryKind::kHold:
    case TrajectoryKind::kStep:
    case TrajectoryKind::kSampled:
      return 0.0;
    default:
      break;
  }
  double omega = 0.0;
  for (int i = 0; i < 2; ++i) {
    if (amp_[i] == 0.0) continue;
    if (!(omega_[i] > 0.0)) return 0.0;
    if (omega == 0.0) {
      omega = omega_[i];
    } else if (std::abs(omega_[i] - omega) > 1e-12 * omega) {
      return 0.0;
    }
  }
  return omega > 0.0 ? 2.0 * kPi / omega : 0.0;
}

double Trajectory::step_time_s() const noexcept {
  return kind_ == TrajectoryKind::kStep ? approach_s_ + t_step_ : std::numeric_limits<double>::quiet_NaN();
}

Vec2 Trajectory::start_pose() const noexcept { return approach_s_ > 0.0 ? approach_start_ : evaluate_window(0.0).q; }

Vec2 Trajectory::end_pose() const noexcept { return evaluate_window(duration_).q; }

std::size_t Trajectory::sample_count() const noexcept { return samples_ ? samples_->t.size() : 0; }

std::string Trajectory::describe() const {
  std::string d = to_string(kind_);
  switch (kind_) {
    case TrajectoryKind::kHold:
      d += fmt::format(" at {}", pose_deg(q0_));
      break;
    case TrajectoryKind::kStep:
      d += fmt::format(" from {} to {} at t = {} s", pose_deg(q0_), pose_deg(q1_), num(t_step_));
      break;
    case TrajectoryKind::kSampled:
      d += fmt::format(" ({}, {} samples{})",
                       samples_->interpolation == Interpolation::kLinear ? "linear" : "cubic Hermite",
                       samples_->t.size(), samples_->source.empty() ? "" : " from " + samples_->source);
      break;
    default: {
      d += ":";
      for (int i = 0; i < 2; ++i) {
        d += fmt::format(" {} = {} + {} sin(2 pi {} Hz t + {} deg) deg{}", kAxisName[i], deg(offset_[i]),
                         deg(amp_[i]), num(omega_[i] / (2.0 * kPi)), deg(phase_[i]), i == 0 ? "," : "");
      }
      break;
    }
  }
  d += fmt::format(", {} s", num(duration_));
  if (approach_s_ > 0.0)
    d += fmt::format(", after a {} s minimum-jerk approach from {}", num(approach_s_), pose_deg(approach_start_));
  return d;
}

// ---------------------------------------------------------------------------------------------------------------
// CSV

namespace {

constexpr const char* kColumns[3] = {"t_s", "theta_deg", "phi_deg"};

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split_cells(std::string_view line) {
  std::vector<std::string_view> cells;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      cells.push_back(trim(line.substr(start)));
      break;
    }
    cells.push_back(trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
  return cells;
}

enum class ParseResult { kOk, kNotANumber, kNotFinite };

ParseResult parse_number(std::string_view s, double* out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return ParseResult::kNotANumber;
  double v = 0.0;
  const auto res = std::from_chars(s.data(), s.data() + s.size(), v, std::chars_format::general);
  if (res.ec == std::errc::result_out_of_range) return ParseResult::kNotFinite;
  if (res.ec != std::errc() || res.ptr != s.data() + s.size()) return ParseResult::kNotANumber;
  if (!std::isfinite(v)) return ParseResult::kNotFinite;
  *out = v;
  return ParseResult::kOk;
}

constexpr std::size_t kMaxStoredProblems = 200;  // problems kept from one file (the rest counted)

struct CsvRow {
  int line = 0;
  bool ok = false;
  std::size_t data_index = 0;  // position among the data rows (adjacent rows differ by 1)
  double t = 0.0;              // [s]
  double q_deg[2] = {0.0, 0.0};
  std::string text[3];         // the three cells as written
};

class CsvProblems {
 public:
  explicit CsvProblems(std::string file) : file_(std::move(file)) {}
  void add(int row, std::string column, std::string value, std::string issue, std::string expected) {
    ++count_;
    if (list_.size() < kMaxStoredProblems)  // the rest are counted
      list_.push_back({file_, std::move(column), std::move(value), std::move(expected), row, std::move(issue)});
  }
  bool empty() const { return count_ == 0; }
  [[noreturn]] void raise() {
    if (count_ > list_.size())
      list_.push_back({file_, "", "", "", 0, fmt::format("{} further problem(s) not listed", count_ - list_.size())});
    throw Error(std::move(list_));
  }
  void throw_if_any() {
    if (!empty()) raise();
  }

 private:
  std::string file_;
  std::vector<Problem> list_;
  std::size_t count_ = 0;
};

void check_options(const CsvOptions& o) {
  Problems pr("CsvOptions.");
  pr.non_negative("rom_margin_rad", o.rom_margin_rad, "rad");
  pr.positive("min_rate_hz", o.min_rate_hz, "Hz");
  pr.positive("max_rate_hz", o.max_rate_hz, "Hz");
  if (o.min_rate_hz > o.max_rate_hz)
    pr.add("min_rate_hz", num(o.min_rate_hz), "greater than max_rate_hz",
           fmt::format("at most max_rate_hz = {} Hz", num(o.max_rate_hz)));
  if (!(0.0 <= o.rate_tolerance && o.rate_tolerance < 1.0))
    pr.add("rate_tolerance", num(o.rate_tolerance), "out of range", "a fraction in [0, 1)");
  pr.positive("max_speed_rad_s", o.max_speed_rad_s, "rad/s");
  pr.positive("max_acceleration_rad_s2", o.max_acceleration_rad_s2, "rad/s^2");
  pr.throw_if_any();
}

}  // namespace

Trajectory Trajectory::from_csv(const std::string& path, const model::RangeOfMotion& rom,
                                const CsvOptions& options) {
  std::string text;
  InputFileError error;
  if (!read_input_file(path, "CSV", kMaxCsvFileBytes, &text, &error)) {
    throw Error(Problem{path, "", "", error.expected, 0, error.what});
  }
  return from_csv_text(text, path, rom, options);
}

Trajectory Trajectory::from_csv_text(std::string_view text, std::string_view name, const model::RangeOfMotion& rom,
                                     const CsvOptions& options) {
  check_options(options);
  const std::string file(name);
  CsvProblems pr(file);
  if (const std::size_t bad = invalid_utf8_offset(text); bad != std::string_view::npos) {
    throw Error(Problem{file, "", "", "a file of UTF-8 text", 0, describe_invalid_utf8(text, bad)});
  }
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 byte order mark

  // --- lines: blank lines and lines starting with '#' are skipped; rows are 1-based line numbers
  std::vector<std::pair<int, std::string_view>> lines;
  {
    int number = 0;
    std::size_t start = 0;
    while (start < text.size()) {
      std::size_t end = text.find('\n', start);
      if (end == std::string_view::npos) end = text.size();
      ++number;
      const std::string_view line = trim(text.substr(start, end - start));
      if (!line.empty() && line.front() != '#') lines.emplace_back(number, line);
      start = end + 1;
    }
  }
  if (lines.empty()) {
    pr.add(0, "", "", "the file is empty", "a header t_s,theta_deg,phi_deg followed by at least 2 data rows");
    pr.raise();
  }

  // --- header: names the columns; t_s, theta_deg and phi_deg exactly once each, any order, others ignored
  const auto [header_line, header_text] = lines.front();
  const std::vector<std::string_view> header = split_cells(header_text);
  int col[3] = {-1, -1, -1};
  {
    double dummy = 0.0;
    if (parse_number(header.front(), &dummy) != ParseResult::kNotANumber) {
      pr.add(header_line, "", std::string(header_text), "missing header: the first line is data",
             "a first line naming the columns t_s,theta_deg,phi_deg");
      pr.raise();
    }
    for (std::size_t c = 0; c < header.size(); ++c) {
      for (int k = 0; k < 3; ++k) {
        if (header[c] != kColumns[k]) continue;
        if (col[k] >= 0) {
          pr.add(header_line, kColumns[k], "", fmt::format("column named twice (cells {} and {})", col[k] + 1, c + 1),
                 "each of t_s, theta_deg, phi_deg exactly once");
        } else {
          col[k] = static_cast<int>(c);
        }
      }
    }
    for (int k = 0; k < 3; ++k) {
      if (col[k] >= 0) continue;
      std::string hint;
      const std::string_view stem = std::string_view(kColumns[k]).substr(0, std::string_view(kColumns[k]).find('_'));
      for (std::string_view h : header) {
        if (h.substr(0, stem.size()) == stem) hint = fmt::format(" (found '{}': times in s, angles in deg)", h);
      }
      pr.add(header_line, kColumns[k], "", "missing column" + hint,
             "a header naming t_s, theta_deg and phi_deg (other columns are ignored)");
    }
    pr.throw_if_any();
  }

  // --- data rows: parse, then range of motion per row
  const Vec2 lo = rom.lower() + Vec2::Constant(options.rom_margin_rad);
  const Vec2 hi = rom.upper() - Vec2::Constant(options.rom_margin_rad);
  const char* lo_name[2] = {"eversion", "dorsiflexion"};
  const char* hi_name[2] = {"inversion", "plantarflexion"};
  std::vector<CsvRow> rows;
  rows.reserve(lines.size() - 1);
  for (std::size_t li = 1; li < lines.size(); ++li) {
    const auto [line_no, line] = lines[li];
    CsvRow row;
    row.line = line_no;
    row.data_index = li - 1;
    const std::vector<std::string_view> cells = split_cells(line);
    if (cells.size() != header.size()) {
      pr.add(line_no, "", std::string(line), fmt::format("{} cell(s), the header has {}", cells.size(), header.size()),
             fmt::format("{} comma-separated cells, as in the header", header.size()));
      rows.push_back(row);
      continue;
    }
    bool ok = true;
    double v[3] = {0.0, 0.0, 0.0};
    for (int k = 0; k < 3; ++k) {
      const std::string_view cell = cells[static_cast<std::size_t>(col[k])];
      row.text[k] = std::string(cell);
      const ParseResult res = parse_number(cell, &v[k]);
      if (res != ParseResult::kOk) {
        ok = false;
        pr.add(line_no, kColumns[k], "'" + row.text[k] + "'",
               res == ParseResult::kNotFinite ? "not a finite number" : "not a number",
               k == 0 ? "a finite decimal number [s]" : "a finite decimal number [deg]");
      }
    }
    if (ok) {
      row.ok = true;
      row.t = v[0];
      row.q_deg[0] = v[1];
      row.q_deg[1] = v[2];
      for (int a = 0; a < 2; ++a) {
        const double x = deg2rad(row.q_deg[a]);
        if (!(lo[a] <= x && x <= hi[a]))
          pr.add(line_no, kColumns[a + 1], row.text[a + 1], "outside the range of motion",
                 fmt::format("[{}, {}] deg ({} {} deg to {} {} deg, margin {} deg)", deg(lo[a]), deg(hi[a]),
                             lo_name[a], deg(a == 0 ? rom.eversion_rad : rom.dorsiflexion_rad), hi_name[a],
                             deg(a == 0 ? rom.inversion_rad : rom.plantarflexion_rad), deg(options.rom_margin_rad)));
      }
    }
    rows.push_back(row);
  }
  std::size_t n_ok = 0;
  for (const CsvRow& r : rows) n_ok += r.ok ? 1 : 0;
  if (n_ok < 2) {
    pr.add(0, "", fmt::format("{} valid data row(s)", n_ok), "too few data rows", "at least 2 data rows");
    pr.raise();
  }

  // --- time: strictly increasing, uniform within tolerance of the median step, rate within [min, max]
  auto adjacent = [&](std::size_t i) {  // rows i - 1 and i both valid and consecutive data rows
    return i > 0 && rows[i].ok && rows[i - 1].ok && rows[i].data_index == rows[i - 1].data_index + 1;
  };
  std::vector<double> steps;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    if (!adjacent(i)) continue;
    const double dt = rows[i].t - rows[i - 1].t;
    if (dt > 0.0) {
      steps.push_back(dt);
    } else {
      pr.add(rows[i].line, "t_s", rows[i].text[0],
             fmt::format("time not strictly increasing (line {} has t_s = {})", rows[i - 1].line,
                         rows[i - 1].text[0]),
             fmt::format("a time > {} s", rows[i - 1].text[0]));
    }
  }
  double dt_nom = 0.0;
  if (!steps.empty()) {
    std::vector<double> sorted = steps;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    dt_nom = sorted[sorted.size() / 2];
    const double rate = 1.0 / dt_nom;
    if (!(options.min_rate_hz <= rate && rate <= options.max_rate_hz))
      pr.add(0, "t_s", fmt::format("{} Hz (median time step {} s)", num(rate), num(dt_nom)),
             "sample rate out of range",
             fmt::format("[{}, {}] Hz", num(options.min_rate_hz), num(options.max_rate_hz)));
    const double tol = options.rate_tolerance * dt_nom + 1e-12;
    for (std::size_t i = 1; i < rows.size(); ++i) {
      if (!adjacent(i)) continue;
      const double dt = rows[i].t - rows[i - 1].t;
      if (dt > 0.0 && !(std::abs(dt - dt_nom) <= tol))
        pr.add(rows[i].line, "t_s", rows[i].text[0],
               fmt::format("irregular rate: time step {} s from line {} differs from the file's {} s by more than "
                           "{} %",
                           num(dt), rows[i - 1].line, num(dt_nom), num(100.0 * options.rate_tolerance)),
               fmt::format("a time step in [{}, {}] s", num(dt_nom - tol), num(dt_nom + tol)));
    }
  }

  // --- continuity: no jump beyond max speed x dt, second differences within the acceleration limit
  const double vmax_deg = rad2deg(options.max_speed_rad_s);
  const double amax_deg = rad2deg(options.max_acceleration_rad_s2);
  std::vector<char> jump(rows.size() * 2, 0);
  for (std::size_t i = 1; i < rows.size(); ++i) {
    if (!adjacent(i)) continue;
    const double dt = rows[i].t - rows[i - 1].t;
    if (!(dt > 0.0)) continue;
    for (int a = 0; a < 2; ++a) {
      const double d = rows[i].q_deg[a] - rows[i - 1].q_deg[a];
      const double limit = vmax_deg * dt;
      if (!(std::abs(d) <= limit * (1.0 + 1e-9))) {
        jump[2 * i + static_cast<std::size_t>(a)] = 1;
        pr.add(rows[i].line, kColumns[a + 1], rows[i].text[a + 1],
               fmt::format("jump of {} deg from line {} ({} deg) in {} s ({} deg/s)", num(d), rows[i - 1].line,
                           rows[i - 1].text[a + 1], num(dt), num(d / dt)),
               fmt::format("a change of at most {} deg (max speed {} deg/s x dt)", num(limit), num(vmax_deg)));
      }
    }
  }
  for (std::size_t i = 1; i + 1 < rows.size(); ++i) {
    if (!adjacent(i) || !adjacent(i + 1)) continue;
    const double dt1 = rows[i].t - rows[i - 1].t;
    const double dt2 = rows[i + 1].t - rows[i].t;
    if (!(dt1 > 0.0 && dt2 > 0.0)) continue;
    for (int a = 0; a < 2; ++a) {
      const std::size_t ua = static_cast<std::size_t>(a);
      if (jump[2 * i + ua] || jump[2 * (i + 1) + ua]) continue;  // already reported as a jump
      const double v1 = (rows[i].q_deg[a] - rows[i - 1].q_deg[a]) / dt1;
      const double v2 = (rows[i + 1].q_deg[a] - rows[i].q_deg[a]) / dt2;
      const double acc = 2.0 * (v2 - v1) / (dt1 + dt2);
      if (!(std::abs(acc) <= amax_deg * (1.0 + 1e-9)))
        pr.add(rows[i].line, kColumns[a + 1], rows[i].text[a + 1],
               fmt::format("acceleration {} deg/s^2 (second difference of lines {}-{})", num(acc), rows[i - 1].line,
                           rows[i + 1].line),
               fmt::format("|acceleration| <= {} deg/s^2", num(amax_deg)));
    }
  }
  pr.throw_if_any();

  std::vector<double> t;
  std::vector<Vec2> q;
  t.reserve(rows.size());
  q.reserve(rows.size());
  for (const CsvRow& r : rows) {
    t.push_back(r.t);
    q.emplace_back(deg2rad(r.q_deg[0]), deg2rad(r.q_deg[1]));
  }
  return sampled(std::move(t), std::move(q), options.interpolation, file);
}

std::string to_csv_text(const Trajectory& trajectory, double rate_hz) {
  const double d = trajectory.duration_s();
  if (!(rate_hz > 0.0 && std::isfinite(rate_hz)) || !(d * rate_hz <= 1e8))
    throw Error(Problem{"", "rate_hz", num(rate_hz), "a rate > 0 Hz giving at most 1e8 samples", 0, "not a usable sample rate"});
  const auto n = static_cast<std::int64_t>(std::floor(d * rate_hz + 1e-9));
  std::string out = "t_s,theta_deg,phi_deg\n";
  out.reserve(out.size() + static_cast<std::size_t>(n + 1) * 40);
  for (std::int64_t k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) / rate_hz;
    const Vec2 q = trajectory.evaluate(t).q;
    out += fmt::format("{},{},{}\n", t, rad2deg(q[0]), rad2deg(q[1]));
  }
  return out;
}

void write_csv(const Trajectory& trajectory, const std::string& path, double rate_hz) {
  const std::string text = to_csv_text(trajectory, rate_hz);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(Problem{path, "", "", "a writable path", 0, "cannot open the file for writing"});
  out << text;
  out.close();
  if (!out) throw Error(Problem{path, "", "", "a writable path", 0, "write error"});
}

// ---------------------------------------------------------------------------------------------------------------
// Checks

std::string TrajectoryCheck::message() const {
  if (ok) return "ok";
  const char* ax = (axis == 0 || axis == 1) ? kAxisName[axis] : "?";
  if (quantity == "angle") {
    if (limit_name == "finite") return fmt::format("t = {} s: {} = {} is not a finite angle", num(t_s), ax, num(value));
    return fmt::format("t = {} s: {} = {} deg is beyond the {} limit {} deg (range of motion {} deg, margin {} deg)",
                       num(t_s), ax, deg(value), limit_name, deg(limit),
                       deg(limit + (limit < 0.0 ? -margin : margin)), deg(margin));
  }
  const char* unit = quantity == "speed" ? "deg/s" : "deg/s^2";
  return fmt::format("t = {} s: {} {} = {} {} exceeds the {} {} {}", num(t_s), ax, quantity, deg(value), unit,
                     limit_name, deg(limit), unit);
}

namespace {

/// Calls f(t) every dt from 0 to the trajectory's end (end included); stops when f returns false.
template <typename F>
void sample_times(const Trajectory& tr, double dt, F&& f) {
  const double d = tr.duration_s();
  if (!(dt > 0.0 && std::isfinite(dt)) || !(d / dt <= 1e8))
    throw Error(Problem{"", "sample_dt_s", num(dt), "a step > 0 s giving at most 1e8 samples", 0, "not a usable sampling step"});
  const auto n = static_cast<std::int64_t>(std::floor(d / dt));
  for (std::int64_t k = 0; k <= n; ++k) {
    const double t = std::min(static_cast<double>(k) * dt, d);
    if (!f(t)) return;
  }
  if (static_cast<double>(n) * dt < d) f(d);
}

}  // namespace

TrajectoryCheck check_range_of_motion(const Trajectory& trajectory, const model::RangeOfMotion& rom,
                                      double margin_rad, double sample_dt_s) {
  if (!(margin_rad >= 0.0 && std::isfinite(margin_rad)))
    throw Error(Problem{"", "margin_rad", num(margin_rad), "a finite margin >= 0 rad", 0, "not a usable margin"});
  const Vec2 lo = rom.lower() + Vec2::Constant(margin_rad);
  const Vec2 hi = rom.upper() - Vec2::Constant(margin_rad);
  const char* lo_name[2] = {"eversion", "dorsiflexion"};
  const char* hi_name[2] = {"inversion", "plantarflexion"};
  TrajectoryCheck out;
  sample_times(trajectory, sample_dt_s, [&](double t) {
    const Vec2 q = trajectory.evaluate(t).q;
    for (int a = 0; a < 2; ++a) {
      if (lo[a] <= q[a] && q[a] <= hi[a]) continue;
      out.ok = false;
      out.quantity = "angle";
      out.t_s = t;
      out.axis = a;
      out.value = q[a];
      out.margin = margin_rad;
      if (!std::isfinite(q[a])) {
        out.limit_name = "finite";
        out.limit = std::numeric_limits<double>::quiet_NaN();
      } else if (q[a] < lo[a]) {
        out.limit_name = lo_name[a];
        out.limit = lo[a];
      } else {
        out.limit_name = hi_name[a];
        out.limit = hi[a];
      }
      return false;
    }
    return true;
  });
  return out;
}

TrajectoryCheck check_motion_limits(const Trajectory& trajectory, const MotionLimits& limits, double sample_dt_s) {
  {
    Problems pr("MotionLimits.");
    pr.positive("max_speed_rad_s", limits.max_speed_rad_s, "rad/s");
    pr.positive("max_acceleration_rad_s2", limits.max_acceleration_rad_s2, "rad/s^2");
    pr.throw_if_any();
  }
  TrajectoryCheck out;
  sample_times(trajectory, sample_dt_s, [&](double t) {
    const Reference r = trajectory.evaluate(t);
    for (int a = 0; a < 2; ++a) {
      const bool speed_bad = !(std::abs(r.qd[a]) <= limits.max_speed_rad_s);
      const bool acc_bad = !(std::abs(r.qdd[a]) <= limits.max_acceleration_rad_s2);
      if (!speed_bad && !acc_bad) continue;
      out.ok = false;
      out.t_s = t;
      out.axis = a;
      if (speed_bad) {
        out.quantity = "speed";
        out.limit_name = "max speed";
        out.value = r.qd[a];
        out.limit = limits.max_speed_rad_s;
      } else {
        out.quantity = "acceleration";
        out.limit_name = "max acceleration";
        out.value = r.qdd[a];
        out.limit = limits.max_acceleration_rad_s2;
      }
      return false;
    }
    return true;
  });
  return out;
}

void require_safe(const Trajectory& trajectory, const model::RangeOfMotion& rom, const TrajectoryLimits& limits) {
  std::vector<Problem> problems;
  const TrajectoryCheck angle = check_range_of_motion(trajectory, rom, limits.rom_margin_rad, limits.sample_dt_s);
  if (!angle.ok)
    problems.push_back({"", "trajectory", "", fmt::format("{} within [{}, {}] deg (range of motion minus margin {} deg)",
                                    angle.axis == 1 ? "phi" : "theta",
                                    deg(rom.lower()[angle.axis == 1 ? 1 : 0] + limits.rom_margin_rad),
                                    deg(rom.upper()[angle.axis == 1 ? 1 : 0] - limits.rom_margin_rad),
                                    deg(limits.rom_margin_rad)), 0, angle.message()});
  const TrajectoryCheck motion = check_motion_limits(trajectory, limits.motion, limits.sample_dt_s);
  if (!motion.ok) {
    const char* unit = motion.quantity == "speed" ? "deg/s" : "deg/s^2";
    problems.push_back({"", "trajectory", "", fmt::format("|{}| <= {} {}", motion.quantity, deg(motion.limit), unit),
                        0, motion.message()});
  }
  if (!problems.empty()) throw Error(std::move(problems));
}

}  // namespace softankle::control
