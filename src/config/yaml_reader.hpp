#pragma once
// Internal (not installed): a small validating reader over yaml-cpp, shared by every configuration loader.
//
// It never throws while reading. Each getter walks from a Node along a dotted key ("valve.time_constant_s",
// "subjects[2].weight_kg"; "" = the node itself), checks the type and the accepted range, and on any trouble records a Problem (file,
// line, full dotted key, the value as written, what is accepted) and returns a placeholder (NaN for numbers, 0, false,
// "") that must not be used. Every key a getter asks for is remembered per mapping, so that at the end every key
// nobody asked for is reported as unknown (with the accepted keys and the nearest one). throw_if_problems() then
// throws Error with every problem of the file at once.
//
// Typical use:
//   YamlReader r(path);
//   const Node body = r.map(r.root(), "body");
//   p.mass_kg = r.number(body, "mass_kg", left_open(0.0, 100.0));
//   r.throw_if_problems();
#include <yaml-cpp/yaml.h>

#include <array>
#include <cstddef>
#include <limits>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "softankle/config/loader.hpp"
#include "softankle/config/overrides.hpp"
#include "softankle/core/types.hpp"

namespace softankle::config {

/// An interval of accepted numbers, each end open or closed (infinite ends allowed). NaN and +-infinity are
/// never accepted.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false;
  bool hi_open = false;
  /// True for a finite x inside the interval; false for NaN (comparisons written so that NaN fails them).
  bool contains(double x) const noexcept;
  /// "a number in [0, 0.3)", "a number > 0", "a number >= 0", "a finite number".
  std::string describe() const;
};
inline Range closed(double lo, double hi) { return {lo, hi, false, false}; }      ///< [lo, hi]
inline Range open(double lo, double hi) { return {lo, hi, true, true}; }          ///< (lo, hi)
inline Range left_open(double lo, double hi) { return {lo, hi, true, false}; }    ///< (lo, hi]
inline Range right_open(double lo, double hi) { return {lo, hi, false, true}; }   ///< [lo, hi)
inline Range positive() { return {0.0, std::numeric_limits<double>::infinity(), true, false}; }  ///< > 0
inline Range non_negative() { return {0.0, std::numeric_limits<double>::infinity(), false, false}; }  ///< >= 0
inline Range any_finite() { return {}; }

/// A YAML node and the full dotted key that reached it ("" for the document root).
struct Node {
  YAML::Node yaml;
  std::string key;
  bool ok = true;  ///< false when it could not be reached (already reported): getters on it stay quiet

  Node() = default;
  Node(YAML::Node y, std::string k, bool reached = true) : yaml(std::move(y)), key(std::move(k)), ok(reached) {}
  Node(const Node&) = default;
  // YAML::Node's own assignment writes through to the node it refers to (it would edit the document): rebind.
  Node& operator=(const Node& other) {
    if (this != &other) {
      yaml.reset(other.yaml);
      key = other.key;
      ok = other.ok;
    }
    return *this;
  }
};

/// Shortest decimal text that reads back as the same double, fmt's "{}" ("0.1", "1e-05", "1500"); NaN and the
/// infinities in YAML's spelling (".nan", ".inf", "-.inf").
std::string format_number(double x);
/// A computed value to `significant` digits, without trailing zeros ("-1" for -0.9999999999999998 at 6).
std::string format_number(double x, int significant);

class YamlReader {
 public:
  /// Reads and parses the file. A missing or unreadable file, a YAML syntax error (with its line) or a document
  /// that is not a mapping becomes a Problem; the getters are then quiet and return placeholders.
  explicit YamlReader(std::string path);
  /// Parses text as if it were the file `name` (for loaders of embedded text and for tests).
  static YamlReader from_text(const std::string& text, std::string name);

  /// Sets the values of `overrides` (document-local keys, config/overrides.hpp) in the parsed document, before any
  /// getter runs: each key a dotted path through mappings, "[i]" for an element of a list. Every step but the last
  /// must exist; the last may be a key the file leaves out (an unknown one is then reported as in a file). A bad path
  /// or a value that is not YAML is a problem naming the override.
  void apply_overrides(const std::vector<Override>& overrides);

  const std::string& file() const { return file_; }
  /// False when the file could not be read or parsed.
  bool loaded() const { return loaded_; }
  /// The document's top-level mapping.
  Node root() const { return {root_, "", loaded_}; }

  // ---- structure
  /// A required mapping.
  Node map(const Node& base, const std::string& key);
  /// A required sequence with min_size..max_size elements; the elements keep their keys ("subjects[0]", ...).
  std::vector<Node> list(const Node& base, const std::string& key, std::size_t min_size, std::size_t max_size);
  /// Whether an optional key is present (and marks it as accepted). Reports nothing.
  bool has(const Node& base, const std::string& key);

  // ---- scalars (required: a missing key is a problem)
  double number(const Node& base, const std::string& key, const Range& range);
  double number(const Node& base, const std::string& key, double lo, double hi) {
    return number(base, key, closed(lo, hi));
  }
  int integer(const Node& base, const std::string& key, int lo, int hi);
  bool flag(const Node& base, const std::string& key);
  /// One of the allowed words, exactly as written there.
  std::string choice(const Node& base, const std::string& key, const std::vector<std::string>& allowed);
  /// Any non-empty string.
  std::string text(const Node& base, const std::string& key);

  // ---- optional scalars: only for keys documented as optional; the fallback is used when the key is absent (a
  // present but invalid value is still a problem).
  double number_or(const Node& base, const std::string& key, const Range& range, double fallback);
  int integer_or(const Node& base, const std::string& key, int lo, int hi, int fallback);
  bool flag_or(const Node& base, const std::string& key, bool fallback);
  std::string choice_or(const Node& base, const std::string& key, const std::vector<std::string>& allowed,
                        const std::string& fallback);

  // ---- fixed-size lists of numbers, each element in range (problems name the element: "key[1]")
  template <std::size_t N>
  std::array<double, N> numbers(const Node& base, const std::string& key, const Range& range) {
    std::array<double, N> out{};
    read_numbers(base, key, range, N, out.data());
    return out;
  }
  Vec2 vec2(const Node& base, const std::string& key, const Range& range);
  Vec3 vec3(const Node& base, const std::string& key, const Range& range);
  /// Like numbers<N>, and strictly increasing.
  template <std::size_t N>
  std::array<double, N> increasing(const Node& base, const std::string& key, const Range& range) {
    std::array<double, N> out = numbers<N>(base, key, range);
    check_increasing(base, key, out.data(), N);
    return out;
  }
  /// A 3x3 nested list, each element in range, symmetric (to 1e-12 of its largest element) and positive definite.
  Mat3 spd_matrix(const Node& base, const std::string& key, const Range& element_range);

  /// The value at base + key as YAML text in flow style ("1.5", "[6, 6]", "{a: 1}"), for handing on as an override;
  /// "" (and a problem) when it is missing.
  std::string yaml_text(const Node& base, const std::string& key);

  // ---- problems
  /// Records a problem about the value at base + key (file, line and value are filled in from the document).
  /// For cross-checks between keys: the value is the one at key, `expected` says what it must be.
  void problem(const Node& base, const std::string& key, const std::string& expected);
  /// Records a problem as given (file filled in if empty). Identical problems are kept once.
  void add(Problem p);
  const std::vector<Problem>& problems() const { return problems_; }
  std::size_t problem_count() const { return problems_.size(); }
  /// Reports every key of every mapping visited so far that no getter asked for (once per key).
  void check_unknown_keys();
  /// check_unknown_keys(), then throws Error with every problem if there is any.
  void throw_if_problems();

 private:
  YamlReader() = default;
  void parse(const std::string& text);
  enum class Mode { kRequired, kOptional, kQuiet };
  /// Walks base along key. Returns false when a step is missing or of the wrong kind. kRequired reports a missing
  /// last step with `expected`; kOptional reports only steps of the wrong kind; kQuiet reports nothing.
  bool resolve(const Node& base, const std::string& key, Mode mode, const std::string& expected, Node* out);
  /// Marks a mapping as visited (checks it once for duplicate keys) and `name` as accepted in it.
  void accept(const Node& mapping, const std::string& name);
  bool scalar_number(const Node& n, const Range& range, double* out);
  void read_numbers(const Node& base, const std::string& key, const Range& range, std::size_t n, double* out);
  void check_increasing(const Node& base, const std::string& key, const double* v, std::size_t n);
  void record(const Node& at, const std::string& expected);
  void record_missing(const Node& parent, const std::string& key, const std::string& expected);
  void report_unknown_keys();

  struct Visited {
    YAML::Node yaml;
    std::set<std::string> accepted;
  };
  std::string file_;
  bool loaded_ = false;
  YAML::Node root_;
  std::vector<Problem> problems_;
  std::map<std::string, Visited> visited_;  ///< by the mapping's dotted key
  std::set<std::string> unknown_reported_;
  std::vector<std::string> overridden_;  ///< keys set by apply_overrides (their problems have no line in the file)
};

}  // namespace softankle::config
