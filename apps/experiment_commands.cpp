// experiment subcommands of the softankle command line: reproduce (the paper's experiments, report, figures,
// summary) and sweep (the sine's frequency sweep).
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <thread>

#include "softankle/config/loader.hpp"
#include "commands.hpp"
#include "validators.hpp"
#include "softankle/control/factory.hpp"
#include "softankle/experiment/figures.hpp"
#include "softankle/experiment/report.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/experiment/calibrate.hpp"
#include "softankle/experiment/reproduce.hpp"
#include "softankle/experiment/study.hpp"

namespace softankle::apps {

namespace {

std::string join(const std::vector<std::string>& parts, const char* sep) {
  return fmt::format("{}", fmt::join(parts, sep));
}

const experiment::Experiment kExperiments[] = {experiment::Experiment::kStep, experiment::Experiment::kSineNoSubject,
                                               experiment::Experiment::kSineSubject,
                                               experiment::Experiment::kDisturbance};

std::vector<std::string> experiment_names() {
  std::vector<std::string> names;
  for (auto e : kExperiments) names.emplace_back(experiment::to_string(e));
  return names;
}

/// The ids CLI11 has checked (each 1..5 or none): none alone is no subject.
std::vector<int> to_subjects(const std::vector<std::string>& ids) {
  std::vector<int> out;
  if (ids.size() == 1 && ids.front() == "none") return out;
  for (const auto& id : ids) {
    if (id == "none") throw Error("--subjects: none stands alone; give subject ids 1..5, e.g. 1,3,5, or none");
    out.push_back(std::stoi(id));
  }
  return out;
}

std::vector<experiment::Experiment> to_experiments(const std::vector<std::string>& names) {
  std::vector<experiment::Experiment> out;
  for (const auto& n : names) {
    for (auto e : kExperiments) {
      if (n == experiment::to_string(e)) out.push_back(e);
    }
  }
  return out;
}

}  // namespace

// Progress lines on stderr: overwritten in place on a terminal, one line per run otherwise (calibrate uses it too).
experiment::ReproduceProgress progress_printer(bool quiet, const std::string& what) {
  if (quiet) return {};
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  return [tty, what](std::size_t done, std::size_t total, const std::string& label) {
    if (tty) {
      std::fprintf(stderr, "\r\033[K%s: %zu/%zu done (%s)", what.c_str(), done, total, label.c_str());
      if (done == total) std::fputc('\n', stderr);
    } else {
      std::fprintf(stderr, "%s: [%zu/%zu] %s\n", what.c_str(), done, total, label.c_str());
    }
    std::fflush(stderr);
  };
}

namespace {

struct ReproduceArgs {
  experiment::ReproduceOptions options;
  std::vector<std::string> controllers{"bs-smc", "abs-smc"};
  std::vector<std::string> subjects{"1", "2", "3", "4", "5"};
  std::vector<std::string> experiments;
  std::string sweep;
  long long seed = -1;     ///< -1: the scenario files' own
  int periods = 0;         ///< 0: the scenario files' own
  double frequency_hz = 0.0;  ///< 0: the scenario files' own
  bool quiet = false;
  bool no_figures = false;
  bool no_logs = false;
  std::string uncertainty;  ///< --uncertainty's value ("" with the flag alone: the shipped calibration)
  std::string part;         ///< --part I/C
  bool slurm = false;
  experiment::SlurmParts slurm_options;
};

void print_headline(const experiment::ReproduceResult& r) {
  for (const auto& c : r.options.controllers) {
    const experiment::Table7Row t = experiment::table7_row(r, c);
    std::string line = fmt::format("  {:8}", experiment::display_name(c));
    if (t.has_no_subject) {
      line += fmt::format("  no subject: ME {:.2f} %, AE {:.2f} %, RMSD {:.2f} deg", t.no_subject.me_pct,
                          t.no_subject.ae_pct, t.no_subject.rmsd_deg);
    }
    if (t.has_subject) {
      line += fmt::format("  | with subjects: ME {:.2f} %, AE {:.2f} %, RMSD {:.2f} deg", t.with_subject.me_pct,
                          t.with_subject.ae_pct, t.with_subject.rmsd_deg);
    }
    if (const auto* d = r.find(experiment::Experiment::kDisturbance, c); d && d->phases.size() > 1) {
      line += fmt::format("  | resistance ii: {:.2f} mm, {:.2f} s", d->phases[1].metrics.max_error,
                          d->phases[1].metrics.recovery_time_s);
    }
    fmt::print("{}\n", line);
  }
}

int cmd_reproduce(ReproduceArgs a) {
  auto& o = a.options;
  o.controllers = a.controllers;
  o.subjects = to_subjects(a.subjects);
  if (!a.experiments.empty()) o.experiments = to_experiments(a.experiments);
  if (o.subjects.empty()) {
    o.experiments.erase(std::remove(o.experiments.begin(), o.experiments.end(), experiment::Experiment::kSineSubject),
                        o.experiments.end());
  }
  if (!a.sweep.empty()) {
    try {
      o.sweep_frequencies_hz = experiment::parse_frequency_list(a.sweep);
    } catch (const Error& e) {
      throw Error(std::string("--sweep-frequency: ") + e.what());
    }
  }
  if (a.seed >= 0) o.overrides.seed = static_cast<std::uint64_t>(a.seed);
  if (a.periods > 0) o.overrides.periods = a.periods;
  if (a.frequency_hz > 0.0) o.overrides.frequency_hz = a.frequency_hz;
  o.figures = !a.no_figures;
  o.write_logs = !a.no_logs;
  if (!a.part.empty()) parse_part(a.part, &o.uncertainty_part, &o.uncertainty_parts);
  experiment::validate(o);
  if (a.slurm) {
    const auto sub = experiment::submit_uncertainty_slurm(o, a.slurm_options);
    fmt::print("{}\n", sub.job_id);
    if (!a.quiet) {
      std::fprintf(stderr, "reproduce: job %s, %zu array tasks (%s); when it has run, the same command without "
                           "--slurm collects the runs over the sample and writes the reproduction\n",
                   sub.job_id.c_str(), sub.array_tasks, sub.script.c_str());
    }
    return 0;
  }
  const auto res = experiment::reproduce(o, config::default_controller_maker(), progress_printer(a.quiet, "reproduce"));
  if (res.uncertainty && res.uncertainty->part_only) {
    if (!a.quiet) {
      fmt::print("reproduce --uncertainty part {}/{}: {} tasks run, {} were already in its shard\n", o.uncertainty_part,
                 o.uncertainty_parts, res.uncertainty->ran, res.uncertainty->resumed);
    }
    return 0;
  }
  fmt::print("reproduce: {} runs of {} in {:.1f} s ({:.1f} s runs, {:.1f} s figures)\n", res.runs.size(),
             join(o.controllers, ", "),
             res.total_wall_s, res.runs_wall_s, res.figures_wall_s);
  print_headline(res);
  if (res.uncertainty) {
    const auto& u = *res.uncertainty;
    fmt::print("  over the calibrated sample ({} robots x {} seed{}, {:.0f} s):\n", u.sets, u.seeds,
               u.seeds == 1 ? "" : "s", u.wall_s);
    if (u.resumed > 0) {
      fmt::print("  resumed: {} of the {} tasks over the sample were finished before (an interrupted run, or the array "
                 "tasks of --slurm)\n",
                 u.resumed, u.resumed + u.ran);
    }
    for (const auto& c : u.controllers) {
      std::string line = fmt::format("  {:8}", experiment::display_name(c.controller));
      for (const auto& [key, iv] : c.table7) {
        if (key == "no_subject.me_pct" || key == "with_subject.me_pct") {
          line += fmt::format("  {} ME {:.2f} [{:.2f}, {:.2f}] %", key.substr(0, key.find('.')) == "no_subject"
                                                                     ? "no subject:" : "with subjects:",
                              iv.median, iv.p05, iv.p95);
        }
      }
      int covered = 0;
      for (const auto& f : c.figures) covered += f.covers();
      if (c.controller == "bs-smc") line += fmt::format("  | covers {} of {} paper figures", covered, c.figures.size());
      fmt::print("{}\n", line);
    }
  }
  if (res.sweep) {
    for (const auto& [c, f] : res.sweep->breakdown_hz) {
      fmt::print("  sweep {}: {}\n", c, f > 0.0 ? fmt::format("tracking breaks down at {:.3g} Hz", f)
                                                : std::string("no breakdown in the sweep"));
    }
  }
  for (const auto& w : res.warnings) fmt::print("  warning: {}\n", w);
  fmt::print("report:  {}\nsummary: {}\n", res.report_path, res.summary_path);
  if (!o.json_path.empty()) fmt::print("json:    {}\n", o.json_path);
  if (!res.figure_files.empty()) {
    fmt::print("figures: {} PNG files in {}\n", res.figure_files.size(),
               (std::filesystem::path(o.out_dir) / "figures").string());
  }
  if (o.write_logs) fmt::print("logs:    {}\n", (std::filesystem::path(o.out_dir) / "logs").string());
  return 0;
}

int cmd_sweep(ReproduceArgs a, const std::string& spec) {
  auto& o = a.options;
  o.controllers = a.controllers;
  try {
    o.sweep_frequencies_hz = experiment::parse_frequency_list(spec);
  } catch (const Error& e) {
    throw Error(std::string("--frequencies: ") + e.what());
  }
  if (a.seed >= 0) o.overrides.seed = static_cast<std::uint64_t>(a.seed);
  if (a.periods > 0) o.overrides.periods = a.periods;
  experiment::validate(o);
  experiment::prepare_output_dir(o.out_dir, {"sweep.md", "sweep.json", "figures"}, o.overwrite);
  const auto sw = experiment::sweep_frequency(o, config::default_controller_maker(), progress_printer(a.quiet, "sweep"));
  std::vector<std::string> warnings;
  const bool fig = !a.no_figures && experiment::write_sweep_figure(sw, o.out_dir, "figures/sweep.png", &warnings);
  const std::string md = (std::filesystem::path(o.out_dir) / "sweep.md").string();
  const std::string js = (std::filesystem::path(o.out_dir) / "sweep.json").string();
  experiment::write_file(md, "# Frequency sweep on the simulated robot\n\n" +
                                 experiment::render_sweep_markdown(sw, fig ? "figures/sweep.png" : ""));
  const std::string json = experiment::render_sweep_json(sw);
  for (const std::string& path : {js, o.json_path}) {
    if (!path.empty()) experiment::write_file(path, json);
  }
  for (const auto& [c, f] : sw.breakdown_hz) {
    fmt::print("{}: {}\n", c, f > 0.0 ? fmt::format("tracking breaks down at {:.3g} Hz (worst-axis ME > {:g} %)", f,
                                                    sw.breakdown_me_pct)
                                      : std::string("no breakdown in the sweep"));
  }
  for (const auto& w : warnings) fmt::print("  warning: {}\n", w);
  fmt::print("table:   {}\njson:    {}\n", md, js);
  if (fig) fmt::print("figure:  {}\n", (std::filesystem::path(o.out_dir) / "figures" / "sweep.png").string());
  return 0;
}

void add_common(CLI::App* sub, const std::shared_ptr<ReproduceArgs>& a) {
  auto& o = a->options;
  sub->add_option("--controllers", a->controllers, "comma-separated controllers (default bs-smc,abs-smc)")
      ->delimiter(',')
      ->transform(CLI::IsMember(control::controller_names(), CLI::ignore_space))
      ->transform(kListItem);
  sub->add_option("--seed", a->seed, "seed of every run (default: the scenario files', 1)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0LL, 2147483647LL));
  sub->add_option("--periods", a->periods, "evaluated periods of the sine (default: the scenario files', 4)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(1, 100));
  sub->add_option("--scenarios", o.scenario_dir,
                  "directory of the experiments' scenario files (default: the shipped scenarios/)");
  sub->add_flag("--overwrite", o.overwrite, "replace an earlier result in the output directory");
  sub->add_option("--jobs", o.jobs, "worker threads (default: the available cores)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0u, 256u));
  sub->add_option("--json", o.json_path, "also write the summary JSON to this file");
  sub->add_flag("--no-figures", a->no_figures, "write no PNG figures");
  sub->add_flag("--quiet", a->quiet, "no progress on stderr");
}

}  // namespace

void add_experiment_commands(CLI::App& app, Registry& reg) {
  {
    auto* sub = app.add_subcommand("reproduce", "run the paper's experiments with each controller and write the "
                                                "report, figures, logs and summary.json");
    auto a = std::make_shared<ReproduceArgs>();
    sub->add_option("--out", a->options.out_dir, "output directory (default results)");
    add_common(sub, a);
    sub->add_option("--subjects", a->subjects, "comma-separated subject ids 1..5, or none (default 1,2,3,4,5)")
        ->delimiter(',')
        ->transform(CLI::IsMember({"1", "2", "3", "4", "5", "none"}, CLI::ignore_space))
        ->transform(kListItem);
    sub->add_option("--frequency-hz", a->frequency_hz, "the sine's frequency (default: the scenario files', 0.1 Hz)")
        ->check(kFiniteNumber)
        ->check(CLI::Range(0.001, 5.0));
    sub->add_option("--experiments", a->experiments,
                    "comma-separated subset of step, sine-no-subject, sine-subject, disturbance (default all)")
        ->delimiter(',')
        ->transform(CLI::IsMember(experiment_names(), CLI::ignore_space))
        ->transform(kListItem);
    sub->add_option("--sweep-frequency", a->sweep, "also sweep the sine without subject: FROM:TO:COUNT or F1,F2,...");
    sub->add_flag("--no-logs", a->no_logs, "write no CSV logs");
    auto* unc = sub->add_option("--uncertainty", a->uncertainty,
                                "also run the experiments over a calibrated sample of robots and report Table 7 and "
                                "every published figure as median and 90 % interval: a calibrate output folder, or "
                                "nothing for the shipped calibration (config/calibration)")
                    ->expected(0, 1);
    sub->add_option("--uncertainty-seeds", a->options.uncertainty_seeds,
                    "seeds per robot of the sample (default 1: each robot of the sample has its own seed)")
        ->check(kFiniteNumber)
        ->check(CLI::Range(1, 100));
    sub->add_flag("--slurm", a->slurm, "with --uncertainty: submit the runs over the sample to Slurm as a job array and "
                                       "print its job id; the same command without --slurm then collects them and "
                                       "writes the reproduction (docs/calibration.md)");
    sub->add_option("--partition", a->slurm_options.partition, "with --slurm: the partition (default: the cluster's)");
    sub->add_option("--max-parallel", a->slurm_options.max_parallel,
                    "with --slurm: array tasks at once (the %N throttle; default no limit)")
        ->check(kFiniteNumber)
        ->check(CLI::Range(0u, 100000u));
    sub->add_option("--tasks-per-job", a->slurm_options.per_job,
                    "with --slurm: runs over the sample (a robot and a seed: every experiment and controller) per "
                    "array task (default 16)")
        ->check(kFiniteNumber)
        ->check(CLI::Range(std::size_t{1}, experiment::kMaxTasksPerArrayTask));
    sub->add_option("--part", a->part, "I/C, with --uncertainty: only the runs over the sample k with k % C == I, into "
                                       "OUT/shards/, and nothing else (what an array task of --slurm runs)");
    reg.on(sub, [a, unc] {
      if (unc->count() > 0) {
        a->options.uncertainty_dir = a->uncertainty.empty() ? experiment::shipped_calibration_dir() : a->uncertainty;
      }
      return cmd_reproduce(*a);
    });
  }
  {
    auto* sub = app.add_subcommand("sweep", "the sine without subject over a range of frequencies: where tracking "
                                            "breaks down");
    auto a = std::make_shared<ReproduceArgs>();
    auto spec = std::make_shared<std::string>("0.05:0.5:10");
    a->options.out_dir = "results/sweep";
    sub->add_option("--frequencies", *spec, "FROM:TO:COUNT or F1,F2,... in Hz (default 0.05:0.5:10)");
    sub->add_option("--out", a->options.out_dir, "output directory (default results/sweep)");
    sub->add_option("--breakdown-me-pct", a->options.breakdown_me_pct,
                    "tracking breaks down above this worst-axis ME % (default 25)")->check(kFiniteNumber)
        ->check(CLI::Range(0.1, 1000.0));
    add_common(sub, a);
    reg.on(sub, [a, spec] { return cmd_sweep(*a, *spec); });
  }
}

}  // namespace softankle::apps
