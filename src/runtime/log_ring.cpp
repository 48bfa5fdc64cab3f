#include "softankle/runtime/log_ring.hpp"

#include <fcntl.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "softankle/core/types.hpp"
#include "softankle/runtime/hardware_interface.hpp"
#include "softankle/runtime/supervisor.hpp"

namespace softankle::runtime {

// ---- ring -------------------------------------------------------------------------------------------------------

namespace {
std::size_t round_up_pow2(std::size_t n) {
  std::size_t c = 2;
  while (c < n) c <<= 1;
  return c;
}
}  // namespace

LogRing::LogRing(std::size_t capacity) : buf_(round_up_pow2(capacity)), mask_(buf_.size() - 1) {}

bool LogRing::push(const LogRecord& r) noexcept {
  const std::uint64_t head = head_.load(std::memory_order_relaxed);
  const std::uint64_t tail = tail_.load(std::memory_order_acquire);
  if (head - tail >= buf_.size()) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  buf_[static_cast<std::size_t>(head) & mask_] = r;
  head_.store(head + 1, std::memory_order_release);
  pushed_.fetch_add(1, std::memory_order_relaxed);
  return true;
}

std::size_t LogRing::pop(LogRecord* out, std::size_t max) noexcept {
  const std::uint64_t tail = tail_.load(std::memory_order_relaxed);
  const std::uint64_t head = head_.load(std::memory_order_acquire);
  const auto n = static_cast<std::size_t>(std::min<std::uint64_t>(head - tail, max));
  for (std::size_t i = 0; i < n; ++i) out[i] = buf_[static_cast<std::size_t>(tail + i) & mask_];
  tail_.store(tail + n, std::memory_order_release);
  return n;
}

std::size_t LogRing::size() const noexcept {
  const std::uint64_t head = head_.load(std::memory_order_acquire);
  const std::uint64_t tail = tail_.load(std::memory_order_acquire);
  return static_cast<std::size_t>(head - tail);
}

// ---- ring sink --------------------------------------------------------------------------------------------------

void RingSink::record(const LogRecord& r) noexcept {
  if (wait_) {  // simulated time: wait for the writer rather than drop
    for (int i = 0; i < 100000 && ring_.size() >= ring_.capacity() && !ring_.failed(); ++i) {
      const timespec ts{0, 100'000};
      nanosleep(&ts, nullptr);
    }
  }
  ring_.push(r);
}

// ---- CSV file ---------------------------------------------------------------------------------------------------

namespace {
const char* hw_name(std::uint8_t s) {
  return s <= static_cast<std::uint8_t>(HardwareState::kFaulted) ? to_string(static_cast<HardwareState>(s))
                                                                  : "unknown";
}
const char* safety_name(std::uint8_t s) {
  return s <= static_cast<std::uint8_t>(SafetyState::kVented) ? to_string(static_cast<SafetyState>(s)) : "unknown";
}
std::string fault_text(const LogRecord& r) {
  const auto len = static_cast<std::size_t>(std::find(r.fault.begin(), r.fault.end(), '\0') - r.fault.begin());
  return std::string(r.fault.data(), len);
}
bool write_all(int fd, const char* data, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, data, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    if (w == 0) {
      errno = ENOSPC;
      return false;
    }
    data += w;
    n -= static_cast<std::size_t>(w);
  }
  return true;
}
}  // namespace

CsvRecordFile::CsvRecordFile(const std::string& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) throw std::runtime_error("cannot create " + path + ": " + std::strerror(errno));
  const std::string header = log_csv_header() + "\n";
  if (!write_all(fd_, header.data(), header.size()) || ::fdatasync(fd_) != 0) {
    const std::string err = std::strerror(errno);
    ::close(fd_);
    fd_ = -1;
    throw std::runtime_error("cannot write " + path + ": " + err);
  }
  buf_.reserve(1 << 16);
}

CsvRecordFile::~CsvRecordFile() {
  if (fd_ >= 0) {
    ::fdatasync(fd_);
    ::close(fd_);
  }
}

bool CsvRecordFile::write(const LogRecord* records, std::size_t n) {
  buf_.clear();
  for (std::size_t i = 0; i < n; ++i) append_log_csv_line(records[i], &buf_);
  if (write_all(fd_, buf_.data(), buf_.size())) return true;
  error_ = "cannot write " + path_ + ": " + std::strerror(errno);
  return false;
}

bool CsvRecordFile::flush() {
  if (::fdatasync(fd_) == 0) return true;
  error_ = "cannot sync " + path_ + ": " + std::strerror(errno);
  return false;
}

int CsvLog::column(const std::string& name) const {
  const auto it = std::find(columns.begin(), columns.end(), name);
  return it == columns.end() ? -1 : static_cast<int>(it - columns.begin());
}

CsvLog read_log_csv(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("cannot read " + path);
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string text = ss.str();
  CsvLog log;
  std::size_t pos = 0;
  bool header = true;
  while (pos < text.size()) {
    const std::size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) {  // unterminated last line: cut by a kill in the middle of a write
      ++log.incomplete_lines;
      break;
    }
    const std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    std::vector<std::string> cells;
    std::size_t a = 0;
    while (true) {
      const std::size_t c = line.find(',', a);
      cells.push_back(line.substr(a, c == std::string::npos ? std::string::npos : c - a));
      if (c == std::string::npos) break;
      a = c + 1;
    }
    if (header) {
      log.columns = cells;
      header = false;
      continue;
    }
    if (cells.size() != log.columns.size()) {
      ++log.incomplete_lines;
      continue;
    }
    std::vector<double> row(cells.size());
    for (std::size_t i = 0; i < cells.size(); ++i) {
      char* end = nullptr;
      const double v = std::strtod(cells[i].c_str(), &end);
      row[i] = (end != cells[i].c_str() && *end == '\0') ? v : std::nan("");
    }
    log.rows.push_back(std::move(row));
    log.text.push_back(std::move(cells));
  }
  return log;
}

// ---- writer -----------------------------------------------------------------------------------------------------

namespace {
double steady_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

LogWriter::LogWriter(LogRing& ring, RecordFile& sink, const LogWriterOptions& options)
    : ring_(ring), sink_(sink), options_(options), batch_(256), history_(std::max<std::size_t>(1, options.fault_history)) {}

LogWriter::~LogWriter() { stop(); }

void LogWriter::start() {
  if (running_.exchange(true)) return;
  last_flush_s_ = steady_s();
  thread_ = std::thread([this] { thread_main(); });
}

void LogWriter::stop() {
  if (running_.exchange(false) && thread_.joinable()) thread_.join();
  drain_now();
}

void LogWriter::fail(const std::string& what) {
  ++stats_.sink_errors;
  if (stats_.first_error.empty()) stats_.first_error = what;
  ring_.set_failed();
}

void LogWriter::drain_now() {
  while (drain()) {
  }
  if (sink_.flush()) {
    ++stats_.flushes;
  } else {
    fail(sink_.error());
  }
}

void LogWriter::thread_main() {
  const auto poll = std::chrono::duration<double>(std::max(1e-4, options_.poll_interval_s));
  while (running_.load(std::memory_order_acquire)) {
    while (drain()) {
    }
    const double now = steady_s();
    if (now - last_flush_s_ >= options_.flush_interval_s) {
      if (sink_.flush()) {
        ++stats_.flushes;
      } else {
        fail(sink_.error());
      }
      last_flush_s_ = now;
    }
    std::this_thread::sleep_for(poll);
  }
}

bool LogWriter::drain() {
  const std::size_t n = ring_.pop(batch_.data(), batch_.size());
  if (n == 0) return false;
  // Into the file first, so that a fault report never holds a cycle the log does not.
  if (sink_.write(batch_.data(), n)) {
    stats_.written += n;
  } else {
    stats_.lost += n;
    fail(sink_.error());
  }
  for (std::size_t i = 0; i < n; ++i) {
    remember(batch_[i]);
    if ((batch_[i].loop_flags & kLoopFlagFaultLatched) != 0) write_fault_report(batch_[i]);
  }
  return true;
}

void LogWriter::remember(const LogRecord& r) {
  history_[history_next_] = r;
  history_next_ = (history_next_ + 1) % history_.size();
  history_count_ = std::min(history_count_ + 1, history_.size());
}

void LogWriter::write_fault_report(const LogRecord& latched) {
  if (options_.fault_dir.empty()) return;
  namespace fs = std::filesystem;
  const std::uint64_t k = stats_.fault_reports + 1;
  const std::string stem = k == 1 ? "fault_report" : "fault_report_" + std::to_string(k);
  const std::string csv = (fs::path(options_.fault_dir) / (stem + ".csv")).string();
  const std::string json = (fs::path(options_.fault_dir) / (stem + ".json")).string();
  std::vector<LogRecord> rows;
  rows.reserve(history_count_);
  const std::size_t first = (history_next_ + history_.size() - history_count_) % history_.size();
  for (std::size_t i = 0; i < history_count_; ++i) rows.push_back(history_[(first + i) % history_.size()]);
  std::uint64_t missing = 0;  // cycles the ring dropped inside the window
  if (!rows.empty()) missing = rows.back().cycle - rows.front().cycle + 1 - rows.size();
  std::string csv_error;
  const bool ok_csv = write_records_csv(csv, rows, &csv_error);
  nlohmann::json j;
  j["fault"] = fault_text(latched);
  j["rule"] = fault_text(latched).substr(0, fault_text(latched).find(' '));
  j["detected_t_s"] = latched.fault_t_s;
  j["detected_cycle"] = latched.fault_cycle;
  j["vented_t_s"] = latched.t_s;
  j["vented_cycle"] = latched.cycle;
  j["hardware_state"] = hw_name(latched.hw_state);
  j["safety_state"] = safety_name(latched.safety_state);
  j["cycles_in_report"] = rows.size();
  j["cycles_missing_in_window"] = missing;
  j["window_s"] = rows.empty() ? nlohmann::json::array() : nlohmann::json::array({rows.front().t_s, rows.back().t_s});
  j["overruns"] = latched.overruns;
  j["lost_cycles"] = latched.lost_cycles;
  j["last"] = {{"theta_deg", rad2deg(latched.q[0])},       {"phi_deg", rad2deg(latched.q[1])},
               {"theta_d_deg", rad2deg(latched.q_d[0])},   {"phi_d_deg", rad2deg(latched.q_d[1])},
               {"pressures_bar", {pa2bar(latched.p[0]), pa2bar(latched.p[1]), pa2bar(latched.p[2])}},
               {"u_ctrl_V", {latched.u_ctrl[0], latched.u_ctrl[1], latched.u_ctrl[2]}},
               {"u_V", {latched.u[0], latched.u[1], latched.u[2]}},
               {"ctrl_flags", latched.ctrl_flags},
               {"loop_flags", latched.loop_flags}};
  j["csv"] = csv;
  const std::string text = j.dump(2) + "\n";
  const int fd = ::open(json.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  const bool ok_json = fd >= 0 && write_all(fd, text.data(), text.size()) && ::fsync(fd) == 0;
  const std::string json_error = std::string("cannot write ") + json + ": " + std::strerror(errno);
  if (fd >= 0) ::close(fd);
  if (!ok_csv || !ok_json) {
    fail(!ok_csv ? csv_error : json_error);
    return;
  }
  ++stats_.fault_reports;
  reports_.push_back(json);
}

}  // namespace softankle::runtime
