#include "softankle/experiment/study.hpp"

#include <SQLiteCpp/SQLiteCpp.h>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>

#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/core/random.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/experiment/reproduce.hpp"
#include "softankle/experiment/simulate.hpp"

namespace softankle::experiment {

namespace fs = std::filesystem;

namespace {

std::string number_text(double v) { return fmt::format("{}", v); }  // the shortest text that reads back the same

std::string repeated(double v, int repeat) {
  if (repeat <= 1) return number_text(v);
  std::string s = "[";
  for (int i = 0; i < repeat; ++i) {
    if (i > 0) s.append(", ");
    s.append(number_text(v));
  }
  return s + "]";
}

/// The samples' values, sample-major: values[j][p] for sample j and parameter p.
std::vector<std::vector<std::string>> draw_samples(const config::StudySpec& spec) {
  std::vector<std::vector<std::string>> out;
  if (spec.sample_method == "none") return {{}};
  const auto n = static_cast<std::size_t>(spec.sample_count);
  const std::size_t k = spec.sampled.size();
  Rng rng(spec.sample_seed);
  std::vector<std::vector<double>> u(n, std::vector<double>(k));
  if (spec.sample_method == "random") {
    for (std::size_t j = 0; j < n; ++j) {
      for (std::size_t p = 0; p < k; ++p) u[j][p] = rng.uniform();
    }
  } else {  // latin-hypercube: per parameter, one sample in each of n strata, the strata shuffled
    for (std::size_t p = 0; p < k; ++p) {
      std::vector<std::size_t> perm(n);
      std::iota(perm.begin(), perm.end(), std::size_t{0});
      for (std::size_t i = n; i > 1; --i) std::swap(perm[i - 1], perm[rng.next_u64() % i]);
      for (std::size_t j = 0; j < n; ++j) {
        u[j][p] = (static_cast<double>(perm[j]) + rng.uniform()) / static_cast<double>(n);
      }
    }
  }
  out.resize(n);
  for (std::size_t j = 0; j < n; ++j) {
    for (std::size_t p = 0; p < k; ++p) {
      const auto& s = spec.sampled[p];
      out[j].push_back(repeated(s.from + (s.to - s.from) * u[j][p], s.repeat));
    }
  }
  return out;
}

/// A task's metric columns: name -> value ("angle_rmsd_deg[1]", "samples").
std::vector<std::pair<std::string, double>> metric_columns(const TrackingMetrics& m) {
  std::vector<std::pair<std::string, double>> c;
  const auto put = [&](const char* name, const auto& a) {
    for (std::size_t i = 0; i < a.size(); ++i) c.emplace_back(fmt::format("{}[{}]", name, i), a[i]);
  };
  put("actuator_me_mm", m.actuator_me_mm);
  put("actuator_ae_mm", m.actuator_ae_mm);
  put("actuator_rmsd_mm", m.actuator_rmsd_mm);
  put("angle_me_deg", m.angle_me_deg);
  put("angle_ae_deg", m.angle_ae_deg);
  put("angle_rmsd_deg", m.angle_rmsd_deg);
  c.emplace_back("samples", static_cast<double>(m.samples));
  return c;
}

bool kept(const config::StudySpec& spec, const std::string& column) {
  if (spec.metrics.empty()) return true;
  const std::string base = column.substr(0, column.find('['));
  return std::find(spec.metrics.begin(), spec.metrics.end(), base) != spec.metrics.end();
}

std::string csv_cell(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char ch : s) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

}  // namespace

const std::vector<std::string>& study_metric_names() {
  static const std::vector<std::string> kNames{"actuator_me_mm", "actuator_ae_mm", "actuator_rmsd_mm", "angle_me_deg",
                                               "angle_ae_deg",   "angle_rmsd_deg", "samples"};
  return kNames;
}

std::vector<std::string> study_parameter_keys(const config::StudySpec& spec) {
  std::vector<std::string> keys;
  for (const auto& a : spec.grid) keys.push_back(a.key);
  for (const auto& s : spec.sampled) keys.push_back(s.key);
  return keys;
}

std::vector<StudyTask> expand_study(const config::StudySpec& spec) {
  const auto samples = draw_samples(spec);
  std::size_t combos = 1;
  for (const auto& a : spec.grid) combos *= a.values.size();
  std::vector<StudyTask> tasks;
  tasks.reserve(spec.task_count());
  for (const auto& sc : spec.scenarios) {
    for (const auto& ctrl : spec.controllers) {
      for (std::size_t c = 0; c < combos; ++c) {
        config::Overrides grid;
        std::size_t rest = c;  // mixed radix, the last axis fastest
        std::vector<std::size_t> pick(spec.grid.size());
        for (std::size_t a = spec.grid.size(); a-- > 0;) {
          pick[a] = rest % spec.grid[a].values.size();
          rest /= spec.grid[a].values.size();
        }
        for (std::size_t a = 0; a < spec.grid.size(); ++a) grid.push_back({spec.grid[a].key, spec.grid[a].values[pick[a]]});
        for (const auto& sample : samples) {
          config::Overrides o = grid;
          for (std::size_t p = 0; p < sample.size(); ++p) o.push_back({spec.sampled[p].key, sample[p]});
          for (const auto seed : spec.seeds) tasks.push_back({tasks.size(), sc, ctrl, seed, o});
        }
      }
    }
  }
  return tasks;
}

StudyOutcome run_study(const config::StudySpec& spec, const StudyOptions& options, const StudyProgress& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& m : spec.metrics) {
    const auto& names = study_metric_names();
    if (std::find(names.begin(), names.end(), m) == names.end()) {
      throw Error(Problem{spec.file, "metrics", m, "one of actuator_me_mm, actuator_ae_mm, actuator_rmsd_mm, "
                                                   "angle_me_deg, angle_ae_deg, angle_rmsd_deg, samples"});
    }
  }
  const std::vector<StudyTask> tasks = expand_study(spec);
  std::size_t first = 0, last = tasks.size();
  if (options.range) {
    first = std::min(options.range->first, tasks.size());
    last = std::min(options.range->second, tasks.size());
  }
  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec) throw Error(Problem{options.out_dir, "--out", options.out_dir, "a folder that can be made", 0, ec.message()});
  StudyOutcome out;
  out.tasks = tasks.size();
  out.database = (fs::path(options.out_dir) / "study.db").string();
  out.results_csv = (fs::path(options.out_dir) / "results.csv").string();

  std::unique_ptr<SQLite::Database> db;
  std::set<std::size_t> done;
  try {
    db = std::make_unique<SQLite::Database>(out.database, SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE);
    db->setBusyTimeout(10000);
    db->exec("PRAGMA journal_mode = WAL");
    db->exec("PRAGMA synchronous = FULL");
    db->exec("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)");
    db->exec("CREATE TABLE IF NOT EXISTS task (task INTEGER PRIMARY KEY, status TEXT NOT NULL, error TEXT NOT NULL, "
             "completed INTEGER NOT NULL, supervisor_state TEXT NOT NULL, supervisor_rule TEXT NOT NULL, "
             "metrics TEXT NOT NULL, wall_s REAL NOT NULL)");
    SQLite::Statement def(*db, "SELECT value FROM meta WHERE key = 'definition'");
    if (def.executeStep()) {
      if (def.getColumn(0).getString() != spec.text) {
        if (!options.overwrite) {
          throw Error(Problem{options.out_dir, "--out", options.out_dir,
                              "a new folder, or the folder of this same study (to go on with it); --overwrite replaces "
                              "it",
                              0, "it holds the results of another study (another study file, or this one changed)"});
        }
        db->exec("DELETE FROM task");
        db->exec("DELETE FROM meta");
      }
    }
    def.reset();
    SQLite::Statement put(*db, "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)");
    put.bind(1, "definition");
    put.bind(2, spec.text);
    put.exec();
    put.reset();
    put.bind(1, "name");
    put.bind(2, spec.name);
    put.exec();
    SQLite::Statement q(*db, "SELECT task FROM task");
    while (q.executeStep()) done.insert(static_cast<std::size_t>(q.getColumn(0).getInt64()));
  } catch (const SQLite::Exception& e) {
    throw Error(Problem{out.database, "", "", "", 0, std::string("cannot be used as the study's database: ") + e.what()});
  }

  std::vector<std::size_t> pending;
  for (std::size_t i = first; i < last; ++i) {
    if (done.count(i) == 0) pending.push_back(i);
  }
  out.skipped = (last - first) - pending.size();
  std::mutex mu;
  std::size_t finished = out.skipped, failed_now = 0;
  if (progress) progress(finished, last - first, 0);
  std::string write_error;
  parallel_for(pending.size(), options.jobs, [&](std::size_t k) {
    const StudyTask& t = tasks[pending[k]];
    const auto start = std::chrono::steady_clock::now();
    SimulateRequest req;
    req.scenario_path = t.scenario;
    req.controller = t.controller;
    req.has_seed_override = true;
    req.seed_override = t.seed;
    req.keep_records = false;
    req.overrides = t.overrides;
    std::string status = "done", error, state, rule;
    bool completed = false;
    nlohmann::json metrics = nlohmann::json::object();
    try {
      const SimulateOutcome r = simulate(req, config::default_controller_maker(t.overrides));
      completed = r.completed();
      state = r.supervisor.state;
      rule = r.supervisor.rule;
      for (const auto& [name, v] : metric_columns(r.metrics)) metrics[name] = v;
    } catch (const std::exception& e) {
      status = "failed";
      error = e.what();
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::lock_guard<std::mutex> lock(mu);
    try {
      SQLite::Statement ins(*db, "INSERT OR REPLACE INTO task (task, status, error, completed, supervisor_state, "
                                 "supervisor_rule, metrics, wall_s) VALUES (?, ?, ?, ?, ?, ?, ?, ?)");
      ins.bind(1, static_cast<std::int64_t>(t.index));
      ins.bind(2, status);
      ins.bind(3, error);
      ins.bind(4, completed ? 1 : 0);
      ins.bind(5, state);
      ins.bind(6, rule);
      ins.bind(7, metrics.dump());
      ins.bind(8, wall);
      ins.exec();
    } catch (const SQLite::Exception& e) {
      if (write_error.empty()) write_error = e.what();
    }
    ++finished;
    ++out.ran;
    if (status == "failed") ++failed_now;
    if (progress) progress(finished, last - first, failed_now);
  });
  if (!write_error.empty()) {
    throw Error(Problem{out.database, "", "", "", 0, "a finished task could not be recorded: " + write_error});
  }

  // The table: every task in the database, by index.
  const std::vector<std::string> keys = study_parameter_keys(spec);
  std::vector<std::string> metric_names;
  for (const auto& [name, v] : metric_columns(TrackingMetrics{})) {
    if (kept(spec, name)) metric_names.push_back(name);
  }
  std::string csv = "task,scenario,controller,seed";
  for (const auto& k : keys) {
    csv.push_back(',');
    csv.append(csv_cell(k));
  }
  csv += ",status,error,completed,supervisor_state,supervisor_rule";
  for (const auto& m : metric_names) {
    csv.push_back(',');
    csv.append(m);
  }
  csv += "\n";
  SQLite::Statement rows(*db, "SELECT task, status, error, completed, supervisor_state, supervisor_rule, metrics FROM "
                              "task ORDER BY task");
  while (rows.executeStep()) {
    const auto i = static_cast<std::size_t>(rows.getColumn(0).getInt64());
    if (i >= tasks.size()) continue;
    const StudyTask& t = tasks[i];
    const std::string status = rows.getColumn(1).getString();
    const bool completed = rows.getColumn(3).getInt() != 0;
    out.failed += status == "failed";
    out.stopped += status == "done" && !completed;
    csv += fmt::format("{},{},{},{}", i, csv_cell(fs::path(t.scenario).stem().string()), t.controller, t.seed);
    for (const auto& o : t.overrides) {
      csv.push_back(',');
      csv.append(csv_cell(o.value));
    }
    csv += fmt::format(",{},{},{},{},{}", status, csv_cell(rows.getColumn(2).getString()), completed ? 1 : 0,
                       rows.getColumn(4).getString(), rows.getColumn(5).getString());
    const nlohmann::json m = nlohmann::json::parse(rows.getColumn(6).getString(), nullptr, false);
    for (const auto& name : metric_names) {
      csv += ",";
      if (m.is_object() && m.contains(name)) csv += number_text(m[name].get<double>());
    }
    csv += "\n";
  }
  write_file(out.results_csv, csv);
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace softankle::experiment
