#pragma once
// The one closed loop (docs/runtime.md, docs/architecture.md). Every closed-loop run of softankle goes through it:
// `run` in real time, and `simulate`, `reproduce`, `sweep`, the fault matrix and `run --fast` as fast as possible on
// simulated time. They differ in the clock (loop_clock.hpp), the backend behind the hardware interface (the
// simulated robot, the UDP link to an I/O box, either one behind a fault injector) and the record sink
// (record.hpp), never in the loop. Each cycle, in this order:
//
//   read (hardware) -> estimate (optional filter) -> control (reference + controller step) -> supervisor (limits,
//   watchdogs, latches faults) -> write (hardware) -> record (one fixed-size record to the sink, live status)
//
// The loop sleeps to absolute deadlines on its clock, passes the measured period on to the controller and the
// supervisor, counts overruns (a cycle that ends after the next deadline) and skips deadlines that are already
// past rather than running a burst of late cycles. On the simulated clock an on-time cycle's time is exactly
// k x period, so a run is bit-deterministic for a deterministic backend and controller.
//
// The safety supervisor (supervisor.hpp) is the loop's own, built from the configuration it is given: no caller
// can put anything else between the controller and the valves. A fault it detects ramps the muscles down and is
// latched when the valves vent: the hardware then goes to faulted. Every run ends with a protective stop: on request
// (request_stop(), e.g. SIGINT), at the end of the duration, or right away after a latched fault: the muscles are
// ramped from the last written command to 0 V over at most stop_ramp_s (through the supervisor, which may only lower
// the ramp), then every valve vents.
//
// One cycle is noexcept and allocates nothing (tests/runtime/loop_test.cpp counts).
#include <atomic>
#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "softankle/control/controller.hpp"
#include "softankle/control/trajectory.hpp"
#include "softankle/model/params.hpp"
#include "softankle/runtime/hardware_interface.hpp"
#include "softankle/runtime/loop_clock.hpp"
#include "softankle/runtime/record.hpp"
#include "softankle/runtime/supervisor.hpp"

namespace softankle::runtime {

/// Optional estimation stage between the sensors and the controller (e.g. a filter on the angles). The controller
/// keeps its own velocity estimate and observer; this stage is for what should be shared by the controller, the
/// supervisor and the log.
class Estimator {
 public:
  virtual ~Estimator() = default;
  virtual void reset(const Measurements& first) noexcept = 0;
  /// `raw` -> `*est`; dt the measured period [s].
  virtual void update(const Measurements& raw, double dt, Measurements* est) noexcept = 0;
};

class Loop;

/// Scripted actions on the loop's own thread, at the start of every cycle before the requests are handled (the
/// fault matrix presses the e-stop and acknowledges on cue; a session could pause). noexcept, allocation-free.
class LoopScript {
 public:
  virtual ~LoopScript() = default;
  virtual void on_cycle(double t_s, Loop& loop) noexcept = 0;
  /// After the reference is computed (the trajectory's, paused or re-approaching) and before the controller: a script
  /// may replace it with one that depends on what is measured (an assessment that moves until the patient resists).
  /// The supervisor checks whatever comes out, as always. noexcept, allocation-free. Default: unchanged.
  virtual void shape_reference(double t_s, const Measurements& meas, control::Reference* ref) noexcept {
    (void)t_s;
    (void)meas;
    (void)ref;
  }
};

/// Histogram of durations in fixed-width bins (allocated once), for latency and period-jitter percentiles.
class DurationHistogram {
 public:
  /// Bins of `bin_s` up to `max_s` (larger values fall in the last bin; the exact maximum is kept as well).
  explicit DurationHistogram(double bin_s = 1e-7, double max_s = 0.02);
  void add(double d_s) noexcept;
  void clear() noexcept;
  std::uint64_t count() const noexcept { return count_; }
  double max_s() const noexcept { return max_; }
  /// The value below which a fraction `q` (0..1) of the samples lie, to one bin (upper edge) [s]; 0 when empty.
  double quantile(double q) const noexcept;

 private:
  double bin_s_;
  std::vector<std::uint32_t> bins_;
  std::uint64_t count_ = 0;
  double max_ = 0.0;
};

/// Why run() returned.
enum class StopReason : std::uint8_t {
  kNone = 0,    ///< still running (or never run)
  kDuration,    ///< the configured duration passed (protective stop done)
  kRequested,   ///< request_stop(), e.g. SIGINT/SIGTERM (protective stop done)
  kFault,       ///< the supervisor (or the hardware) latched a fault: vented; the loop kept logging for after_fault_s
  kNotReady,    ///< prepare() was not called or failed
};
/// "end of the run", "stop requested", "fault", "not prepared", "running".
const char* to_string(StopReason r) noexcept;

struct LoopConfig {
  double period_s = 1e-3;            ///< control period (1 kHz) [s]
  double duration_s = std::numeric_limits<double>::infinity();  ///< loop time at which the run ends [s]
  double stop_ramp_s = 0.3;          ///< protective stop: ramp to 0 V within this, then vent [s]
  double after_fault_s = 1.0;        ///< keep cycling (vented, logging) this long after a latched fault [s];
                                     ///< negative: never end on a fault (until the duration, or a stop request)
  double reapproach_s = 2.0;         ///< after a re-activation: minimum-jerk from the measured pose to the
                                     ///< trajectory over this long (0: jump back onto it) [s]
  double pause_ramp_s = 0.5;         ///< a pause slows the path's time to a halt over this long, a resume brings it
                                     ///< back to speed the same way (> 0) [s]
  model::Geometry geometry;          ///< nominal geometry, for the desired actuator positions in the record
  bool collect_timing = false;       ///< fill the latency / period-jitter histograms (real clock only)
};

/// A fault the supervisor (or the hardware) raised: when and what.
struct FaultEvent {
  FaultCode rule = FaultCode::kNone;  ///< kNone: the hardware faulted by itself (text says why)
  std::array<char, 64> text{};        ///< the rule with what tripped it, e.g. "angle-limit theta=-0.23 limit=-0.21"
  double detect_t_s = -1.0;           ///< loop time of the detection (-1: none) [s]
  std::uint64_t detect_cycle = 0;     ///< cycle of the detection
  double vented_t_s = -1.0;           ///< loop time the valves vented for it (-1: not yet, or acknowledged first) [s]
  bool any() const noexcept { return detect_t_s >= 0.0; }
};

/// Counters and extremes of a run (read after run(), or between cycles on the loop's thread).
struct LoopStats {
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;          ///< cycles that ended after the next deadline
  std::uint64_t missed_deadlines = 0;  ///< deadlines skipped because they were already past
  std::uint64_t stale_reads = 0;       ///< cycles without a fresh sample
  std::uint64_t controller_errors = 0; ///< controller steps that returned a status other than kOk
  std::uint64_t write_failures = 0;
  std::uint64_t faults = 0;            ///< faults latched
  std::uint64_t detections = 0;        ///< faults the supervisor detected (some latch, some are acknowledged first)
  std::array<std::uint64_t, 3> clipped_cycles{};  ///< cycles the supervisor clipped the command: rate, pressure, force
  std::uint64_t held_cycles = 0;       ///< cycles the supervisor held the last command (frame not fresh)
  std::uint64_t acknowledged = 0;      ///< acknowledge requests that left the fault
  std::uint64_t acknowledge_refused = 0;  ///< ... that could not (the cause still present)
  std::uint64_t activations = 0;       ///< times the hardware went active
  double min_period_s = std::numeric_limits<double>::infinity();
  double max_period_s = 0.0;
  double max_latency_s = 0.0;          ///< wake-up after the deadline [s]
  double max_work_s = 0.0;             ///< read..record of one cycle [s] (real clock only)
  double total_work_s = 0.0;           ///< read..record summed over the cycles [s] (real clock only)
  /// Median and 99th percentile of one cycle's read..record, to 0.05 µs, set when run() returns (real clock only):
  /// unlike the mean, the median is not moved by the few cycles the machine stalls [s].
  double median_work_s = 0.0;
  double p99_work_s = 0.0;
  double max_abs_error_rad = 0.0;      ///< max |q - q_d| over both axes while active [rad]
  double stop_started_s = -1.0;        ///< loop time of the protective stop (-1: none) [s]
  double vented_at_s = -1.0;           ///< loop time the stop (or fault) vented the valves [s]
  FaultEvent first_fault;              ///< the first fault detected before the protective stop began
  FaultEvent stop_fault;               ///< a fault detected during the protective stop (not the run's end)
};

/// A snapshot any thread may read while the loop runs (relaxed atomics, updated every cycle).
/// A short text that one thread (the loop) writes and any thread reads, never half-written: a copy in atomic
/// characters under a sequence counter (a seqlock). store() writes only when the text changed (normally never: ""),
/// is noexcept and allocation-free; load() retries while a store is under way.
class LiveText {
 public:
  static constexpr std::size_t kCapacity = 64;  ///< with the NUL; longer texts are cut
  /// The writer's thread only.
  void store(const char* text) noexcept;
  /// Any thread.
  std::string load() const;

 private:
  std::atomic<std::uint32_t> version_{0};
  std::atomic<char> chars_[kCapacity] = {};
};

struct LiveStatus {
  std::atomic<double> t_s{0.0};
  std::atomic<std::uint8_t> hw_state{0};
  std::atomic<std::uint8_t> safety_state{0};
  std::atomic<bool> stopping{false};
  std::atomic<double> error_rad{0.0};      ///< present max |q - q_d| [rad]
  std::atomic<double> max_error_rad{0.0};  ///< since the start [rad]
  std::atomic<double> p_pa[3] = {0.0, 0.0, 0.0};
  std::atomic<std::uint64_t> cycles{0};
  std::atomic<std::uint64_t> overruns{0};
  LiveText fault;                          ///< the present fault and what tripped it ("" when none)
  std::atomic<bool> paused{false};         ///< a pause was asked for and not yet resumed
  std::atomic<double> path_t_s{0.0};       ///< the trajectory's own time (loop time less the time paused) [s]
};

/// Result of asking for memory locking, a real-time priority and a CPU of the loop's own.
struct RealtimeSetup {
  bool memory_locked = false;
  bool fifo = false;       ///< SCHED_FIFO granted
  int priority = 0;
  int cpu = -1;            ///< the CPU the calling thread was pinned to (-1: not asked, or refused)
  std::string message;     ///< one line: what was granted, or what was refused and how to permit it
};
/// mlockall(MCL_CURRENT | MCL_FUTURE) and SCHED_FIFO at `priority` for the calling thread (each when asked), the
/// thread pinned to `cpu` (>= 0; see keep_off_cpu()), plus a pre-faulted stack. Never fails: what is refused is said
/// in the message.
RealtimeSetup enable_realtime(bool lock_memory, int priority, int cpu = -1);
/// Puts the calling thread back to SCHED_OTHER (after a real-time run).
void restore_normal_scheduling() noexcept;

/// The CPUs the calling thread may run on (its affinity mask), ascending.
std::vector<int> thread_cpus();
/// Sets the calling thread's affinity mask; false (errno set) when the kernel refuses it.
bool set_thread_cpus(const std::vector<int>& cpus) noexcept;
/// Checks a loop CPU (`--cpu`): -1 (none) or one of thread_cpus() that leaves at least one other for the rest of
/// the process. Throws softankle::Error naming `option`, the value and the CPUs accepted.
void check_loop_cpu(int cpu, const std::string& option = "--cpu");
/// Gives the loop `cpu` to itself (docs/runtime.md, "A CPU for the loop"): the calling thread, and every thread it
/// starts from now on, leaves that CPU; the loop's thread then takes it with enable_realtime(..., cpu), even when it
/// was started under the reservation (check_loop_cpu() accepts the reserved CPU). When destroyed, on the thread that
/// made it, restores that thread's mask as it was (also after enable_realtime pinned it). cpu < 0: does nothing.
/// Throws softankle::Error for a CPU that check_loop_cpu() refuses.
class CpuReservation {
 public:
  explicit CpuReservation(int cpu);
  ~CpuReservation();
  CpuReservation(const CpuReservation&) = delete;
  CpuReservation& operator=(const CpuReservation&) = delete;

 private:
  std::vector<int> saved_;
  bool owner_ = false;  ///< this one took the CPU from the process (not one around it)
};

class Loop {
 public:
  /// The loop drives `hw` on `clock` with `controller` through its own supervisor (built from `supervisor`; throws
  /// std::invalid_argument when that configuration is not usable), following `trajectory` (null: hold the first
  /// measured pose). `sink` (null: none) receives a record per cycle; `estimator` (null: none). Everything passed
  /// by reference or pointer must outlive the loop.
  Loop(const LoopConfig& config, Clock& clock, HardwareInterface& hw, control::Controller& controller,
       const SupervisorConfig& supervisor, const control::Trajectory* trajectory = nullptr,
       RecordSink* sink = nullptr, Estimator* estimator = nullptr);

  /// Not real time: configures and activates the hardware (whatever of it is not done yet). False with *error
  /// set when the hardware refuses. The controller and the supervisor are reset from the first sample of cycle 0.
  bool prepare(std::string* error);

  /// Runs cycles until the run ends (see StopReason), sleeping to absolute deadlines on the clock. Leaves the
  /// hardware configured (vented) or faulted.
  StopReason run();

  /// One cycle at loop time t with measured period dt (what run() calls; tests call it directly). noexcept,
  /// allocation-free (except a requested acknowledge/activate, which are lifecycle transitions).
  void cycle(double t_s, double dt_s) noexcept;
  /// True once the run has ended (stop done, or the time after a fault passed).
  bool finished() const noexcept { return finished_; }
  StopReason stop_reason() const noexcept { return reason_; }

  /// Scripted actions at the start of every cycle (null: none); it must outlive the loop.
  void set_script(LoopScript* script) noexcept { script_ = script; }

  // --- requests, from any thread or a signal handler (lock-free atomics), handled at the next cycle
  /// Protective stop: ramp down, vent, end.
  void request_stop() noexcept { stop_request_.store(true, std::memory_order_relaxed); }
  /// The emergency stop input given to the supervisor.
  void set_estop(bool on) noexcept { estop_.store(on, std::memory_order_relaxed); }
  /// Acknowledge a latched fault: the supervisor first, then the hardware (back to configured, vented).
  void request_acknowledge() noexcept { ack_request_.store(true, std::memory_order_relaxed); }
  /// Pause: the trajectory's time slows to a halt over pause_ramp_s (the reference stays on the planned path and comes
  /// to rest on it), and the run's end moves back by the time paused. Resume brings it back to speed the same way.
  /// The supervisor keeps watching throughout; a stop or e-stop works while paused.
  void set_paused(bool on) noexcept { pause_.store(on, std::memory_order_relaxed); }
  bool paused() const noexcept { return pause_.load(std::memory_order_relaxed); }
  /// The trajectory's own time: loop time less the time lost to pauses [s].
  double path_time(double t_s) const noexcept { return t_s - lost_s_; }
  /// configured -> active (after an acknowledge); the controller and the supervisor's histories are reset from the
  /// present sample and the reference re-approaches the trajectory from the measured pose (reapproach_s).
  void request_activate() noexcept { activate_request_.store(true, std::memory_order_relaxed); }

  const LoopStats& stats() const noexcept { return stats_; }
  const LiveStatus& live() const noexcept { return live_; }
  const LoopConfig& config() const noexcept { return config_; }
  const Supervisor& supervisor() const noexcept { return supervisor_; }
  HardwareInterface& hardware() noexcept { return hw_; }
  /// The last record built (the loop's thread).
  const LogRecord& last_record() const noexcept { return record_; }
  /// Wake-up latency and |period - nominal| histograms (empty unless collect_timing and a real clock).
  const DurationHistogram& latency_histogram() const noexcept { return latency_; }
  const DurationHistogram& jitter_histogram() const noexcept { return jitter_; }

 private:
  void handle_requests() noexcept;
  void reset_stages(const Measurements& m) noexcept;
  void reference(double t, double dt) noexcept;
  void open_fault(double t, FaultCode rule, const char* text) noexcept;
  void record(double t_s, double dt_s, const ValveCommand& written, std::uint32_t flags) noexcept;

  LoopConfig config_;
  Clock& clock_;
  HardwareInterface& hw_;
  control::Controller& controller_;
  Supervisor supervisor_;
  const control::Trajectory* trajectory_;
  RecordSink* sink_;
  Estimator* estimator_;
  LoopScript* script_ = nullptr;
  Vec3 home_lengths_ = Vec3::Zero();

  bool prepared_ = false;
  bool first_cycle_ = true;
  bool finished_ = false;
  StopReason reason_ = StopReason::kNone;
  bool stopping_ = false;
  double stop_t_s_ = 0.0;
  Vec3 stop_from_v_ = Vec3::Zero();
  bool fault_latched_ = false;
  bool fault_open_ = false;        // a detected fault is not yet acknowledged
  FaultEvent current_;             // that fault
  double fault_t_s_ = 0.0;
  std::uint64_t cycle_ = 0;
  double latency_s_ = 0.0;         // of the present cycle (set by run())
  bool overran_ = false;           // the previous cycle overran (set by run())
  Vec2 hold_q_ = Vec2::Zero();
  bool reapproach_ = false;        // re-approaching the trajectory after a re-activation
  double reapproach_t0_ = 0.0;
  Vec2 reapproach_q0_ = Vec2::Zero();
  double pause_s_ = 0.0;           // progress of the pause ramp: 0 running, 1 halted
  double lost_s_ = 0.0;            // loop time not spent on the path (pauses) [s]

  Measurements raw_;
  Measurements meas_;
  control::Reference ref_;
  control::ControlOutput ctrl_;
  control::ControlOutput stop_ctrl_;
  SupervisorReport report_;
  GroundTruth truth_;
  LogRecord record_;
  LoopStats stats_;
  LiveStatus live_;
  DurationHistogram latency_;
  DurationHistogram jitter_;
  DurationHistogram work_{5e-8, 2e-4};  // read..record of the cycles (real clock)

  std::atomic<bool> stop_request_{false};
  std::atomic<bool> estop_{false};
  std::atomic<bool> ack_request_{false};
  std::atomic<bool> activate_request_{false};
  std::atomic<bool> pause_{false};
};

}  // namespace softankle::runtime
