#pragma once
// `softankle simulate`: one scenario on the simulated robot, open loop or closed loop, through the one closed loop
// on simulated time (runtime/loop.hpp): the same supervisor, lifecycle and protective stop as `run`. Written to a
// directory as the CSV log (one row per cycle, the run log's format) and a JSON summary (docs/scenarios.md).
#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <memory>
#include <string>

#include "softankle/config/overrides.hpp"
#include "softankle/control/controller.hpp"
#include "softankle/control/trajectory.hpp"
#include "softankle/experiment/metrics.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/record.hpp"
#include "softankle/runtime/scenario_run.hpp"
#include "softankle/sim/scenario.hpp"

namespace softankle::experiment {

struct SimulateRequest {
  std::string scenario_path;
  std::string controller;        ///< "" = the scenario's own, or open loop
  std::string controller_file;   ///< "" = config/controllers/<controller>.yaml
  std::string out_dir;           ///< "" = write nothing
  std::uint64_t seed_override = 0;  ///< 0 = the scenario's seed
  bool has_seed_override = false;
  bool overwrite = false;        ///< out_dir may hold an earlier result (log.csv and summary.json are replaced)
  bool keep_records = true;      ///< false: compute the metrics on the fly and keep no per-cycle rows (no log)
  /// Changed values (config/overrides.hpp): the "scenario." ones applied when the scenario is loaded from
  /// scenario_path, the "robot.", "truth.", "subjects." ones to those files; the "controller." ones are the
  /// controller maker's (config::default_controller_maker(overrides)).
  config::Overrides overrides;
};

/// What the supervisor did in a run.
struct SupervisorOutcome {
  std::string state = "ok";      ///< "ok" when it never stopped the run; "ramp-down" or "vented" when it did
  std::string rule = "none";     ///< the rule that stopped it
  std::string text;              ///< the rule with what tripped it
  double t_s = -1.0;             ///< loop time of the detection (-1: none) [s]
  double vented_t_s = -1.0;      ///< loop time the valves vented [s]
  std::string during_stop;       ///< a fault raised during the final protective stop ("" if none)
  std::array<std::uint64_t, 3> clipped_cycles{};  ///< cycles it clipped the command: rate, pressure, force
  std::uint64_t held_cycles = 0; ///< cycles it held the last command (stale sample)
  bool stopped() const noexcept { return t_s >= 0.0; }
};
SupervisorOutcome supervisor_outcome(const runtime::LoopStats& stats);

struct SimulateOutcome {
  sim::RunSetup setup;
  std::string controller;             ///< "open-loop" for an open-loop scenario
  std::string trajectory;             ///< one line describing it ("" in open loop)
  std::string adaptive_law;           ///< the SMC's adaptive law ("" for other controllers)
  runtime::StopReason reason = runtime::StopReason::kNone;
  runtime::LoopStats stats;
  runtime::HardwareHealth health;
  SupervisorOutcome supervisor;
  runtime::MemorySink::Rows rows;     ///< every cycle, the protective stop included (empty without keep_records)
  TrackingMetrics metrics;            ///< closed loop only, the evaluated window before the stop (zeros in open loop)
  std::uint32_t plant_nonfinite = 0;  ///< the plant's non-finite derivative events
  std::string summary_json;           ///< what summary.json holds
  std::string log_path, summary_path;
  /// True when the run reached its duration (the supervisor did not stop it).
  bool completed() const noexcept { return reason == runtime::StopReason::kDuration; }
  /// The rows before the protective stop began.
  std::span<const runtime::LogRecord> active_rows() const noexcept { return runtime::controlled_rows(rows); }
};

/// Loads the scenario, runs it, computes the metrics and (if out_dir) writes `log.csv` and `summary.json`.
/// Throws softankle::Error for bad input and for files that cannot be written.
SimulateOutcome simulate(const SimulateRequest& req, const runtime::ControllerMaker& maker,
                         const std::function<void(double)>& progress = {});
/// The same for a scenario already loaded (used by the experiments).
SimulateOutcome simulate(const sim::Scenario& scenario, const SimulateRequest& req,
                         const runtime::ControllerMaker& maker, const std::function<void(double)>& progress = {});

}  // namespace softankle::experiment
