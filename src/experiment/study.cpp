#include "softankle/experiment/study.hpp"

#include <SQLiteCpp/SQLiteCpp.h>
#include <sys/wait.h>
#include <boost/random/sobol.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>
#include <thread>

#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/core/random.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/experiment/reproduce.hpp"
#include "softankle/experiment/simulate.hpp"

namespace softankle::experiment {

namespace fs = std::filesystem;

std::vector<std::vector<double>> unit_samples(const std::string& method, std::size_t n, std::size_t k,
                                              std::uint64_t seed) {
  Rng rng(seed);
  std::vector<std::vector<double>> u(n, std::vector<double>(k));
  if (method == "random") {
    for (std::size_t j = 0; j < n; ++j) {
      for (std::size_t p = 0; p < k; ++p) u[j][p] = rng.uniform();
    }
  } else if (method == "sobol") {
    // Sobol's low-discrepancy sequence (Boost.Random, Joe and Kuo's direction numbers) from its point number `seed`:
    // seed 0 starts at the origin, the default 1 skips it. Boost's generator begins after the origin (its point 0 is
    // the sequence's point 1); point j's coordinates are its next k numbers.
    boost::random::sobol gen(k);
    const double scale = 1.0 / (static_cast<double>(gen.max()) + 1.0);
    std::size_t j = 0;
    if (seed == 0) {
      j = 1;  // u[0] is the origin (zeros)
    } else {
      gen.seed(seed - 1);
    }
    for (; j < n; ++j) {
      for (std::size_t p = 0; p < k; ++p) u[j][p] = static_cast<double>(gen()) * scale;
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
  return u;
}

namespace {

std::string number_text(double v) { return fmt::format("{}", v); }  // the shortest text that reads back the same

/// The samples' values, sample-major: values[j][p] for sample j and parameter p.
std::vector<std::vector<std::string>> draw_samples(const config::StudySpec& spec) {
  std::vector<std::vector<std::string>> out;
  if (spec.sample_method == "none") return {{}};
  const auto n = static_cast<std::size_t>(spec.sample_count);
  const std::size_t k = spec.sampled.size();
  const std::vector<std::vector<double>> u = unit_samples(spec.sample_method, n, k, spec.sample_seed);
  out.resize(n);
  for (std::size_t j = 0; j < n; ++j) {
    for (std::size_t p = 0; p < k; ++p) {
      out[j].push_back(spec.sampled[p].text(spec.sampled[p].at(u[j][p])));
    }
  }
  return out;
}

/// A task's metric columns: name -> value ("angle_rmsd_deg[1]", "samples"); a percentage of a zero range is NaN
/// (left empty in the table).
std::vector<std::pair<std::string, double>> metric_columns(const TrackingMetrics& m) {
  std::vector<std::pair<std::string, double>> c;
  const auto put = [&](const char* name, const auto& a) {
    for (std::size_t i = 0; i < a.size(); ++i) c.emplace_back(fmt::format("{}[{}]", name, i), a[i]);
  };
  std::array<double, 2> me_pct{}, ae_pct{};
  for (std::size_t j = 0; j < 2; ++j) {
    const double range = m.desired_range_deg[j];
    me_pct[j] = range > 0.0 ? 100.0 * m.angle_me_deg[j] / range : std::numeric_limits<double>::quiet_NaN();
    ae_pct[j] = range > 0.0 ? 100.0 * m.angle_ae_deg[j] / range : std::numeric_limits<double>::quiet_NaN();
  }
  put("actuator_me_mm", m.actuator_me_mm);
  put("actuator_ae_mm", m.actuator_ae_mm);
  put("actuator_rmsd_mm", m.actuator_rmsd_mm);
  put("angle_me_deg", m.angle_me_deg);
  put("angle_ae_deg", m.angle_ae_deg);
  put("angle_rmsd_deg", m.angle_rmsd_deg);
  put("angle_me_pct", me_pct);
  put("angle_ae_pct", ae_pct);
  put("desired_range_deg", m.desired_range_deg);
  put("amplitude_ratio", m.amplitude_ratio);
  put("phase_lag_deg", m.phase_lag_deg);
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

/// Opens (making) DIR/study.db for this study: its tables, and the study's definition, which must be the one it holds
/// (or `overwrite`: the other study's results are removed). Throws Error.
std::unique_ptr<SQLite::Database> open_study_db(const config::StudySpec& spec, const std::string& dir, bool overwrite) {
  const std::string file = (fs::path(dir) / "study.db").string();
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw Error(Problem{dir, "--out", dir, "a folder that can be made", 0, ec.message()});
  try {
    auto db = std::make_unique<SQLite::Database>(file, SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE);
    db->setBusyTimeout(10000);
    db->exec("PRAGMA journal_mode = WAL");
    db->exec("PRAGMA synchronous = FULL");
    db->exec("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)");
    db->exec("CREATE TABLE IF NOT EXISTS task (task INTEGER PRIMARY KEY, status TEXT NOT NULL, error TEXT NOT NULL, "
             "completed INTEGER NOT NULL, supervisor_state TEXT NOT NULL, supervisor_rule TEXT NOT NULL, "
             "metrics TEXT NOT NULL, wall_s REAL NOT NULL)");
    SQLite::Statement def(*db, "SELECT value FROM meta WHERE key = 'definition'");
    if (def.executeStep() && def.getColumn(0).getString() != spec.text) {
      if (!overwrite) {
        throw Error(Problem{dir, "--out", dir,
                            "a new folder, or the folder of this same study (to go on with it); --overwrite replaces it",
                            0, "it holds the results of another study (another study file, or this one changed)"});
      }
      db->exec("DELETE FROM task");
      db->exec("DELETE FROM meta");
    }
    def.reset();
    const std::string abs_file = spec.file.empty() ? "" : fs::absolute(spec.file).lexically_normal().string();
    for (const auto& [k, v] : std::vector<std::pair<std::string, std::string>>{
             {"definition", spec.text}, {"name", spec.name}, {"file", abs_file},
             {"tasks", std::to_string(spec.task_count())}}) {
      SQLite::Statement put(*db, "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)");
      put.bind(1, k);
      put.bind(2, v);
      put.exec();
    }
    return db;
  } catch (const SQLite::Exception& e) {
    throw Error(Problem{file, "", "", "", 0, std::string("cannot be used as the study's database: ") + e.what()});
  }
}

struct TableCounts {
  std::size_t rows = 0, failed = 0, stopped = 0;
};

/// results.csv: every task in the database, by index (docs/studies.md).
TableCounts write_study_table(const config::StudySpec& spec, const std::vector<StudyTask>& tasks, SQLite::Database& db,
                              const std::string& path) {
  TableCounts counts;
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
  SQLite::Statement rows(db, "SELECT task, status, error, completed, supervisor_state, supervisor_rule, metrics FROM "
                             "task ORDER BY task");
  while (rows.executeStep()) {
    const auto i = static_cast<std::size_t>(rows.getColumn(0).getInt64());
    if (i >= tasks.size()) continue;
    const StudyTask& t = tasks[i];
    const std::string status = rows.getColumn(1).getString();
    const bool completed = rows.getColumn(3).getInt() != 0;
    ++counts.rows;
    counts.failed += status == "failed";
    counts.stopped += status == "done" && !completed;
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
  write_file(path, csv);
  return counts;
}

}  // namespace

const std::vector<std::string>& study_metric_names() {
  static const std::vector<std::string> kNames{"actuator_me_mm", "actuator_ae_mm", "actuator_rmsd_mm",
                                               "angle_me_deg",   "angle_ae_deg",   "angle_rmsd_deg",
                                               "angle_me_pct",   "angle_ae_pct",   "desired_range_deg",
                                               "amplitude_ratio", "phase_lag_deg", "samples"};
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
  for (const auto& a : spec.grid) {
    if (!a.linked) combos *= a.values.size();
  }
  std::vector<StudyTask> tasks;
  tasks.reserve(spec.task_count());
  for (const auto& sc : spec.scenarios) {
    for (const auto& ctrl : spec.controllers) {
      for (std::size_t c = 0; c < combos; ++c) {
        config::Overrides grid;
        std::size_t rest = c;  // mixed radix, the last axis fastest
        std::vector<std::size_t> pick(spec.grid.size());
        for (std::size_t a = spec.grid.size(); a-- > 0;) {
          if (spec.grid[a].linked) continue;  // set from its leader below
          pick[a] = rest % spec.grid[a].values.size();
          rest /= spec.grid[a].values.size();
        }
        for (std::size_t a = 1; a < spec.grid.size(); ++a) {
          if (spec.grid[a].linked) pick[a] = pick[a - 1];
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

std::string study_task_log_dir(const std::string& dir, std::size_t index) {
  return (fs::path(dir) / "logs" / fmt::format("task-{:06d}", index)).string();
}

StudyTaskResult run_study_task(const StudyTask& t, const runtime::ControllerMaker* maker, const std::string& log_dir) {
  const auto start = std::chrono::steady_clock::now();
  SimulateRequest req;
  req.scenario_path = t.scenario;
  req.controller = t.controller;
  req.has_seed_override = true;
  req.seed_override = t.seed;
  req.keep_records = !log_dir.empty();
  req.out_dir = log_dir;
  req.overwrite = true;  // a task run again after a kill replaces its partial log
  req.overrides = t.overrides;
  StudyTaskResult out;
  try {
    const SimulateOutcome r = simulate(req, maker != nullptr ? *maker : config::default_controller_maker(t.overrides));
    out.completed = r.completed();
    out.supervisor_state = r.supervisor.state;
    out.supervisor_rule = r.supervisor.rule;
    if (r.supervisor.stopped()) out.supervisor_text = r.supervisor.text;
    out.tracking = r.metrics;
    out.metrics = metric_columns(r.metrics);
  } catch (const std::exception& e) {
    out.status = "failed";
    out.error = e.what();
  }
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

double StudyTaskResult::metric(const std::string& name) const noexcept {
  for (const auto& [n, v] : metrics) {
    if (n == name) return v;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

StudyOutcome run_study(const config::StudySpec& spec, const StudyOptions& options, const StudyProgress& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& m : spec.metrics) {
    const auto& names = study_metric_names();
    if (std::find(names.begin(), names.end(), m) == names.end()) {
      std::string all;
      for (const auto& n : names) all += (all.empty() ? "" : ", ") + n;
      throw Error(Problem{spec.file, "metrics", m, "one of " + all});
    }
  }
  const std::vector<StudyTask> tasks = expand_study(spec);
  std::size_t first = 0, last = tasks.size();
  if (options.range) {
    first = std::min(options.range->first, tasks.size());
    last = std::min(options.range->second, tasks.size());
  }
  StudyOutcome out;
  out.tasks = tasks.size();
  out.database = (fs::path(options.out_dir) / "study.db").string();
  out.results_csv = (fs::path(options.out_dir) / "results.csv").string();

  std::unique_ptr<SQLite::Database> db = open_study_db(spec, options.out_dir, options.overwrite);
  std::set<std::size_t> done;
  {
    SQLite::Statement q(*db, "SELECT task FROM task");
    while (q.executeStep()) done.insert(static_cast<std::size_t>(q.getColumn(0).getInt64()));
  }

  std::vector<std::size_t> pending;
  const std::size_t stride = std::max<std::size_t>(1, options.stride);
  std::size_t selected = 0;
  for (std::size_t i = first; i < last; i += stride) {
    ++selected;
    if (done.count(i) == 0) pending.push_back(i);
  }
  out.skipped = selected - pending.size();
  std::mutex mu;
  std::size_t finished = out.skipped, failed_now = 0;
  if (progress) progress(finished, selected, 0);
  std::string write_error;
  parallel_for(pending.size(), options.jobs, [&](std::size_t k) {
    const StudyTask& t = tasks[pending[k]];
    const StudyTaskResult r =
        run_study_task(t, nullptr, spec.keep_logs ? study_task_log_dir(options.out_dir, t.index) : std::string());
    nlohmann::json metrics = nlohmann::json::object();
    for (const auto& [name, v] : r.metrics) {
      if (std::isfinite(v)) metrics[name] = v;
    }
    std::lock_guard<std::mutex> lock(mu);
    try {
      SQLite::Statement ins(*db, "INSERT OR REPLACE INTO task (task, status, error, completed, supervisor_state, "
                                 "supervisor_rule, metrics, wall_s) VALUES (?, ?, ?, ?, ?, ?, ?, ?)");
      ins.bind(1, static_cast<std::int64_t>(t.index));
      ins.bind(2, r.status);
      ins.bind(3, r.error);
      ins.bind(4, r.completed ? 1 : 0);
      ins.bind(5, r.supervisor_state);
      ins.bind(6, r.supervisor_rule);
      ins.bind(7, metrics.dump());
      ins.bind(8, r.wall_s);
      ins.exec();
    } catch (const SQLite::Exception& e) {
      if (write_error.empty()) write_error = e.what();
    }
    ++finished;
    ++out.ran;
    if (r.status == "failed") ++failed_now;
    if (progress) progress(finished, selected, failed_now);
  });
  if (!write_error.empty()) {
    throw Error(Problem{out.database, "", "", "", 0, "a finished task could not be recorded: " + write_error});
  }

  const TableCounts counts = write_study_table(spec, tasks, *db, out.results_csv);
  out.failed = counts.failed;
  out.stopped = counts.stopped;
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace softankle::experiment

// ---- Slurm ------------------------------------------------------------------------------------------------------
namespace softankle::experiment {

namespace {

std::string meta_value(SQLite::Database& db, const std::string& key) {
  SQLite::Statement q(db, "SELECT value FROM meta WHERE key = ?");
  q.bind(1, key);
  return q.executeStep() ? q.getColumn(0).getString() : std::string();
}

void set_meta(SQLite::Database& db, const std::string& key, const std::string& value) {
  SQLite::Statement put(db, "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)");
  put.bind(1, key);
  put.bind(2, value);
  put.exec();
}

}  // namespace

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string self_path() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("softankle") : p.string();
}

std::string submit_slurm_array(const SlurmArrayJob& job, const std::string& script_path, const std::string& sbatch) {
  std::string script = "#!/bin/bash\n";
  script += "# " + job.comment + "\n";
  script += fmt::format("#SBATCH --job-name={}\n", shell_quote(job.name));
  script += fmt::format("#SBATCH --array={}\n", job.array);
  script += fmt::format("#SBATCH --output={}\n", job.output);
  script += "#SBATCH --ntasks=1\n#SBATCH --cpus-per-task=1\n";
  if (!job.partition.empty()) script += fmt::format("#SBATCH --partition={}\n", job.partition);
  script += "set -euo pipefail\n";
  script += job.body;
  write_file(script_path, script);
  std::error_code ec;
  fs::permissions(script_path, fs::perms::owner_exec | fs::perms::group_exec, fs::perm_options::add, ec);
  const std::string cmd = shell_quote(sbatch) + " --parsable " + shell_quote(script_path) + " 2>&1";
  std::FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) throw Error("cannot run " + sbatch);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p) != nullptr) out += buf;
  const int st = ::pclose(p);
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
  if (st != 0) {
    throw Error(Problem{script_path, "", "", "", 0,
                        fmt::format("{} refused the job array (exit {}): {}", sbatch, WEXITSTATUS(st),
                                    out.empty() ? "no message" : out)});
  }
  return out.substr(0, out.find(';'));  // --parsable: "ID" or "ID;cluster"
}

std::optional<Problem> tasks_per_array_task_problem(std::size_t per_job, const std::string& option) {
  if (1 <= per_job && per_job <= kMaxTasksPerArrayTask) return std::nullopt;
  return Problem{"", option, std::to_string(per_job), fmt::format("1 to {}", kMaxTasksPerArrayTask)};
}

SlurmSubmission submit_study_slurm(const config::StudySpec& spec, const SlurmOptions& options) {
  if (auto p = tasks_per_array_task_problem(options.tasks_per_job, "--tasks-per-job")) throw Error(std::move(*p));
  if (spec.file.empty()) throw Error("a study submitted to Slurm needs its file (the array tasks read it)");
  const std::size_t n = spec.task_count();
  const std::size_t k = options.tasks_per_job;
  const std::size_t chunks = (n + k - 1) / k;
  const fs::path dir = fs::absolute(options.out_dir).lexically_normal();
  auto db = open_study_db(spec, dir.string(), options.overwrite);
  const std::string recorded_k = meta_value(*db, "tasks_per_job");
  if (!recorded_k.empty() && recorded_k != std::to_string(k)) {
    throw Error(Problem{"", "--tasks-per-job", std::to_string(k), recorded_k + " (what this study's shards were made with)"});
  }
  set_meta(*db, "tasks_per_job", std::to_string(k));
  set_meta(*db, "slurm_partition", options.partition);
  set_meta(*db, "slurm_max_parallel", std::to_string(options.max_parallel));
  std::string array;
  std::size_t count = 0;
  if (options.only_array_tasks.empty()) {
    array = chunks > 1 ? fmt::format("0-{}", chunks - 1) : "0";
    count = chunks;
  } else {
    for (const std::size_t i : options.only_array_tasks) {
      if (i >= chunks) throw Error(Problem{"", "array task", std::to_string(i), fmt::format("0 to {}", chunks - 1)});
      if (!array.empty()) array.push_back(',');
      array.append(std::to_string(i));
      ++count;
    }
  }
  if (options.max_parallel > 0) array += fmt::format("%{}", options.max_parallel);
  std::error_code ec;
  fs::create_directories(dir / "slurm", ec);
  fs::create_directories(dir / "shards", ec);
  const std::string softankle = options.softankle.empty() ? self_path() : options.softankle;
  const std::string study_file = fs::absolute(spec.file).lexically_normal().string();
  SlurmArrayJob job;
  job.comment = fmt::format("softankle study {}: {} tasks, {} per array task (docs/studies.md)", spec.name, n, k);
  job.name = "softankle-" + spec.name;
  job.array = array;
  job.output = (dir / "slurm" / "%A_%a.out").string();
  job.partition = options.partition;
  // Array task i runs the study's tasks i, i + C, i + 2C, ... (C array tasks in all, about K tasks each): strided,
  // so that each array task gets a share of every part of the study and they end together.
  job.body = fmt::format("K={}\nN={}\nC={}\n", k, n, chunks);
  job.body += fmt::format("exec {} study run {} --out {}/\"$SLURM_ARRAY_TASK_ID\" --range \"$SLURM_ARRAY_TASK_ID:$N\" "
                          "--stride \"$C\" --jobs 1 --quiet\n",
                          shell_quote(softankle), shell_quote(study_file), shell_quote((dir / "shards").string()));
  const std::string subs = meta_value(*db, "submissions");
  const int number = subs.empty() ? 1 : std::stoi(subs) + 1;  // array-1.sbatch, then array-2.sbatch for a resubmission
  const std::string path = (dir / "slurm" / fmt::format("array-{}.sbatch", number)).string();
  const std::string out = submit_slurm_array(job, path, options.sbatch);
  SlurmSubmission s;
  s.job_id = out;
  s.script = path;
  s.array_tasks = count;
  set_meta(*db, "submissions", std::to_string(number));
  set_meta(*db, "slurm_job", out);  // the job wait_for_study() watches
  return s;
}

namespace {
// The finished tasks of a study's database (DIR/study.db or a shard): their numbers set in `seen`. A database being
// written (WAL) is read as of its last commit; one that cannot be read now counts nothing this time.
void mark_finished(const fs::path& file, std::vector<char>* seen) {
  try {
    SQLite::Database db(file.string(), SQLite::OPEN_READONLY);
    db.setBusyTimeout(1000);
    SQLite::Statement q(db, "SELECT task FROM task");
    while (q.executeStep()) {
      const auto i = q.getColumn(0).getInt64();
      if (i >= 0 && static_cast<std::size_t>(i) < seen->size()) (*seen)[static_cast<std::size_t>(i)] = 1;
    }
  } catch (const SQLite::Exception&) {
  }
}

// Is the job still in the queue? 1 yes, 0 no (an empty answer, or a job the controller no longer knows), -1 the
// queue could not be asked.
int job_in_queue(const std::string& squeue, const std::string& job_id) {
  if (job_id.empty()) return -1;
  const std::string id = job_id.substr(0, job_id.find(';'));  // --parsable: "ID" or "ID;CLUSTER"
  const std::string cmd = shell_quote(squeue) + " -h -o %i -j " + shell_quote(id) + " 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) return -1;
  std::string text;
  char buf[256];
  while (std::fgets(buf, sizeof buf, p) != nullptr) text += buf;
  const int st = ::pclose(p);
  const bool ok = st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 0;
  if (text.find("Invalid job id") != std::string::npos) return 0;
  if (!ok) return -1;
  return text.find_first_not_of(" \t\r\n") == std::string::npos ? 0 : 1;
}
}  // namespace

WaitOutcome wait_for_study(const std::string& dir, const WaitOptions& options, const StudyProgress& progress) {
  if (!(options.poll_s >= 0.01 && options.poll_s <= 60.0)) {
    throw Error(Problem{"", "--poll-s", fmt::format("{}", options.poll_s), "0.01 to 60 s"});
  }
  if (!(options.timeout_s >= 0.0 && std::isfinite(options.timeout_s))) {
    throw Error(Problem{"", "--timeout-s", fmt::format("{}", options.timeout_s), "a finite number of seconds >= 0"});
  }
  const config::StudySpec spec = recorded_study(dir, nullptr);
  std::string job;
  {
    SQLite::Database db((fs::path(dir) / "study.db").string(), SQLite::OPEN_READONLY);
    job = meta_value(db, "slurm_job");
  }
  WaitOutcome out;
  out.tasks = spec.task_count();
  const auto start = std::chrono::steady_clock::now();
  const auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  double next_queue_check = 0.0;  // at once, then every queue_check_s
  std::size_t reported = static_cast<std::size_t>(-1);
  const fs::path shards = fs::path(dir) / "shards";
  for (;;) {
    std::vector<char> seen(out.tasks, 0);
    mark_finished(fs::path(dir) / "study.db", &seen);
    std::error_code ec;
    if (fs::is_directory(shards, ec)) {
      for (const auto& e : fs::directory_iterator(shards, ec)) {
        if (fs::is_regular_file(e.path() / "study.db", ec)) mark_finished(e.path() / "study.db", &seen);
      }
    }
    out.done = static_cast<std::size_t>(std::count(seen.begin(), seen.end(), 1));
    out.waited_s = elapsed();
    if (progress && out.done != reported) {
      progress(out.done, out.tasks, 0);
      reported = out.done;
    }
    if (out.complete()) return out;
    if (out.job_gone) return out;  // counted once more after the job left: what it wrote is all there is
    if (options.timeout_s > 0.0 && out.waited_s >= options.timeout_s) {
      out.timed_out = true;
      return out;
    }
    if (out.waited_s >= next_queue_check) {
      next_queue_check = out.waited_s + options.queue_check_s;
      if (job_in_queue(options.squeue, job) == 0) {
        out.job_gone = true;
        continue;  // count once more
      }
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(options.poll_s));
  }
}

config::StudySpec recorded_study(const std::string& dir, SlurmOptions* submitted) {
  const std::string file = (fs::path(dir) / "study.db").string();
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) {
    throw Error(Problem{dir, "DIR", dir, "the --out folder of a study (it has study.db)", 0, "no study.db in it"});
  }
  std::string path, text, k, partition, max_parallel;
  try {
    SQLite::Database db(file, SQLite::OPEN_READONLY);
    path = meta_value(db, "file");
    text = meta_value(db, "definition");
    k = meta_value(db, "tasks_per_job");
    partition = meta_value(db, "slurm_partition");
    max_parallel = meta_value(db, "slurm_max_parallel");
  } catch (const SQLite::Exception& e) {
    throw Error(Problem{file, "", "", "", 0, std::string("cannot be read as a study's database: ") + e.what()});
  }
  config::StudySpec spec = config::load_study(path);
  if (spec.text != text) {
    throw Error(Problem{path, "", "", "", 0, "the study file changed since " + dir + " was made with it"});
  }
  if (submitted != nullptr) {
    submitted->out_dir = dir;
    submitted->partition = partition;
    submitted->max_parallel = max_parallel.empty() ? 0u : static_cast<unsigned>(std::stoul(max_parallel));
    submitted->tasks_per_job = k.empty() ? 0 : static_cast<std::size_t>(std::stoull(k));
  }
  return spec;
}

CollectOutcome collect_study(const std::string& dir) {
  SlurmOptions submitted;
  const config::StudySpec spec = recorded_study(dir, &submitted);
  const std::vector<StudyTask> tasks = expand_study(spec);
  auto db = open_study_db(spec, dir, false);
  std::error_code ec;
  const fs::path shards = fs::path(dir) / "shards";
  std::vector<fs::path> files;
  if (fs::is_directory(shards, ec)) {
    for (const auto& e : fs::directory_iterator(shards, ec)) {
      if (fs::is_regular_file(e.path() / "study.db", ec)) files.push_back(e.path() / "study.db");
    }
  }
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    try {
      {
        SQLite::Database shard(f.string(), SQLite::OPEN_READONLY);
        if (meta_value(shard, "definition") != spec.text) {
          throw Error(Problem{f.string(), "", "", "", 0, "a shard of another study"});
        }
      }
      SQLite::Statement attach(*db, "ATTACH DATABASE ? AS shard");
      attach.bind(1, f.string());
      attach.exec();
      db->exec("INSERT OR REPLACE INTO task SELECT * FROM shard.task");
      db->exec("DETACH DATABASE shard");
    } catch (const SQLite::Exception& e) {
      throw Error(Problem{f.string(), "", "", "", 0, std::string("cannot be merged: ") + e.what()});
    }
  }
  CollectOutcome out;
  out.tasks = tasks.size();
  out.tasks_per_job = submitted.tasks_per_job;
  out.results_csv = (fs::path(dir) / "results.csv").string();
  std::set<std::size_t> have;
  {
    SQLite::Statement q(*db, "SELECT task, status FROM task ORDER BY task");
    while (q.executeStep()) {
      const auto i = static_cast<std::size_t>(q.getColumn(0).getInt64());
      have.insert(i);
      if (q.getColumn(1).getString() == "failed") out.failed_tasks.push_back(i);
    }
  }
  const std::size_t chunks =
      out.tasks_per_job > 0 ? std::max<std::size_t>(1, (tasks.size() + out.tasks_per_job - 1) / out.tasks_per_job) : 1;
  std::set<std::size_t> chunks_missing;
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    if (have.count(i) == 0) {
      out.missing.push_back(i);
      if (out.tasks_per_job > 0) chunks_missing.insert(i % chunks);  // array task i % C holds task i
    }
  }
  out.missing_array_tasks.assign(chunks_missing.begin(), chunks_missing.end());
  const TableCounts counts = write_study_table(spec, tasks, *db, out.results_csv);
  out.collected = counts.rows;
  out.failed = counts.failed;
  out.stopped = counts.stopped;
  return out;
}

}  // namespace softankle::experiment
