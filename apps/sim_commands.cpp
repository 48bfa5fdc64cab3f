// simulate: one scenario on the simulated robot.
#include <fmt/format.h>

#include <cstdio>
#include <memory>

#include "commands.hpp"
#include "validators.hpp"
#include "progress.hpp"
#include "softankle/experiment/simulate.hpp"

namespace softankle::apps {

namespace {
int cmd_simulate(const experiment::SimulateRequest& req, bool json, bool quiet) {
  if (req.out_dir.empty()) throw UsageError("--out DIR is required (the log and the summary are written there)");
  ProgressLine bar("simulate", quiet);
  const auto out = experiment::simulate(req, experiment::default_controller_maker(),
                                        [&](double f) { bar.update(f); });
  bar.done();
  if (json) {
    std::puts(out.summary_json.c_str());
    return 0;
  }
  fmt::print("{}: {} periods of {} ({}), seed {}\n", out.setup.scenario.name, out.result.rows.size(),
             out.result.controller.empty() ? "open loop" : out.result.controller,
             out.setup.subject ? fmt::format("subject {}", out.setup.subject->id) : "no subject",
             out.setup.scenario.seed);
  if (out.result.aborted) fmt::print("  run stopped early: {}\n", out.result.abort_reason);
  if (!out.result.controller.empty()) {
    const auto& m = out.metrics;
    fmt::print("  evaluated {:.1f}-{:.1f} s\n", m.from_s, m.to_s);
    fmt::print("  actuator ME [mm] {:.3f} {:.3f} {:.3f}   AE [mm] {:.3f} {:.3f} {:.3f}\n", m.actuator_me_mm[0],
               m.actuator_me_mm[1], m.actuator_me_mm[2], m.actuator_ae_mm[0], m.actuator_ae_mm[1],
               m.actuator_ae_mm[2]);
    fmt::print("  angle ME [deg] theta {:.3f} phi {:.3f}   AE [deg] {:.3f} {:.3f}   RMSD [deg] {:.3f} {:.3f}\n",
               m.angle_me_deg[0], m.angle_me_deg[1], m.angle_ae_deg[0], m.angle_ae_deg[1], m.angle_rmsd_deg[0],
               m.angle_rmsd_deg[1]);
  } else if (!out.result.rows.empty()) {
    const auto& r = out.result.rows.back();
    fmt::print("  final pose theta {:.3f} deg, phi {:.3f} deg; pressures {:.3f} {:.3f} {:.3f} bar\n",
               rad2deg(r.q_true[0]), rad2deg(r.q_true[1]), pa2bar(r.pressure_pa[0]), pa2bar(r.pressure_pa[1]),
               pa2bar(r.pressure_pa[2]));
  }
  fmt::print("  log: {}\n  summary: {}\n", out.log_path, out.summary_path);
  return 0;
}
}  // namespace

void add_sim_commands(CLI::App& app, Registry& reg) {
  auto* sub = app.add_subcommand("simulate", "run a scenario on the simulated robot (open loop, or closed loop "
                                             "with --controller)");
  auto req = std::make_shared<experiment::SimulateRequest>();
  auto json = std::make_shared<bool>(false);
  auto quiet = std::make_shared<bool>(false);
  auto seed = std::make_shared<long long>(-1);
  sub->add_option("scenario", req->scenario_path, "scenario file (YAML)")->required()->check(CLI::ExistingFile);
  sub->add_option("--out", req->out_dir, "output directory (log.csv, summary.json)");
  sub->add_option("--controller", req->controller, "bs-smc, abs-smc, pid, actuator-pid, bs-smc-oracle, abs-smc-oracle");
  sub->add_option("--controller-config", req->controller_file, "controller gains (default: config/controllers/NAME.yaml)");
  sub->add_option("--seed", *seed, "override the scenario's seed")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0LL, 2147483647LL));
  sub->add_flag("--json", *json, "print the summary as one JSON object");
  sub->add_flag("--quiet", *quiet, "no progress line");
  reg.on(sub, [=] {
    experiment::SimulateRequest r = *req;
    if (*seed >= 0) {
      r.has_seed_override = true;
      r.seed_override = static_cast<std::uint64_t>(*seed);
    }
    return cmd_simulate(r, *json, *quiet);
  });
}

}  // namespace softankle::apps
