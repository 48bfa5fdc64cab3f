// Study files (docs/studies.md).
#include <algorithm>
#include <cmath>
#include <filesystem>

#include "softankle/config/loader.hpp"
#include "softankle/config/overrides.hpp"
#include "softankle/config/study.hpp"
#include "softankle/core/error.hpp"
#include "softankle/core/input_file.hpp"
#include "softankle/control/factory.hpp"
#include "yaml_reader.hpp"

namespace softankle::config {

namespace fs = std::filesystem;

std::size_t StudySpec::task_count() const noexcept {
  std::size_t n = scenarios.size() * controllers.size() * seeds.size();
  for (const auto& a : grid) {
    if (!a.linked) n *= a.values.size();
  }
  if (sample_method != "none") n *= static_cast<std::size_t>(sample_count);
  return n;
}

std::string default_scenario_dir() { return (fs::path(default_config_dir()).parent_path() / "scenarios").string(); }

std::string default_study_dir() { return (fs::path(default_config_dir()).parent_path() / "studies").string(); }

namespace {

constexpr int kMaxTasks = 10000000;

bool known_document(const std::string& key) {
  const auto& docs = override_documents();
  const std::size_t dot = key.find('.');
  return dot != std::string::npos && dot + 1 < key.size() &&
         std::find(docs.begin(), docs.end(), key.substr(0, dot)) != docs.end();
}

std::string override_key(YamlReader& r, const Node& n) {
  const std::string key = r.text(n, "key");
  if (!key.empty() && !known_document(key)) {
    r.problem(n, "key", "an override key <document>.<path>, the document one of scenario, robot, truth, subjects, "
                        "controller (e.g. truth.mass_scale)");
  }
  return key;
}

std::string repeated(double v, int repeat) {
  const std::string one = format_number(v);
  if (repeat <= 1) return one;
  std::string s = "[";
  for (int i = 0; i < repeat; ++i) {
    if (i > 0) s.append(", ");
    s.append(one);
  }
  return s + "]";
}

std::string resolve_scenario(const std::string& study_file, const std::string& name) {
  std::error_code ec;
  if (name.find('/') == std::string::npos && name.find(".yaml") == std::string::npos) {
    return (fs::path(default_scenario_dir()) / (name + ".yaml")).string();
  }
  if (fs::path(name).is_absolute()) return name;
  const fs::path rel = fs::path(study_file).parent_path() / name;
  return fs::exists(rel, ec) ? rel.string() : name;
}

SampledParameter read_sampled(YamlReader& r, const Node& n) {
  SampledParameter p;
  p.key = override_key(r, n);
  p.from = r.number(n, "from", closed(-1e9, 1e9));
  p.to = r.number(n, "to", closed(-1e9, 1e9));
  p.log_scale = r.choice_or(n, "scale", {"uniform", "log"}, "uniform") == "log";
  p.repeat = r.integer_or(n, "repeat", 1, 16, 1);
  if (r.has(n, "unit")) p.unit = r.text(n, "unit");
  if (r.has(n, "source")) p.source = r.text(n, "source");
  if (!(p.to > p.from)) {
    r.problem(n, "to", "a number greater than from");
  } else if (p.log_scale && !(p.from > 0.0)) {
    r.problem(n, "from", "a number above 0 (scale: log draws in log(value))");
  }
  return p;
}

/// `sample.uncertainty`: "shipped" is config/uncertainty.yaml; a path is taken from the study file's folder.
std::string resolve_uncertainty(const std::string& study_file, const std::string& name) {
  if (name == "shipped") return default_uncertainty_file();
  if (fs::path(name).is_absolute()) return name;
  return (fs::path(study_file).parent_path() / name).string();
}

}  // namespace

double SampledParameter::at(double u) const noexcept {
  if (log_scale) return std::exp(std::log(from) + u * (std::log(to) - std::log(from)));
  return from + u * (to - from);
}

std::string SampledParameter::text(double v) const { return repeated(v, repeat); }

std::string default_uncertainty_file() { return config_path("uncertainty.yaml"); }

std::vector<SampledParameter> load_uncertainty(const std::string& path) {
  YamlReader r(path);
  if (!r.loaded()) r.throw_if_problems();
  std::vector<SampledParameter> out;
  for (const Node& n : r.list(r.root(), "parameters", 1, 50)) {
    SampledParameter p = read_sampled(r, n);
    if (p.source.empty()) r.problem(n, "source", "the range's source (a datasheet, the literature, physics)");
    for (const auto& q : out) {
      if (!p.key.empty() && q.key == p.key) r.problem(n, "key", "a key not already listed");
    }
    out.push_back(std::move(p));
  }
  r.throw_if_problems();
  return out;
}

StudySpec load_study(const std::string& path) {
  YamlReader r(path);
  StudySpec s;
  s.file = path;
  if (!r.loaded()) r.throw_if_problems();
  {
    std::string text;
    InputFileError error;
    if (read_input_file(path, "YAML", kMaxYamlFileBytes, &text, &error)) s.text = text;
  }
  const Node root = r.root();
  s.name = r.text(root, "name");
  s.description = r.has(root, "description") ? r.text(root, "description") : "";
  for (const Node& n : r.list(root, "scenarios", 1, 1000)) {
    const std::string name = r.text(n, "");
    if (name.empty()) continue;
    s.scenarios.push_back(resolve_scenario(path, name));
    std::error_code ec;
    if (!fs::is_regular_file(s.scenarios.back(), ec)) {
      r.problem(n, "", "a scenario file, or the name of a shipped one (scenarios/<name>.yaml)");
    }
  }
  const auto names = control::controller_names();
  for (const Node& n : r.list(root, "controllers", 1, 100)) {
    s.controllers.push_back(r.choice(n, "", names));
  }
  // seeds: a list, or {from, count}
  Node seeds;
  if (r.has(root, "seeds.from")) {
    const int from = r.integer(root, "seeds.from", 0, 2147483647);
    const int count = r.integer(root, "seeds.count", 1, 100000);
    for (int i = 0; i < count && from + static_cast<long long>(i) <= 2147483647LL; ++i) {
      s.seeds.push_back(static_cast<std::uint64_t>(from) + static_cast<std::uint64_t>(i));
    }
  } else {
    for (const Node& n : r.list(root, "seeds", 1, 100000)) {
      s.seeds.push_back(static_cast<std::uint64_t>(r.integer(n, "", 0, 2147483647)));
    }
  }
  if (r.has(root, "grid")) {
    for (const Node& n : r.list(root, "grid", 1, 20)) {
      if (r.has(n, "keys")) {  // keys that vary together: values[i] is a list of one value per key
        const std::vector<Node> keys = r.list(n, "keys", 2, 10);
        std::vector<StudyAxis> linked(keys.size());
        for (std::size_t k = 0; k < keys.size(); ++k) {
          linked[k].key = r.text(keys[k], "");
          linked[k].linked = k > 0;
          if (!linked[k].key.empty() && !known_document(linked[k].key)) {
            r.problem(keys[k], "", "an override key <document>.<path>, the document one of scenario, robot, truth, "
                                   "subjects, controller (e.g. truth.mass_scale)");
          }
          for (const auto& b : s.grid) {
            if (b.key == linked[k].key) r.problem(keys[k], "", "a key not already on the grid");
          }
        }
        for (const Node& v : r.list(n, "values", 1, 10000)) {
          const std::vector<Node> one = r.list(v, "", keys.size(), keys.size());
          for (std::size_t k = 0; k < one.size() && k < linked.size(); ++k) {
            linked[k].values.push_back(r.yaml_text(one[k], ""));
          }
        }
        for (auto& a : linked) s.grid.push_back(std::move(a));
        continue;
      }
      StudyAxis a;
      a.key = override_key(r, n);
      if (r.has(n, "values")) {
        for (const Node& v : r.list(n, "values", 1, 10000)) a.values.push_back(r.yaml_text(v, ""));
      } else {
        const double from = r.number(n, "range.from", closed(-1e9, 1e9));
        const double to = r.number(n, "range.to", closed(-1e9, 1e9));
        const int count = r.integer(n, "range.count", 2, 10000);
        const int repeat = r.integer_or(n, "range.repeat", 1, 16, 1);
        for (int i = 0; i < count; ++i) {
          const double v = from + (to - from) * static_cast<double>(i) / static_cast<double>(count - 1);
          a.values.push_back(repeated(v, repeat));
        }
      }
      for (const auto& b : s.grid) {
        if (b.key == a.key) r.problem(n, "key", "a key not already on the grid");
      }
      s.grid.push_back(std::move(a));
    }
  }
  if (r.has(root, "sample")) {
    s.sample_method = r.choice(root, "sample.method", {"random", "latin-hypercube", "sobol"});
    s.sample_count = r.integer(root, "sample.count", 1, 1000000);
    s.sample_seed = static_cast<std::uint64_t>(r.integer_or(root, "sample.seed", 0, 2147483647, 1));
    if (r.has(root, "sample.uncertainty")) {
      const Node at = r.map(root, "sample");
      s.uncertainty_file = resolve_uncertainty(path, r.text(root, "sample.uncertainty"));
      try {
        s.sampled = load_uncertainty(s.uncertainty_file);
        // The study's definition (kept with its results, compared on a resume and a collect) holds the ranges too.
        std::string text;
        InputFileError error;
        if (read_input_file(s.uncertainty_file, "YAML", kMaxYamlFileBytes, &text, &error)) {
          s.text += "\n# --- sample.uncertainty: " + fs::path(s.uncertainty_file).filename().string() + "\n" + text;
        }
      } catch (const Error& e) {
        r.problem(at, "uncertainty", "shipped (config/uncertainty.yaml) or an uncertainty file that loads: " +
                                         join_messages(e.problems(), 5));
      }
    }
    const std::size_t given = s.sampled.size();
    const std::vector<Node> listed = r.has(root, "sample.parameters") || !r.has(root, "sample.uncertainty")
                                         ? r.list(root, "sample.parameters", 1, 50)
                                         : std::vector<Node>{};
    for (const Node& n : listed) {
      SampledParameter p = read_sampled(r, n);
      for (const auto& a : s.grid) {
        if (a.key == p.key) r.problem(n, "key", "a key that is not also on the grid");
      }
      for (std::size_t q = 0; q < given; ++q) {
        if (s.sampled[q].key == p.key) r.problem(n, "key", "a key that sample.uncertainty does not already draw");
      }
      s.sampled.push_back(std::move(p));
    }
    for (std::size_t q = 0; q < given; ++q) {
      for (const auto& a : s.grid) {
        if (a.key == s.sampled[q].key) {
          r.problem(r.map(root, "sample"), "uncertainty", "ranges of keys not also on the grid (" + a.key + " is)");
        }
      }
    }
  }
  if (r.has(root, "metrics")) {
    for (const Node& n : r.list(root, "metrics", 1, 100)) s.metrics.push_back(r.text(n, ""));
  }
  s.keep_logs = r.flag_or(root, "logs", false);
  if (r.problem_count() == 0 && s.task_count() > static_cast<std::size_t>(kMaxTasks)) {
    r.problem(root, "", "a study of at most 10000000 tasks (it has " + std::to_string(s.task_count()) + ")");
  }
  r.throw_if_problems();
  return s;
}

}  // namespace softankle::config
