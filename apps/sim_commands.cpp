// simulate: one scenario on the simulated robot.
#include <fmt/format.h>

#include <cstdio>
#include <memory>

#include "softankle/config/loader.hpp"
#include "commands.hpp"
#include "validators.hpp"
#include "progress.hpp"
#include "softankle/experiment/simulate.hpp"

namespace softankle::apps {

namespace {
int cmd_simulate(const experiment::SimulateRequest& req, bool json, bool quiet) {
  ProgressLine bar("simulate", quiet);
  const auto out = experiment::simulate(req, config::default_controller_maker(req.overrides),
                                        [&](double f) { bar.update(f); });
  bar.done();
  const int rc = out.supervisor.stopped() ? 1 : 0;  // 1: the supervisor stopped the run, as `run` does
  if (json) {
    std::puts(out.summary_json.c_str());
    return rc;
  }
  fmt::print("{}: {} cycles of {} ({}), seed {}\n", out.setup.scenario.name, out.stats.cycles, out.controller,
             out.setup.subject ? fmt::format("subject {}", out.setup.subject->id) : "no subject",
             out.setup.scenario.seed);
  const auto& sv = out.supervisor;
  const auto clipped = sv.clipped_cycles[0] + sv.clipped_cycles[1] + sv.clipped_cycles[2];
  if (sv.stopped()) {
    fmt::print("  supervisor: STOPPED the run at t = {:.3f} s: {} (valves vented at {:.3f} s); the figures below "
               "are of the run up to there\n",
               sv.t_s, sv.text, sv.vented_t_s);
  } else {
    fmt::print("  supervisor: never stopped the run; it limited the command in {} cycles{}\n", clipped,
               sv.during_stop.empty() ? "" : "; during the final stop: " + sv.during_stop);
  }
  const auto active = out.active_rows();
  if (out.controller != "open-loop") {
    const auto& m = out.metrics;
    fmt::print("  evaluated {:.1f}-{:.1f} s\n", m.from_s, m.to_s);
    fmt::print("  actuator ME [mm] {:.3f} {:.3f} {:.3f}   AE [mm] {:.3f} {:.3f} {:.3f}\n", m.actuator_me_mm[0],
               m.actuator_me_mm[1], m.actuator_me_mm[2], m.actuator_ae_mm[0], m.actuator_ae_mm[1],
               m.actuator_ae_mm[2]);
    fmt::print("  angle ME [deg] theta {:.3f} phi {:.3f}   AE [deg] {:.3f} {:.3f}   RMSD [deg] {:.3f} {:.3f}\n",
               m.angle_me_deg[0], m.angle_me_deg[1], m.angle_ae_deg[0], m.angle_ae_deg[1], m.angle_rmsd_deg[0],
               m.angle_rmsd_deg[1]);
  } else if (!active.empty()) {
    const auto& r = active.back();
    fmt::print("  final pose theta {:.3f} deg, phi {:.3f} deg; pressures {:.3f} {:.3f} {:.3f} bar\n",
               rad2deg(r.q_true[0]), rad2deg(r.q_true[1]), pa2bar(r.p_true[0]), pa2bar(r.p_true[1]),
               pa2bar(r.p_true[2]));
  }
  fmt::print("  log: {}\n  summary: {}\n", out.log_path, out.summary_path);
  return rc;
}
}  // namespace

void add_sim_commands(CLI::App& app, Registry& reg) {
  auto* sub = app.add_subcommand("simulate", "run a scenario on the simulated robot, on simulated time, through the "
                                             "one loop and its supervisor (exit 1 if the supervisor stops it)");
  auto req = std::make_shared<experiment::SimulateRequest>();
  auto json = std::make_shared<bool>(false);
  auto quiet = std::make_shared<bool>(false);
  auto seed = std::make_shared<long long>(-1);
  auto sets = std::make_shared<std::vector<std::string>>();
  sub->add_option("scenario", req->scenario_path, "scenario file (YAML)")->required()->check(CLI::ExistingFile);
  sub->add_option("--out", req->out_dir, "output directory, where the log and the summary are written (log.csv, "
                                         "summary.json)")
      ->required();
  sub->add_option("--controller", req->controller, "bs-smc, abs-smc, pid, actuator-pid, bs-smc-oracle, abs-smc-oracle");
  sub->add_option("--controller-config", req->controller_file, "controller gains (default: config/controllers/NAME.yaml)");
  sub->add_option("--seed", *seed, "override the scenario's seed")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0LL, 2147483647LL));
  sub->add_option("--set", *sets, "change one value of a configuration document, KEY=VALUE (repeatable): "
                                 "scenario.*, robot.*, truth.*, subjects.*, controller.* (docs/configuration.md), e.g. "
                                 "--set truth.mass_scale=1.3 --set controller.gains.k1=[8,8]")
      ->allow_extra_args(false);
  sub->add_flag("--overwrite", req->overwrite, "replace an earlier result in the output directory");
  sub->add_flag("--json", *json, "print the summary as one JSON object");
  sub->add_flag("--quiet", *quiet, "no progress line");
  reg.on(sub, [=] {
    experiment::SimulateRequest r = *req;
    for (const auto& text : *sets) r.overrides.push_back(config::parse_override(text));
    if (*seed >= 0) {
      r.has_seed_override = true;
      r.seed_override = static_cast<std::uint64_t>(*seed);
    }
    return cmd_simulate(r, *json, *quiet);
  });
}

}  // namespace softankle::apps
