// study run: a study file's tasks on every core, resumable (docs/studies.md).
#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "softankle/config/study.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/study.hpp"
#include "softankle/experiment/robustness.hpp"
#include "softankle/experiment/study_report.hpp"
#include "validators.hpp"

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

// `study collect DIR`: merge the shards, print what is there and missing, resubmit the missing when asked. Exit 0
// when every task is in the table and none failed, 1 otherwise.
int collect_and_report(const std::string& dir, bool resubmit, bool json) {
  const auto out = experiment::collect_study(dir);
  std::string resubmitted;
  if (resubmit && !out.missing_array_tasks.empty()) {
    experiment::SlurmOptions o;
    const config::StudySpec spec = experiment::recorded_study(dir, &o);
    o.only_array_tasks = out.missing_array_tasks;
    resubmitted = experiment::submit_study_slurm(spec, o).job_id;
  }
  const auto list = [](const std::vector<std::size_t>& v) {
    std::string s;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (i > 0) s.push_back(',');
      s.append(std::to_string(v[i]));
    }
    return s;
  };
  if (json) {
    std::puts(fmt::format("{{\"tasks\": {}, \"collected\": {}, \"missing\": [{}], \"failed\": [{}], "
                          "\"stopped\": {}, \"resubmitted_job\": \"{}\", \"results\": \"{}\"}}",
                          out.tasks, out.collected, list(out.missing), list(out.failed_tasks), out.stopped,
                          resubmitted, out.results_csv)
                  .c_str());
  } else {
    fmt::print("study: {} of {} tasks collected, {} missing, {} failed, {} stopped by the supervisor\n",
               out.collected, out.tasks, out.missing.size(), out.failed, out.stopped);
    if (!out.missing.empty()) fmt::print("  missing tasks: {} (array tasks {})\n", list(out.missing),
                                         list(out.missing_array_tasks));
    if (!out.failed_tasks.empty()) fmt::print("  failed tasks: {}\n", list(out.failed_tasks));
    if (!resubmitted.empty()) fmt::print("  resubmitted the missing array tasks as job {}\n", resubmitted);
    fmt::print("  results: {}\n", out.results_csv);
  }
  return out.missing.empty() && out.failed == 0 ? 0 : 1;
}

// --wait: until the study's tasks are all finished, or its job left the queue, or the timeout; says which.
void wait_then_say(const std::string& dir, const experiment::WaitOptions& options, bool quiet) {
  const auto w = experiment::wait_for_study(dir, options, study_progress(quiet));
  if (w.complete() || quiet) return;
  if (w.job_gone) {
    fmt::print(stderr, "study: the job left the queue with {} of {} tasks finished\n", w.done, w.tasks);
  } else if (w.timed_out) {
    fmt::print(stderr, "study: gave up waiting after {:.0f} s with {} of {} tasks finished\n", w.waited_s, w.done,
               w.tasks);
  }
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
  auto range = std::make_shared<std::string>();
  run->add_option("--range", *range, "only the tasks FIRST:LAST (from FIRST, before LAST; what a Slurm array task "
                                     "runs)");
  run->add_option("--stride", opt->stride, "with --range: only every N-th task from FIRST (a Slurm array task's "
                                          "share)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{100000000}));
  auto slurm = std::make_shared<experiment::SlurmOptions>();
  auto use_slurm = std::make_shared<bool>(false);
  run->add_flag("--slurm", *use_slurm, "submit the study as a Slurm job array (sbatch) instead, print the job id; "
                                       "then `softankle study collect DIR`");
  run->add_option("--partition", slurm->partition, "--slurm: the partition (default: the cluster's)");
  run->add_option("--max-parallel", slurm->max_parallel, "--slurm: at most this many array tasks at once (%N)")
      ->check(CLI::Range(1u, 100000u));
  run->add_option("--tasks-per-job", slurm->tasks_per_job, "--slurm: study tasks per array task (default 16)")
      ->check(CLI::Range(std::size_t{1}, experiment::kMaxTasksPerArrayTask));
  auto run_wait = std::make_shared<bool>(false);
  run->add_flag("--wait", *run_wait, "--slurm: then wait for the array's tasks and collect them (as `study collect "
                                     "DIR --wait`)");
  run->add_flag("--quiet", *quiet, "no progress on stderr");
  run->add_flag("--json", *json, "print the outcome as one JSON object");
  reg.on(run, [=] {
    const config::StudySpec spec = config::load_study(*file);
    if (*use_slurm) {
      if (!range->empty()) throw Error(Problem{"", "--range", *range, "no --range with --slurm (each array task has one)"});
      if (opt->stride != 1) throw Error(Problem{"", "--stride", std::to_string(opt->stride), "no --stride with --slurm"});
      slurm->out_dir = opt->out_dir;
      slurm->overwrite = opt->overwrite;
      const auto sub = experiment::submit_study_slurm(spec, *slurm);
      if (*run_wait) {
        fmt::print(stderr, "study {}: {} tasks as {} array tasks, job {}; waiting for them\n", spec.name,
                   spec.task_count(), sub.array_tasks, sub.job_id);
        wait_then_say(opt->out_dir, experiment::WaitOptions{}, *quiet);
        return collect_and_report(opt->out_dir, false, *json);
      }
      if (*json) {
        std::puts(fmt::format("{{\"job_id\": \"{}\", \"array_tasks\": {}, \"tasks\": {}, \"script\": \"{}\"}}",
                              sub.job_id, sub.array_tasks, spec.task_count(), sub.script)
                      .c_str());
      } else {
        fmt::print("{}\n", sub.job_id);
        fmt::print(stderr, "study {}: {} tasks as {} array tasks, job {} ({}); when it has run: softankle study "
                           "collect {}\n",
                   spec.name, spec.task_count(), sub.array_tasks, sub.job_id, sub.script, opt->out_dir);
      }
      return 0;
    }
    if (*run_wait) {
      throw Error(Problem{"", "--wait", "", "--slurm (a local run waits for its tasks anyway)", 0, "only with --slurm"});
    }
    experiment::StudyOptions o = *opt;
    if (!range->empty()) {
      const std::size_t colon = range->find(':');
      std::size_t a = 0, b = 0;
      try {
        if (colon == std::string::npos) throw std::invalid_argument("no colon");
        std::size_t used = 0;
        a = std::stoull(range->substr(0, colon), &used);
        if (used != colon) throw std::invalid_argument("FIRST");
        b = std::stoull(range->substr(colon + 1), &used);
        if (used != range->size() - colon - 1) throw std::invalid_argument("LAST");
      } catch (const std::exception&) {
        throw Error(Problem{"", "--range", *range, "FIRST:LAST, two task numbers"});
      }
      if (!(a < b && b <= spec.task_count())) {
        throw Error(Problem{"", "--range", *range, fmt::format("FIRST < LAST <= {} (the study's tasks)", spec.task_count())});
      }
      o.range = std::make_pair(a, b);
    }
    const auto out = experiment::run_study(spec, o, study_progress(*quiet));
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

  auto* collect = study->add_subcommand("collect", "merge a Slurm study's shards into DIR/results.csv; list missing "
                                                   "and failed tasks (exit 1 when any is missing or failed)");
  auto dir = std::make_shared<std::string>();
  auto resubmit = std::make_shared<bool>(false);
  auto cjson = std::make_shared<bool>(false);
  collect->add_option("dir", *dir, "the study's --out folder")->required();
  collect->add_flag("--resubmit-missing", *resubmit, "submit the array tasks of the missing tasks again");
  collect->add_flag("--json", *cjson, "print the outcome as one JSON object");
  auto wait = std::make_shared<bool>(false);
  auto wopt = std::make_shared<experiment::WaitOptions>();
  auto cquiet = std::make_shared<bool>(false);
  collect->add_flag("--wait", *wait, "first wait until every task is finished (counted in the shards every "
                                     "--poll-s), or the study's job has left the queue");
  collect->add_option("--poll-s", wopt->poll_s, "--wait: how often the shards are counted (default 0.25 s)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0.01, 60.0));
  collect->add_option("--timeout-s", wopt->timeout_s, "--wait: give up after this long (default: never)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0.0, 1e7));
  collect->add_flag("--quiet", *cquiet, "--wait: no progress on stderr");
  reg.on(collect, [=] {
    if (*wait) wait_then_say(*dir, *wopt, *cquiet);
    return collect_and_report(*dir, *resubmit, *cjson);
  });

  auto* report = study->add_subcommand("report", "draw a study's metrics against its parameters and write a "
                                                 "Markdown page (DIR/report/report.md)");
  auto rdir = std::make_shared<std::string>();
  auto ropt = std::make_shared<experiment::StudyReportOptions>();
  auto rjson = std::make_shared<bool>(false);
  report->add_option("dir", *rdir, "the study's --out folder")->required();
  report->add_option("--out", ropt->out_dir, "the report's folder (default DIR/report)");
  report->add_flag("--json", *rjson, "print the outcome as one JSON object");
  reg.on(report, [=] {
    const auto out = experiment::write_study_report(*rdir, *ropt);
    if (*rjson) {
      nlohmann::json j{{"page", out.page}, {"figures", out.figures}, {"warnings", out.warnings}, {"rows", out.rows}};
      std::puts(j.dump(2).c_str());
    } else {
      fmt::print("study report: {} ({} figures, {} tasks with results)\n", out.page, out.figures.size(), out.rows);
      for (const auto& w : out.warnings) fmt::print(stderr, "warning: {}\n", w);
    }
    return 0;
  });

  auto* rob = app.add_subcommand("robustness", "each controller over sampled true robots and patients x seeds "
                                               "(a study preset, studies/robustness.yaml): Table 7's figures as "
                                               "distributions, the supervisor's stops, the worst cases");
  auto rfile = std::make_shared<std::string>((std::filesystem::path(config::default_study_dir()) / "robustness.yaml").string());
  auto ro = std::make_shared<experiment::StudyOptions>();
  ro->out_dir = "results/robustness";
  auto rquiet = std::make_shared<bool>(false);
  auto rbjson = std::make_shared<bool>(false);
  rob->add_option("--study", *rfile, "the study file (default: the shipped studies/robustness.yaml)")
      ->check(CLI::ExistingFile);
  rob->add_option("--out", ro->out_dir, "output folder (default results/robustness); a rerun goes on where it stopped");
  rob->add_option("--jobs", ro->jobs, "worker threads (default: the available cores)")->check(CLI::Range(0u, 256u));
  rob->add_flag("--overwrite", ro->overwrite, "replace the results of another study in --out");
  rob->add_flag("--quiet", *rquiet, "no progress on stderr");
  rob->add_flag("--json", *rbjson, "print robustness.json's content");
  reg.on(rob, [=] {
    const config::StudySpec spec = config::load_study(*rfile);
    const auto ran = experiment::run_study(spec, *ro, study_progress(*rquiet));
    const experiment::StudyTable table = experiment::read_study_table(ro->out_dir);
    const experiment::RobustnessResult r = experiment::robustness_of(table);
    const experiment::RobustnessFiles files = experiment::write_robustness(r, ro->out_dir);
    const auto rep = experiment::write_study_report(ro->out_dir, {});
    if (*rbjson) {
      std::fputs(files.json_text.c_str(), stdout);
    } else {
      fmt::print("robustness: {} runs ({} run now, {} already done, {} failed), {:.1f} s\n", ran.tasks, ran.ran,
                 ran.skipped, ran.failed, ran.wall_s);
      for (const auto& c : r.controllers) {
        const auto& rmsd = c.figures[5].distribution;
        fmt::print("  {:<8} with subjects RMSD {:.3g} deg [{:.3g}, {:.3g}], worst {:.3g}; {} of {} runs stopped by "
                   "the supervisor\n",
                   c.controller, rmsd.median, rmsd.p05, rmsd.p95, rmsd.max, c.stopped, c.runs);
      }
      fmt::print("  page: {}\n  figures: {}\n  table: {}\n", files.page, rep.page, ran.results_csv);
    }
    for (const auto& w : files.warnings) fmt::print(stderr, "warning: {}\n", w);
    for (const auto& w : rep.warnings) fmt::print(stderr, "warning: {}\n", w);
    return ran.failed > 0 ? 1 : 0;
  });
}

}  // namespace softankle::apps
