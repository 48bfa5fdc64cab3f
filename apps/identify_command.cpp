// identify: the model's valves, muscles, hysteresis and friction fitted to a robot's logs with Ceres
// (docs/identification.md).
#include <fmt/format.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "softankle/experiment/identify.hpp"

namespace softankle::apps {

void add_identify_commands(CLI::App& app, Registry& reg) {
  auto* sub = app.add_subcommand(
      "identify", "fit the model to logs of the identification protocols (scenarios/ident-*.yaml) with Ceres: the "
                  "valves (gain, offsets, catalogue errors, time constants and dead times per pressure) from the "
                  "pressures, the platform (the muscles' strengths and force law, their hysteresis, the capstans' and "
                  "the joint's friction) from the angles; each parameter with its standard error, 95 % interval and "
                  "correlations, a warning for each one the logs cannot identify, validation on data not fitted, and "
                  "a robot file that every command loads (docs/identification.md)");
  auto logs = std::make_shared<std::vector<std::string>>();
  auto req = std::make_shared<experiment::IdentifyRequest>();
  auto out = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  auto quiet = std::make_shared<bool>(false);
  auto overwrite = std::make_shared<bool>(false);
  sub->add_option("logs", *logs, "the fit's logs (log.csv of simulate or run)")->required()->check(CLI::ExistingFile);
  sub->add_option("--model", req->model, "what to fit: valve (default; from the pressures), muscle, hysteresis, "
                                         "friction (from the angles; or a comma list of these three), or all")
      ->check(CLI::IsMember({"valve", "muscle", "hysteresis", "friction", "all", "muscle,hysteresis",
                             "muscle,friction", "hysteresis,friction", "muscle,hysteresis,friction"}));
  sub->add_option("--law", req->law, "the muscles' force law for the platform's fit: sarosi, tondu-lopez, "
                                     "chou-hannaford (default: the robot file's), or compare (each fitted, the best "
                                     "by AIC kept)")
      ->check(CLI::IsMember({"sarosi", "tondu-lopez", "chou-hannaford", "compare"}));
  auto mass = std::make_shared<double>(0.0);
  auto com = std::make_shared<std::vector<double>>();
  sub->add_option("--mass-kg", *mass, "the weighed platform's mass (without a foot) in place of the robot file's; "
                                      "the inertia is scaled with it")
      ->check(CLI::Range(0.05, 100.0));
  sub->add_option("--com-mm", *com, "the platform's measured centre of mass X,Y,Z in the moving frame [mm]")
      ->delimiter(',')
      ->expected(3)
      ->check(CLI::Range(-500.0, 500.0));
  sub->add_option("--validate", req->validation_logs, "logs held out for validation (repeatable); without them, the "
                                                      "last --holdout of each log")
      ->check(CLI::ExistingFile);
  sub->add_option("--holdout", req->holdout_fraction, "the fraction of each log held out when there is no "
                                                      "--validate (default 0.3)")
      ->check(CLI::Range(0.1, 0.9));
  sub->add_option("--robot", req->robot_file, "the robot file to start from and to keep the rest of (default: the "
                                              "one the first log's run used, from its summary.json)")
      ->check(CLI::ExistingFile);
  sub->add_option("--jobs", req->threads, "threads (default: the available cores)")->check(CLI::Range(0, 256));
  sub->add_option("--out", *out, "output folder: identification.json, report.md, robot.yaml, truth.yaml, valve.png "
                                 "(default results/identify; new or empty, or --overwrite)");
  sub->add_flag("--overwrite", *overwrite, "replace an earlier identification's files in --out");
  sub->add_flag("--json", *json, "print identification.json's content on stdout");
  sub->add_flag("--quiet", *quiet, "no progress on stderr");
  reg.on(sub, [=] {
    experiment::IdentifyRequest r = *req;
    r.logs = *logs;
    if (*mass > 0.0) r.mass_kg = *mass;
    if (com->size() == 3) r.com_mm = Vec3((*com)[0], (*com)[1], (*com)[2]);
    const bool tty = ::isatty(STDERR_FILENO) != 0;
    if (!*quiet) {
      r.progress = [tty](int iteration, double cost) {
        const std::string line = fmt::format("identify: iteration {}, cost {:.6g}", iteration, cost);
        std::fprintf(stderr, tty ? "\r\033[K%s" : "%s\n", line.c_str());
        std::fflush(stderr);
      };
    }
    const experiment::IdentifyResult res = experiment::identify(r);
    if (!*quiet && tty) std::fputc('\n', stderr);
    const auto files = experiment::write_identification(res, out->empty() ? "results/identify" : *out, *overwrite);
    if (*json) {
      std::fputs(experiment::identification_json(res).c_str(), stdout);
      return 0;
    }
    int ident = 0, covered = 0, with_truth = 0;
    for (const auto& p : res.parameters) {
      if (!p.identifiable) continue;
      ++ident;
      if (p.truth) {
        ++with_truth;
        if (*p.truth >= p.ci_lo && *p.truth <= p.ci_hi) ++covered;
      }
    }
    fmt::print("identify {}: {} of {} parameters identifiable, {} samples, {} iterations ({}), residual sigma {:.4g} "
               "{}\n",
               res.model, ident, res.parameters.size(), res.fit_samples, res.iterations, res.termination,
               res.residual_sigma, res.residual_unit);
    for (const auto& l : res.laws) {
      fmt::print("  force law {}: AIC {:.1f}{}\n", l.law, l.aic, l.chosen ? " (kept)" : "");
    }
    if (res.has_truth) fmt::print("  the simulated robot's truth inside the 95 % interval: {} of {}\n", covered, with_truth);
    if (std::isfinite(res.min_fit_pct)) fmt::print("  validation: lowest fit {:.2f} %\n", res.min_fit_pct);
    for (const auto& w : res.warnings) fmt::print("  warning: {}\n", w);
    fmt::print("  report: {}\n  robot file: {}\n", files.report, files.robot);
    return 0;
  });
}

}  // namespace softankle::apps
