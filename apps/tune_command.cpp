// tune: a sliding-mode controller's gains tuned on a study's tasks with NLopt (docs/tuning.md).
#include <fmt/format.h>
#include <unistd.h>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "softankle/config/study.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/tune.hpp"

namespace softankle::apps {

namespace {

/// "NAME=LO:HI" -> (NAME, (LO, HI)); the range itself is checked by experiment::validate.
std::pair<std::string, std::pair<double, double>> parse_bound(const std::string& text) {
  const Problem bad{"", "--bound", text, "NAME=LO:HI, e.g. h=20:300"};
  const std::size_t eq = text.find('='), colon = text.find(':', eq == std::string::npos ? 0 : eq);
  if (eq == std::string::npos || eq == 0 || colon == std::string::npos) throw Error(bad);
  try {
    std::size_t used = 0;
    const std::string lo_text = text.substr(eq + 1, colon - eq - 1), hi_text = text.substr(colon + 1);
    const double lo = std::stod(lo_text, &used);
    if (used != lo_text.size()) throw Error(bad);
    const double hi = std::stod(hi_text, &used);
    if (used != hi_text.size()) throw Error(bad);
    return {text.substr(0, eq), {lo, hi}};
  } catch (const std::logic_error&) {
    throw Error(bad);
  }
}

std::string fmt_value(double v) { return fmt::format("{:.4g}", v); }

}  // namespace

void add_tune_commands(CLI::App& app, Registry& reg) {
  auto* sub = app.add_subcommand(
      "tune", "tune a sliding-mode controller's gains (c1, k1, h and beta, or the observer's xi2 for abs-smc) on a "
              "study's tasks with NLopt: a global search, then a local one, under the gain conditions (eq. 47); "
              "then compare with the shipped gains on held-out seeds (docs/tuning.md)");
  auto controller = std::make_shared<std::string>();
  auto study = std::make_shared<std::string>();
  auto o = std::make_shared<experiment::TuneOptions>();
  auto held = std::make_shared<std::string>("101:104");
  auto bounds = std::make_shared<std::vector<std::string>>();
  auto json = std::make_shared<bool>(false);
  auto quiet = std::make_shared<bool>(false);
  auto out = std::make_shared<std::string>();
  sub->add_option("controller", *controller, "bs-smc, abs-smc or abs-smc-bounded")->required();
  sub->add_option("--study", *study, "study file (docs/studies.md): the scenarios, robots and training seeds; its "
                                     "controllers must list CONTROLLER (only its tasks run), e.g. "
                                     "studies/tune-bs-smc.yaml")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--objective", o->objective, "the metric to minimise: a metric column (angle_rmsd_deg: the worse "
                                               "axis of each task; angle_rmsd_deg[0]: theta only)")
      ->required();
  sub->add_option("--statistic", o->statistic, "over the tasks: mean (default), max or p90");
  sub->add_option("--out", *out, "output folder: gains.yaml, tune.md, tune.json, history.csv (default "
                                 "results/tune-CONTROLLER; new or empty, or --overwrite)");
  sub->add_option("--evaluations", o->evaluations, "NLopt's budget of evaluations, 2/3 global and 1/3 local "
                                                   "(default 60), the calibrated run apart");
  sub->add_option("--held-out-seeds", *held, "A:B: compare tuned and shipped gains on the seeds A to B-1, none of "
                                             "the study's (default 101:104); 'none' to skip");
  sub->add_option("--bound", *bounds, "NAME=LO:HI: a parameter's search bounds instead of the default (repeatable), "
                                      "e.g. --bound h=20:300");
  sub->add_option("--nlopt-seed", o->nlopt_seed, "seed of NLopt's global search (default 1)");
  sub->add_option("--jobs", o->jobs, "worker threads (default: the available cores)")->check(CLI::Range(0u, 256u));
  sub->add_flag("--overwrite", o->overwrite, "replace an earlier tune's files in --out");
  sub->add_flag("--json", *json, "print tune.json's content on stdout");
  sub->add_flag("--quiet", *quiet, "no progress on stderr");
  reg.on(sub, [=] {
    experiment::TuneOptions opt = *o;
    opt.controller = *controller;
    opt.out_dir = out->empty() ? "results/tune-" + *controller : *out;
    opt.held_out_seeds = *held == "none" ? std::vector<std::uint64_t>{} : experiment::parse_seed_range(*held);
    for (const auto& b : *bounds) opt.bounds.push_back(parse_bound(b));
    opt.command = fmt::format("softankle tune {} --study {} --objective {} --statistic {} --evaluations {} "
                              "--held-out-seeds {}",
                              opt.controller, *study, opt.objective, opt.statistic, opt.evaluations, *held);
    for (const auto& b : *bounds) opt.command += " --bound " + b;
    if (opt.nlopt_seed != 1) opt.command += fmt::format(" --nlopt-seed {}", opt.nlopt_seed);
    const config::StudySpec spec = config::load_study(*study);
    experiment::validate(opt, spec);  // before anything runs or is written
    const bool tty = ::isatty(STDERR_FILENO) != 0;
    experiment::TuneProgress progress;
    if (!*quiet) {
      progress = [tty](const experiment::TuneEvaluation& e, int budget, double best) {
        const std::string what = !e.feasible ? "refused (eq. 47)" : fmt::format("{}{}", fmt_value(e.objective),
                                                                              e.ran ? "" : " (repeat)");
        const std::string line = fmt::format("tune: evaluation {}/{} ({}): {}, best {}{}", e.index, budget, e.phase,
                                             what, fmt_value(best),
                                             e.stopped + e.failed > 0
                                                 ? fmt::format(", {} stopped, {} failed", e.stopped, e.failed)
                                                 : "");
        if (tty) {
          std::fprintf(stderr, "\r\033[K%s", line.c_str());
        } else {
          std::fprintf(stderr, "%s\n", line.c_str());
        }
        std::fflush(stderr);
      };
    }
    const experiment::TuneResult r = experiment::tune_controller(spec, opt, progress);
    if (!*quiet && tty) std::fputc('\n', stderr);
    if (*json) {
      std::fputs(experiment::render_tune_json(r).c_str(), stdout);
      return 0;
    }
    fmt::print("tune {}: {} of {} over {} training tasks: calibrated {} -> tuned {} ({} evaluations, {:.1f} s)\n",
               opt.controller, opt.statistic, opt.objective, r.training_tasks.size(),
               fmt_value(r.calibrated_training.objective), fmt_value(r.tuned_training.objective), r.history.size(),
               r.wall_s);
    if (r.calibrated_held_out && r.tuned_held_out) {
      fmt::print("  held out (seeds {}, {} tasks): calibrated {} -> tuned {}; stopped by the supervisor {} -> {}\n",
                 *held, r.tuned_held_out->tasks, fmt_value(r.calibrated_held_out->objective),
                 fmt_value(r.tuned_held_out->objective), r.calibrated_held_out->stopped, r.tuned_held_out->stopped);
    }
    std::string gains;
    for (std::size_t i = 0; i < r.parameters.size(); ++i) {
      gains += fmt::format("{}{} {} -> {}", i ? ", " : "", r.parameters[i].name, fmt_value(r.calibrated[i]),
                           fmt_value(r.tuned[i]));
    }
    fmt::print("  gains: {}\n", gains);
    for (const auto& f : r.files) fmt::print("  {}\n", f);
    return 0;
  });
}

}  // namespace softankle::apps
