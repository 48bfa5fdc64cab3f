#include "softankle/control/trajectory.hpp"

#include "softankle/core/fastmath.hpp"
#include "trajectory_checks.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>
#include <utility>
#include <variant>

namespace softankle::control {

using detail::deg;
using detail::kAxisName;
using detail::num;
using detail::pose_deg;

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
  detail::check_params(p);
  Trajectory tr;
  tr.kind_ = TrajectoryKind::kHold;
  tr.q0_ = tr.q1_ = p.q_rad;
  tr.duration_ = p.duration_s;
  return tr;
}

Trajectory Trajectory::step(const StepParams& p) {
  detail::check_params(p);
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
  detail::check_params(p);
  return sine_family(TrajectoryKind::kSine, p.amplitude_rad, p.frequency_hz, p.phase_rad, p.offset_rad,
                     p.duration_s);
}

Trajectory Trajectory::paper_sine(const PaperSineParams& p) {
  detail::check_params(p);
  const double a = p.amplitude_rad;
  const double f = p.frequency_hz;
  return sine_family(TrajectoryKind::kPaperSine, Vec2(a, a), Vec2(f, f), Vec2(0.0, kPi / 2.0), Vec2::Zero(),
                     p.duration_s);
}

Trajectory Trajectory::disturbance_sine(const PaperSineParams& p) {
  detail::check_params(p);
  const double f = p.frequency_hz;
  return sine_family(TrajectoryKind::kDisturbanceSine, Vec2(0.0, p.amplitude_rad), Vec2(f, f),
                     Vec2(0.0, kPi / 2.0), Vec2::Zero(), p.duration_s);
}

Trajectory Trajectory::dorsi_plantarflexion(const AxisExerciseParams& p) {
  detail::check_params(p);
  const double f = p.frequency_hz;
  return sine_family(TrajectoryKind::kDorsiPlantarflexion, Vec2(0.0, p.amplitude_rad), Vec2(f, f),
                     Vec2(0.0, p.phase_rad), Vec2(p.other_axis_rad, p.centre_rad), p.duration_s);
}

Trajectory Trajectory::inversion_eversion(const AxisExerciseParams& p) {
  detail::check_params(p);
  const double f = p.frequency_hz;
  return sine_family(TrajectoryKind::kInversionEversion, Vec2(p.amplitude_rad, 0.0), Vec2(f, f),
                     Vec2(p.phase_rad, 0.0), Vec2(p.centre_rad, p.other_axis_rad), p.duration_s);
}

Trajectory Trajectory::circumduction(const CircumductionParams& p) {
  detail::check_params(p);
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
  detail::check_samples(t_s, q_rad);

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
  detail::check_approach(start_rad, T_approach_s);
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
        double s = 0.0, c = 0.0;
        sincos_inline(arg, &s, &c);  // the path is evaluated several times a period (controller, patient, record)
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


}  // namespace softankle::control
