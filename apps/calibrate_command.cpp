// calibrate: the simulated robots consistent with the paper's BS-SMC figures (docs/calibration.md).
#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>

#include "commands.hpp"
#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/config/uncertainty.hpp"
#include "softankle/experiment/calibrate.hpp"
#include "softankle/experiment/study.hpp"
#include "validators.hpp"

namespace softankle::apps {

experiment::ReproduceProgress progress_printer(bool quiet, const std::string& what);

void add_calibrate_commands(CLI::App& app, Registry& reg) {
  auto* sub = app.add_subcommand(
      "calibrate", "draw the simulated robot's uncertain parameters over their plausible ranges, run the paper's "
                   "experiments with BS-SMC on each robot and keep the robots closest to the paper's published "
                   "BS-SMC figures: the calibrated sample that reproduce --uncertainty runs (docs/calibration.md)");
  auto o = std::make_shared<experiment::CalibrationOptions>();
  auto quiet = std::make_shared<bool>(false);
  auto json = std::make_shared<bool>(false);
  auto periods = std::make_shared<int>(0);
  auto ranges = std::make_shared<std::string>();
  auto part = std::make_shared<std::string>();
  auto slurm = std::make_shared<bool>(false);
  auto so = std::make_shared<experiment::SlurmParts>();
  sub->add_option("--target", o->target, "what to calibrate against: paper-bs-smc (the default, the only one)")
      ->check(CLI::IsMember({"paper-bs-smc"}));
  sub->add_option("--out", o->out_dir, "output folder: report.md, calibration.json, sample.json (new or empty, or "
                                       "--overwrite; the folder of an interrupted calibration resumes it)")
      ->required();
  sub->add_option("--sets", o->sets, "robots drawn (default 400)")->check(kFiniteNumber)->check(CLI::Range(10, 100000));
  sub->add_option("--accept", o->accept_fraction, "the closest fraction kept as the sample (default 0.1, at least 5 "
                                                  "robots)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0.0001, 1.0));
  sub->add_option("--seed", o->seed, "the draw's seed; robot i runs with seed SEED + i (default 1)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(1ULL, 2147383647ULL));
  sub->add_option("--periods", *periods, "evaluated periods of the sine (default: the scenario files', 4)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(1, 100));
  sub->add_option("--scenarios", o->scenario_dir, "directory of the experiments' scenario files (default: the "
                                                  "shipped scenarios/)");
  sub->add_option("--ranges", *ranges, "the uncertain parameters and their ranges (default: the shipped "
                                       "config/uncertainty.yaml; docs/calibration.md)");
  sub->add_option("--jobs", o->jobs, "worker threads (default: the available cores)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0u, 256u));
  sub->add_flag("--slurm", *slurm, "submit the robots to Slurm as a job array and print its job id; the same command "
                                   "without --slurm then collects them (docs/calibration.md)");
  sub->add_option("--partition", so->partition, "with --slurm: the partition (default: the cluster's)");
  sub->add_option("--max-parallel", so->max_parallel, "with --slurm: array tasks at once (the %N throttle; default "
                                                      "no limit)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0u, 100000u));
  sub->add_option("--robots-per-job", so->per_job, "with --slurm: robots per array task (default 16)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(std::size_t{1}, experiment::kMaxTasksPerArrayTask));
  sub->add_option("--part", *part, "I/C: run only the robots k with k % C == I into DIR/shards/ (what an array task "
                                   "of --slurm runs)");
  sub->add_flag("--overwrite", o->overwrite, "replace an earlier calibration's files in --out");
  sub->add_flag("--json", *json, "print calibration.json's content on stdout");
  sub->add_flag("--quiet", *quiet, "no progress on stderr");
  reg.on(sub, [=] {
    experiment::CalibrationOptions opt = *o;
    if (*periods > 0) opt.overrides.periods = *periods;
    if (!ranges->empty()) {
      opt.parameters = config::load_uncertainty(*ranges);
      opt.ranges_file = *ranges;
    }
    if (!part->empty()) parse_part(*part, &opt.part, &opt.parts);
    if (*slurm) {
      const auto sub_res = experiment::submit_calibration_slurm(opt, *so);
      if (*json) {
        fmt::print("{{\"job_id\": \"{}\", \"script\": \"{}\", \"array_tasks\": {}}}\n", sub_res.job_id, sub_res.script,
                   sub_res.array_tasks);
      } else {
        fmt::print("{}\n", sub_res.job_id);
        if (!*quiet) {
          std::fprintf(stderr, "calibrate: job %s, %zu array tasks (%s); when it has run, the same command without "
                               "--slurm collects the robots\n",
                       sub_res.job_id.c_str(), sub_res.array_tasks, sub_res.script.c_str());
        }
      }
      return 0;
    }
    const auto res = experiment::calibrate(opt, config::default_controller_maker(),
                                           progress_printer(*quiet || *json, "calibrate"));
    if (res.part_only) {
      if (!*quiet) {
        fmt::print("calibrate part {}/{}: {} robots run, {} were already in {}\n", opt.part, opt.parts, res.ran,
                   res.resumed, experiment::calibration_shard_file(opt.out_dir, opt.part));
      }
      return 0;
    }
    if (*json) {
      std::fputs(res.json.c_str(), stdout);
      return 0;
    }
    const auto& best = res.sets[res.accepted.front()].discrepancy;
    fmt::print("calibrate {}: {} robots in {:.0f} s; the sample: the {} closest (discrepancy {:.3f} .. {:.3f})\n",
               res.options.target, res.sets.size(), res.wall_s, res.accepted.size(), best.total, res.tolerance);
    if (res.resumed > 0) {
      fmt::print("  resumed: {} of the {} robots were finished before (an interrupted run, or the array tasks of --slurm)\n", res.resumed,
                 res.sets.size() + 1);
    }
    fmt::print("  the shipped robot: discrepancy {:.3f}, {} of {} figures within a factor 1.3 of the paper's\n",
               res.shipped.discrepancy.total, res.shipped.discrepancy.within, res.shipped.discrepancy.figures);
    fmt::print("  the closest robot: discrepancy {:.3f}, {} of {} figures within a factor 1.3 of the paper's\n", best.total, best.within,
               best.figures);
    fmt::print("  report: {}\n  sample: {} (reproduce --uncertainty {})\n", res.report_path, res.sample_path,
               res.options.out_dir);
    return 0;
  });
}

}  // namespace softankle::apps
