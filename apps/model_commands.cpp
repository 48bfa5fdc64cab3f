// ik, fk, workspace: the robot's kinematics at the command line.
#include <fmt/format.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "progress.hpp"
#include "validators.hpp"
#include "softankle/config/loader.hpp"
#include "softankle/experiment/plot.hpp"
#include "softankle/model/kinematics.hpp"

namespace softankle::apps {

std::string version() { return "softankle 0.1.0"; }

namespace {

struct RobotOption {
  std::string file;
  model::RobotParams load() const {
    return config::load_robot(file.empty() ? config::config_path("robot.yaml") : file);
  }
};

int cmd_ik(const RobotOption& ro, double theta_deg, double phi_deg, bool json) {
  const model::RobotParams robot = ro.load();
  const Vec2 q(deg2rad(theta_deg), deg2rad(phi_deg));
  const auto st = model::actuator_state(robot.geometry, robot.muscle, q);
  const Mat32 J = model::wire_jacobian(robot.geometry, q);
  double margin = 0.0;
  const bool feasible = model::tension_feasible(robot.geometry, q, &margin);
  if (json) {
    nlohmann::json j;
    j["theta_deg"] = theta_deg;
    j["phi_deg"] = phi_deg;
    j["wire_length_m"] = {st.wire_length_m[0], st.wire_length_m[1], st.wire_length_m[2]};
    j["actuator_mm"] = {st.actuator_m[0] * 1e3, st.actuator_m[1] * 1e3, st.actuator_m[2] * 1e3};
    j["contraction_pct"] = {st.contraction[0] * 100, st.contraction[1] * 100, st.contraction[2] * 100};
    j["jacobian_m_per_rad"] = nlohmann::json::array();
    for (int i = 0; i < 3; ++i) j["jacobian_m_per_rad"].push_back({J(i, 0), J(i, 1)});
    j["tension_feasible"] = feasible;
    std::puts(j.dump(2).c_str());
    return 0;
  }
  fmt::print("pose: theta = {:.3f} deg, phi = {:.3f} deg ({})\n", theta_deg, phi_deg,
             feasible ? "tension-feasible" : "NOT tension-feasible");
  fmt::print("{:>6} {:>14} {:>14} {:>16} {:>16} {:>16}\n", "wire", "length [m]", "actuator [mm]", "contraction [%]",
             "dl/dtheta [m/rad]", "dl/dphi [m/rad]");
  for (int i = 0; i < 3; ++i) {
    fmt::print("{:>6} {:>14.6f} {:>14.3f} {:>16.3f} {:>16.6f} {:>16.6f}\n", i + 1, st.wire_length_m[i],
               st.actuator_m[i] * 1e3, st.contraction[i] * 100, J(i, 0), J(i, 1));
  }
  return 0;
}

int cmd_fk(const RobotOption& ro, const std::vector<double>& a_mm, bool json) {
  const model::RobotParams robot = ro.load();
  const Vec3 x(a_mm[0] * 1e-3, a_mm[1] * 1e-3, a_mm[2] * 1e-3);
  const model::FkResult r = model::forward_kinematics(robot.geometry, x);
  if (!r.converged) {
    throw Error(fmt::format(
        "actuator positions [{}, {}, {}] mm are not reachable by the platform: the best pose (theta = {:.2f} deg, "
        "phi = {:.2f} deg) leaves a wire-length residual of {:.3f} mm after {} iterations (accepted: <= 0.1 mm)",
        a_mm[0], a_mm[1], a_mm[2], rad2deg(r.q[0]), rad2deg(r.q[1]), r.residual_m * 1e3, r.iterations));
  }
  if (json) {
    nlohmann::json j;
    j["theta_deg"] = rad2deg(r.q[0]);
    j["phi_deg"] = rad2deg(r.q[1]);
    j["residual_m"] = r.residual_m;
    j["iterations"] = r.iterations;
    std::puts(j.dump(2).c_str());
    return 0;
  }
  fmt::print("theta = {:.6f} deg, phi = {:.6f} deg (residual {:.3g} m after {} Gauss-Newton iterations)\n",
             rad2deg(r.q[0]), rad2deg(r.q[1]), r.residual_m, r.iterations);
  return 0;
}

int cmd_workspace(const RobotOption& ro, double range_deg, double step_deg, const std::string& png, bool json) {
  if (!(range_deg > 0.0 && range_deg <= 60.0)) throw Error(fmt::format("--range-deg {} is outside (0, 60]", range_deg));
  if (!(step_deg > 0.0 && step_deg <= range_deg)) {
    throw Error(fmt::format("--step-deg {} is outside (0, range = {}]", step_deg, range_deg));
  }
  const std::uint64_t count = model::workspace_grid_points(deg2rad(range_deg), deg2rad(step_deg));
  if (count > model::kMaxWorkspaceGridPoints) {
    throw Error(fmt::format("--step-deg {} over --range-deg {} is a grid of {} poses; at most {} (a half-width "
                                 "of at most 1000 steps: --step-deg >= {})",
                                 step_deg, range_deg, count, model::kMaxWorkspaceGridPoints, range_deg / 1000.0));
  }
  const model::RobotParams robot = ro.load();
  ProgressLine bar("workspace", count < 250000);  // long grids only
  const auto pts = model::workspace_grid(robot.geometry, deg2rad(range_deg), deg2rad(step_deg),
                                         [&](double f) { bar.update(f); });
  bar.done();
  std::size_t feasible = 0;
  double min_margin = 1.0;
  // The largest square |theta|, |phi| <= k step that is entirely feasible: k below the smallest ring index
  // max(|i|, |j|) of an infeasible pose, at most the grid's half-width n.
  const auto n = static_cast<std::int64_t>(std::floor(range_deg / step_deg + 1e-9));
  std::int64_t first_infeasible_ring = n + 1;
  for (const auto& p : pts) {
    feasible += p.feasible;
    min_margin = std::min(min_margin, p.margin);
    if (!p.feasible) {
      const double ring = std::max(std::abs(p.q[0]), std::abs(p.q[1])) / deg2rad(step_deg);
      first_infeasible_ring = std::min(first_infeasible_ring, static_cast<std::int64_t>(std::llround(ring)));
    }
  }
  const double inner = static_cast<double>(std::max<std::int64_t>(first_infeasible_ring - 1, 0)) * step_deg;
  if (!png.empty()) {
    namespace fs = std::filesystem;
    const fs::path data = fs::path(png).replace_extension(".dat");
    {
      std::ofstream out(data);
      if (!out) throw Error("cannot write " + data.string());
      double last = NAN;
      for (const auto& p : pts) {
        if (!std::isnan(last) && p.q[0] != last) out << "\n";
        last = p.q[0];
        out << rad2deg(p.q[0]) << " " << rad2deg(p.q[1]) << " " << p.margin << "\n";
      }
    }
    std::string err;
    const std::string script = fmt::format(
        "set terminal pngcairo size 800,700\nset output {}\nset title 'Tension-feasible workspace (margin = min_i "
        "n_i of the unit null vector of J^T)'\nset xlabel 'theta [deg] (inversion +)'\nset ylabel 'phi [deg] "
        "(plantarflexion +)'\nset view map\nset palette defined (-0.3 'red', 0 'white', 0.6 'forest-green')\n"
        "set cbrange [-0.3:0.6]\nset contour base\nset cntrparam levels discrete 0\nset size ratio -1\n"
        "splot {} using 1:2:3 with pm3d notitle\n",
        experiment::gnuplot_quote(png), experiment::gnuplot_quote(data.string()));
    if (!experiment::run_gnuplot(script, &err)) throw Error("cannot draw " + png + ": " + err);
  }
  if (json) {
    nlohmann::json j;
    j["range_deg"] = range_deg;
    j["step_deg"] = step_deg;
    j["points"] = pts.size();
    j["feasible_points"] = feasible;
    j["feasible_fraction"] = static_cast<double>(feasible) / static_cast<double>(pts.size());
    j["min_margin"] = min_margin;
    j["feasible_square_half_width_deg"] = inner;
    j["grid"] = nlohmann::json::array();
    for (const auto& p : pts) j["grid"].push_back({rad2deg(p.q[0]), rad2deg(p.q[1]), p.feasible, p.margin});
    if (!png.empty()) j["png"] = png;
    std::puts(j.dump().c_str());
    return 0;
  }
  fmt::print("tension-feasible workspace over |theta|, |phi| <= {} deg, step {} deg:\n", range_deg, step_deg);
  fmt::print("  {} of {} poses feasible ({:.1f} %), smallest margin {:.3f}\n", feasible, pts.size(),
             100.0 * static_cast<double>(feasible) / static_cast<double>(pts.size()), min_margin);
  fmt::print("  every pose with |theta|, |phi| <= {} deg is feasible\n", inner);
  if (!png.empty()) fmt::print("  figure: {}\n", png);
  return 0;
}

}  // namespace

void add_model_commands(CLI::App& app, Registry& reg) {
  auto ro = std::make_shared<RobotOption>();
  auto json = std::make_shared<bool>(false);
  {
    auto* sub = app.add_subcommand("ik", "inverse kinematics: wire lengths, actuator positions, contractions, Jacobian");
    auto th = std::make_shared<double>(0.0), ph = std::make_shared<double>(0.0);
    sub->add_option("--theta-deg", *th, "rotation about X (inversion +) [deg]")
        ->check(kFiniteNumber)
        ->required()->check(CLI::Range(-60.0, 60.0));
    sub->add_option("--phi-deg", *ph, "rotation about Y (plantarflexion +) [deg]")
        ->check(kFiniteNumber)
        ->required()->check(CLI::Range(-60.0, 60.0));
    sub->add_option("--robot", ro->file, "robot configuration (default: config/robot.yaml)");
    sub->add_flag("--json", *json, "print one JSON object");
    reg.on(sub, [=] { return cmd_ik(*ro, *th, *ph, *json); });
  }
  {
    auto* sub = app.add_subcommand("fk", "forward kinematics from three actuator positions (Gauss-Newton)");
    auto a = std::make_shared<std::vector<double>>();
    sub->add_option("--actuator-mm", *a, "actuator positions A1 A2 A3, positive when a muscle contracts [mm]")
        ->check(kFiniteNumber)
        ->required()
        ->expected(3)
        ->check(CLI::Range(-150.0, 150.0));
    sub->add_option("--robot", ro->file, "robot configuration (default: config/robot.yaml)");
    sub->add_flag("--json", *json, "print one JSON object");
    reg.on(sub, [=] { return cmd_fk(*ro, *a, *json); });
  }
  {
    auto* sub = app.add_subcommand("workspace", "the tension-feasible workspace (pull-only muscles hold any torque)");
    auto range = std::make_shared<double>(30.0), step = std::make_shared<double>(1.0);
    auto png = std::make_shared<std::string>();
    sub->add_option("--range-deg", *range, "half-width of the grid [deg] (default 30)")->check(kFiniteNumber);
    sub->add_option("--step-deg", *step, "grid step [deg] (default 1)")->check(kFiniteNumber);
    sub->add_option("--png", *png, "draw the feasibility margin into this PNG file");
    sub->add_option("--robot", ro->file, "robot configuration (default: config/robot.yaml)");
    sub->add_flag("--json", *json, "print one JSON object");
    reg.on(sub, [=] { return cmd_workspace(*ro, *range, *step, *png, *json); });
  }
}

}  // namespace softankle::apps
