#include "softankle/experiment/study_report.hpp"

#include <SQLiteCpp/SQLiteCpp.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>

#include "softankle/core/error.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/experiment/plot.hpp"
#include "softankle/experiment/reproduce.hpp"

namespace softankle::experiment {

namespace fs = std::filesystem;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t");
  return s.substr(a, b - a + 1);
}

std::optional<double> one_number(const std::string& text) {
  const std::string t = trim(text);
  if (t.empty()) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(t.c_str(), &end);
  if (end == t.c_str() || *end != '\0' || !std::isfinite(v)) return std::nullopt;
  return v;
}

/// "sine-no-subject / BS-SMC" groups: each (scenario, controller) pair of the study, in task order.
std::string group_of(const StudyTask& t, bool many_scenarios) {
  const std::string sc = fs::path(t.scenario).stem().string();
  return many_scenarios ? sc + " / " + t.controller : t.controller;
}

/// A file name's part for a metric or key: "angle_rmsd_deg[1]" -> "angle_rmsd_deg1", dots kept.
std::string slug(const std::string& s) {
  std::string out;
  for (const char c : s) {
    if (std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '-' || c == '.' || c == '_') {
      out.push_back(c);
    } else if (c != '[' && c != ']') {
      out.push_back('_');
    }
  }
  return out;
}

std::string number(double v) {
  if (!std::isfinite(v)) return "–";
  return fmt::format("{:.4g}", v);
}

struct Figure {
  std::string file;      // relative to the report's folder
  std::string caption;
  std::string script;
};

}  // namespace

Distribution distribution(std::vector<double> values) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }), values.end());
  Distribution d;
  d.n = values.size();
  if (values.empty()) {
    d.median = d.p05 = d.p95 = d.min = d.max = d.mean = kNaN;
    return d;
  }
  std::sort(values.begin(), values.end());
  const auto at = [&](double p) {
    const double x = p * static_cast<double>(values.size() - 1);
    const auto i = static_cast<std::size_t>(std::floor(x));
    const std::size_t j = std::min(i + 1, values.size() - 1);
    return values[i] + (x - static_cast<double>(i)) * (values[j] - values[i]);
  };
  d.median = at(0.5);
  d.p05 = at(0.05);
  d.p95 = at(0.95);
  d.min = values.front();
  d.max = values.back();
  d.mean = std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size());
  return d;
}

std::optional<double> parameter_number(const std::string& value) {
  const std::string t = trim(value);
  if (t.size() >= 2 && t.front() == '[' && t.back() == ']') {
    std::optional<double> first;
    std::string rest = t.substr(1, t.size() - 2);
    std::size_t pos = 0;
    do {
      const std::size_t comma = rest.find(',', pos);
      const auto v = one_number(rest.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos));
      if (!v || (first && *v != *first)) return std::nullopt;
      first = v;
      pos = comma == std::string::npos ? std::string::npos : comma + 1;
    } while (pos != std::string::npos);
    return first;
  }
  return one_number(t);
}

double rank_correlation(const std::vector<double>& x, const std::vector<double>& y) {
  const std::size_t n = std::min(x.size(), y.size());
  if (n < 3) return kNaN;
  const auto ranks = [n](const std::vector<double>& v) {
    std::vector<std::size_t> idx(n);
    std::iota(idx.begin(), idx.end(), std::size_t{0});
    std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return v[a] < v[b]; });
    std::vector<double> r(n);
    for (std::size_t i = 0; i < n;) {
      std::size_t j = i;
      while (j + 1 < n && v[idx[j + 1]] == v[idx[i]]) ++j;
      const double mean_rank = 0.5 * static_cast<double>(i + j);
      for (std::size_t k = i; k <= j; ++k) r[idx[k]] = mean_rank;
      i = j + 1;
    }
    return r;
  };
  const std::vector<double> rx = ranks(x), ry = ranks(y);
  const double mx = std::accumulate(rx.begin(), rx.end(), 0.0) / static_cast<double>(n);
  const double my = std::accumulate(ry.begin(), ry.end(), 0.0) / static_cast<double>(n);
  double sxy = 0.0, sxx = 0.0, syy = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    sxy += (rx[i] - mx) * (ry[i] - my);
    sxx += (rx[i] - mx) * (rx[i] - mx);
    syy += (ry[i] - my) * (ry[i] - my);
  }
  if (sxx <= 0.0 || syy <= 0.0) return kNaN;
  return sxy / std::sqrt(sxx * syy);
}

StudyTable read_study_table(const std::string& dir) {
  StudyTable t;
  t.spec = recorded_study(dir);
  t.tasks = expand_study(t.spec);
  for (const std::string& m : study_metric_names()) {
    if (!t.spec.metrics.empty() && std::find(t.spec.metrics.begin(), t.spec.metrics.end(), m) == t.spec.metrics.end()) {
      continue;
    }
    const std::size_t width = m == "samples" ? 0 : m.rfind("actuator_", 0) == 0 ? 3 : 2;
    if (width == 0) t.metric_columns.push_back(m);
    for (std::size_t i = 0; i < width; ++i) t.metric_columns.push_back(fmt::format("{}[{}]", m, i));
  }
  const std::string file = (fs::path(dir) / "study.db").string();
  try {
    SQLite::Database db(file, SQLite::OPEN_READONLY);
    SQLite::Statement q(db, "SELECT task, status, error, completed, supervisor_state, supervisor_rule, metrics FROM "
                            "task ORDER BY task");
    while (q.executeStep()) {
      StudyRow r;
      r.task = static_cast<std::size_t>(q.getColumn(0).getInt64());
      if (r.task >= t.tasks.size()) continue;
      r.status = q.getColumn(1).getString();
      r.error = q.getColumn(2).getString();
      r.completed = q.getColumn(3).getInt() != 0;
      r.supervisor_state = q.getColumn(4).getString();
      r.supervisor_rule = q.getColumn(5).getString();
      const nlohmann::json m = nlohmann::json::parse(q.getColumn(6).getString(), nullptr, false);
      if (m.is_object()) {
        for (const auto& c : t.metric_columns) {
          if (m.contains(c) && m[c].is_number()) r.metrics[c] = m[c].get<double>();
        }
      }
      t.rows.push_back(std::move(r));
    }
  } catch (const SQLite::Exception& e) {
    throw Error(Problem{file, "", "", "", 0, std::string("cannot be read as a study's database: ") + e.what()});
  }
  return t;
}

StudyReportOutcome write_study_report(const std::string& dir, const StudyReportOptions& options) {
  const StudyTable t = read_study_table(dir);
  const fs::path out = options.out_dir.empty() ? fs::path(dir) / "report" : fs::path(options.out_dir);
  std::error_code ec;
  fs::create_directories(out / "figures" / "data", ec);
  if (ec) throw Error(Problem{out.string(), "--out", out.string(), "a folder that can be made", 0, ec.message()});

  const bool many_scenarios = t.spec.scenarios.size() > 1;
  std::vector<std::string> groups;  // in task order
  for (const auto& task : t.tasks) {
    const std::string g = group_of(task, many_scenarios);
    if (std::find(groups.begin(), groups.end(), g) == groups.end()) groups.push_back(g);
  }
  const std::vector<std::string> keys = study_parameter_keys(t.spec);
  // Each parameter's number per task (NaN where not a number): the parameters that can be drawn are those with a
  // number for every task.
  std::vector<std::vector<double>> param(keys.size(), std::vector<double>(t.tasks.size(), kNaN));
  std::vector<bool> numeric(keys.size(), true);
  for (std::size_t i = 0; i < t.tasks.size(); ++i) {
    for (std::size_t p = 0; p < keys.size(); ++p) {
      const auto v = parameter_number(t.tasks[i].overrides[p].value);
      if (v) {
        param[p][i] = *v;
      } else {
        numeric[p] = false;
      }
    }
  }
  std::vector<const StudyRow*> done;
  std::size_t failed = 0, stopped = 0;
  std::map<std::string, std::size_t> rules;
  for (const auto& r : t.rows) {
    if (r.status == "failed") {
      ++failed;
      continue;
    }
    done.push_back(&r);
    if (!r.completed) {
      ++stopped;
      ++rules[r.supervisor_rule];
    }
  }

  // ---- figures: each metric column against each numeric parameter; histograms of sampled studies
  std::vector<Figure> figures;
  const auto data_file = [&](const std::string& name) { return (out / "figures" / "data" / name).string(); };
  for (std::size_t p = 0; p < keys.size(); ++p) {
    if (!numeric[p]) continue;
    for (const auto& m : t.metric_columns) {
      if (m == "samples") continue;
      const std::string id = slug(m) + "-vs-" + slug(keys[p]);
      std::string plot;
      for (std::size_t g = 0; g < groups.size(); ++g) {
        std::string dat = "# " + keys[p] + " " + m + "\n";
        for (const StudyRow* r : done) {
          if (group_of(t.tasks[r->task], many_scenarios) != groups[g]) continue;
          const auto it = r->metrics.find(m);
          if (it == r->metrics.end()) continue;
          dat += fmt::format("{} {} {}\n", param[p][r->task], it->second, r->completed ? 1 : 0);
        }
        const std::string file = data_file(fmt::format("{}-{}.dat", id, g));
        write_file(file, dat);
        plot += fmt::format("{}{} using 1:2 with points pt 7 ps 0.8 lc rgb '{}' title \"{}\"", plot.empty() ? "" : ", \\\n  ",
                            gnuplot_quote(file), kSeriesColour[g % 8], groups[g]);
      }
      Figure f;
      f.file = "figures/" + id + ".png";
      f.caption = fmt::format("{} against {}, each point a task.", m, keys[p]);
      f.script = fmt::format(
          "set terminal pngcairo size 640,420 enhanced font 'Sans,10' linewidth 1.2\nset output {}\n"
          "set grid lc rgb '#dddddd'\nset key outside right top box font ',9' noenhanced\n"
          "set xlabel \"{}\" noenhanced\nset ylabel \"{}\" noenhanced\nset yrange [0:*]\nset offsets graph 0.03, graph 0.03, graph 0.05, "
          "graph 0.05\nplot {}\n",
          gnuplot_quote((out / f.file).string()), keys[p], m, plot);
      figures.push_back(std::move(f));
    }
  }
  if (t.spec.sample_method != "none") {
    for (const auto& m : t.metric_columns) {
      if (m == "samples") continue;
      std::vector<double> all;
      for (const StudyRow* r : done) {
        const auto it = r->metrics.find(m);
        if (it != r->metrics.end()) all.push_back(it->second);
      }
      if (all.empty()) continue;
      const auto [lo_it, hi_it] = std::minmax_element(all.begin(), all.end());
      const double lo = *lo_it, hi = *hi_it > *lo_it ? *hi_it : *lo_it + 1.0;
      const int bins = std::clamp(static_cast<int>(std::sqrt(static_cast<double>(all.size()))), 5, 40);
      const double w = (hi - lo) / bins;
      const std::string id = "hist-" + slug(m);
      std::string plot;
      for (std::size_t g = 0; g < groups.size(); ++g) {
        std::vector<int> count(static_cast<std::size_t>(bins), 0);
        for (const StudyRow* r : done) {
          if (group_of(t.tasks[r->task], many_scenarios) != groups[g]) continue;
          const auto it = r->metrics.find(m);
          if (it == r->metrics.end()) continue;
          const int b = std::clamp(static_cast<int>((it->second - lo) / w), 0, bins - 1);
          ++count[static_cast<std::size_t>(b)];
        }
        std::string dat = "# bin_centre count\n";
        for (int b = 0; b < bins; ++b) dat += fmt::format("{} {}\n", lo + (b + 0.5) * w, count[static_cast<std::size_t>(b)]);
        const std::string file = data_file(fmt::format("{}-{}.dat", id, g));
        write_file(file, dat);
        plot += fmt::format("{}{} using 1:2 with boxes fs transparent solid 0.35 lc rgb '{}' title \"{}\"",
                            plot.empty() ? "" : ", \\\n  ", gnuplot_quote(file), kSeriesColour[g % 8], groups[g]);
      }
      Figure f;
      f.file = "figures/" + id + ".png";
      f.caption = fmt::format("Histogram of {} over the sampled tasks.", m);
      f.script = fmt::format(
          "set terminal pngcairo size 640,420 enhanced font 'Sans,10' linewidth 1.2\nset output {}\n"
          "set grid lc rgb '#dddddd'\nset key outside right top box font ',9' noenhanced\nset boxwidth {}\n"
          "set style fill transparent solid 0.35\nset xlabel \"{}\" noenhanced\nset ylabel \"tasks\"\n"
          "set yrange [0:*]\nplot {}\n",
          gnuplot_quote((out / f.file).string()), w, m, plot);
      figures.push_back(std::move(f));
    }
  }
  StudyReportOutcome outcome;
  outcome.rows = t.rows.size();
  std::vector<bool> drawn(figures.size(), false);
  std::mutex mu;
  parallel_for(figures.size(), options.jobs, [&](std::size_t k) {
    std::string err;
    const bool ok = run_gnuplot(figures[k].script, &err);
    std::lock_guard<std::mutex> lock(mu);
    drawn[k] = ok;
    if (!ok) outcome.warnings.push_back(figures[k].file + ": " + err);
  });
  std::sort(outcome.warnings.begin(), outcome.warnings.end());

  // ---- the page
  std::string md = fmt::format("# Study {}\n\n", t.spec.name);
  if (!t.spec.description.empty()) md += t.spec.description + ".\n\n";
  md += fmt::format("`{}`: {} tasks ({} scenario(s) × {} controller(s) × {} parameter combination(s) × {} seed(s)); "
                    "{} with results, {} failed, {} stopped by the supervisor. Written by `softankle study report`; "
                    "the table is `results.csv` beside `study.db` (docs/studies.md).\n\n",
                    t.spec.file, t.tasks.size(), t.spec.scenarios.size(), t.spec.controllers.size(),
                    t.tasks.size() / std::max<std::size_t>(1, t.spec.scenarios.size() * t.spec.controllers.size() *
                                                                  t.spec.seeds.size()),
                    t.spec.seeds.size(), t.rows.size(), failed, stopped);
  if (t.rows.size() < t.tasks.size()) {
    md += fmt::format("**Incomplete:** {} of the {} tasks have no result yet; the figures below are of those that "
                      "have.\n\n",
                      t.tasks.size() - t.rows.size(), t.tasks.size());
  }
  if (!keys.empty()) {
    md += "## Parameters\n\n| parameter | values |\n|---|---|\n";
    for (std::size_t p = 0; p < keys.size(); ++p) {
      std::string vals;
      if (p < t.spec.grid.size()) {
        for (const auto& v : t.spec.grid[p].values) vals += (vals.empty() ? "" : ", ") + ("`" + v + "`");
      } else {
        const auto& s = t.spec.sampled[p - t.spec.grid.size()];
        vals = fmt::format("{} sample of {} in [{:g}, {:g}]", t.spec.sample_method, t.spec.sample_count, s.from, s.to);
      }
      md += fmt::format("| `{}` | {} |\n", keys[p], vals);
    }
    md += "\n";
  }
  md += "## Metrics\n\nMedian [5th, 95th percentile] and the worst (largest) value of the tasks that ran, per "
        "controller";
  md += many_scenarios ? " and scenario.\n\n" : ".\n\n";
  md += "| metric |";
  for (const auto& g : groups) md += " " + g + " |";
  md += "\n|---|";
  for (std::size_t g = 0; g < groups.size(); ++g) md += "---|";
  md += "\n";
  for (const auto& m : t.metric_columns) {
    md += "| `" + m + "` |";
    for (const auto& g : groups) {
      std::vector<double> v;
      for (const StudyRow* r : done) {
        if (group_of(t.tasks[r->task], many_scenarios) != g) continue;
        const auto it = r->metrics.find(m);
        if (it != r->metrics.end()) v.push_back(it->second);
      }
      const Distribution d = distribution(v);
      md += d.n == 0 ? " – |"
                     : fmt::format(" {} [{}, {}], worst {} |", number(d.median), number(d.p05), number(d.p95),
                                   number(d.max));
    }
    md += "\n";
  }
  md += "\n";
  bool any_numeric = false;
  for (std::size_t p = 0; p < keys.size(); ++p) any_numeric = any_numeric || numeric[p];
  if (any_numeric) {
    md += "## Sensitivity\n\nSpearman's rank correlation of each metric with each parameter over the tasks that ran";
    md += groups.size() > 1 ? ", per controller" + std::string(many_scenarios ? " and scenario" : "") : "";
    md += " (+1: the metric grows with the parameter, −1: it falls, near 0: no monotone relation).\n\n| metric |";
    if (groups.size() > 1) md += " of |";
    for (std::size_t p = 0; p < keys.size(); ++p) {
      if (numeric[p]) md += " `" + keys[p] + "` |";
    }
    md += groups.size() > 1 ? "\n|---|---|" : "\n|---|";
    for (std::size_t p = 0; p < keys.size(); ++p) {
      if (numeric[p]) md += "---|";
    }
    md += "\n";
    for (const auto& m : t.metric_columns) {
      if (m == "samples") continue;
      for (const auto& g : groups) {
        md += "| `" + m + "` |";
        if (groups.size() > 1) md += " " + g + " |";
        for (std::size_t p = 0; p < keys.size(); ++p) {
          if (!numeric[p]) continue;
          std::vector<double> x, y;
          for (const StudyRow* r : done) {
            if (group_of(t.tasks[r->task], many_scenarios) != g) continue;
            const auto it = r->metrics.find(m);
            if (it == r->metrics.end()) continue;
            x.push_back(param[p][r->task]);
            y.push_back(it->second);
          }
          const double rho = rank_correlation(x, y);
          md += std::isfinite(rho) ? fmt::format(" {:+.2f} |", rho) : " – |";
        }
        md += "\n";
      }
    }
    md += "\n";
  }
  md += "## The supervisor and failures\n\n";
  if (stopped == 0) {
    md += "The supervisor stopped no run.\n\n";
  } else {
    md += fmt::format("The supervisor stopped {} of the {} runs (their metrics are of the run up to the stop):\n\n",
                      stopped, done.size());
    for (const auto& [rule, n] : rules) md += fmt::format("- `{}`: {} run(s)\n", rule, n);
    md += "\n";
  }
  if (failed == 0) {
    md += "No task failed.\n\n";
  } else {
    md += fmt::format("{} task(s) failed:\n\n", failed);
    std::size_t listed = 0;
    for (const auto& r : t.rows) {
      if (r.status != "failed") continue;
      if (++listed > 20) {
        md += fmt::format("- and {} more (results.csv lists them all)\n", failed - 20);
        break;
      }
      md += fmt::format("- task {}: {}\n", r.task, r.error);
    }
    md += "\n";
  }
  if (!figures.empty()) {
    md += "## Figures\n\n";
    for (std::size_t k = 0; k < figures.size(); ++k) {
      if (!drawn[k]) continue;
      outcome.figures.push_back(figures[k].file);
      md += fmt::format("![{}]({})\n\n*{}*\n\n", figures[k].caption, figures[k].file, figures[k].caption);
    }
  }
  if (!outcome.warnings.empty()) {
    md += "## Warnings\n\n";
    for (const auto& w : outcome.warnings) md += "- " + w + "\n";
  }
  outcome.page = (out / "report.md").string();
  write_file(outcome.page, md);
  return outcome;
}

}  // namespace softankle::experiment
