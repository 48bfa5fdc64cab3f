#include "softankle/runtime/record.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "softankle/core/error.hpp"
#include "softankle/core/input_file.hpp"
#include "softankle/core/types.hpp"
#include "softankle/runtime/hardware_interface.hpp"
#include "softankle/runtime/supervisor.hpp"

namespace softankle::runtime {

// ---- sinks ------------------------------------------------------------------------------------------------------

MemorySink::MemorySink(std::size_t capacity) { rows_.reserve(capacity); }

void MemorySink::record(const LogRecord& r) noexcept {
  if (rows_.size() < rows_.capacity()) {
    rows_.push_back(r);  // within the reserved capacity: no allocation
  } else {
    ++dropped_;
  }
}

TeeSink::TeeSink(RecordSink* a, RecordSink* b, RecordSink* c, RecordSink* d) noexcept : sinks_{a, b, c, d} {}

void TeeSink::record(const LogRecord& r) noexcept {
  for (RecordSink* s : sinks_) {
    if (s != nullptr) s->record(r);
  }
}

bool TeeSink::healthy() const noexcept {
  for (const RecordSink* s : sinks_) {
    if (s != nullptr && !s->healthy()) return false;
  }
  return true;
}

std::span<const LogRecord> controlled_rows(std::span<const LogRecord> rows) noexcept {
  std::size_t n = 0;
  while (n < rows.size() && controlled(rows[n])) ++n;
  return rows.first(n);
}

// ---- CSV --------------------------------------------------------------------------------------------------------

namespace {
const char* hw_name(std::uint8_t s) {
  return s <= static_cast<std::uint8_t>(HardwareState::kFaulted) ? to_string(static_cast<HardwareState>(s))
                                                                  : "unknown";
}
const char* safety_name(std::uint8_t s) {
  return s <= static_cast<std::uint8_t>(SafetyState::kVented) ? to_string(static_cast<SafetyState>(s)) : "unknown";
}

// A CSV line built in a fixed buffer, every number in printf's %.Nf digits.
class Line {
 public:
  /// printf's %.Nf digits. Fast path: s = v 10^N (10^N exact, one rounding) rounded to an integer and printed as one.
  /// Below 2^31 the product is within 2.4e-7 of the exact v 10^N, so when s is more than 1e-6 from a half the
  /// integer is the one printf rounds to; otherwise (or for larger values) std::to_chars.
  void fixed(double v, int precision) {
    static constexpr double kPow10[] = {1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6};
    const double s = v * kPow10[precision];
    if (!(std::abs(s) < 2147483648.0)) {  // large, or not finite
      put(v, std::chars_format::fixed, precision);
      return;
    }
    // Nearest integer; near a half (where the product's rounding could decide the digit) std::to_chars decides.
    const auto n0 = static_cast<std::int64_t>(s >= 0.0 ? s + 0.5 : s - 0.5);
    if (!(std::abs(std::abs(s - static_cast<double>(n0)) - 0.5) > 1e-6)) {
      put(v, std::chars_format::fixed, precision);
      return;
    }
    if (n0 < 0 || (n0 == 0 && std::signbit(s))) *p_++ = '-';
    auto n = static_cast<std::uint64_t>(n0 < 0 ? -n0 : n0);
    char digits[24];
    int k = 0;
    do {
      digits[k++] = static_cast<char>('0' + n % 10);
      n /= 10;
    } while (n != 0 || k <= precision);
    for (int i = k - 1; i >= 0; --i) {
      *p_++ = digits[i];
      if (i == precision && precision > 0) *p_++ = '.';
    }
    *p_++ = ',';
  }
  template <typename Int>
  void integer(Int v) {
    p_ = std::to_chars(p_, end_, v).ptr;
    *p_++ = ',';
  }
  void text(const char* s) {
    for (; *s != '\0' && p_ < end_ - 2; ++s) *p_++ = *s;
    *p_++ = ',';
  }
  void empty(int n) {
    for (int i = 0; i < n; ++i) *p_++ = ',';
  }
  /// The fault text (commas, quotes and line breaks made spaces) and the newline.
  void finish(const std::array<char, 64>& fault) {
    for (char c : fault) {
      if (c == '\0') break;
      *p_++ = (c == ',' || c == '\n' || c == '\r' || c == '"') ? ' ' : c;
    }
    *p_++ = '\n';
  }
  void append_to(std::string* out) const { out->append(buf_.data(), static_cast<std::size_t>(p_ - buf_.data())); }

 private:
  void put(double v, std::chars_format fmt, int precision) {
    p_ = std::to_chars(p_, end_, v, fmt, precision).ptr;
    *p_++ = ',';
  }
  std::array<char, 4096> buf_{};
  char* p_ = buf_.data();
  char* end_ = buf_.data() + buf_.size() - 80;  // room for the fault text and the newline
};

template <std::size_t N>
void fixed_all(Line& l, const std::array<double, N>& a, double scale, int precision) {
  for (double v : a) l.fixed(v * scale, precision);
}
constexpr double kDeg = 180.0 / kPi;
}  // namespace

std::string log_csv_header() {
  return "cycle,t_s,sample_t_s,period_ms,latency_us,hw_state,safety_state,vent,loop_flags,ctrl_flags,clip_flags,"
         "lost_cycles,overruns,theta_deg,phi_deg,theta_d_deg,phi_d_deg,x1_mm,x2_mm,x3_mm,x1_d_mm,x2_d_mm,x3_d_mm,"
         "p1_bar,p2_bar,p3_bar,u1_ctrl_V,u2_ctrl_V,u3_ctrl_V,u1_V,u2_V,u3_V,p1_cmd_bar,p2_cmd_bar,p3_cmd_bar,"
         "F1_cmd_N,F2_cmd_N,F3_cmd_N,s_theta_rad_s,s_phi_rad_s,tau_theta_Nm,tau_phi_Nm,tau_ach_theta_Nm,"
         "tau_ach_phi_Nm,tau_d_hat_theta_Nm,tau_d_hat_phi_Nm,beta_hat_theta,beta_hat_phi,"
         "theta_true_deg,phi_true_deg,p1_true_bar,p2_true_bar,p3_true_bar,F1_N,F2_N,F3_N,"
         "tau_human_theta_Nm,tau_human_phi_Nm,tau_vol_theta_Nm,tau_vol_phi_Nm,tau_ext_theta_Nm,tau_ext_phi_Nm,f_ext_N,"
         "fault";
}

void append_log_csv_line(const LogRecord& r, std::string* out) {
  Line l;
  l.integer(r.cycle);
  l.fixed(r.t_s, 6);
  l.fixed(r.sample_t_s, 6);
  l.fixed(r.period_s * 1e3, 6);
  l.fixed(r.latency_s * 1e6, 3);
  l.text(hw_name(r.hw_state));
  l.text(safety_name(r.safety_state));
  l.integer(static_cast<unsigned>(r.vent));
  l.integer(r.loop_flags);
  l.integer(r.ctrl_flags);
  l.integer(r.clip_flags);
  l.integer(r.lost_cycles);
  l.integer(r.overruns);
  fixed_all(l, r.q, kDeg, 5);
  fixed_all(l, r.q_d, kDeg, 5);
  fixed_all(l, r.x, 1e3, 4);
  fixed_all(l, r.x_d, 1e3, 4);
  fixed_all(l, r.p, 1e-5, 5);
  fixed_all(l, r.u_ctrl, 1.0, 5);
  fixed_all(l, r.u, 1.0, 5);
  fixed_all(l, r.p_cmd, 1e-5, 5);
  fixed_all(l, r.f_cmd, 1.0, 3);
  fixed_all(l, r.s, 1.0, 6);
  fixed_all(l, r.tau, 1.0, 6);
  fixed_all(l, r.tau_achieved, 1.0, 6);
  fixed_all(l, r.tau_d_hat, 1.0, 6);
  fixed_all(l, r.beta_hat, 1.0, 6);
  if (r.has_truth != 0) {
    fixed_all(l, r.q_true, kDeg, 5);
    fixed_all(l, r.p_true, 1e-5, 5);
    fixed_all(l, r.f_true, 1.0, 3);
    fixed_all(l, r.tau_human, 1.0, 6);
    fixed_all(l, r.tau_voluntary, 1.0, 6);
    fixed_all(l, r.tau_ext, 1.0, 6);
    l.fixed(r.f_ext, 4);
  } else {
    l.empty(15);
  }
  l.finish(r.fault);
  l.append_to(out);
}

std::string log_csv_line(const LogRecord& r) {
  std::string s;
  append_log_csv_line(r, &s);
  s.pop_back();
  return s;
}

namespace {
bool write_all(int fd, const char* data, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, data, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    data += w;
    n -= static_cast<std::size_t>(w);
  }
  return true;
}
}  // namespace

bool write_records_csv(const std::string& path, std::span<const LogRecord> records, std::string* error) {
  auto fail = [&](const char* what) {
    if (error != nullptr) *error = std::string(what) + " " + path + ": " + std::strerror(errno);
    return false;
  };
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return fail("cannot create");
  std::string buf = log_csv_header();
  buf += '\n';
  buf.reserve(1 << 20);
  bool ok = true;
  for (const LogRecord& r : records) {
    append_log_csv_line(r, &buf);
    if (buf.size() >= (1u << 20) - 4096) {
      ok = write_all(fd, buf.data(), buf.size());
      buf.clear();
      if (!ok) break;
    }
  }
  if (ok) ok = write_all(fd, buf.data(), buf.size());
  if (!ok) {
    const int e = errno;
    ::close(fd);
    errno = e;
    return fail("cannot write");
  }
  if (::fsync(fd) != 0) {
    const int e = errno;
    ::close(fd);
    errno = e;
    return fail("cannot write");
  }
  if (::close(fd) != 0) return fail("cannot write");
  return true;
}

std::vector<std::vector<double>> read_log_columns(const std::string& path, const std::vector<std::string>& names) {
  // A regular file only, read without blocking (a FIFO or a device is refused before a byte is read).
  std::string text;
  InputFileError error;
  if (!read_input_file(path, "CSV", kMaxLogFileBytes, &text, &error)) {
    throw Error(Problem{path, "", error.what, error.expected, 0, "cannot read the log"});
  }
  std::istringstream in(std::move(text));
  std::string line;
  if (!std::getline(in, line)) throw Error(Problem{path, "", "", "", 1, "the log has no header"});
  std::vector<std::string> header;
  {
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) header.push_back(cell);
  }
  std::vector<std::size_t> idx;
  for (const std::string& n : names) {
    const auto it = std::find(header.begin(), header.end(), n);
    if (it == header.end()) throw Error(Problem{path, n, "", "a column of the log", 1, "missing column"});
    idx.push_back(static_cast<std::size_t>(it - header.begin()));
  }
  std::vector<std::vector<double>> cols(names.size());
  std::vector<std::string> cells;
  while (std::getline(in, line)) {
    cells.clear();
    std::size_t start = 0;
    for (;;) {
      const std::size_t c = line.find(',', start);
      cells.push_back(line.substr(start, c == std::string::npos ? std::string::npos : c - start));
      if (c == std::string::npos) break;
      start = c + 1;
    }
    if (cells.size() != header.size()) continue;  // a last line cut by a crash
    bool ok = true;
    std::vector<double> row(names.size());
    for (std::size_t k = 0; k < idx.size() && ok; ++k) {
      char* end = nullptr;
      row[k] = std::strtod(cells[idx[k]].c_str(), &end);
      ok = end != cells[idx[k]].c_str();
    }
    if (!ok) continue;
    for (std::size_t k = 0; k < idx.size(); ++k) cols[k].push_back(row[k]);
  }
  return cols;
}

}  // namespace softankle::runtime
