#pragma once
// A training session (docs/sessions.md): a protocol run for a patient through the one closed loop and its supervisor,
// recorded in the patient database before anything moves and after it ends, with its crash-safe log in the session's
// folder. The supervisor holds the patient's limits on top of its own (range and speed: never beyond the robot's).
//
// DATA/sessions/<code>-<UTC time>/ holds: lock (held while it runs), protocol.yaml (the protocol as run),
// trajectory.csv (the planned path, robot angles), log.csv (one row per control period, written while it runs),
// summary.json (the run's summary, at the end), fault_report.* (when the supervisor latched a fault).
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "softankle/experiment/run.hpp"
#include "softankle/runtime/record.hpp"
#include "softankle/session/database.hpp"
#include "softankle/session/exercise.hpp"

namespace softankle::session {

/// What the therapist changes of a protocol for one session (the console's setup page, `session run`'s options), each
/// within the protocol file's accepted range; the plan is then checked against the patient's limits as always.
struct ProtocolAdjust {
  std::optional<double> range_fraction;    ///< of the therapist's limit in each direction moved (0.1 to 1) [-]
  std::optional<double> peak_speed_deg_s;  ///< fastest motion (1 to 60; the plan holds it to the patient's) [deg/s]
  std::optional<int> repetitions;          ///< full cycles after the warm-up (1 to 500) [-]
  std::optional<double> assistance_level;  ///< assist-as-needed only: the initial assistance level (0 to 1) [-]
  bool empty() const noexcept {
    return !range_fraction && !peak_speed_deg_s && !repetitions && !assistance_level;
  }
};
/// Applies `adjust` to `protocol`. Throws softankle::Error naming every value outside its range or not meant for the
/// protocol's kind (keys as the command line's options: "--range-fraction", "--speed-deg-s", "--repetitions",
/// "--assistance-level").
void adjust_protocol(const ProtocolAdjust& adjust, config::Protocol* protocol);

struct SessionRequest {
  std::string data_dir;             ///< "" = default_data_dir()
  std::string patient;              ///< the patient's code
  std::string protocol;             ///< a protocol file, or the name of a shipped one ("passive-rom")
  std::string backend = "sim";      ///< "sim" (the simulated robot and patient) or "udp://HOST:PORT"
  int subject = 1;                  ///< the simulated patient (config/subjects.yaml id), sim backend only
  /// The simulated patient's voluntary strength (fraction of a healthy peak, docs/subject.md); < 0: subjects.yaml's.
  /// For trying active training on the simulated robot; sim backend only.
  double simulated_strength = -1.0;
  bool fast = false;                ///< simulated time, as fast as possible (sim backend only)
  double comm_timeout_ms = 0.0;     ///< the I/O link's watchdog (experiment::RunRequest)
  bool realtime_setup = true;       ///< mlockall + SCHED_FIFO when not fast
  int cpu = -1;                     ///< real time: a CPU for the loop alone (experiment::RunRequest::cpu)
  ProtocolAdjust adjust;            ///< the therapist's changes to the protocol for this session
};

/// What a session measured, in the patient's anatomical terms.
struct SessionMetrics {
  double duration_s = 0.0;             ///< loop time run [s]
  double planned_s = 0.0;              ///< the protocol's path, approach included [s]
  int repetitions_planned = 0;
  double rms_error_deg[2] = {0, 0};    ///< |desired - measured|, RMS over the path: [plantar/dorsi, inversion/eversion]
  double max_error_deg = 0.0;          ///< largest of either axis over the path [deg]
  AnatomicalRange reached;             ///< furthest measured in each direction [deg]
  AnatomicalRange planned;             ///< furthest the path asked for [deg]
  std::uint64_t cycles = 0;
  std::uint64_t clipped_cycles = 0;    ///< the supervisor limited the command
};

struct SessionOutcome {
  SessionRecord record;                ///< as stored at the end
  SessionMetrics metrics;
  experiment::RunOutcome run;
  ExercisePlan plan;
  std::string json;                    ///< what `session run --json` prints
};

/// Called once the loop is built (to point the stop, pause and e-stop signals at it) and when it ended, and with the
/// live status; as experiment::RunHooks.
using SessionHooks = experiment::RunHooks;

/// Runs the session: loads the patient and the protocol, plans the path within the patient's limits, records the
/// session as running, runs it (the supervisor's range and speed are the patient's), records how it ended. Throws
/// softankle::Error for bad input before anything moves (no session is recorded then). The outcome's status:
/// completed, stopped (request_stop: the operator), aborted (the supervisor latched a fault: its rule).
SessionOutcome run_session(const SessionRequest& request, const SessionHooks& hooks = {});

/// The metrics of a session's log (the crash-safe CSV), for the plan it ran.
SessionMetrics session_metrics(const std::string& log_csv, const ExercisePlan& plan, double approach_s, Side side);

/// runtime::read_log_columns (runtime/record.hpp), for the session's callers.
using runtime::read_log_columns;

}  // namespace softankle::session
