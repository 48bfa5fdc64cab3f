#include "softankle/experiment/robustness.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>

#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/metrics.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/experiment/plot.hpp"
#include "softankle/experiment/report.hpp"

namespace softankle::experiment {

namespace fs = std::filesystem;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::array<const char*, 6> kFigureTitle{"ME % (no subject)", "AE % (no subject)", "RMSD [deg] (no subject)",
                                                   "ME % (with subject)", "AE % (with subject)",
                                                   "RMSD [deg] (with subject)"};

std::string case_key(const StudyTask& t) {
  std::string k = t.controller + "\n" + std::to_string(t.seed);
  for (const auto& o : t.overrides) k += "\n" + o.value;
  return k;
}

std::string num(double v) { return std::isfinite(v) ? fmt::format("{:.3g}", v) : std::string("–"); }

}  // namespace

RobustnessResult robustness_of(const StudyTable& table) {
  const auto& spec = table.spec;
  for (const char* need : {"angle_me_deg", "angle_ae_deg", "angle_rmsd_deg", "desired_range_deg", "samples"}) {
    if (!spec.metrics.empty() && std::find(spec.metrics.begin(), spec.metrics.end(), need) == spec.metrics.end()) {
      throw Error(Problem{spec.file, "metrics", "", fmt::format("a list that has {} (Table 7 needs it), or none "
                                                                "(every metric)", need)});
    }
  }
  // Which scenarios have a subject strapped on.
  std::map<std::string, bool> with_subject;
  for (const auto& sc : spec.scenarios) with_subject[sc] = config::load_scenario(sc).subject_id.has_value();

  RobustnessResult r;
  r.study = spec.name;
  r.tasks = table.tasks.size();
  r.with_results = table.rows.size();
  std::vector<const StudyRow*> rows(table.tasks.size(), nullptr);
  for (const auto& row : table.rows) rows[row.task] = &row;

  for (const auto& c : spec.controllers) {
    RobustnessController rc;
    rc.controller = c;
    // The cases of this controller in task order, and their runs.
    std::map<std::string, std::size_t> index;
    std::vector<std::vector<std::size_t>> none_runs, subject_runs;
    std::vector<bool> complete;
    for (const auto& t : table.tasks) {
      if (t.controller != c) continue;
      const std::string key = case_key(t);
      auto [it, fresh] = index.emplace(key, rc.cases.size());
      if (fresh) {
        RobustnessCase k;
        k.controller = c;
        k.seed = t.seed;
        k.parameters = t.overrides;
        rc.cases.push_back(std::move(k));
        none_runs.emplace_back();
        subject_runs.emplace_back();
        complete.push_back(true);
      }
      const std::size_t ci = it->second;
      const StudyRow* row = rows[t.index];
      if (row == nullptr || row->status == "failed") {
        complete[ci] = false;  // a case with a missing or failed run has no figures
        rc.failed += row != nullptr;
        continue;
      }
      ++rc.runs;
      ++rc.cases[ci].runs;
      if (!row->completed) {
        ++rc.stopped;
        ++rc.cases[ci].stopped;
        ++rc.stop_rules[row->supervisor_rule];
      }
      (with_subject[t.scenario] ? subject_runs : none_runs)[ci].push_back(t.index);
    }
    const auto tracking = [&](std::size_t task, std::array<double, 2>* range) {
      const auto& m = rows[task]->metrics;
      const auto get = [&](const std::string& name) {
        const auto it = m.find(name);
        return it == m.end() ? 0.0 : it->second;
      };
      TrackingMetrics tm;
      for (std::size_t j = 0; j < 2; ++j) {
        tm.angle_me_deg[j] = get(fmt::format("angle_me_deg[{}]", j));
        tm.angle_ae_deg[j] = get(fmt::format("angle_ae_deg[{}]", j));
        tm.angle_rmsd_deg[j] = get(fmt::format("angle_rmsd_deg[{}]", j));
        (*range)[j] = get(fmt::format("desired_range_deg[{}]", j));
      }
      return tm;
    };
    // A run the supervisor stopped did not run its course: its half of the case (without or with subjects) has no
    // figures, rather than those of a run cut short (a stop just inside the evaluated window divides by a desired
    // range of almost nothing: millions of %). The stops are counted by rule beside the figures.
    const auto figures_of = [&](const std::vector<std::size_t>& tasks, bool* unevaluated) -> std::array<double, 3> {
      if (tasks.empty()) return {kNaN, kNaN, kNaN};
      std::vector<TrackingMetrics> ms;
      std::vector<std::array<double, 2>> ranges;
      for (const std::size_t k : tasks) {
        const auto n = rows[k]->metrics.find("samples");
        if (!rows[k]->completed || n == rows[k]->metrics.end() || n->second <= 0.0) {
          *unevaluated = true;
          return {kNaN, kNaN, kNaN};
        }
      }
      for (const std::size_t k : tasks) {
        ranges.emplace_back();
        ms.push_back(tracking(k, &ranges.back()));
      }
      const PercentMetrics p = percent_metrics(ms, ranges);
      if (p.terms == 0) return {kNaN, kNaN, p.rmsd_deg};
      return {p.me_pct, p.ae_pct, p.rmsd_deg};
    };
    for (std::size_t ci = 0; ci < rc.cases.size(); ++ci) {
      if (!complete[ci]) {
        rc.cases[ci].figures.fill(kNaN);
        continue;
      }
      bool unevaluated = false;
      const auto a = figures_of(none_runs[ci], &unevaluated);
      const auto b = figures_of(subject_runs[ci], &unevaluated);
      rc.unevaluated += unevaluated;
      rc.cases[ci].figures = {a[0], a[1], a[2], b[0], b[1], b[2]};
    }
    for (std::size_t f = 0; f < 6; ++f) {
      std::vector<double> v;
      double worst = -std::numeric_limits<double>::infinity();
      for (std::size_t ci = 0; ci < rc.cases.size(); ++ci) {
        const double x = rc.cases[ci].figures[f];
        v.push_back(x);
        if (std::isfinite(x) && x > worst) {
          worst = x;
          rc.figures[f].worst = ci;
        }
      }
      rc.figures[f].distribution = distribution(v);
    }
    r.controllers.push_back(std::move(rc));
  }
  return r;
}

RobustnessFiles write_robustness(const RobustnessResult& r, const std::string& dir) {
  RobustnessFiles out;
  const fs::path d(dir);
  std::error_code ec;
  fs::create_directories(d / "figures" / "data", ec);
  if (ec) throw Error(Problem{dir, "--out", dir, "a folder that can be made", 0, ec.message()});

  // ---- robustness.json
  nlohmann::json j;
  j["study"] = r.study;
  j["tasks"] = r.tasks;
  j["with_results"] = r.with_results;
  const auto finite_or_null = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  for (const auto& c : r.controllers) {
    nlohmann::json jc;
    jc["runs"] = c.runs;
    jc["stopped"] = c.stopped;
    jc["failed"] = c.failed;
    jc["stopped_share"] = c.runs ? static_cast<double>(c.stopped) / static_cast<double>(c.runs) : 0.0;
    jc["stop_rules"] = c.stop_rules;
    jc["cases"] = c.cases.size();
    jc["unevaluated_cases"] = c.unevaluated;
    for (std::size_t f = 0; f < 6; ++f) {
      const auto& fd = c.figures[f];
      const Distribution& ds = fd.distribution;
      nlohmann::json jf{{"n", ds.n},
                        {"median", finite_or_null(ds.median)},
                        {"p05", finite_or_null(ds.p05)},
                        {"p95", finite_or_null(ds.p95)},
                        {"mean", finite_or_null(ds.mean)},
                        {"worst", finite_or_null(ds.max)}};
      if (ds.n > 0) {
        const RobustnessCase& w = c.cases[fd.worst];
        nlohmann::json params = nlohmann::json::object();
        for (const auto& p : w.parameters) params[p.key] = p.value;
        jf["worst_case"] = {{"seed", w.seed}, {"parameters", params}, {"stopped_runs", w.stopped}};
      }
      jc["figures"][kTable7Figures[f]] = jf;
    }
    j["controllers"][c.controller] = jc;
  }
  out.json = (d / "robustness.json").string();
  out.json_text = j.dump(2) + "\n";
  write_file(out.json, out.json_text);

  // ---- figures/robustness.png: a histogram of each figure, the controllers overlaid
  std::string script = fmt::format(
      "set terminal pngcairo size 1200,700 enhanced font 'Sans,10' linewidth 1.2\nset output {}\n"
      "set grid lc rgb '#dddddd'\nset key top right box opaque font ',9' noenhanced\n"
      "set style fill transparent solid 0.35\nset multiplot layout 2,3 title \"{}: Table 7's figures over the "
      "sampled robots and seeds\" font ',12' noenhanced\n",
      gnuplot_quote((d / "figures" / "robustness.png").string()), r.study);
  bool any = false;
  for (std::size_t f = 0; f < 6; ++f) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const auto& c : r.controllers) {
      for (const auto& k : c.cases) {
        if (std::isfinite(k.figures[f])) {
          lo = std::min(lo, k.figures[f]);
          hi = std::max(hi, k.figures[f]);
        }
      }
    }
    if (!(lo <= hi)) {
      script += "set multiplot next\n";
      continue;
    }
    any = true;
    if (hi <= lo) hi = lo + 1.0;
    constexpr int kBins = 30;
    const double w = (hi - lo) / kBins;
    std::string plot;
    for (std::size_t ci = 0; ci < r.controllers.size(); ++ci) {
      std::array<int, kBins> n{};
      for (const auto& k : r.controllers[ci].cases) {
        if (!std::isfinite(k.figures[f])) continue;
        ++n[static_cast<std::size_t>(std::clamp(static_cast<int>((k.figures[f] - lo) / w), 0, kBins - 1))];
      }
      std::string dat = "# bin_centre cases\n";
      for (int b = 0; b < kBins; ++b) dat += fmt::format("{} {}\n", lo + (b + 0.5) * w, n[static_cast<std::size_t>(b)]);
      const std::string file = (d / "figures" / "data" / fmt::format("robustness-{}-{}.dat", kTable7Figures[f], ci)).string();
      write_file(file, dat);
      plot += fmt::format("{}{} using 1:2 with boxes lc rgb '{}' title \"{}\"", plot.empty() ? "" : ", ",
                          gnuplot_quote(file), kSeriesColour[ci % 8], r.controllers[ci].controller);
    }
    script += fmt::format("set title \"{}\"\nset boxwidth {}\nset yrange [0:*]\nset ylabel \"cases\"\nplot {}\n",
                          kFigureTitle[f], w, plot);
  }
  script += "unset multiplot\n";
  if (any) {
    std::string err;
    if (run_gnuplot(script, &err)) {
      out.figures.push_back("figures/robustness.png");
    } else {
      out.warnings.push_back("figures/robustness.png: " + err);
    }
  }

  // ---- robustness.md
  std::string md = fmt::format("# Robustness: {}\n\n", r.study);
  md += fmt::format(
      "Each controller on every sampled true robot and patient of the study, each with every seed: {} runs, {} with "
      "results. A *case* is one sampled robot with one seed; its figures are read as the paper's Table 7: without a "
      "subject from the scenario without one, with subjects the worst over the subject scenarios and both axes. ME "
      "and AE are in % of the desired angle's peak-to-peak range, RMSD in degrees. Median [5th, 95th percentile] and "
      "the worst case over the cases (docs/studies.md, \"Robustness\").\n\n",
      r.tasks, r.with_results);
  md += "| controller | cases |";
  for (const auto* t : kFigureTitle) md += std::string(" ") + t + " |";
  md += "\n|---|---|---|---|---|---|---|---|\n";
  for (const auto& c : r.controllers) {
    md += c.unevaluated == 0 ? fmt::format("| {} | {} |", display_name(c.controller), c.cases.size())
                             : fmt::format("| {} | {} ({} with every run evaluated) |", display_name(c.controller),
                                           c.cases.size(), c.cases.size() - c.unevaluated);
    for (std::size_t f = 0; f < 6; ++f) {
      const Distribution& ds = c.figures[f].distribution;
      md += ds.n == 0 ? " – |" : fmt::format(" {} [{}, {}], worst {} |", num(ds.median), num(ds.p05), num(ds.p95),
                                              num(ds.max));
    }
    md += "\n";
  }
  for (const auto& peer : table7_peers()) {
    md += fmt::format("| {} (published) | |", peer.reference);
    for (const double v : {peer.me_pct_no_subject, peer.ae_pct_no_subject, peer.rmsd_deg_no_subject,
                           peer.me_pct_subject, peer.ae_pct_subject, peer.rmsd_deg_subject}) {
      md += std::isfinite(v) ? fmt::format(" {:g} |", v) : std::string(" * |");
    }
    md += "\n";
  }
  md += "\nThe published rows are Table 7's (\"*\": not reported).\n\n";
  md += "## The supervisor\n\n";
  for (const auto& c : r.controllers) {
    md += fmt::format("- **{}**: {} of {} runs stopped ({:.1f} %)", display_name(c.controller), c.stopped, c.runs,
                      c.runs ? 100.0 * static_cast<double>(c.stopped) / static_cast<double>(c.runs) : 0.0);
    if (!c.stop_rules.empty()) {
      std::string rules;
      for (const auto& [rule, n] : c.stop_rules) rules += (rules.empty() ? "" : ", ") + fmt::format("`{}` {}", rule, n);
      md += ": " + rules;
    }
    if (c.failed > 0) md += fmt::format("; {} run(s) failed (their cases have no figures)", c.failed);
    md += ".";
    if (c.unevaluated > 0) {
      md += fmt::format(" {} of its {} cases have a run the supervisor stopped: that half of the case (without or "
                        "with subjects) has no figures and is left out of the distributions above, which are "
                        "therefore of the runs the supervisor let finish.",
                        c.unevaluated, c.cases.size());
    }
    md += "\n";
  }
  md += "\n";
  md += "## Worst cases\n\nThe case behind each figure's worst value: its seed and sampled parameters.\n\n";
  std::vector<std::string> keys;
  for (const auto& c : r.controllers) {
    for (const auto& k : c.cases) {
      for (const auto& p : k.parameters) {
        if (std::find(keys.begin(), keys.end(), p.key) == keys.end()) keys.push_back(p.key);
      }
    }
  }
  md += "| controller | figure | worst | seed | stopped runs |";
  for (const auto& k : keys) md += " `" + k + "` |";
  md += "\n|---|---|---|---|---|";
  for (std::size_t i = 0; i < keys.size(); ++i) md += "---|";
  md += "\n";
  for (const auto& c : r.controllers) {
    for (std::size_t f = 0; f < 6; ++f) {
      const auto& fd = c.figures[f];
      if (fd.distribution.n == 0) continue;
      const RobustnessCase& w = c.cases[fd.worst];
      md += fmt::format("| {} | {} | {} | {} | {} of {} |", display_name(c.controller), kFigureTitle[f],
                        num(fd.distribution.max), w.seed, w.stopped, w.runs);
      for (const auto& k : keys) {
        std::string v = "–";
        for (const auto& p : w.parameters) {
          if (p.key != k) continue;
          const auto x = parameter_number(p.value);
          v = x ? fmt::format("{:.4g}", *x) : p.value;
        }
        md += " " + v + " |";
      }
      md += "\n";
    }
  }
  md += "\n";
  if (!out.figures.empty()) {
    md += "## Figure\n\n![Histograms of the six Table 7 figures over the cases, per controller]"
          "(figures/robustness.png)\n\n";
  }
  if (!out.warnings.empty()) {
    md += "## Warnings\n\n";
    for (const auto& w : out.warnings) md += "- " + w + "\n";
  }
  md += "\nEvery metric against every sampled parameter, and their rank correlations: `report/report.md`.\n";
  out.page = (d / "robustness.md").string();
  write_file(out.page, md);
  return out;
}

}  // namespace softankle::experiment
