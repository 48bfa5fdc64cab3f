// `softankle identify --model muscle|hysteresis|friction`: the platform's model fitted to the measured angles, driven
// by the measured pressures (docs/identification.md, "The platform's fit").
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <thread>

#include "identify_fit.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/identify.hpp"
#include "softankle/model/dynamics.hpp"
#include "softankle/model/friction.hpp"
#include "softankle/model/kinematics.hpp"
#include "softankle/model/muscle.hpp"
#include "softankle/runtime/record.hpp"
#include "softankle/sim/plant.hpp"

namespace softankle::experiment {

namespace fs = std::filesystem;

namespace {

constexpr double kDeg = 180.0 / 3.141592653589793;
constexpr double kSkipS = 0.25;  // the start of each log left out of the residuals (the state starts from a mean)
// The residuals are the angles' means over blocks of 0.1 s, measured minus predicted: the goniometers' noise averages
// out, and so does the platform's small self-excited roll oscillation (about 11 Hz, a few hundredths of a degree on
// the simulated robot: its phase is not predictable over a minute, and a fit of the raw samples would be pulled
// toward parameters that damp it); the protocols' motion is a hundred times slower.
constexpr double kBlockS = 0.5;

// Block means of x over rows [skip, count): blocks of `block` rows, the last partial block dropped.
void block_means(const std::vector<double>& x, std::size_t skip, std::size_t count, std::size_t block,
                 std::vector<double>* out) {
  for (std::size_t b = skip; b + block <= count; b += block) {
    double sum = 0.0;
    for (std::size_t k = b; k < b + block; ++k) sum += x[k];
    out->push_back(sum / static_cast<double>(block));
  }
}

// The platform's state between rows: angles, rates, the muscles' hysteresis states.
struct State {
  Vec2 q = Vec2::Zero(), qd = Vec2::Zero();
  Vec3 z = Vec3::Zero();
};

// The state's derivative at pressures p [Pa]: the plant's muscles and platform (sim/plant.cpp, state_terms), without a
// patient, a fault or an external force.
struct Derivative {
  const model::RobotParams* r;
  Vec3 home;
  State operator()(const State& x, const Vec3& p) const {
    Vec3 l;
    Mat32 J;
    model::wire_lengths_and_jacobian(r->geometry, x.q, &l, &J);
    const auto& e = r->effects;
    const double inv_ln = 1.0 / r->muscle.nominal_length_m;
    Vec2 tau = Vec2::Zero();
    State dx;
    for (int i = 0; i < 3; ++i) {
      const double ldot = J(i, 0) * x.qd[0] + J(i, 1) * x.qd[1];
      const double kappa = r->muscle.home_contraction - (l[i] - home[i]) * inv_ln;
      const double kappa_dot = -ldot * inv_ln;
      const double F = model::plant_muscle_force(r->muscle, e, p[i], kappa, kappa_dot, x.z[i]) *
                       r->muscle_force_scale[static_cast<std::size_t>(i)];
      const double T = (e.pulley_mu > 0.0) ? model::capstan_platform_tension(e, F, ldot) : F;
      tau[0] -= J(i, 0) * T;
      tau[1] -= J(i, 1) * T;
      dx.z[i] = (e.hysteresis_band > 0.0) ? model::hysteresis_rate(e, x.z[i], kappa_dot) : 0.0;
    }
    tau += model::joint_friction_torque(e, x.qd);  // it opposes qd (model/friction.hpp): added, not subtracted
    dx.q = x.qd;
    dx.qd = model::forward_dynamics(r->body, x.q, x.qd, tau);
    return dx;
  }
};

State add(const State& x, const State& d, double h) {
  State y;
  y.q = x.q + h * d.q;
  y.qd = x.qd + h * d.qd;
  y.z = x.z + h * d.z;
  return y;
}


void predict(const MechanicsLog& log, const MechanicsModel& m, std::size_t count, double* theta, double* phi) {
  model::RobotParams r = m.robot;
  r.effects = sim::effective_effects(r.effects);
  const Derivative f{&r, model::home_lengths(r.geometry)};
  State x;
  const std::size_t n0 = std::min<std::size_t>(20, log.size());
  for (std::size_t k = 0; k < n0; ++k) {
    x.q[0] += log.angle_deg[0][k] / kDeg;
    x.q[1] += log.angle_deg[1][k] / kDeg;
  }
  if (n0 > 0) x.q /= static_cast<double>(n0);
  const int n = std::max(1, m.substeps);
  const double h = log.period_s / n;
  auto pressure = [&](std::size_t k) -> Vec3 {
    return Vec3(std::max(0.0, log.pressure_bar[0][k]), std::max(0.0, log.pressure_bar[1][k]),
                std::max(0.0, log.pressure_bar[2][k])) * 1e5;
  };
  for (std::size_t k = 0; k < count; ++k) {
    theta[k] = x.q[0] * kDeg;
    phi[k] = x.q[1] * kDeg;
    if (k + 1 >= count) break;
    const Vec3 p0 = pressure(k), p1 = pressure(k + 1);
    for (int s = 0; s < n; ++s) {
      const double a = static_cast<double>(s) / n, b = static_cast<double>(s + 1) / n;
      const Vec3 pa = p0 + a * (p1 - p0), pm = p0 + 0.5 * (a + b) * (p1 - p0), pb = p0 + b * (p1 - p0);
      const State k1 = f(x, pa);
      const State k2 = f(add(x, k1, 0.5 * h), pm);
      const State k3 = f(add(x, k2, 0.5 * h), pm);
      const State k4 = f(add(x, k3, h), pb);
      x.q += (h / 6.0) * (k1.q + 2.0 * k2.q + 2.0 * k3.q + k4.q);
      x.qd += (h / 6.0) * (k1.qd + 2.0 * k2.qd + 2.0 * k3.qd + k4.qd);
      x.z += (h / 6.0) * (k1.z + 2.0 * k2.z + 2.0 * k3.z + k4.z);
    }
  }
}

// ---- the parameters --------------------------------------------------------------------------------------------

enum class Group { kMuscle, kHysteresis, kFriction };

struct MechParameter {
  detail::FitParameter fit;
  Group group;
  double (*get)(const model::RobotParams&);
  void (*set)(model::RobotParams*, double);
};

// The muscles' damping and the joint's viscous friction act as the capstans' friction does at the protocols' speeds
// (the capstan's tanh(l_dot / v0) is linear there, an effective damping of mu wrap F / v0, ten times the muscles'):
// measured on the simulated robot, a fit of all three drifts along that line (the muscles' damping at twice its
// truth with an interval that excludes it). They are held; a free-swing protocol would separate them.
const char* const kViscousHeld =
    "held at the robot file's value: at the protocols' slow speeds (a few mm/s of wire) a viscous term is not told "
    "apart from the capstans' friction, which is linear in the speed there";

// The muscles' common strength (muscle 1's scale) and muscles 2 and 3 relative to muscle 1: the ratios are what the
// angles fix well; the common strength only against gravity (and the friction), through the weighed platform.
std::vector<MechParameter> mechanics_parameters() {
  using R = model::RobotParams;
  std::vector<MechParameter> p;
  p.push_back({{"muscle_force_scale[0]", "-", 0.2, 3.0, 0.1, 1e-6, -1, true, ""}, Group::kMuscle,
               [](const R& r) { return r.muscle_force_scale[0]; },
               [](R* r, double v) {
                 const double r1 = r->muscle_force_scale[1] / r->muscle_force_scale[0];
                 const double r2 = r->muscle_force_scale[2] / r->muscle_force_scale[0];
                 r->muscle_force_scale = {v, v * r1, v * r2};
               }});
  p.push_back({{"muscle_force_ratio[1]", "-", 0.5, 2.0, 0.03, 1e-7, -1, false, ""}, Group::kMuscle,
               [](const R& r) { return r.muscle_force_scale[1] / r.muscle_force_scale[0]; },
               [](R* r, double v) { r->muscle_force_scale[1] = v * r->muscle_force_scale[0]; }});
  p.push_back({{"muscle_force_ratio[2]", "-", 0.5, 2.0, 0.03, 1e-7, -1, false, ""}, Group::kMuscle,
               [](const R& r) { return r.muscle_force_scale[2] / r.muscle_force_scale[0]; },
               [](R* r, double v) { r->muscle_force_scale[2] = v * r->muscle_force_scale[0]; }});
  p.push_back({{"effects.hysteresis_band", "-", 0.0, 0.2, 0.03, 1e-7, -1, false, ""}, Group::kHysteresis,
               [](const R& r) { return r.effects.hysteresis ? r.effects.hysteresis_band : 0.0; },
               [](R* r, double v) {
                 r->effects.hysteresis = true;
                 r->effects.hysteresis_band = v;
               }});
  p.push_back({{"effects.hysteresis_width", "-", 2e-4, 0.05, 0.005, 1e-7, -1, false, ""}, Group::kHysteresis,
               [](const R& r) { return r.effects.hysteresis_width; },
               [](R* r, double v) { r->effects.hysteresis_width = v; }});
  p.push_back({{"effects.pulley_mu", "-", 0.0, 0.5, 0.1, 1e-6, -1, false, ""}, Group::kFriction,
               [](const R& r) { return r.effects.pulley_friction ? r.effects.pulley_mu : 0.0; },
               [](R* r, double v) {
                 r->effects.pulley_friction = true;
                 r->effects.pulley_mu = v;
               }});
  p.push_back({{"effects.muscle_damping_ns_per_m", "N s/m", 0.0, 3000.0, 150.0, 1e-3, -1, false, kViscousHeld},
               Group::kFriction,
               [](const R& r) { return r.effects.muscle_damping ? r.effects.muscle_damping_ns_per_m : 0.0; },
               [](R* r, double v) {
                 r->effects.muscle_damping = true;
                 r->effects.muscle_damping_ns_per_m = v;
               }});
  // (one capture-free lambda per axis: the function pointers cannot capture the axis)
  p.push_back({{"effects.joint_coulomb_nm[0]", "N m", 0.0, 2.0, 0.05, 1e-7, -1, false, ""}, Group::kFriction,
               [](const R& r) { return r.effects.joint_friction ? r.effects.joint_coulomb[0] : 0.0; },
               [](R* r, double v) {
                 r->effects.joint_friction = true;
                 r->effects.joint_coulomb[0] = v;
               }});
  p.push_back({{"effects.joint_coulomb_nm[1]", "N m", 0.0, 2.0, 0.05, 1e-7, -1, false, ""}, Group::kFriction,
               [](const R& r) { return r.effects.joint_friction ? r.effects.joint_coulomb[1] : 0.0; },
               [](R* r, double v) {
                 r->effects.joint_friction = true;
                 r->effects.joint_coulomb[1] = v;
               }});
  p.push_back({{"effects.joint_viscous_nms_per_rad[0]", "N m s/rad", 0.0, 2.0, 0.05, 1e-7, -1, false, kViscousHeld},
               Group::kFriction,
               [](const R& r) { return r.effects.joint_friction ? r.effects.joint_viscous[0] : 0.0; },
               [](R* r, double v) {
                 r->effects.joint_friction = true;
                 r->effects.joint_viscous[0] = v;
               }});
  p.push_back({{"effects.joint_viscous_nms_per_rad[1]", "N m s/rad", 0.0, 2.0, 0.05, 1e-7, -1, false, kViscousHeld},
               Group::kFriction,
               [](const R& r) { return r.effects.joint_friction ? r.effects.joint_viscous[1] : 0.0; },
               [](R* r, double v) {
                 r->effects.joint_friction = true;
                 r->effects.joint_viscous[1] = v;
               }});
  return p;
}

// The force law's own shape, for the law being fitted: what the strengths (a factor on the whole law) leave free.
// Sarosi's F = (a p + b) e^(c k) + d p k + e p + f: d, the contraction's effect on the force per bar (most of the
// muscle's stiffness at the protocols' pressures); the others are held (freeing f as well, the force at no pressure,
// left the common strength unidentified: docs/identification.md). Tondu-Lopez: alpha0 and k (r0 only scales it).
// Chou-Hannaford: the thread's length b (the turns n only scale it).
std::vector<MechParameter> law_parameters(model::MuscleModelKind kind) {
  using R = model::RobotParams;
  std::vector<MechParameter> p;
  switch (kind) {
    case model::MuscleModelKind::kSarosi:
      p.push_back({{"muscle.sarosi.d", "N/(bar %)", -30.0, 10.0, 1.0, 1e-6, -1, false, ""}, Group::kMuscle,
                   [](const R& r) { return r.muscle.sarosi.d; }, [](R* r, double v) { r->muscle.sarosi.d = v; }});
      break;
    case model::MuscleModelKind::kTonduLopez:
      p.push_back({{"muscle.tondu_lopez.alpha0_deg", "deg", 10.0, 40.0, 1.0, 1e-6, -1, false, ""}, Group::kMuscle,
                   [](const R& r) { return rad2deg(r.muscle.tondu.alpha0_rad); },
                   [](R* r, double v) { r->muscle.tondu.alpha0_rad = deg2rad(v); }});
      p.push_back({{"muscle.tondu_lopez.k", "-", 0.5, 3.0, 0.1, 1e-7, -1, false, ""}, Group::kMuscle,
                   [](const R& r) { return r.muscle.tondu.k; }, [](R* r, double v) { r->muscle.tondu.k = v; }});
      break;
    case model::MuscleModelKind::kChouHannaford:
      p.push_back({{"muscle.chou_hannaford.thread_length_mm", "mm", 400.0, 700.0, 10.0, 1e-5, -1, false, ""},
                   Group::kMuscle, [](const R& r) { return 1e3 * r.muscle.chou.thread_length_m; },
                   [](R* r, double v) { r->muscle.chou.thread_length_m = 1e-3 * v; }});
      break;
  }
  return p;
}

// The simulated robot's values of the parameters, from the logs' summary.json (truth.muscle_force_scale and
// truth.effects); none when a log has none or the logs' robots differ in one.
std::vector<std::optional<double>> read_mechanics_truth(const std::vector<MechanicsLog>& logs,
                                                        const std::vector<MechParameter>& params,
                                                        model::MuscleModelKind kind) {
  std::vector<std::optional<double>> t(params.size());
  bool first = true;
  for (const auto& log : logs) {
    std::ifstream in(fs::path(log.file).parent_path() / "summary.json");
    if (!in) return {};
    const auto j = nlohmann::json::parse(in, nullptr, false);
    if (j.is_discarded() || !j.contains("truth") || !j["truth"].contains("effects")) return {};
    model::RobotParams r;
    try {
      const auto& tr = j["truth"];
      for (std::size_t i = 0; i < 3; ++i) r.muscle_force_scale[i] = tr.at("muscle_force_scale").at(i).get<double>();
      const auto& e = tr.at("effects");
      r.effects.hysteresis = r.effects.muscle_damping = r.effects.pulley_friction = r.effects.joint_friction = true;
      r.effects.hysteresis_band = e.at("hysteresis_band").get<double>();
      r.effects.hysteresis_width = e.at("hysteresis_width").get<double>();
      r.effects.pulley_mu = e.at("pulley_mu").get<double>();
      r.effects.muscle_damping_ns_per_m = e.at("muscle_damping_ns_per_m").get<double>();
      for (std::size_t a = 0; a < 2; ++a) {
        r.effects.joint_coulomb[static_cast<Eigen::Index>(a)] = e.at("joint_coulomb_nm").at(a).get<double>();
        r.effects.joint_viscous[static_cast<Eigen::Index>(a)] = e.at("joint_viscous_nms_per_rad").at(a).get<double>();
      }
    } catch (const nlohmann::json::exception&) {
      return {};
    }
    // The law's coefficients have a truth only where the plant's law is the one fitted (truth.muscle, recorded since
    // the law's shape is fitted).
    bool law_known = false;
    if (j["truth"].contains("muscle")) {
      try {
        const auto& mu = j["truth"]["muscle"];
        model::MuscleModelKind plant_kind{};
        law_known = model::parse_muscle_model(mu.at("model").get<std::string>(), &plant_kind) && plant_kind == kind;
        const auto& sa = mu.at("sarosi");
        r.muscle.sarosi = {sa.at("a").get<double>(), sa.at("b").get<double>(), sa.at("c").get<double>(),
                           sa.at("d").get<double>(), sa.at("e").get<double>(), sa.at("f").get<double>()};
        r.muscle.tondu.alpha0_rad = deg2rad(mu.at("tondu_lopez").at("alpha0_deg").get<double>());
        r.muscle.tondu.k = mu.at("tondu_lopez").at("k").get<double>();
        r.muscle.chou.thread_length_m = 1e-3 * mu.at("chou_hannaford").at("thread_length_mm").get<double>();
      } catch (const nlohmann::json::exception&) {
        law_known = false;
      }
    }
    for (std::size_t k = 0; k < params.size(); ++k) {
      if (params[k].fit.name.rfind("muscle.", 0) == 0 && !law_known) {
        t[k].reset();
        continue;
      }
      const double x = params[k].get(r);
      if (first) {
        t[k] = x;
      } else if (t[k] && std::abs(*t[k] - x) > 1e-12 * std::max(1.0, std::abs(x))) {
        t[k].reset();
      }
    }
    first = false;
  }
  if (first) return {};
  return t;
}

// The pressure monitors' noise (0.005 bar on the simulated robot, as the catalogue's monitors) drives the predicted
// platform as a force noise of a newton or two per muscle, and a noisy input biases the fit (the prediction's own
// noise grows with the muscles' strengths, so least squares pulls them down; unfiltered, muscle 1's strength comes
// out 21 % low on seed 5). It is filtered by a centred moving mean of +-75 ms (151 rows at 1 kHz): at the
// regulators' hysteresis, where a triangle's pressure rests for half a second at each turn, +-50 ms left muscle 1's
// strength 6 % low and +-100 ms rounded the turns enough to bias the capstans' friction (docs/identification.md).
void smooth_pressures(MechanicsLog* log) {
  const auto half = static_cast<std::size_t>(std::lround(0.075 / log->period_s));
  for (auto& p : log->pressure_bar) {
    const std::size_t n = p.size();
    std::vector<double> sum(n + 1, 0.0);
    for (std::size_t k = 0; k < n; ++k) sum[k + 1] = sum[k] + p[k];
    std::vector<double> out(n);
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t lo = k >= half ? k - half : 0, hi = std::min(n, k + half + 1);
      out[k] = (sum[hi] - sum[lo]) / static_cast<double>(hi - lo);
    }
    p = std::move(out);
  }
}

// A log whose run carried a patient is not the platform alone.
void refuse_a_patient(const MechanicsLog& log) {
  std::ifstream in(fs::path(log.file).parent_path() / "summary.json");
  if (!in) return;  // a real robot's log may come without one: the lab says the platform was empty
  const auto j = nlohmann::json::parse(in, nullptr, false);
  if (!j.is_discarded() && j.contains("subject") && !j["subject"].is_null()) {
    throw Error(Problem{log.file, "subject", "", "a log of the platform without a patient", 0,
                        "its run carried a patient's foot (summary.json): the platform's fit models the platform "
                        "alone; run the protocol without --subject"});
  }
}

struct Segment {
  const MechanicsLog* log;
  std::size_t skip, count;  // rows [skip, count) of each angle
  std::size_t block() const { return std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(kBlockS / log->period_s))); }
  std::size_t rows() const { return count > skip ? (count - skip) / block() : 0; }  // residual rows: block means
};

}  // namespace

MechanicsLog read_mechanics_log(const std::string& log_csv) {
  auto cols = runtime::read_log_columns(log_csv, {"t_s", "p1_bar", "p2_bar", "p3_bar", "theta_deg", "phi_deg", "vent",
                                                  "loop_flags"});
  // The protocol's rows: up to the protective stop that ends every run (its ramp-down and vent are not the
  // protocol's motion), or an emergency stop or a fault.
  constexpr unsigned kStop = runtime::kLoopFlagStopping | runtime::kLoopFlagEstop | runtime::kLoopFlagFaultLatched |
                             runtime::kLoopFlagFaultDetected;
  std::size_t end = cols[0].size();
  for (std::size_t k = 0; k < cols[0].size(); ++k) {
    const double flags = cols[7][k];
    if (cols[6][k] != 0.0 || (std::isfinite(flags) && (static_cast<unsigned>(flags) & kStop) != 0)) {
      end = k;
      break;
    }
  }
  for (auto& c : cols) c.resize(end);
  MechanicsLog log;
  log.file = log_csv;
  log.t_s = cols[0];
  for (std::size_t i = 0; i < 3; ++i) log.pressure_bar[i] = cols[1 + i];
  for (std::size_t a = 0; a < 2; ++a) log.angle_deg[a] = cols[4 + a];
  try {  // the simulated robot's true angles, when the log has them (a real robot's log has empty cells)
    const auto t = runtime::read_log_columns(log_csv, {"theta_true_deg", "phi_true_deg"});
    if (t[0].size() >= log.size()) {
      for (std::size_t a = 0; a < 2; ++a) log.true_angle_deg[a].assign(t[a].begin(), t[a].begin() + static_cast<std::ptrdiff_t>(log.size()));
    }
  } catch (const Error&) {
  }
  const std::size_t n = log.size();
  if (n < 2) throw Error(Problem{log_csv, "", "", "at least 1 s of a log", 0, "the log has fewer than two rows"});
  for (std::size_t k = 0; k < n; ++k) {
    for (std::size_t i = 0; i < 3; ++i) {
      const double p = log.pressure_bar[i][k];
      if (!(std::isfinite(p) && p >= -1.0 && p <= 20.0)) {
        throw Error(Problem{log_csv, fmt::format("p{}_bar", i + 1), fmt::format("{}", p), "a pressure in [-1, 20] bar",
                            static_cast<int>(k + 2)});
      }
    }
    for (std::size_t a = 0; a < 2; ++a) {
      const double q = log.angle_deg[a][k];
      if (!(std::isfinite(q) && std::abs(q) <= 90.0)) {
        throw Error(Problem{log_csv, a == 0 ? "theta_deg" : "phi_deg", fmt::format("{}", q), "an angle in [-90, 90] deg",
                            static_cast<int>(k + 2)});
      }
    }
  }
  log.period_s = detail::check_log_timing(log_csv, log.t_s);
  return log;
}

std::array<std::vector<double>, 2> predict_mechanics_angles(const MechanicsLog& log, const MechanicsModel& m,
                                                            std::size_t count) {
  if (count == 0 || count > log.size()) count = log.size();
  std::array<std::vector<double>, 2> out;
  out[0].resize(count);
  out[1].resize(count);
  predict(log, m, count, out[0].data(), out[1].data());
  return out;
}

namespace detail {

void identify_mechanics(const IdentifyRequest& req, const model::RobotParams& robot_file, IdentifyResult* out) {
  IdentifyResult& res = *out;
  const std::string& mdl = req.model;
  auto has = [&](const char* name) {
    return mdl == "all" || mdl == name || (mdl.find(',') != std::string::npos && mdl.find(name) != std::string::npos);
  };
  std::vector<MechanicsLog> fit_logs, val_logs;
  for (const auto& f : req.logs) fit_logs.push_back(read_mechanics_log(f));
  for (const auto& f : req.validation_logs) val_logs.push_back(read_mechanics_log(f));
  for (auto& log : fit_logs) {
    refuse_a_patient(log);
    smooth_pressures(&log);
  }
  for (auto& log : val_logs) {
    refuse_a_patient(log);
    smooth_pressures(&log);
  }

  model::RobotParams base = robot_file;
  if (req.mass_kg) {
    if (!(*req.mass_kg > 0.05 && *req.mass_kg < 100.0)) {
      throw Error(Problem{"", "--mass-kg", fmt::format("{}", *req.mass_kg), "a mass in (0.05, 100) kg"});
    }
    base.body.inertia_O *= *req.mass_kg / base.body.mass_kg;
    base.body.mass_kg = *req.mass_kg;
  } else {
    res.warnings.push_back(fmt::format("the muscles' common strength is fitted against the robot file's platform "
                                       "({:.4g} kg, centre of mass at {:.4g} mm): weigh the platform (--mass-kg, "
                                       "--com-mm)", base.body.mass_kg, base.body.com.z() * 1e3));
  }
  if (req.com_mm) {
    if (!(req.com_mm->allFinite() && req.com_mm->cwiseAbs().maxCoeff() < 500.0)) {
      throw Error(Problem{"", "--com-mm", "", "a centre of mass within 500 mm of O'"});
    }
    base.body.com = *req.com_mm * 1e-3;
  }

  // The force laws to fit: the robot file's, the one asked for, or each (compared by AIC).
  std::vector<model::MuscleModelKind> laws;
  if (req.law.empty()) {
    laws.push_back(base.muscle.kind);
  } else if (req.law == "compare") {
    laws = {model::MuscleModelKind::kSarosi, model::MuscleModelKind::kTonduLopez, model::MuscleModelKind::kChouHannaford};
  } else {
    model::MuscleModelKind k{};
    if (!model::parse_muscle_model(req.law, &k)) {
      throw Error(Problem{"", "--law", req.law, "sarosi, tondu-lopez, chou-hannaford or compare"});
    }
    laws.push_back(k);
  }

  std::vector<Segment> fit, val;
  for (const auto& log : fit_logs) {
    const auto skip = static_cast<std::size_t>(std::ceil(kSkipS / log.period_s));
    const std::size_t cut = req.validation_logs.empty()
                                ? static_cast<std::size_t>(std::floor(static_cast<double>(log.size()) *
                                                                      (1.0 - req.holdout_fraction)))
                                : log.size();
    fit.push_back({&log, skip, cut});
    if (req.validation_logs.empty()) val.push_back({&log, cut, log.size()});
  }
  for (const auto& log : val_logs) {
    val.push_back({&log, static_cast<std::size_t>(std::ceil(kSkipS / log.period_s)), log.size()});
  }
  std::size_t rows = 0;
  for (const auto& s : fit) rows += 2 * s.rows();
  check_fit_rows(rows, "the two angles", 100);  // 0.5-s means of two angles: 25 s of fit data

  const auto all = mechanics_parameters();
  std::vector<MechParameter> params;
  for (const auto& p : all) {
    if ((p.group == Group::kMuscle && has("muscle")) || (p.group == Group::kHysteresis && has("hysteresis")) ||
        (p.group == Group::kFriction && has("friction"))) {
      params.push_back(p);
    }
  }
  // One RK4 step per period (the plant takes the robot file's two): the predicted angles differ by a few 1e-4 deg
  // at most (IdentifyPlatform.ThePredictorIsThePlantsPlatform), and the fit takes half the time.
  const int substeps = 1;
  auto model_at = [&](const model::RobotParams& b, const std::vector<MechParameter>& ps, const std::vector<double>& th) {
    MechanicsModel m;
    m.robot = b;
    for (std::size_t j = 0; j < ps.size(); ++j) ps[j].set(&m.robot, th[j]);
    m.substeps = substeps;
    return m;
  };
  const int threads = req.threads > 0 ? req.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));

  struct LawResult {
    FitProblem prob;
    FitOutcome outcome;
    model::RobotParams base;
    std::vector<MechParameter> params;  ///< the problem's: the chosen ones and, with the muscles, the law's shape
    std::vector<std::optional<double>> truth;
    double rss = 0.0;
  };
  std::vector<LawResult> done;
  for (const auto kind : laws) {
    LawResult lr;
    lr.base = base;
    lr.base.muscle.kind = kind;
    FitProblem& prob = lr.prob;
    lr.params = params;
    if (has("muscle")) {
      for (auto& p : law_parameters(kind)) lr.params.push_back(p);
    }
    lr.truth = read_mechanics_truth(fit_logs, lr.params, kind);
    for (const auto& p : lr.params) {
      prob.params.push_back(p.fit);
      prob.start.push_back(p.get(lr.base));
    }
    prob.rows = rows;
    for (const auto& s : fit) {
      prob.segment_rows.push_back(s.rows());
      prob.segment_rows.push_back(s.rows());
    }
    prob.threads = threads;
    prob.progress = req.progress;
    // A law that fits converges in 10-20 iterations on the protocols; one that does not (a law far from the
    // robot's, in a comparison) is stopped at 30, said so, and loses by its criterion anyway.
    prob.max_iterations = 30;
    // (the law's robot and parameters by value: the problem outlives this iteration's lr, which is moved into done)
    prob.residuals = [&, b = lr.base, ps = lr.params](const std::vector<double>& th, int, const std::vector<double>*) {
      std::vector<double> r;
      r.reserve(rows);
      const MechanicsModel m = model_at(b, ps, th);
      std::array<std::vector<double>, 2> pred;
      std::vector<double> y, yhat;
      for (const auto& s : fit) {
        pred[0].resize(s.count);
        pred[1].resize(s.count);
        predict(*s.log, m, s.count, pred[0].data(), pred[1].data());
        for (std::size_t a = 0; a < 2; ++a) {
          y.clear();
          yhat.clear();
          block_means(s.log->angle_deg[a], s.skip, s.count, s.block(), &y);
          block_means(pred[a], s.skip, s.count, s.block(), &yhat);
          for (std::size_t k = 0; k < y.size(); ++k) r.push_back(y[k] - yhat[k]);
        }
      }
      return r;
    };
    prob.not_excited = [](int) { return std::string("not excited by these logs"); };
    lr.outcome = fit_least_squares(prob);
    for (double x : prob.residuals(lr.outcome.value, -1, nullptr)) lr.rss += x * x;
    done.push_back(std::move(lr));
  }
  // Akaike's criterion: N ln(RSS / N) + 2 k over the fit's rows; the smallest is kept.
  std::size_t best = 0;
  if (done.size() > 1) {
    const double n = static_cast<double>(rows);
    for (std::size_t i = 0; i < done.size(); ++i) {
      LawFit lf;
      lf.law = model::to_string(done[i].base.muscle.kind);
      lf.samples = rows;
      for (char h : done[i].outcome.held) lf.parameters += h == 0 ? 1 : 0;
      lf.rss = done[i].rss;
      lf.aic = n * std::log(std::max(done[i].rss, 1e-300) / n) + 2.0 * lf.parameters;
      res.laws.push_back(lf);
      if (lf.aic < res.laws[best].aic) best = i;
    }
    res.laws[best].chosen = true;
  }
  const LawResult& chosen = done[best];
  add_fit_to_result(chosen.prob, chosen.outcome, chosen.truth, &res);
  res.has_truth = res.has_truth || !chosen.truth.empty();
  res.residual_unit = "deg";
  res.has_mechanics = true;
  res.mechanics = model_at(chosen.base, chosen.params, chosen.outcome.value);

  // Validation on the rows not fitted: each log simulated from its start, compared on the held-out rows.
  for (const auto& s : val) {
    if (s.rows() < 20) continue;  // 2 s
    const auto pred = predict_mechanics_angles(*s.log, res.mechanics, s.count);
    for (std::size_t a = 0; a < 2; ++a) {
      std::vector<double> y, yhat;
      block_means(s.log->angle_deg[a], s.skip, s.count, s.block(), &y);
      block_means(pred[a], s.skip, s.count, s.block(), &yhat);
      SignalValidation sv = validate_signal(s.log->file, a == 0 ? "theta_deg" : "phi_deg", "deg", y, yhat, 0, y.size());
      // An angle the log hardly moves (a spread below 0.2 deg, ten goniometer steps) has no fit percentage: its
      // NRMSE would measure the unpredictable roll oscillation, not the model.
      double mean = 0.0, var = 0.0;
      for (double v : y) mean += v / static_cast<double>(y.size());
      for (double v : y) var += (v - mean) * (v - mean) / static_cast<double>(y.size());
      if (std::sqrt(var) < 0.2) sv.fit_pct = std::numeric_limits<double>::quiet_NaN();
      res.validation.push_back(sv);
    }
  }
}

}  // namespace detail

}  // namespace softankle::experiment
