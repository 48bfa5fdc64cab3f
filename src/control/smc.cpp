#include "softankle/control/smc.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "controller_util.hpp"
#include "softankle/model/dynamics.hpp"
#include "softankle/model/kinematics.hpp"

namespace softankle::control {

// ---- names ------------------------------------------------------------------------------------------------------
bool parse_switching_function(const char* name, SwitchingFunction* out) noexcept {
  if (name == nullptr) return false;
  SwitchingFunction f{};
  if (std::strcmp(name, "sign") == 0) {
    f = SwitchingFunction::kSign;
  } else if (std::strcmp(name, "sat") == 0) {
    f = SwitchingFunction::kSaturation;
  } else if (std::strcmp(name, "tanh") == 0) {
    f = SwitchingFunction::kTanh;
  } else {
    return false;
  }
  if (out != nullptr) *out = f;
  return true;
}

const char* to_string(SwitchingFunction f) noexcept {
  switch (f) {
    case SwitchingFunction::kSign:
      return "sign";
    case SwitchingFunction::kSaturation:
      return "sat";
    case SwitchingFunction::kTanh:
      return "tanh";
  }
  return "unknown";
}

bool parse_adaptive_law(const char* name, AdaptiveLaw* out) noexcept {
  if (name == nullptr) return false;
  AdaptiveLaw a{};
  if (std::strcmp(name, "none") == 0) {
    a = AdaptiveLaw::kNone;
  } else if (std::strcmp(name, "paper") == 0) {
    a = AdaptiveLaw::kPaper;
  } else if (std::strcmp(name, "bounded") == 0) {
    a = AdaptiveLaw::kBounded;
  } else {
    return false;
  }
  if (out != nullptr) *out = a;
  return true;
}

const char* to_string(AdaptiveLaw a) noexcept {
  switch (a) {
    case AdaptiveLaw::kNone:
      return "none";
    case AdaptiveLaw::kPaper:
      return "paper";
    case AdaptiveLaw::kBounded:
      return "bounded";
  }
  return "unknown";
}

double switching(SwitchingFunction f, double s, double phi) noexcept {
  switch (f) {
    case SwitchingFunction::kSign:
      return s > 0.0 ? 1.0 : (s < 0.0 ? -1.0 : 0.0);
    case SwitchingFunction::kSaturation: {
      const double x = s / phi;
      return x > 1.0 ? 1.0 : (x < -1.0 ? -1.0 : x);
    }
    case SwitchingFunction::kTanh:
      return std::tanh(s / phi);
  }
  return 0.0;
}

// ---- gain conditions --------------------------------------------------------------------------------------------
namespace {

const char* const kAxis[2] = {"theta", "phi"};

std::string fmt(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

void add(std::vector<GainCondition>* out, std::string name, std::string gain, double value, bool holds) {
  out->push_back({std::move(name), std::move(gain), value, holds});
}

// Per-axis condition on a Vec2 field: "<label>[axis] <op> <bound>".
void per_axis(std::vector<GainCondition>* out, const std::string& key, const Vec2& v, bool strict, double bound) {
  for (int i = 0; i < 2; ++i) {
    const std::string name = key + "[" + kAxis[i] + "] " + (strict ? "> " : ">= ") + fmt(bound);
    const bool holds = strict ? (v[i] > bound) : (v[i] >= bound);  // NaN fails both
    add(out, name, key + "[" + std::to_string(i) + "]", v[i], holds && std::isfinite(v[i]));
  }
}

}  // namespace

std::vector<GainCondition> gain_conditions(const SmcGains& g) {
  std::vector<GainCondition> out;
  per_axis(&out, "gains.c1", g.c1, true, 0.0);
  per_axis(&out, "gains.k1", g.k1, true, 0.0);
  per_axis(&out, "gains.h", g.h, true, 0.0);
  per_axis(&out, "gains.beta", g.beta, false, 0.0);
  for (int i = 0; i < 2; ++i) {
    // det B from its definition (eq. 44); it equals h (c1 + k1) - 1/4 (eq. 47).
    const double h = g.h[i], c1 = g.c1[i], k1 = g.k1[i];
    const double b11 = c1 + h * k1 * k1, b12 = h * k1 - 0.5, b22 = h;
    const double det = b11 * b22 - b12 * b12;
    const std::string idx = std::to_string(i);
    add(&out, std::string("det B[") + kAxis[i] + "] = h (c1 + k1) - 1/4 > 0",
        "gains.h[" + idx + "], gains.c1[" + idx + "], gains.k1[" + idx + "]", det, det > 0.0 && std::isfinite(det));
  }
  return out;
}

std::vector<GainCondition> config_conditions(const SmcConfig& c, bool abs) {
  std::vector<GainCondition> out = gain_conditions(c.gains);
  if (c.switching.function != SwitchingFunction::kSign)
    per_axis(&out, "switching.boundary_layer", c.switching.boundary_layer, true, 0.0);
  add(&out, "velocity.cutoff_hz > 0", "velocity.cutoff_hz", c.velocity.cutoff_hz,
      c.velocity.cutoff_hz > 0.0 && std::isfinite(c.velocity.cutoff_hz));
  const char* why = validate(c.allocation);
  add(&out, std::string("allocation valid") + (why[0] != '\0' ? std::string(": ") + why : std::string()),
      "allocation", c.allocation.pretension_n, why[0] == '\0');
  if (abs) {
    per_axis(&out, "observer.xi2", c.observer.xi2, true, 0.0);
    per_axis(&out, "observer.xi1", c.observer.xi1, false, 0.0);
    per_axis(&out, "observer.bound_nm", c.observer.bound_nm, true, 0.0);
    const AdaptiveConfig& a = c.adaptive;
    if (a.law != AdaptiveLaw::kNone) {
      add(&out, "adaptive.gamma >= 0", "adaptive.gamma", a.gamma, a.gamma >= 0.0 && std::isfinite(a.gamma));
      add(&out, "adaptive.initial_delta >= 0", "adaptive.initial_delta", a.initial_delta,
          a.initial_delta >= 0.0 && std::isfinite(a.initial_delta));
    }
    if (a.law == AdaptiveLaw::kBounded) {
      add(&out, "adaptive.max_delta >= adaptive.initial_delta", "adaptive.max_delta", a.max_delta,
          a.max_delta >= a.initial_delta && std::isfinite(a.max_delta));
      add(&out, "adaptive.dead_zone >= 0", "adaptive.dead_zone", a.dead_zone,
          a.dead_zone >= 0.0 && std::isfinite(a.dead_zone));
      add(&out, "adaptive.leakage >= 0", "adaptive.leakage", a.leakage, a.leakage >= 0.0 && std::isfinite(a.leakage));
    }
  }
  return out;
}

void check_conditions(const std::vector<GainCondition>& conditions) {
  std::string msg;
  for (const auto& c : conditions) {
    if (c.holds) continue;
    if (!msg.empty()) msg += "; ";
    msg += c.gain + ": " + c.name + " fails (value " + fmt(c.value) + ")";
  }
  if (!msg.empty()) throw std::invalid_argument(msg);
}

// ---- the controller ---------------------------------------------------------------------------------------------
namespace {
const SmcConfig& checked(const SmcConfig& cfg, SmcVariant v) {
  check_conditions(config_conditions(cfg, v == SmcVariant::kAbsSmc));
  return cfg;
}
}  // namespace

SmcController::SmcController(SmcVariant variant, const SmcConfig& cfg, const model::RobotParams& model, bool oracle)
    : variant_(variant),
      cfg_(checked(cfg, variant)),
      model_(model),
      oracle_(oracle),
      velocity_(cfg.velocity),
      observer_(variant == SmcVariant::kAbsSmc ? cfg.observer : ObserverConfig{}, model.body) {
  reset(Measurements{});
}

const char* SmcController::name() const noexcept {
  if (variant_ == SmcVariant::kBsSmc) return oracle_ ? "bs-smc-oracle" : "bs-smc";
  if (cfg_.adaptive.law == AdaptiveLaw::kBounded) return oracle_ ? "abs-smc-bounded-oracle" : "abs-smc-bounded";
  return oracle_ ? "abs-smc-oracle" : "abs-smc";
}

AdaptiveLaw SmcController::adaptive_law() const noexcept {
  return variant_ == SmcVariant::kAbsSmc ? cfg_.adaptive.law : AdaptiveLaw::kNone;
}

void SmcController::reset(const Measurements& first) noexcept {
  state_ = SmcState{};
  const Vec2 q0 = first.angles_rad.allFinite() ? first.angles_rad : Vec2::Zero();
  velocity_.reset(&state_.velocity, q0);
  state_.velocity.initialised = first.angles_rad.allFinite();
  observer_.reset(&state_.observer, q0, Vec2::Zero());
  state_.delta_hat = cfg_.adaptive.initial_delta;
  state_.last_output = detail::holding_output(model_, cfg_.allocation, first);
  state_.last_output.beta_hat = cfg_.gains.beta;
}

Status SmcController::step(const Measurements& meas, const Reference& ref, double dt, ControlOutput* out) noexcept {
  Status status = Status::kOk;
  const double h_dt = detail::sanitize_dt(dt, model_.integrator.control_period_s, &status);
  if (detail::hold_on_nonfinite(meas, ref, h_dt, state_.last_output, &state_.held_dt, &state_.velocity.pending_dt,
                                out))
    return Status::kNonFinite;
  const Vec2 q = meas.angles_rad;
  const bool abs = variant_ == SmcVariant::kAbsSmc;
  const double period = h_dt + state_.held_dt;
  state_.held_dt = 0.0;
  velocity_.update(&state_.velocity, q, h_dt);
  const Vec2 qd = state_.velocity.v;

  const SmcGains& g = cfg_.gains;
  const Vec2 lambda = g.k1 + g.c1;
  const Vec2 e1 = q - ref.q;
  const Vec2 e1d = qd - ref.qd;
  const Vec2 s = lambda.cwiseProduct(e1) + e1d;

  detail::PoseModel pm;
  detail::pose_model(model_, q, qd, &pm);
  const Mat2& M = pm.M;
  const Vec2& cg = pm.c_qd_plus_g;
  Vec2 tau_d_hat = Vec2::Zero();
  std::uint32_t flags = kFlagNone;
  if (abs) {
    tau_d_hat = observer_.estimate(&state_.observer, q, qd, period);
    if (state_.observer.at_bound) flags |= kFlagObserverBound;
  }

  Vec2 beta = g.beta;
  const AdaptiveLaw law = adaptive_law();
  if (law != AdaptiveLaw::kNone) beta = Vec2(state_.delta_hat / g.h[0], state_.delta_hat / g.h[1]);
  Vec2 sw;
  for (int i = 0; i < 2; ++i) sw[i] = switching(cfg_.switching.function, s[i], cfg_.switching.boundary_layer[i]);
  const Vec2 v = ref.qdd - lambda.cwiseProduct(e1d) - g.h.cwiseProduct(s + beta.cwiseProduct(sw));
  const Vec2 tau = M * v + cg - tau_d_hat;

  const Vec3 kappa = detail::contraction_or_ik(model_, meas.actuator_m, q, &flags);
  ValveAllocation a;
  torque_to_valves(model_, cfg_.allocation, pm.J, kappa, tau, &a);
  if (abs) observer_.record(&state_.observer, q, qd, M, cg, a.tau_achieved);

  // Adaptive switching gain, explicit in ||s||_1 (the leakage implicitly).
  const bool saturated = (a.flags & (kFlagForceSaturated | kFlagPressureSaturated)) != 0u;
  const double s1 = s.lpNorm<1>();
  if (law == AdaptiveLaw::kPaper) {
    const double d = state_.delta_hat + period * cfg_.adaptive.gamma * s1;
    if (std::isfinite(d)) state_.delta_hat = d;
  } else if (law == AdaptiveLaw::kBounded) {
    const AdaptiveConfig& ac = cfg_.adaptive;
    if (ac.freeze_when_saturated && saturated) {
      flags |= kFlagAdaptiveFrozen;
    } else {
      double growth = 0.0;
      if (s1 > ac.dead_zone) {
        growth = ac.gamma * (s1 - ac.dead_zone);
      } else {
        flags |= kFlagAdaptiveFrozen;
      }
      double d = (state_.delta_hat + period * (growth + ac.leakage * ac.initial_delta)) / (1.0 + period * ac.leakage);
      if (!(d >= 0.0)) d = 0.0;
      if (d > ac.max_delta) d = ac.max_delta;
      state_.delta_hat = d;
    }
  }

  out->q_hat = q;
  out->qd_hat = qd;
  out->e1 = e1;
  out->s = s;
  out->tau = tau;
  out->tau_d_hat = tau_d_hat;
  out->beta_hat = beta;
  out->flags = flags;
  detail::fill_from_allocation(a, out);
  state_.last_output = *out;
  ++state_.steps;
  return detail::status_from_flags(out->flags, status);
}

}  // namespace softankle::control
