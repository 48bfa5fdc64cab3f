#pragma once
// What the one closed loop records each cycle, and where it goes (docs/runtime.md, "Records"). The loop builds one
// fixed-size LogRecord per cycle and hands it to a RecordSink:
//
//   MemorySink   every record in preallocated memory (simulate, reproduce: the metrics and the CSV log afterwards)
//   RingSink     into the lock-free ring that the crash-safe log writer drains to a file (run; log_ring.hpp)
//   TeeSink      to several sinks at once
//   ...or a sink of one's own that computes what it needs on the fly and keeps no rows (a study's metrics).
//
// RecordSink::record() runs on the loop's thread inside the cycle: noexcept, allocation-free, bounded in time. A
// sink that can no longer keep the record says so through healthy(); the loop then stops the robot (the supervisor's
// record-failure rule): a session whose record is failing must not go on.
//
// The CSV form of a record (log_csv_header(), append_log_csv_line()) is the one log format of every run, simulated or
// real; the ground-truth columns are empty when the backend has no truth (a real robot).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "softankle/core/huge_pages.hpp"

namespace softankle::runtime {

/// Loop flags of a record (bit mask).
enum LoopFlag : std::uint32_t {
  kLoopFlagNone = 0,
  kLoopFlagStale = 1u << 0,            ///< no fresh sample this cycle (the last one held)
  kLoopFlagOverrun = 1u << 1,          ///< the previous cycle ended after its deadline
  kLoopFlagStopping = 1u << 2,         ///< protective stop in progress (ramp, then vent)
  kLoopFlagEstop = 1u << 3,            ///< the emergency stop input is set
  kLoopFlagFaultLatched = 1u << 4,     ///< the fault was latched in this cycle: valves vented, hardware faulted
  kLoopFlagControllerError = 1u << 5,  ///< the controller's step returned a status other than kOk
  kLoopFlagWriteFailed = 1u << 6,      ///< the command could not be delivered
  kLoopFlagFaultDetected = 1u << 7,    ///< the supervisor detected a fault in this cycle (its ramp-down starts)
  kLoopFlagReapproach = 1u << 8,       ///< re-approach to the trajectory after a re-activation
  kLoopFlagPaused = 1u << 9,           ///< paused, or slowing into or out of a pause (the path's time runs slower)
};

/// One control cycle, as recorded. Plain data (trivially copyable), SI units.
struct LogRecord {
  std::uint64_t cycle = 0;           ///< cycle counter from 0
  double t_s = 0.0;                  ///< loop time since the start [s]
  double sample_t_s = 0.0;           ///< the sample's own time stamp [s]
  double period_s = 0.0;             ///< measured period that was passed on [s]
  double latency_s = 0.0;            ///< wake-up after the deadline [s]
  std::uint8_t hw_state = 0;         ///< HardwareState
  std::uint8_t safety_state = 0;     ///< SafetyState
  std::uint8_t vent = 0;             ///< 1 when the valves were vented this cycle
  std::uint8_t has_truth = 0;        ///< 1 when the truth fields are filled (simulated robot)
  std::uint32_t loop_flags = 0;      ///< LoopFlag bits
  std::uint32_t ctrl_flags = 0;      ///< control::ControlFlag bits
  std::uint32_t clip_flags = 0;      ///< the supervisor's ClipFlag bits of this cycle's command
  std::uint32_t lost_cycles = 0;     ///< consecutive cycles without a fresh sample
  std::uint64_t overruns = 0;        ///< overruns so far
  // --- measured and desired
  std::array<double, 2> q{};         ///< measured angles [rad]
  std::array<double, 2> q_d{};       ///< desired angles (the reference the supervisor saw) [rad]
  std::array<double, 3> x{};         ///< measured actuator positions [m]
  std::array<double, 3> x_d{};       ///< desired actuator positions (nominal IK of q_d) [m]
  std::array<double, 3> p{};         ///< measured muscle pressures [Pa]
  // --- the controller and the valves
  std::array<double, 3> u_ctrl{};    ///< the controller's valve command [V]
  std::array<double, 3> u{};         ///< the command written to the valves [V]
  std::array<double, 3> p_cmd{};     ///< the controller's pressure commands [Pa]
  std::array<double, 3> f_cmd{};     ///< the controller's muscle force commands [N]
  std::array<double, 2> s{};         ///< sliding variable [rad/s]
  std::array<double, 2> tau{};       ///< demanded joint torque [N m]
  std::array<double, 2> tau_achieved{};  ///< torque the commanded forces give after limits [N m]
  std::array<double, 2> tau_d_hat{}; ///< disturbance estimate [N m]
  std::array<double, 2> beta_hat{};  ///< switching gain in use [-]
  // --- ground truth (simulated robot only; has_truth)
  std::array<double, 2> q_true{};        ///< true angles [rad]
  std::array<double, 3> p_true{};        ///< true muscle pressures [Pa]
  std::array<double, 3> f_true{};        ///< true muscle forces [N]
  std::array<double, 2> tau_human{};     ///< the subject's torque on the platform [N m]
  std::array<double, 2> tau_voluntary{}; ///< its voluntary part, the patient's own effort (in tau_human) [N m]
  std::array<double, 2> tau_ext{};       ///< generalised torque of the external force acting this period [N m]
  double f_ext = 0.0;                    ///< magnitude of that external force [N]
  // --- the present fault
  double fault_t_s = -1.0;           ///< loop time the present fault was detected (-1: none) [s]
  std::uint64_t fault_cycle = 0;     ///< cycle it was detected in
  std::array<char, 64> fault{};      ///< the present fault and what tripped it, NUL-terminated ("" when none)
};

/// Where the loop puts each cycle's record (on the loop's thread).
class RecordSink {
 public:
  virtual ~RecordSink() = default;
  /// Takes one record. noexcept, allocation-free, bounded in time.
  virtual void record(const LogRecord& r) noexcept = 0;
  /// False once the sink can no longer keep the records (a write failed, a disk is full): the loop stops the robot.
  virtual bool healthy() const noexcept { return true; }
};

/// Keeps every record in memory reserved up front (in huge pages where the kernel offers them). A record beyond the
/// capacity is not kept; it is counted, and the sink is no longer healthy.
class MemorySink final : public RecordSink {
 public:
  using Rows = std::vector<LogRecord, HugePageAllocator<LogRecord>>;
  explicit MemorySink(std::size_t capacity);
  void record(const LogRecord& r) noexcept override;
  bool healthy() const noexcept override { return dropped_ == 0; }
  std::span<const LogRecord> rows() const noexcept { return rows_; }
  std::uint64_t dropped() const noexcept { return dropped_; }
  /// Moves the rows out (the sink is empty afterwards).
  Rows take_rows() noexcept { return std::move(rows_); }

 private:
  Rows rows_;
  std::uint64_t dropped_ = 0;
};

/// Hands each record to up to four sinks; healthy while all of them are.
class TeeSink final : public RecordSink {
 public:
  TeeSink(RecordSink* a, RecordSink* b, RecordSink* c = nullptr, RecordSink* d = nullptr) noexcept;
  void record(const LogRecord& r) noexcept override;
  bool healthy() const noexcept override;

 private:
  std::array<RecordSink*, 4> sinks_{};
};

/// The rows of a run while its controller drove the robot: those before the protective stop began and before the
/// supervisor first left ok (the ramp-down, the vent and the stop come after them).
std::span<const LogRecord> controlled_rows(std::span<const LogRecord> rows) noexcept;
/// True for a row of that kind.
inline bool controlled(const LogRecord& r) noexcept { return (r.loop_flags & kLoopFlagStopping) == 0 && r.safety_state == 0; }

// ---- the CSV log ------------------------------------------------------------------------------------------------

/// The CSV header line (no newline): every column with its unit (angles deg, positions mm, pressures bar, voltages
/// V, torques N m, forces N, times s), the ground-truth columns, then `fault`.
std::string log_csv_header();
/// Appends one record as a CSV line (with its newline) to `out`, every number fixed-point in printf's digits: angles
/// %.5f deg, positions %.4f mm, pressures %.5f bar, voltages %.5f V, forces %.3f N, torques and the controller's
/// internals %.6f, times %.6f s.
void append_log_csv_line(const LogRecord& r, std::string* out);
/// One record as a CSV line (no newline).
std::string log_csv_line(const LogRecord& r);
/// Writes records as CSV (header + lines) to `path`: every write checked, then fsync. False on an I/O error, with
/// *error (optional) saying what failed.
bool write_records_csv(const std::string& path, std::span<const LogRecord> records, std::string* error = nullptr);

/// Columns of a log CSV by name (every row that has all of them parsed; a truncated last line, a crash's, is skipped).
/// Throws Error when the file cannot be read or a column is missing (the file and the column named).
std::vector<std::vector<double>> read_log_columns(const std::string& path, const std::vector<std::string>& names);

}  // namespace softankle::runtime
