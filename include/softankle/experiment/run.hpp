#pragma once
// `softankle run SCENARIO.yaml`: a scenario driven through the hardware interface by the one closed loop, in real
// time by default (docs/runtime.md). The loop runs on the calling thread; the crash-safe log writer and the status
// callback on their own threads. Everything the command line does is here, so that a test can do it too; the command
// line only parses, installs the signal handlers (which call Loop::request_stop()) and prints.
//
// Output directory (new or empty, or --overwrite): log.csv (one line per cycle, written while the run goes on),
// summary.json (written at the end), fault_report.csv/.json (when a fault latched).
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "softankle/control/controller.hpp"
#include "softankle/experiment/simulate.hpp"
#include "softankle/runtime/hardware_interface.hpp"
#include "softankle/runtime/log_ring.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/loop_clock.hpp"
#include "softankle/runtime/scenario_run.hpp"
#include "softankle/runtime/udp_backend.hpp"
#include "softankle/sim/scenario.hpp"

namespace softankle::experiment {

using runtime::HardwareHealth;
using runtime::HardwareInterface;
using runtime::HardwareState;
using runtime::LogWriterStats;
using runtime::Loop;
using runtime::LoopStats;
using runtime::SafetyState;
using runtime::StopReason;
using runtime::UdpLinkStats;

struct RunRequest {
  std::string scenario_path;
  std::string backend = "sim";    ///< "sim" (in-process simulated robot) or "SCHEME://ADDRESS" (e.g. udp://host:port)
  std::string controller;         ///< "" = the scenario's own (closed loop) or its profiles (open loop)
  std::string controller_file;    ///< "" = config/controllers/<controller>.yaml
  std::string out_dir;            ///< required here (the command line defaults it to a fresh runs/<scenario>-<time>)
  bool overwrite = false;         ///< out_dir may hold an earlier run (what a run writes there is removed first)
  bool fast = false;              ///< fast mode: simulated time, no sleeping (sim backend only)
  double rate_hz = 0.0;           ///< loop rate; 0 = the robot's control period (1 kHz) [Hz]
  double duration_s = -1.0;       ///< < 0: the scenario's duration [s]
  bool realtime_setup = true;     ///< ask for mlockall + SCHED_FIFO (real-time mode only)
  int rt_priority = 80;           ///< SCHED_FIFO priority asked for
  /// Real time: the loop's thread alone on this CPU, the run's other threads kept off it (runtime::CpuReservation;
  /// -1: wherever the kernel puts them). Checked by runtime::check_loop_cpu().
  int cpu = -1;
  std::size_t ring_capacity = 8192;   ///< log ring, records
  std::size_t fault_history = 2000;   ///< cycles in a fault report
  double status_interval_s = 0.2;     ///< status callback period [s]
  /// The comm watchdog: a fault after more than this long without a fresh sample, in whole periods; 0 = the
  /// supervisor's default (5 periods); otherwise 2 to 20 ms (docs/safety.md, "The I/O link") [ms].
  double comm_timeout_ms = 0.0;
};

/// The comm watchdog's limit in periods for RunRequest::comm_timeout_ms at `period_s` (-1 for 0: the default);
/// throws softankle::Error outside 2 to 20 ms (NaN included) or below one period.
int comm_watchdog_periods(double comm_timeout_ms, double period_s);

/// Builds the hardware interface for a --backend value (the part after "SCHEME://" is the maker's to parse), on the
/// loop's clock. `trajectory` is the run's (RunPlan::trajectory_ptr(): null in open loop; it outlives the
/// interface): a simulated robot gives it to its patient as the path to follow (SimBackendOptions::patient_path);
/// a real robot ignores it.
using BackendMaker = std::function<std::unique_ptr<HardwareInterface>(
    const std::string& spec, const sim::RunSetup& setup, runtime::Clock& clock,
    const control::Trajectory* trajectory)>;
/// Makers by scheme ("sim", "udp", ...).
using BackendMakers = std::map<std::string, BackendMaker>;
/// {"sim": the in-process simulated robot (wall clock in real time, simulated time in fast mode)}.
BackendMakers default_backends();
/// The scheme of a --backend value: "sim" -> "sim", "udp://h:p" -> "udp"; "" if it has neither form.
std::string backend_scheme(const std::string& spec);

/// What the status line shows (a copy of Loop::live()).
struct RunStatus {
  double t_s = 0.0;
  HardwareState hw = HardwareState::kUnconfigured;
  SafetyState safety = SafetyState::kOk;
  bool stopping = false;
  double error_deg = 0.0;       ///< present max |q - q_d| [deg]
  double max_error_deg = 0.0;   ///< since the start [deg]
  Vec3 pressure_bar = Vec3::Zero();
  std::uint64_t cycles = 0, overruns = 0, log_drops = 0;
  std::string fault;
};

/// Called once the loop is built and before it starts (e.g. to point a signal handler at it), and when it ended.
struct RunHooks {
  std::function<void(Loop&)> on_start;
  std::function<void()> on_end;
  std::function<void(const RunStatus&)> on_status;  ///< every status_interval_s while the loop runs
  std::function<void(const std::string&)> on_message;  ///< one-line notices (real-time setup, ...)
  /// Called with the run's plan before the robot is brought up, to tighten it (a session adds the patient's limits
  /// to the supervisor's: docs/sessions.md). It may throw softankle::Error; nothing has moved yet.
  std::function<void(runtime::RunPlan&)> on_plan;
  /// A sink that also gets every cycle's record, on the loop's thread (noexcept, allocation-free, bounded: the
  /// console's stream, docs/console.md). Its health counts like the log's: an unhealthy tap stops the robot.
  runtime::RecordSink* tap = nullptr;
};

struct RunOutcome {
  StopReason reason = StopReason::kNone;
  LoopStats stats;
  HardwareHealth health;
  SupervisorOutcome supervisor;      ///< what the supervisor did
  std::optional<UdpLinkStats> link;  ///< the udp backend's link counters (none for the in-process backend)
  LogWriterStats log;
  std::uint64_t ring_dropped = 0;
  std::string scenario, controller, backend;
  std::string fault;               ///< the latched fault with what tripped it ("" if none)
  std::string fault_during_stop;   ///< a fault the supervisor raised during the final stop ramp
  std::string realtime_message;    ///< "" in fast mode
  std::string log_path, summary_path;
  std::vector<std::string> fault_reports;
  std::string summary_json;
  std::string summary_error;       ///< why summary.json could not be written ("" when it was)
  /// True when the record is whole: every cycle written, the file synced, the summary written.
  bool log_complete() const noexcept {
    return log.sink_errors == 0 && log.lost == 0 && ring_dropped == 0 && summary_error.empty();
  }
};

/// Loads the scenario, builds the backend, the controller (closed loop: `maker`; open loop: the scenario's
/// profiles), checks the output directory, and runs the loop until the end, a stop request or a fault. Throws
/// softankle::Error for bad input, an output directory that cannot be used, or a backend that cannot be brought up
/// (all before anything moves). A record that fails during the run stops the robot (record-failure) and is
/// reported in the outcome, not thrown.
RunOutcome run(const RunRequest& request, const runtime::ControllerMaker& maker, const BackendMakers& backends,
               const RunHooks& hooks = {});
/// The same on a run already set up (a scenario built in code, e.g. a training session's); request.scenario_path
/// and request.duration_s are not used.
RunOutcome run_setup(sim::RunSetup setup, const RunRequest& request, const runtime::ControllerMaker& maker,
                     const BackendMakers& backends, const RunHooks& hooks = {});

}  // namespace softankle::experiment
