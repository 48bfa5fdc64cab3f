// study run: a study file's tasks on every core, resumable (docs/studies.md).
#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <memory>

#include "commands.hpp"
#include "softankle/config/study.hpp"
#include "softankle/experiment/study.hpp"

namespace softankle::apps {

namespace {

/// Progress on stderr: tasks done of the total, the rate, the time left; one line rewritten on a terminal, a line
/// each 5 % otherwise (a log file, a Slurm job's output).
experiment::StudyProgress study_progress(bool quiet) {
  if (quiet) return {};
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  auto start = std::make_shared<std::chrono::steady_clock::time_point>(std::chrono::steady_clock::now());
  auto first = std::make_shared<std::size_t>(static_cast<std::size_t>(-1));
  auto last_pct = std::make_shared<int>(-1);
  return [=](std::size_t done, std::size_t total, std::size_t failed) {
    if (*first == static_cast<std::size_t>(-1)) *first = done;  // the skipped ones are not this run's rate
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - *start).count();
    const double rate = el > 0.0 ? static_cast<double>(done - *first) / el : 0.0;
    const double left = rate > 0.0 ? static_cast<double>(total - done) / rate : 0.0;
    const int pct = total ? static_cast<int>(100 * done / total) : 100;
    const std::string line = fmt::format("study: {}/{} tasks, {:.1f} tasks/s, {:.0f} s left{}", done, total, rate,
                                         left, failed ? fmt::format(", {} failed", failed) : "");
    if (tty) {
      std::fprintf(stderr, "\r\033[K%s", line.c_str());
      if (done == total) std::fputc('\n', stderr);
    } else if (pct / 5 != *last_pct / 5 || done == total) {
      std::fprintf(stderr, "%s\n", line.c_str());
      *last_pct = pct;
    }
    std::fflush(stderr);
  };
}

}  // namespace

void add_study_commands(CLI::App& app, Registry& reg) {
  auto* study = app.add_subcommand("study", "studies of many runs: a study file's tasks on every core (docs/studies.md)");
  study->require_subcommand(1);
  auto* run = study->add_subcommand("run", "run a study's tasks (those not already in --out), then write "
                                           "results.csv; exit 1 when a task failed");
  auto file = std::make_shared<std::string>();
  auto opt = std::make_shared<experiment::StudyOptions>();
  auto quiet = std::make_shared<bool>(false);
  auto json = std::make_shared<bool>(false);
  run->add_option("file", *file, "study file (YAML), e.g. studies/gains-grid.yaml")->required()->check(CLI::ExistingFile);
  run->add_option("--out", opt->out_dir, "output folder: study.db and results.csv; a rerun into it goes on where it "
                                         "stopped")
      ->required();
  run->add_option("--jobs", opt->jobs, "worker threads (default: the available cores)")->check(CLI::Range(0u, 256u));
  run->add_flag("--overwrite", opt->overwrite, "replace the results of another study in --out");
  run->add_flag("--quiet", *quiet, "no progress on stderr");
  run->add_flag("--json", *json, "print the outcome as one JSON object");
  reg.on(run, [=] {
    const config::StudySpec spec = config::load_study(*file);
    const auto out = experiment::run_study(spec, *opt, study_progress(*quiet));
    if (*json) {
      std::puts(fmt::format("{{\"study\": \"{}\", \"tasks\": {}, \"ran\": {}, \"skipped\": {}, \"failed\": {}, "
                            "\"stopped\": {}, \"results\": \"{}\", \"database\": \"{}\", \"wall_s\": {:.3f}}}",
                            spec.name, out.tasks, out.ran, out.skipped, out.failed, out.stopped, out.results_csv,
                            out.database, out.wall_s)
                    .c_str());
    } else {
      fmt::print("study {}: {} tasks, {} run now, {} already done, {} failed, {} stopped by the supervisor, {:.1f} s\n",
                 spec.name, out.tasks, out.ran, out.skipped, out.failed, out.stopped, out.wall_s);
      fmt::print("  results: {}\n  database: {}\n", out.results_csv, out.database);
    }
    return out.failed > 0 ? 1 : 0;
  });
}

}  // namespace softankle::apps
