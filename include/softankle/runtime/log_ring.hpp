#pragma once
// The crash-safe log of a run (docs/runtime.md): the loop's RingSink pushes one fixed-size record per cycle into a
// preallocated single-producer/single-consumer ring (lock-free, never blocks in real time: when the ring is full the
// record is dropped and counted); a writer thread drains the ring into a file (the CSV log), makes it durable at
// least every flush interval (100 ms by default), and writes a fault report (the last N cycles before the vent,
// with the detection's time and cycle) when a record says a fault was latched in that cycle. Every write is
// checked: a failed one marks the ring failed, the RingSink stops being healthy, and the loop's supervisor stops the
// robot (record-failure).
//
// What survives a crash or kill -9: every record handed to the kernel, i.e. all cycles up to the last drain (the
// writer drains every poll interval, 10 ms by default); fdatasync every flush interval bounds what a power loss can
// take. The file is written in whole lines; a kill in the middle of a write(2) can at most leave a final line
// without its newline, which read_log_csv() (and any reader) drops.
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

#include "softankle/runtime/record.hpp"

namespace softankle::runtime {

/// Lock-free single-producer (the loop) / single-consumer (the writer) ring of records, preallocated.
class LogRing {
 public:
  /// `capacity` records (rounded up to a power of two, at least 2), allocated here and never again.
  explicit LogRing(std::size_t capacity = 8192);
  LogRing(const LogRing&) = delete;
  LogRing& operator=(const LogRing&) = delete;

  /// Producer: copies the record in; false (and one more drop counted) when the ring is full. Never blocks,
  /// never allocates.
  bool push(const LogRecord& r) noexcept;
  /// Consumer: moves up to `max` of the oldest records to `out`; returns how many.
  std::size_t pop(LogRecord* out, std::size_t max) noexcept;

  std::size_t capacity() const noexcept { return buf_.size(); }
  /// Records waiting (a snapshot).
  std::size_t size() const noexcept;
  std::uint64_t pushed() const noexcept { return pushed_.load(std::memory_order_relaxed); }
  std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }
  /// Consumer: the records can no longer be kept (a write failed). Sticky.
  void set_failed() noexcept { failed_.store(true, std::memory_order_release); }
  bool failed() const noexcept { return failed_.load(std::memory_order_acquire); }

 private:
  std::vector<LogRecord> buf_;
  std::size_t mask_ = 0;
  alignas(64) std::atomic<std::uint64_t> head_{0};  // next slot the producer writes
  alignas(64) std::atomic<std::uint64_t> tail_{0};  // next slot the consumer reads
  alignas(64) std::atomic<std::uint64_t> pushed_{0};
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<bool> failed_{false};
};

/// The loop's sink into a ring: push, never block (real time) or, with `wait_when_full` (simulated time only), wait
/// up to 10 s for the writer to make room rather than drop. Healthy while the ring's consumer has not failed.
class RingSink final : public RecordSink {
 public:
  explicit RingSink(LogRing& ring, bool wait_when_full = false) noexcept : ring_(ring), wait_(wait_when_full) {}
  void record(const LogRecord& r) noexcept override;
  bool healthy() const noexcept override { return !ring_.failed(); }

 private:
  LogRing& ring_;
  bool wait_;
};

/// Where the writer puts records. Called from the writer thread only.
class RecordFile {
 public:
  virtual ~RecordFile() = default;
  /// Appends n records; false on an I/O error (error() says which).
  virtual bool write(const LogRecord* records, std::size_t n) = 0;
  /// Makes what was written durable (fdatasync); false on an I/O error.
  virtual bool flush() = 0;
  /// What the last failure was ("" if none).
  virtual std::string error() const { return {}; }
};

/// The CSV log (record.hpp's format): the header, then one line per record. Each write() goes to the kernel in whole
/// lines; a short or failed write(2) and a failed fdatasync are failures.
class CsvRecordFile final : public RecordFile {
 public:
  /// Creates (truncates) the file and writes the header; throws std::runtime_error if it cannot.
  explicit CsvRecordFile(const std::string& path);
  ~CsvRecordFile() override;
  CsvRecordFile(const CsvRecordFile&) = delete;
  CsvRecordFile& operator=(const CsvRecordFile&) = delete;
  bool write(const LogRecord* records, std::size_t n) override;
  bool flush() override;
  std::string error() const override { return error_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
  std::string buf_;
  std::string error_;
};

/// A log read back: every complete line (an unterminated last line is dropped and counted).
struct CsvLog {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;       ///< every cell as a number (NaN for text: states, fault)
  std::vector<std::vector<std::string>> text;  ///< every cell as written
  std::size_t incomplete_lines = 0;       ///< lines dropped: unterminated last line, or a wrong field count
  /// Index of a column, or -1.
  int column(const std::string& name) const;
};
/// Reads a CSV log (record.hpp's format); throws std::runtime_error if the file cannot be read.
CsvLog read_log_csv(const std::string& path);

struct LogWriterOptions {
  double poll_interval_s = 0.01;    ///< how often the ring is drained [s]
  double flush_interval_s = 0.1;    ///< how often the sink is made durable [s]
  std::size_t fault_history = 2000; ///< cycles kept for a fault report [-]
  std::string fault_dir;            ///< directory of fault_report.csv/.json ("" = no fault reports)
};

struct LogWriterStats {
  std::uint64_t written = 0;        ///< records the file took
  std::uint64_t lost = 0;           ///< records drained from the ring that the file did not take (write failed)
  std::uint64_t flushes = 0;
  std::uint64_t sink_errors = 0;    ///< failed writes and flushes of the log, failed fault reports
  std::uint64_t fault_reports = 0;
  std::string first_error;          ///< what the first failure was ("" if none)
};

/// Drains a ring into a file on its own thread.
class LogWriter {
 public:
  LogWriter(LogRing& ring, RecordFile& file, const LogWriterOptions& options = {});
  ~LogWriter();  ///< stop()s
  LogWriter(const LogWriter&) = delete;
  LogWriter& operator=(const LogWriter&) = delete;

  /// Starts the thread (once).
  void start();
  /// Drains everything left, flushes, joins. Idempotent.
  void stop();
  /// Drains and flushes on the calling thread (when no thread runs; tests).
  void drain_now();

  /// Valid after stop() (or from the thread that calls drain_now()).
  const LogWriterStats& stats() const noexcept { return stats_; }
  /// Paths of the fault reports written so far (after stop()).
  const std::vector<std::string>& fault_reports() const noexcept { return reports_; }

 private:
  void thread_main();
  bool drain();  // true if anything was drained
  void remember(const LogRecord& r);
  void write_fault_report(const LogRecord& latched);

  void fail(const std::string& what);

  LogRing& ring_;
  RecordFile& sink_;
  LogWriterOptions options_;
  LogWriterStats stats_;
  std::vector<LogRecord> batch_;
  std::vector<LogRecord> history_;  // circular, the last fault_history records
  std::size_t history_next_ = 0;
  std::size_t history_count_ = 0;
  std::vector<std::string> reports_;
  std::atomic<bool> running_{false};
  std::thread thread_;
  double last_flush_s_ = 0.0;
};

}  // namespace softankle::runtime
