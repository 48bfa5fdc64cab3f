// Sampled trajectories as CSV (docs/trajectories.md): the reader, which reports every problem of a file at once,
// and the writer.
#include "softankle/control/trajectory.hpp"

#include "softankle/core/input_file.hpp"
#include "trajectory_checks.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <utility>

namespace softankle::control {

using detail::deg;
using detail::num;

namespace {

constexpr const char* kColumns[3] = {"t_s", "theta_deg", "phi_deg"};

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split_cells(std::string_view line) {
  std::vector<std::string_view> cells;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      cells.push_back(trim(line.substr(start)));
      break;
    }
    cells.push_back(trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
  return cells;
}

enum class ParseResult { kOk, kNotANumber, kNotFinite };

ParseResult parse_number(std::string_view s, double* out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return ParseResult::kNotANumber;
  double v = 0.0;
  const auto res = std::from_chars(s.data(), s.data() + s.size(), v, std::chars_format::general);
  if (res.ec == std::errc::result_out_of_range) return ParseResult::kNotFinite;
  if (res.ec != std::errc() || res.ptr != s.data() + s.size()) return ParseResult::kNotANumber;
  if (!std::isfinite(v)) return ParseResult::kNotFinite;
  *out = v;
  return ParseResult::kOk;
}

constexpr std::size_t kMaxStoredProblems = 200;  // problems kept from one file (the rest counted)

struct CsvRow {
  int line = 0;
  bool ok = false;
  std::size_t data_index = 0;  // position among the data rows (adjacent rows differ by 1)
  double t = 0.0;              // [s]
  double q_deg[2] = {0.0, 0.0};
  std::string text[3];         // the three cells as written
};

class CsvProblems {
 public:
  explicit CsvProblems(std::string file) : file_(std::move(file)) {}
  void add(int row, std::string column, std::string value, std::string issue, std::string expected) {
    ++count_;
    if (list_.size() < kMaxStoredProblems)  // the rest are counted
      list_.push_back({file_, std::move(column), std::move(value), std::move(expected), row, std::move(issue)});
  }
  bool empty() const { return count_ == 0; }
  [[noreturn]] void raise() {
    if (count_ > list_.size())
      list_.push_back({file_, "", "", "", 0, fmt::format("{} further problem(s) not listed", count_ - list_.size())});
    throw Error(std::move(list_));
  }
  void throw_if_any() {
    if (!empty()) raise();
  }

 private:
  std::string file_;
  std::vector<Problem> list_;
  std::size_t count_ = 0;
};

}  // namespace

Trajectory Trajectory::from_csv(const std::string& path, const model::RangeOfMotion& rom,
                                const CsvOptions& options) {
  std::string text;
  InputFileError error;
  if (!read_input_file(path, "CSV", kMaxCsvFileBytes, &text, &error)) {
    throw Error(Problem{path, "", "", error.expected, 0, error.what});
  }
  return from_csv_text(text, path, rom, options);
}

Trajectory Trajectory::from_csv_text(std::string_view text, std::string_view name, const model::RangeOfMotion& rom,
                                     const CsvOptions& options) {
  detail::check_params(options);
  const std::string file(name);
  CsvProblems pr(file);
  if (const std::size_t bad = invalid_utf8_offset(text); bad != std::string_view::npos) {
    throw Error(Problem{file, "", "", "a file of UTF-8 text", 0, describe_invalid_utf8(text, bad)});
  }
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 byte order mark

  // --- lines: blank lines and lines starting with '#' are skipped; rows are 1-based line numbers
  std::vector<std::pair<int, std::string_view>> lines;
  {
    int number = 0;
    std::size_t start = 0;
    while (start < text.size()) {
      std::size_t end = text.find('\n', start);
      if (end == std::string_view::npos) end = text.size();
      ++number;
      const std::string_view line = trim(text.substr(start, end - start));
      if (!line.empty() && line.front() != '#') lines.emplace_back(number, line);
      start = end + 1;
    }
  }
  if (lines.empty()) {
    pr.add(0, "", "", "the file is empty", "a header t_s,theta_deg,phi_deg followed by at least 2 data rows");
    pr.raise();
  }

  // --- header: names the columns; t_s, theta_deg and phi_deg exactly once each, any order, others ignored
  const auto [header_line, header_text] = lines.front();
  const std::vector<std::string_view> header = split_cells(header_text);
  int col[3] = {-1, -1, -1};
  {
    double dummy = 0.0;
    if (parse_number(header.front(), &dummy) != ParseResult::kNotANumber) {
      pr.add(header_line, "", std::string(header_text), "missing header: the first line is data",
             "a first line naming the columns t_s,theta_deg,phi_deg");
      pr.raise();
    }
    for (std::size_t c = 0; c < header.size(); ++c) {
      for (int k = 0; k < 3; ++k) {
        if (header[c] != kColumns[k]) continue;
        if (col[k] >= 0) {
          pr.add(header_line, kColumns[k], "", fmt::format("column named twice (cells {} and {})", col[k] + 1, c + 1),
                 "each of t_s, theta_deg, phi_deg exactly once");
        } else {
          col[k] = static_cast<int>(c);
        }
      }
    }
    for (int k = 0; k < 3; ++k) {
      if (col[k] >= 0) continue;
      std::string hint;
      const std::string_view stem = std::string_view(kColumns[k]).substr(0, std::string_view(kColumns[k]).find('_'));
      for (std::string_view h : header) {
        if (h.substr(0, stem.size()) == stem) hint = fmt::format(" (found '{}': times in s, angles in deg)", h);
      }
      pr.add(header_line, kColumns[k], "", "missing column" + hint,
             "a header naming t_s, theta_deg and phi_deg (other columns are ignored)");
    }
    pr.throw_if_any();
  }

  // --- data rows: parse, then range of motion per row
  const Vec2 lo = rom.lower() + Vec2::Constant(options.rom_margin_rad);
  const Vec2 hi = rom.upper() - Vec2::Constant(options.rom_margin_rad);
  const char* lo_name[2] = {"eversion", "dorsiflexion"};
  const char* hi_name[2] = {"inversion", "plantarflexion"};
  std::vector<CsvRow> rows;
  rows.reserve(lines.size() - 1);
  for (std::size_t li = 1; li < lines.size(); ++li) {
    const auto [line_no, line] = lines[li];
    CsvRow row;
    row.line = line_no;
    row.data_index = li - 1;
    const std::vector<std::string_view> cells = split_cells(line);
    if (cells.size() != header.size()) {
      pr.add(line_no, "", std::string(line), fmt::format("{} cell(s), the header has {}", cells.size(), header.size()),
             fmt::format("{} comma-separated cells, as in the header", header.size()));
      rows.push_back(row);
      continue;
    }
    bool ok = true;
    double v[3] = {0.0, 0.0, 0.0};
    for (int k = 0; k < 3; ++k) {
      const std::string_view cell = cells[static_cast<std::size_t>(col[k])];
      row.text[k] = std::string(cell);
      const ParseResult res = parse_number(cell, &v[k]);
      if (res != ParseResult::kOk) {
        ok = false;
        pr.add(line_no, kColumns[k], "'" + row.text[k] + "'",
               res == ParseResult::kNotFinite ? "not a finite number" : "not a number",
               k == 0 ? "a finite decimal number [s]" : "a finite decimal number [deg]");
      }
    }
    if (ok) {
      row.ok = true;
      row.t = v[0];
      row.q_deg[0] = v[1];
      row.q_deg[1] = v[2];
      for (int a = 0; a < 2; ++a) {
        const double x = deg2rad(row.q_deg[a]);
        if (!(lo[a] <= x && x <= hi[a]))
          pr.add(line_no, kColumns[a + 1], row.text[a + 1], "outside the range of motion",
                 fmt::format("[{}, {}] deg ({} {} deg to {} {} deg, margin {} deg)", deg(lo[a]), deg(hi[a]),
                             lo_name[a], deg(a == 0 ? rom.eversion_rad : rom.dorsiflexion_rad), hi_name[a],
                             deg(a == 0 ? rom.inversion_rad : rom.plantarflexion_rad), deg(options.rom_margin_rad)));
      }
    }
    rows.push_back(row);
  }
  std::size_t n_ok = 0;
  for (const CsvRow& r : rows) n_ok += r.ok ? 1 : 0;
  if (n_ok < 2) {
    pr.add(0, "", fmt::format("{} valid data row(s)", n_ok), "too few data rows", "at least 2 data rows");
    pr.raise();
  }

  // --- time: strictly increasing, uniform within tolerance of the median step, rate within [min, max]
  auto adjacent = [&](std::size_t i) {  // rows i - 1 and i both valid and consecutive data rows
    return i > 0 && rows[i].ok && rows[i - 1].ok && rows[i].data_index == rows[i - 1].data_index + 1;
  };
  std::vector<double> steps;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    if (!adjacent(i)) continue;
    const double dt = rows[i].t - rows[i - 1].t;
    if (dt > 0.0) {
      steps.push_back(dt);
    } else {
      pr.add(rows[i].line, "t_s", rows[i].text[0],
             fmt::format("time not strictly increasing (line {} has t_s = {})", rows[i - 1].line,
                         rows[i - 1].text[0]),
             fmt::format("a time > {} s", rows[i - 1].text[0]));
    }
  }
  double dt_nom = 0.0;
  if (!steps.empty()) {
    std::vector<double> sorted = steps;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    dt_nom = sorted[sorted.size() / 2];
    const double rate = 1.0 / dt_nom;
    if (!(options.min_rate_hz <= rate && rate <= options.max_rate_hz))
      pr.add(0, "t_s", fmt::format("{} Hz (median time step {} s)", num(rate), num(dt_nom)),
             "sample rate out of range",
             fmt::format("[{}, {}] Hz", num(options.min_rate_hz), num(options.max_rate_hz)));
    const double tol = options.rate_tolerance * dt_nom + 1e-12;
    for (std::size_t i = 1; i < rows.size(); ++i) {
      if (!adjacent(i)) continue;
      const double dt = rows[i].t - rows[i - 1].t;
      if (dt > 0.0 && !(std::abs(dt - dt_nom) <= tol))
        pr.add(rows[i].line, "t_s", rows[i].text[0],
               fmt::format("irregular rate: time step {} s from line {} differs from the file's {} s by more than "
                           "{} %",
                           num(dt), rows[i - 1].line, num(dt_nom), num(100.0 * options.rate_tolerance)),
               fmt::format("a time step in [{}, {}] s", num(dt_nom - tol), num(dt_nom + tol)));
    }
  }

  // --- continuity: no jump beyond max speed x dt, second differences within the acceleration limit
  const double vmax_deg = rad2deg(options.max_speed_rad_s);
  const double amax_deg = rad2deg(options.max_acceleration_rad_s2);
  std::vector<char> jump(rows.size() * 2, 0);
  for (std::size_t i = 1; i < rows.size(); ++i) {
    if (!adjacent(i)) continue;
    const double dt = rows[i].t - rows[i - 1].t;
    if (!(dt > 0.0)) continue;
    for (int a = 0; a < 2; ++a) {
      const double d = rows[i].q_deg[a] - rows[i - 1].q_deg[a];
      const double limit = vmax_deg * dt;
      if (!(std::abs(d) <= limit * (1.0 + 1e-9))) {
        jump[2 * i + static_cast<std::size_t>(a)] = 1;
        pr.add(rows[i].line, kColumns[a + 1], rows[i].text[a + 1],
               fmt::format("jump of {} deg from line {} ({} deg) in {} s ({} deg/s)", num(d), rows[i - 1].line,
                           rows[i - 1].text[a + 1], num(dt), num(d / dt)),
               fmt::format("a change of at most {} deg (max speed {} deg/s x dt)", num(limit), num(vmax_deg)));
      }
    }
  }
  for (std::size_t i = 1; i + 1 < rows.size(); ++i) {
    if (!adjacent(i) || !adjacent(i + 1)) continue;
    const double dt1 = rows[i].t - rows[i - 1].t;
    const double dt2 = rows[i + 1].t - rows[i].t;
    if (!(dt1 > 0.0 && dt2 > 0.0)) continue;
    for (int a = 0; a < 2; ++a) {
      const std::size_t ua = static_cast<std::size_t>(a);
      if (jump[2 * i + ua] || jump[2 * (i + 1) + ua]) continue;  // already reported as a jump
      const double v1 = (rows[i].q_deg[a] - rows[i - 1].q_deg[a]) / dt1;
      const double v2 = (rows[i + 1].q_deg[a] - rows[i].q_deg[a]) / dt2;
      const double acc = 2.0 * (v2 - v1) / (dt1 + dt2);
      if (!(std::abs(acc) <= amax_deg * (1.0 + 1e-9)))
        pr.add(rows[i].line, kColumns[a + 1], rows[i].text[a + 1],
               fmt::format("acceleration {} deg/s^2 (second difference of lines {}-{})", num(acc), rows[i - 1].line,
                           rows[i + 1].line),
               fmt::format("|acceleration| <= {} deg/s^2", num(amax_deg)));
    }
  }
  pr.throw_if_any();

  std::vector<double> t;
  std::vector<Vec2> q;
  t.reserve(rows.size());
  q.reserve(rows.size());
  for (const CsvRow& r : rows) {
    t.push_back(r.t);
    q.emplace_back(deg2rad(r.q_deg[0]), deg2rad(r.q_deg[1]));
  }
  return sampled(std::move(t), std::move(q), options.interpolation, file);
}

std::string to_csv_text(const Trajectory& trajectory, double rate_hz) {
  const double d = trajectory.duration_s();
  if (!(rate_hz > 0.0 && std::isfinite(rate_hz)) || !(d * rate_hz <= 1e8))
    throw Error(Problem{"", "rate_hz", num(rate_hz), "a rate > 0 Hz giving at most 1e8 samples", 0, "not a usable sample rate"});
  const auto n = static_cast<std::int64_t>(std::floor(d * rate_hz + 1e-9));
  std::string out = "t_s,theta_deg,phi_deg\n";
  out.reserve(out.size() + static_cast<std::size_t>(n + 1) * 40);
  for (std::int64_t k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) / rate_hz;
    const Vec2 q = trajectory.evaluate(t).q;
    out += fmt::format("{},{},{}\n", t, rad2deg(q[0]), rad2deg(q[1]));
  }
  return out;
}

void write_csv(const Trajectory& trajectory, const std::string& path, double rate_hz) {
  const std::string text = to_csv_text(trajectory, rate_hz);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(Problem{path, "", "", "a writable path", 0, "cannot open the file for writing"});
  out << text;
  out.close();
  if (!out) throw Error(Problem{path, "", "", "a writable path", 0, "write error"});
}

}  // namespace softankle::control
