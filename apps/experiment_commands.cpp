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
#include <sstream>
#include <thread>

#include "softankle/config/loader.hpp"
#include "commands.hpp"
#include "validators.hpp"
#include "softankle/control/factory.hpp"
#include "softankle/experiment/figures.hpp"
#include "softankle/experiment/report.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/experiment/reproduce.hpp"

namespace softankle::apps {

namespace {

std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, ',')) {
    part.erase(0, part.find_first_not_of(" \t"));
    part.erase(part.find_last_not_of(" \t") + 1);
    if (!part.empty()) out.push_back(part);
  }
  return out;
}

std::string join(const std::vector<std::string>& parts, const char* sep) {
  return fmt::format("{}", fmt::join(parts, sep));
}

std::vector<std::string> parse_controllers(const std::string& text) {
  const std::vector<std::string> names = split(text);
  if (names.empty()) throw Error("--controllers: give a comma-separated list, e.g. bs-smc,abs-smc");
  const std::vector<std::string> known = control::controller_names();
  for (const auto& n : names) {
    if (std::find(known.begin(), known.end(), n) == known.end()) {
      throw Error("--controllers: unknown controller '" + n + "'; known: " + join(known, ", "));
    }
  }
  return names;
}

std::vector<int> parse_subjects(const std::string& text) {
  std::vector<int> out;
  if (text == "none") return out;
  for (const auto& s : split(text)) {
    std::size_t used = 0;
    int v = 0;
    try {
      v = std::stoi(s, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != s.size() || v < 1 || v > 5) {
      throw Error("--subjects: '" + s + "' is not a subject id (1..5); give e.g. 1,2,3,4,5 or none");
    }
    out.push_back(v);
  }
  if (out.empty()) throw Error("--subjects: give subject ids 1..5, e.g. 1,3,5, or none");
  return out;
}

std::vector<experiment::Experiment> parse_experiments(const std::string& text) {
  std::vector<experiment::Experiment> out;
  for (const auto& s : split(text)) {
    bool found = false;
    for (auto e : {experiment::Experiment::kStep, experiment::Experiment::kSineNoSubject,
                   experiment::Experiment::kSineSubject, experiment::Experiment::kDisturbance}) {
      if (s == experiment::to_string(e)) {
        out.push_back(e);
        found = true;
      }
    }
    if (!found) {
      throw Error("--experiments: unknown experiment '" + s +
                       "'; known: step, sine-no-subject, sine-subject, disturbance");
    }
  }
  if (out.empty()) throw Error("--experiments: give at least one experiment");
  return out;
}

// Progress lines on stderr: overwritten in place on a terminal, one line per run otherwise.
experiment::ReproduceProgress progress_printer(bool quiet, const std::string& what) {
  if (quiet) return {};
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  return [tty, what](std::size_t done, std::size_t total, const std::string& label) {
    if (tty) {
      std::fprintf(stderr, "\r\033[K%s: %zu/%zu runs done (%s)", what.c_str(), done, total, label.c_str());
      if (done == total) std::fputc('\n', stderr);
    } else {
      std::fprintf(stderr, "%s: [%zu/%zu] %s\n", what.c_str(), done, total, label.c_str());
    }
    std::fflush(stderr);
  };
}

struct ReproduceArgs {
  experiment::ReproduceOptions options;
  std::string controllers = "bs-smc,abs-smc";
  std::string subjects = "1,2,3,4,5";
  std::string experiments;
  std::string sweep;
  long long seed = -1;     ///< -1: the scenario files' own
  int periods = 0;         ///< 0: the scenario files' own
  double frequency_hz = 0.0;  ///< 0: the scenario files' own
  bool quiet = false;
  bool no_figures = false;
  bool no_logs = false;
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
  o.controllers = parse_controllers(a.controllers);
  o.subjects = parse_subjects(a.subjects);
  if (!a.experiments.empty()) o.experiments = parse_experiments(a.experiments);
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
  experiment::validate(o);
  const auto res = experiment::reproduce(o, config::default_controller_maker(), progress_printer(a.quiet, "reproduce"));
  fmt::print("reproduce: {} runs of {} in {:.1f} s ({:.1f} s runs, {:.1f} s figures)\n", res.runs.size(),
             join(o.controllers, ", "),
             res.total_wall_s, res.runs_wall_s, res.figures_wall_s);
  print_headline(res);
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
  o.controllers = parse_controllers(a.controllers);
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
  sub->add_option("--controllers", a->controllers, "comma-separated controllers (default bs-smc,abs-smc)");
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
    sub->add_option("--subjects", a->subjects, "comma-separated subject ids 1..5, or none (default 1,2,3,4,5)");
    sub->add_option("--frequency-hz", a->frequency_hz, "the sine's frequency (default: the scenario files', 0.1 Hz)")
        ->check(kFiniteNumber)
        ->check(CLI::Range(0.001, 5.0));
    sub->add_option("--experiments", a->experiments,
                    "comma-separated subset of step, sine-no-subject, sine-subject, disturbance (default all)");
    sub->add_option("--sweep-frequency", a->sweep, "also sweep the sine without subject: FROM:TO:COUNT or F1,F2,...");
    sub->add_flag("--no-logs", a->no_logs, "write no CSV logs");
    reg.on(sub, [a] { return cmd_reproduce(*a); });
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
