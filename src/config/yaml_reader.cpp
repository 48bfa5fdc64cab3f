#include "yaml_reader.hpp"

#include "softankle/core/input_file.hpp"

#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <system_error>
#include <utility>

namespace softankle::config {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::size_t kMaxValueChars = 80;

std::string join_key(const std::string& parent, const std::string& name) {
  if (parent.empty()) return name;
  if (name.empty()) return parent;
  return parent + "." + name;
}

std::string index_key(const std::string& parent, std::size_t i) { return parent + "[" + std::to_string(i) + "]"; }

int line_of(const YAML::Node& n) {
  if (!n.IsDefined()) return 0;
  const YAML::Mark m = n.Mark();
  return m.line >= 0 ? m.line + 1 : 0;
}

bool is_quoted(const YAML::Node& n) { return n.Tag() == "!" || n.Tag() == "tag:yaml.org,2002:str"; }

/// The value as written, short: scalars verbatim (quoted ones in quotes), collections in flow style.
std::string show(const YAML::Node& n) {
  if (!n.IsDefined()) return "";
  std::string s;
  if (n.IsNull()) {
    s = "null";
  } else if (n.IsScalar()) {
    s = is_quoted(n) ? "\"" + n.Scalar() + "\"" : n.Scalar();
    if (s.empty()) s = "\"\"";
  } else {
    YAML::Emitter e;
    e.SetMapFormat(YAML::Flow);
    e.SetSeqFormat(YAML::Flow);
    e << n;
    s = e.good() ? e.c_str() : "(unprintable)";
  }
  if (s.size() > kMaxValueChars) s = s.substr(0, kMaxValueChars - 3) + "...";
  return s;
}

/// A YAML 1.2 core-schema float or integer; NaN and infinities are parsed (and rejected later by the range).
bool parse_double(const std::string& s, double* out) {
  if (s == ".nan" || s == ".NaN" || s == ".NAN") {
    *out = kNaN;
    return true;
  }
  const char* b = s.data();
  const char* e = s.data() + s.size();
  bool negative = false;
  if (b != e && (*b == '+' || *b == '-')) {
    negative = *b == '-';
    ++b;
  }
  const std::string rest(b, e);
  if (rest == ".inf" || rest == ".Inf" || rest == ".INF") {
    *out = negative ? -std::numeric_limits<double>::infinity() : std::numeric_limits<double>::infinity();
    return true;
  }
  if (b == e || *b == '+' || *b == '-') return false;
  double v = 0.0;
  const auto [p, ec] = std::from_chars(b, e, v, std::chars_format::general);
  if (ec != std::errc() || p != e) return false;
  *out = negative ? -v : v;
  return true;
}

bool parse_integer(const std::string& s, long long* out) {
  const char* b = s.data();
  const char* e = s.data() + s.size();
  if (b != e && *b == '+') ++b;
  if (b == e || *b == '+') return false;
  const auto [p, ec] = std::from_chars(b, e, *out);
  return ec == std::errc() && p == e;
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0u : 1u)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string join_words(const std::vector<std::string>& words) {
  std::string s;
  for (const auto& w : words) {
    if (!s.empty()) s += ", ";
    s += w;
  }
  return s;
}

/// One step of a dotted key: a mapping key (name) or a sequence index.
struct Step {
  bool is_index = false;
  std::string name;
  std::size_t index = 0;
};

bool split_key(const std::string& key, std::vector<Step>* steps) {
  std::size_t i = 0;
  while (i < key.size()) {
    std::size_t j = i;
    while (j < key.size() && key[j] != '.' && key[j] != '[') ++j;
    if (j > i) steps->push_back({false, key.substr(i, j - i), 0});
    while (j < key.size() && key[j] == '[') {
      const std::size_t close = key.find(']', j);
      if (close == std::string::npos) return false;
      long long idx = 0;
      if (!parse_integer(key.substr(j + 1, close - j - 1), &idx) || idx < 0) return false;
      steps->push_back({true, "", static_cast<std::size_t>(idx)});
      j = close + 1;
    }
    if (j < key.size()) {
      if (key[j] != '.') return false;
      ++j;
    }
    i = j;
  }
  return !steps->empty();
}

std::string bounds_text(const Range& r) {
  const bool lo_inf = std::isinf(r.lo);
  const bool hi_inf = std::isinf(r.hi);
  if (lo_inf && hi_inf) return "";
  if (hi_inf) return (r.lo_open ? "> " : ">= ") + format_number(r.lo);
  if (lo_inf) return (r.hi_open ? "< " : "<= ") + format_number(r.hi);
  return std::string("in ") + (r.lo_open ? "(" : "[") + format_number(r.lo) + ", " + format_number(r.hi) +
         (r.hi_open ? ")" : "]");
}

std::string list_text(const Range& r, std::size_t n) {
  const std::string b = bounds_text(r);
  return "a list of " + std::to_string(n) + (b.empty() ? " finite numbers" : " numbers, each " + b);
}

}  // namespace

std::string format_number(double x) {
  if (std::isnan(x)) return ".nan";
  if (std::isinf(x)) return x > 0 ? ".inf" : "-.inf";
  return fmt::format("{}", x);  // shortest round trip: fixed from 1e-4 to below 1e16, else with an exponent
}

std::string format_number(double x, int significant) {
  if (!std::isfinite(x)) return format_number(x);
  const std::string text = fmt::format("{:.{}g}", x, significant);
  double rounded = 0.0;
  return parse_double(text, &rounded) ? format_number(rounded) : text;
}

bool Range::contains(double x) const noexcept {
  if (!std::isfinite(x)) return false;
  const bool above = lo_open ? lo < x : lo <= x;
  const bool below = hi_open ? x < hi : x <= hi;
  return above && below;
}

std::string Range::describe() const {
  const std::string b = bounds_text(*this);
  return b.empty() ? "a finite number" : "a number " + b;
}

// ---------------------------------------------------------------------------------------------------------------
YamlReader::YamlReader(std::string path) : file_(std::move(path)) {
  std::string text;
  InputFileError error;
  if (!read_input_file(file_, "YAML", kMaxYamlFileBytes, &text, &error)) {
    add({file_, "", error.what, error.expected, 0});
    return;
  }
  parse(text);
}

YamlReader YamlReader::from_text(const std::string& text, std::string name) {
  YamlReader r;
  r.file_ = std::move(name);
  r.parse(text);
  return r;
}

void YamlReader::parse(const std::string& text) {
  if (const std::size_t bad = invalid_utf8_offset(text); bad != std::string::npos) {
    add({file_, "", describe_invalid_utf8(text, bad), "a file of UTF-8 text", 0});
    return;
  }
  try {
    root_.reset(YAML::Load(text));
  } catch (const YAML::Exception& e) {
    const int line = e.mark.line >= 0 ? e.mark.line + 1 : 0;
    std::string where = e.mark.column >= 0 ? "YAML syntax error at column " + std::to_string(e.mark.column + 1)
                                           : "YAML syntax error";
    add({file_, "", where + ": " + e.msg, "valid YAML", line});
    return;
  } catch (const std::exception& e) {
    add({file_, "", std::string("cannot be parsed: ") + e.what(), "valid YAML", 0});
    return;
  }
  if (!root_.IsMap()) {
    add({file_, "", root_.IsNull() ? "the document is empty" : "the document is " + show(root_),
         "a mapping of keys to values at the top level", line_of(root_)});
    root_.reset();
    return;
  }
  loaded_ = true;
}

// ---- overrides --------------------------------------------------------------------------------------------------
void YamlReader::apply_overrides(const std::vector<Override>& overrides) {
  if (!loaded_) return;
  for (const Override& o : overrides) {
    const auto bad = [&](const std::string& expected) {
      add({file_, o.key, o.value, expected + " (an override)", 0});
    };
    YAML::Node value;
    try {
      value = YAML::Load(o.value);
    } catch (const YAML::Exception& e) {
      bad("a YAML value (" + e.msg + ")");
      continue;
    }
    // The steps: names and [i] indices.
    std::vector<std::pair<std::string, long>> steps;  // (name, -1) or ("", index)
    bool ok = !o.key.empty();
    std::size_t at = 0;
    while (ok && at < o.key.size()) {
      if (o.key[at] == '[') {
        const std::size_t close = o.key.find(']', at);
        const std::string digits = close == std::string::npos ? "" : o.key.substr(at + 1, close - at - 1);
        long index = -1;
        const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), index);
        ok = !digits.empty() && ec == std::errc() && end == digits.data() + digits.size() && index >= 0;
        if (ok) steps.emplace_back("", index);
        at = close == std::string::npos ? o.key.size() : close + 1;
        if (at < o.key.size() && o.key[at] == '.') ++at;
      } else {
        const std::size_t stop = o.key.find_first_of(".[", at);
        const std::string name = o.key.substr(at, stop == std::string::npos ? std::string::npos : stop - at);
        ok = !name.empty();
        steps.emplace_back(name, -1);
        at = stop == std::string::npos ? o.key.size() : (o.key[stop] == '.' ? stop + 1 : stop);
      }
    }
    if (!ok || steps.empty()) {
      bad("a dotted key path such as valve.time_constant_s[2]");
      continue;
    }
    YAML::Node cur;
    cur.reset(root_);
    std::string walked;
    for (std::size_t i = 0; ok && i < steps.size(); ++i) {
      const bool last = i + 1 == steps.size();
      const auto& [name, index] = steps[i];
      if (index < 0) {
        if (!cur.IsMap()) {
          bad("a path into the document: " + (walked.empty() ? "its top level" : walked) + " is not a mapping");
          ok = false;
        } else if (last) {
          cur[name] = value;
          overridden_.push_back(join_key(walked, name));
        } else {
          const YAML::Node& view = cur;
          if (!view[name]) {
            bad("a path into the document: " + join_key(walked, name) + " is not in it");
            ok = false;
          } else {
            YAML::Node next = cur[name];
            cur.reset(next);
          }
        }
        walked = join_key(walked, name);
      } else {
        const auto n = static_cast<std::size_t>(index);
        if (!cur.IsSequence() || n >= cur.size()) {
          bad("a path into the document: " + walked +
              (cur.IsSequence() ? " has " + std::to_string(cur.size()) + " elements" : " is not a list"));
          ok = false;
        } else if (last) {
          cur[n] = value;
          overridden_.push_back(index_key(walked, n));
        } else {
          YAML::Node next = cur[n];
          cur.reset(next);
        }
        walked = index_key(walked, n);
      }
    }
  }
}

// ---- problems ---------------------------------------------------------------------------------------------------
void YamlReader::add(Problem p) {
  if (p.file.empty()) p.file = file_;
  for (const std::string& k : overridden_) {  // a value an override set: not on any line of the file
    if (p.key == k || (p.key.size() > k.size() && p.key.compare(0, k.size(), k) == 0 &&
                       (p.key[k.size()] == '.' || p.key[k.size()] == '['))) {
      p.line = 0;
      p.expected += p.expected.empty() ? "(set by an override)" : " (set by an override)";
      break;
    }
  }
  for (const auto& q : problems_) {
    if (q.file == p.file && q.key == p.key && q.value == p.value && q.expected == p.expected) return;
  }
  problems_.push_back(std::move(p));
}

void YamlReader::record(const Node& at, const std::string& expected) {
  std::string value = show(at.yaml);
  if (value.empty()) value = "null";
  add({file_, at.key, value, expected, line_of(at.yaml)});
}

void YamlReader::record_missing(const Node& parent, const std::string& key, const std::string& expected) {
  add({file_, key, "", expected, line_of(parent.yaml)});
}

void YamlReader::problem(const Node& base, const std::string& key, const std::string& expected) {
  if (!base.ok) return;
  Node at;
  if (resolve(base, key, Mode::kQuiet, "", &at)) {
    record(at, expected);
  } else {
    std::vector<Step> steps;
    std::string full = base.key;
    if (split_key(key, &steps)) {
      for (const auto& s : steps) full = s.is_index ? index_key(full, s.index) : join_key(full, s.name);
    }
    record_missing(base, full, expected);
  }
}

void YamlReader::check_unknown_keys() {
  try {
    report_unknown_keys();
  } catch (const YAML::Exception& e) {  // defensive: yaml-cpp should not throw on a parsed document here
    add({file_, "", std::string("cannot be checked for unknown keys: ") + e.what(), "a valid YAML document", 0});
  }
}

void YamlReader::report_unknown_keys() {
  for (const auto& [path, visited] : visited_) {
    const std::vector<std::string> accepted(visited.accepted.begin(), visited.accepted.end());
    for (auto it = visited.yaml.begin(); it != visited.yaml.end(); ++it) {
      const std::string name = it->first.IsScalar() ? it->first.Scalar() : show(it->first);
      if (visited.accepted.count(name) != 0) continue;
      const std::string key = join_key(path, name);
      if (!unknown_reported_.insert(key).second) continue;
      std::string nearest;
      std::size_t best = 3;  // suggest only within two edits, and only when one key is nearest
      bool unique = false;
      for (const auto& a : accepted) {
        const std::size_t d = edit_distance(name, a);
        if (d < best) {
          best = d;
          nearest = a;
          unique = true;
        } else if (d == best) {
          unique = false;
        }
      }
      std::string expected = "a known key of " + (path.empty() ? std::string("the top level") : path) + ", one of: " +
                             join_words(accepted);
      if (unique) expected += " (did you mean " + nearest + "?)";
      add({file_, key, show(it->second), expected, line_of(it->first)});
    }
  }
}

void YamlReader::throw_if_problems() {
  check_unknown_keys();
  if (!problems_.empty()) throw Error(problems_);
}

// ---- structure --------------------------------------------------------------------------------------------------
void YamlReader::accept(const Node& mapping, const std::string& name) {
  auto [it, inserted] = visited_.try_emplace(mapping.key);
  if (inserted) {
    it->second.yaml.reset(mapping.yaml);
    std::map<std::string, int> count;
    for (auto kv = mapping.yaml.begin(); kv != mapping.yaml.end(); ++kv) {
      if (!kv->first.IsScalar()) continue;
      if (++count[kv->first.Scalar()] == 2) {
        add({file_, join_key(mapping.key, kv->first.Scalar()), show(kv->second), "each key only once in a mapping",
             line_of(kv->first)});
      }
    }
  }
  it->second.accepted.insert(name);
}

bool YamlReader::resolve(const Node& base, const std::string& key, Mode mode, const std::string& expected,
                         Node* out) {
  if (!base.ok) return false;
  if (key.empty()) {  // the base itself
    *out = base;
    return true;
  }
  std::vector<Step> steps;
  if (!split_key(key, &steps)) {
    if (mode != Mode::kQuiet) add({file_, join_key(base.key, key), "", "a well-formed key (loader bug)", 0});
    return false;
  }
  Node cur = base;
  for (std::size_t s = 0; s < steps.size(); ++s) {
    const Step& step = steps[s];
    const bool last = s + 1 == steps.size();
    const std::string what_here = last ? expected : (steps[s + 1].is_index ? "a list" : "a mapping");
    if (!step.is_index) {
      if (!cur.yaml.IsMap()) {
        if (mode != Mode::kQuiet) record(cur, "a mapping");
        return false;
      }
      accept(cur, step.name);
      const std::string child_key = join_key(cur.key, step.name);
      bool found = false;
      for (auto it = cur.yaml.begin(); it != cur.yaml.end(); ++it) {
        if (it->first.IsScalar() && it->first.Scalar() == step.name) {
          cur = Node{it->second, child_key, true};
          found = true;
          break;
        }
      }
      if (!found) {
        if (mode == Mode::kRequired) record_missing(cur, child_key, what_here);
        return false;
      }
    } else {
      if (!cur.yaml.IsSequence()) {
        if (mode != Mode::kQuiet) record(cur, "a list");
        return false;
      }
      const std::string child_key = index_key(cur.key, step.index);
      if (step.index >= cur.yaml.size()) {
        if (mode == Mode::kRequired) record_missing(cur, child_key, what_here);
        return false;
      }
      cur = Node{cur.yaml[step.index], child_key, true};
    }
  }
  *out = cur;
  return true;
}

Node YamlReader::map(const Node& base, const std::string& key) {
  Node n;
  if (!resolve(base, key, Mode::kRequired, "a mapping", &n)) return {YAML::Node(), join_key(base.key, key), false};
  if (!n.yaml.IsMap()) {
    record(n, "a mapping");
    n.ok = false;
  }
  return n;
}

std::vector<Node> YamlReader::list(const Node& base, const std::string& key, std::size_t min_size,
                                   std::size_t max_size) {
  const std::string expected = "a list of " + std::to_string(min_size) + " to " + std::to_string(max_size) + " items";
  Node n;
  std::vector<Node> out;
  if (!resolve(base, key, Mode::kRequired, expected, &n)) return out;
  if (!n.yaml.IsSequence() || n.yaml.size() < min_size || n.yaml.size() > max_size) {
    record(n, expected);
    return out;
  }
  for (std::size_t i = 0; i < n.yaml.size(); ++i) out.push_back({n.yaml[i], index_key(n.key, i), true});
  return out;
}

bool YamlReader::has(const Node& base, const std::string& key) {
  Node n;
  return resolve(base, key, Mode::kQuiet, "", &n);
}

// ---- scalars ----------------------------------------------------------------------------------------------------
bool YamlReader::scalar_number(const Node& n, const Range& range, double* out) {
  double v = kNaN;
  if (!n.yaml.IsScalar() || is_quoted(n.yaml) || !parse_double(n.yaml.Scalar(), &v) || !range.contains(v)) {
    record(n, range.describe());
    *out = kNaN;
    return false;
  }
  *out = v;
  return true;
}

double YamlReader::number(const Node& base, const std::string& key, const Range& range) {
  Node n;
  double v = kNaN;
  if (resolve(base, key, Mode::kRequired, range.describe(), &n)) scalar_number(n, range, &v);
  return v;
}

double YamlReader::number_or(const Node& base, const std::string& key, const Range& range, double fallback) {
  Node n;
  if (!resolve(base, key, Mode::kOptional, range.describe(), &n)) return base.ok ? fallback : kNaN;
  double v = kNaN;
  scalar_number(n, range, &v);
  return v;
}

namespace {
std::string integer_text(int lo, int hi) {
  return "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
}
bool read_integer(const YAML::Node& y, int lo, int hi, int* out) {
  long long v = 0;
  if (!y.IsScalar() || is_quoted(y) || !parse_integer(y.Scalar(), &v) || v < lo || v > hi) return false;
  *out = static_cast<int>(v);
  return true;
}
bool read_flag(const YAML::Node& y, bool* out) {
  if (!y.IsScalar() || is_quoted(y)) return false;
  const std::string& s = y.Scalar();
  if (s == "true" || s == "True" || s == "TRUE") {
    *out = true;
    return true;
  }
  if (s == "false" || s == "False" || s == "FALSE") {
    *out = false;
    return true;
  }
  return false;
}
std::string choice_text(const std::vector<std::string>& allowed) { return "one of: " + join_words(allowed); }
bool read_choice(const YAML::Node& y, const std::vector<std::string>& allowed, std::string* out) {
  if (!y.IsScalar()) return false;
  if (std::find(allowed.begin(), allowed.end(), y.Scalar()) == allowed.end()) return false;
  *out = y.Scalar();
  return true;
}
}  // namespace

int YamlReader::integer(const Node& base, const std::string& key, int lo, int hi) {
  Node n;
  int v = 0;
  const std::string expected = integer_text(lo, hi);
  if (resolve(base, key, Mode::kRequired, expected, &n) && !read_integer(n.yaml, lo, hi, &v)) {
    record(n, expected);
    v = 0;
  }
  return v;
}

int YamlReader::integer_or(const Node& base, const std::string& key, int lo, int hi, int fallback) {
  Node n;
  const std::string expected = integer_text(lo, hi);
  if (!resolve(base, key, Mode::kOptional, expected, &n)) return base.ok ? fallback : 0;
  int v = 0;
  if (!read_integer(n.yaml, lo, hi, &v)) {
    record(n, expected);
    v = 0;
  }
  return v;
}

bool YamlReader::flag(const Node& base, const std::string& key) {
  Node n;
  bool v = false;
  if (resolve(base, key, Mode::kRequired, "true or false", &n) && !read_flag(n.yaml, &v)) {
    record(n, "true or false");
    v = false;
  }
  return v;
}

bool YamlReader::flag_or(const Node& base, const std::string& key, bool fallback) {
  Node n;
  if (!resolve(base, key, Mode::kOptional, "true or false", &n)) return base.ok ? fallback : false;
  bool v = false;
  if (!read_flag(n.yaml, &v)) {
    record(n, "true or false");
    v = false;
  }
  return v;
}

std::string YamlReader::choice(const Node& base, const std::string& key, const std::vector<std::string>& allowed) {
  Node n;
  std::string v;
  const std::string expected = choice_text(allowed);
  if (resolve(base, key, Mode::kRequired, expected, &n) && !read_choice(n.yaml, allowed, &v)) record(n, expected);
  return v;
}

std::string YamlReader::choice_or(const Node& base, const std::string& key, const std::vector<std::string>& allowed,
                                  const std::string& fallback) {
  Node n;
  const std::string expected = choice_text(allowed);
  if (!resolve(base, key, Mode::kOptional, expected, &n)) return base.ok ? fallback : "";
  std::string v;
  if (!read_choice(n.yaml, allowed, &v)) record(n, expected);
  return v;
}

std::string YamlReader::text(const Node& base, const std::string& key) {
  Node n;
  const std::string expected = "a non-empty string";
  if (!resolve(base, key, Mode::kRequired, expected, &n)) return "";
  if (!n.yaml.IsScalar() || n.yaml.Scalar().empty()) {
    record(n, expected);
    return "";
  }
  return n.yaml.Scalar();
}

std::string YamlReader::yaml_text(const Node& base, const std::string& key) {
  Node n;
  if (!resolve(base, key, Mode::kRequired, "a value", &n)) return "";
  YAML::Emitter e;
  e.SetMapFormat(YAML::Flow);
  e.SetSeqFormat(YAML::Flow);
  e << n.yaml;
  return e.good() ? std::string(e.c_str()) : std::string();
}

// ---- fixed-size -------------------------------------------------------------------------------------------------
void YamlReader::read_numbers(const Node& base, const std::string& key, const Range& range, std::size_t n,
                              double* out) {
  std::fill(out, out + n, kNaN);
  const std::string expected = list_text(range, n);
  Node seq;
  if (!resolve(base, key, Mode::kRequired, expected, &seq)) return;
  if (!seq.yaml.IsSequence() || seq.yaml.size() != n) {
    record(seq, expected);
    return;
  }
  for (std::size_t i = 0; i < n; ++i) scalar_number({seq.yaml[i], index_key(seq.key, i), true}, range, &out[i]);
}

Vec2 YamlReader::vec2(const Node& base, const std::string& key, const Range& range) {
  std::array<double, 2> a = numbers<2>(base, key, range);
  return {a[0], a[1]};
}

Vec3 YamlReader::vec3(const Node& base, const std::string& key, const Range& range) {
  std::array<double, 3> a = numbers<3>(base, key, range);
  return {a[0], a[1], a[2]};
}

void YamlReader::check_increasing(const Node& base, const std::string& key, const double* v, std::size_t n) {
  for (std::size_t i = 1; i < n; ++i) {
    if (std::isfinite(v[i - 1]) && std::isfinite(v[i]) && !(v[i - 1] < v[i])) {
      Node seq;
      if (!resolve(base, key, Mode::kQuiet, "", &seq)) return;
      record({seq.yaml[i], index_key(seq.key, i), true},
             "a strictly increasing list: a number greater than " + index_key(seq.key, i - 1) + " = " +
                 format_number(v[i - 1]));
    }
  }
}

Mat3 YamlReader::spd_matrix(const Node& base, const std::string& key, const Range& element_range) {
  Mat3 m = Mat3::Constant(kNaN);
  const std::string shape = "a symmetric positive definite 3x3 matrix written as 3 lists of 3 numbers, each " +
                            bounds_text(element_range);
  Node rows;
  if (!resolve(base, key, Mode::kRequired, shape, &rows)) return m;
  bool shape_ok = rows.yaml.IsSequence() && rows.yaml.size() == 3;
  for (std::size_t i = 0; shape_ok && i < 3; ++i) {
    shape_ok = rows.yaml[i].IsSequence() && rows.yaml[i].size() == 3;
  }
  if (!shape_ok) {
    record(rows, shape);
    return m;
  }
  bool all_ok = true;
  for (std::size_t i = 0; i < 3; ++i) {
    const Node row{rows.yaml[i], index_key(rows.key, i), true};
    for (std::size_t j = 0; j < 3; ++j) {
      double v = kNaN;
      all_ok = scalar_number({row.yaml[j], index_key(row.key, j), true}, element_range, &v) && all_ok;
      m(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = v;
    }
  }
  if (!all_ok) return m;
  const double tol = 1e-12 * m.cwiseAbs().maxCoeff();
  for (Eigen::Index i = 0; i < 3; ++i) {
    for (Eigen::Index j = i + 1; j < 3; ++j) {
      if (!(std::abs(m(i, j) - m(j, i)) <= tol)) {
        record(rows, "a symmetric matrix: element [" + std::to_string(i) + "][" + std::to_string(j) + "] = " +
                         format_number(m(i, j)) + " differs from [" + std::to_string(j) + "][" + std::to_string(i) +
                         "] = " + format_number(m(j, i)));
        return Mat3::Constant(kNaN);
      }
    }
  }
  const Mat3 sym = 0.5 * (m + m.transpose());
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(sym, Eigen::EigenvaluesOnly);
  const double smallest = eig.eigenvalues().minCoeff();
  if (eig.info() != Eigen::Success || !(smallest > 0.0)) {
    record(rows, "a positive definite matrix (its smallest eigenvalue is " + format_number(smallest, 6) + ")");
    return Mat3::Constant(kNaN);
  }
  return sym;
}

}  // namespace softankle::config
