#include "softankle/experiment/figures.hpp"
#include "softankle/experiment/report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <mutex>

#include "softankle/experiment/plot.hpp"

namespace softankle::experiment {

namespace fs = std::filesystem;

namespace {

constexpr const char* kActuatorColour[3] = {"#1f77b4", "#d62728", "#2ca02c"};
constexpr const char* kAxisColour[2] = {"#1f77b4", "#d62728"};
constexpr const char* kSubjectColour[5] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"};
constexpr const char* kAxisName[2] = {"{/Symbol q}", "{/Symbol f}"};

// A figure to draw: its data files (written first) and its gnuplot script.
struct FigureJob {
  FigureSpec spec;
  std::function<void()> write_data;  // throws std::runtime_error when a file cannot be written
  std::string script;
};

// Columns of a Series over [from_s, to_s) written as a whitespace-separated table with a header comment.
struct Column {
  std::string name;
  std::function<double(std::size_t)> value;
};

void write_table(const std::string& path, const Series& s, double from_s, double to_s,
                 const std::vector<Column>& cols) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) throw std::runtime_error("cannot write " + path);
  std::fputs("# t_s", f);
  for (const auto& c : cols) std::fprintf(f, " %s", c.name.c_str());
  std::fputc('\n', f);
  for (std::size_t k = 0; k < s.t_s.size(); ++k) {
    const double t = s.t_s[k];
    if (!(t >= from_s && t < to_s)) continue;
    std::fprintf(f, "%.4f", t);
    for (const auto& c : cols) std::fprintf(f, " %.6g", c.value(k));
    std::fputc('\n', f);
  }
  const bool ok = std::ferror(f) == 0;
  if (std::fclose(f) != 0 || !ok) throw std::runtime_error("cannot write " + path);
}

std::string q(const std::string& path) { return gnuplot_quote(path); }

std::string header(const std::string& png, int width, int height, int rows, int cols, const std::string& title) {
  return fmt::format(
      "set terminal pngcairo size {},{} enhanced font 'Sans,10' linewidth 1.2\n"
      "set output {}\n"
      "set grid lc rgb '#dddddd'\n"
      "set key top right box opaque samplen 2 font ',9'\n"
      "set multiplot layout {},{} title \"{}\" font ',12'\n",
      width, height, q(png), rows, cols, title);
}

const RunRecord* find_run(const ReproduceResult& r, Experiment e, const std::string& c, int subject = 0) {
  return r.find(e, c, subject);
}

bool has_estimate(const RunRecord& run) {
  for (std::size_t j = 0; j < 2; ++j) {
    for (double v : run.series.tau_d_hat_nm[j]) {
      if (v != 0.0) return true;
    }
  }
  return false;
}

std::string data_path(const std::string& out_dir, const std::string& id, const std::string& tag) {
  return (fs::path(out_dir) / "figures" / "data" / (id + "-" + tag + ".dat")).string();
}

// ---- the figures

// One panel of the actuators' figures from a table whose columns 2-4 are the desired positions, 5-7 the measured ones
// and 8-10 their errors [mm]: desired (dashed) and measured positions, or the errors.
std::string actuator_panel(const std::string& d, bool errors) {
  std::string sc = errors ? "set ylabel 'error x - x_d (mm)'\nplot " : "set ylabel 'actuator position (mm)'\nplot ";
  for (int i = 0; i < 3; ++i) {
    const char* sep = i < 2 ? ", " : "\n";
    sc += errors ? fmt::format("{} u 1:{} w l lc rgb '{}' t 'e_{}'{}", d, 8 + i, kActuatorColour[i], i + 1, sep)
                 : fmt::format("{} u 1:{} w l lc rgb '{}' dt 2 t 'x_{{{},d}}', {} u 1:{} w l lc rgb '{}' t 'x_{}'{}", d,
                               2 + i, kActuatorColour[i], i + 1, d, 5 + i, kActuatorColour[i], i + 1, sep);
  }
  return sc;
}

// Figure 5: step response, actuator positions and errors.
FigureJob step_figure(const ReproduceResult& r, const std::string& dir) {
  FigureJob job;
  job.spec = {"fig5-step", "figures/fig5-step.png",
              "Step response (paper Figure 5): desired (dashed) and measured actuator positions, and their errors."};
  const auto& cs = r.options.controllers;
  const double ts = r.protocol.step_time_s, te = step_duration_s(r.protocol);
  const double from = std::max(0.0, ts - 2.0);
  std::vector<std::pair<std::string, const RunRecord*>> runs;
  for (const auto& c : cs) runs.emplace_back(c, find_run(r, Experiment::kStep, c));
  job.write_data = [runs, dir, from, te]() {
    for (const auto& [c, run] : runs) {
      const Series& s = run->series;
      std::vector<Column> cols;
      for (std::size_t i = 0; i < 3; ++i) cols.push_back({fmt::format("x{}_d_mm", i + 1), [&s, i](std::size_t k) { return s.x_desired_mm[i][k]; }});
      for (std::size_t i = 0; i < 3; ++i) cols.push_back({fmt::format("x{}_mm", i + 1), [&s, i](std::size_t k) { return s.x_mm[i][k]; }});
      for (std::size_t i = 0; i < 3; ++i) {
        cols.push_back({fmt::format("e{}_mm", i + 1),
                        [&s, i](std::size_t k) { return s.x_mm[i][k] - s.x_desired_mm[i][k]; }});
      }
      write_table(data_path(dir, "fig5-step", c), s, from, te + 1.0, cols);
    }
  };
  const int n = static_cast<int>(cs.size());
  std::string sc = header((fs::path(dir) / job.spec.file).string(), 520 * n + 80, 820, 2, n,
                          "Step response: actuator positions");
  for (int row = 0; row < 2; ++row) {
    for (const auto& c : cs) {
      const std::string d = q(data_path(dir, "fig5-step", c));
      sc += fmt::format("set title '{}' noenhanced\nset xlabel 'time (s)'\nset xrange [{}:{}]\n", display_name(c), from, te);
      sc += actuator_panel(d, row == 1);
    }
  }
  sc += "unset multiplot\n";
  job.script = sc;
  return job;
}

// Figures 6 and 7: sine without subject, actuators or angles.
FigureJob sine_figure(const ReproduceResult& r, const std::string& dir, bool angles) {
  FigureJob job;
  const std::string id = angles ? "fig7-sine-angles" : "fig6-sine-actuators";
  job.spec = {id, "figures/" + id + ".png",
              angles ? "Sine without subject (paper Figure 7): desired (dashed) and measured angles, and their errors."
                     : "Sine without subject (paper Figure 6): desired (dashed) and measured actuator positions, and "
                       "their errors."};
  const auto& cs = r.options.controllers;
  const double from = r.protocol.approach_s, to = sine_duration_s(r.protocol);
  std::vector<std::pair<std::string, const RunRecord*>> runs;
  for (const auto& c : cs) runs.emplace_back(c, find_run(r, Experiment::kSineNoSubject, c));
  job.write_data = [runs, dir, id, angles]() {
    for (const auto& [c, run] : runs) {
      const Series& s = run->series;
      std::vector<Column> cols;
      if (angles) {
        for (std::size_t j = 0; j < 2; ++j) cols.push_back({fmt::format("q{}_d_deg", j), [&s, j](std::size_t k) { return s.q_desired_deg[j][k]; }});
        for (std::size_t j = 0; j < 2; ++j) cols.push_back({fmt::format("q{}_deg", j), [&s, j](std::size_t k) { return s.q_deg[j][k]; }});
        for (std::size_t j = 0; j < 2; ++j) {
          cols.push_back({fmt::format("e{}_deg", j), [&s, j](std::size_t k) { return s.q_deg[j][k] - s.q_desired_deg[j][k]; }});
        }
      } else {
        for (std::size_t i = 0; i < 3; ++i) cols.push_back({fmt::format("x{}_d_mm", i + 1), [&s, i](std::size_t k) { return s.x_desired_mm[i][k]; }});
        for (std::size_t i = 0; i < 3; ++i) cols.push_back({fmt::format("x{}_mm", i + 1), [&s, i](std::size_t k) { return s.x_mm[i][k]; }});
        for (std::size_t i = 0; i < 3; ++i) {
          cols.push_back({fmt::format("e{}_mm", i + 1), [&s, i](std::size_t k) { return s.x_mm[i][k] - s.x_desired_mm[i][k]; }});
        }
      }
      write_table(data_path(dir, id, c), s, 0.0, 1e9, cols);
    }
  };
  const int n = static_cast<int>(cs.size());
  std::string sc = header((fs::path(dir) / job.spec.file).string(), 560 * n + 80, 820, 2, n,
                          angles ? "Sine without subject: platform angles" : "Sine without subject: actuator positions");
  for (int row = 0; row < 2; ++row) {
    for (const auto& c : cs) {
      const std::string d = q(data_path(dir, id, c));
      sc += fmt::format("set title '{}' noenhanced\nset xlabel 'time (s)'\nset xrange [0:{}]\n", display_name(c), to);
      sc += fmt::format("set arrow 1 from {},graph 0 to {},graph 1 nohead dt 3 lc rgb '#888888'\n", from, from);
      if (angles && row == 0) {
        sc += "set ylabel 'angle (deg)'\nplot ";
        for (int j = 0; j < 2; ++j) {
          sc += fmt::format("{} u 1:{} w l lc rgb '{}' dt 2 t '{}_d', {} u 1:{} w l lc rgb '{}' t '{}'{}", d, 2 + j,
                            kAxisColour[j], kAxisName[j], d, 4 + j, kAxisColour[j], kAxisName[j], j < 1 ? ", " : "\n");
        }
      } else if (angles) {
        sc += "set ylabel 'angle error (deg)'\nplot ";
        for (int j = 0; j < 2; ++j) {
          sc += fmt::format("{} u 1:{} w l lc rgb '{}' t 'e_{}'{}", d, 6 + j, kAxisColour[j], kAxisName[j], j < 1 ? ", " : "\n");
        }
      } else {
        sc += actuator_panel(d, row == 1);
      }
    }
  }
  sc += "unset multiplot\n";
  job.script = sc;
  return job;
}

// Figure 8: angle errors with each subject (and without, in grey).
FigureJob subjects_figure(const ReproduceResult& r, const std::string& dir) {
  FigureJob job;
  job.spec = {"fig8-subject-errors", "figures/fig8-subject-errors.png",
              "Sine with subjects (paper Figure 8): angle errors with each subject, and without a subject (grey)."};
  const auto& cs = r.options.controllers;
  const auto& subjects = r.options.subjects;
  const double from = r.protocol.approach_s, to = sine_duration_s(r.protocol);
  struct Item {
    std::string tag;
    const RunRecord* run;
  };
  std::vector<Item> items;
  for (const auto& c : cs) {
    if (const RunRecord* none = find_run(r, Experiment::kSineNoSubject, c)) items.push_back({c + "-none", none});
    for (int s : subjects) items.push_back({c + "-s" + std::to_string(s), find_run(r, Experiment::kSineSubject, c, s)});
  }
  job.write_data = [items, dir, from]() {
    for (const auto& it : items) {
      const Series& s = it.run->series;
      std::vector<Column> cols;
      for (std::size_t j = 0; j < 2; ++j) {
        cols.push_back({fmt::format("e{}_deg", j), [&s, j](std::size_t k) { return s.q_deg[j][k] - s.q_desired_deg[j][k]; }});
      }
      write_table(data_path(dir, "fig8-subject-errors", it.tag), s, from, 1e9, cols);
    }
  };
  const int n = static_cast<int>(cs.size());
  std::string sc = header((fs::path(dir) / job.spec.file).string(), 560 * n + 80, 820, 2, n,
                          "Sine with subjects: angle errors");
  for (int j = 0; j < 2; ++j) {
    for (const auto& c : cs) {
      sc += fmt::format("set title '{}' noenhanced\nset xlabel 'time (s)'\nset xrange [{}:{}]\n", display_name(c), from, to);
      sc += fmt::format("set ylabel '{} error (deg)'\nplot ", kAxisName[j]);
      std::vector<std::string> parts;
      if (find_run(r, Experiment::kSineNoSubject, c)) {
        parts.push_back(fmt::format("{} u 1:{} w l lc rgb '#aaaaaa' t 'no subject'",
                                    q(data_path(dir, "fig8-subject-errors", c + "-none")), 2 + j));
      }
      for (std::size_t k = 0; k < subjects.size(); ++k) {
        const int s = subjects[k];
        parts.push_back(fmt::format("{} u 1:{} w l lc rgb '{}' t 'subject {}'",
                                    q(data_path(dir, "fig8-subject-errors", c + "-s" + std::to_string(s))), 2 + j,
                                    kSubjectColour[(s - 1) % 5], s));
      }
      for (std::size_t k = 0; k < parts.size(); ++k) sc += parts[k] + (k + 1 < parts.size() ? ", " : "\n");
    }
  }
  sc += "unset multiplot\n";
  job.script = sc;
  return job;
}

// Figure 9: the estimated disturbance against the subject's actual torque.
FigureJob estimate_figure(const ReproduceResult& r, const std::string& dir, const std::vector<std::string>& cs,
                          int subject) {
  FigureJob job;
  job.spec = {"fig9-disturbance-estimate", "figures/fig9-disturbance-estimate.png",
              fmt::format("Sine with subject {} (paper Figure 9): the observer's estimated disturbance against the "
                          "subject's actual torque on the platform, per axis.",
                          subject)};
  const double from = r.protocol.approach_s, to = sine_duration_s(r.protocol);
  std::vector<std::pair<std::string, const RunRecord*>> runs;
  for (const auto& c : cs) runs.emplace_back(c, find_run(r, Experiment::kSineSubject, c, subject));
  job.write_data = [runs, dir]() {
    for (const auto& [c, run] : runs) {
      const Series& s = run->series;
      std::vector<Column> cols;
      for (std::size_t j = 0; j < 2; ++j) cols.push_back({fmt::format("tau_d_hat{}_Nm", j), [&s, j](std::size_t k) { return s.tau_d_hat_nm[j][k]; }});
      for (std::size_t j = 0; j < 2; ++j) cols.push_back({fmt::format("tau_human{}_Nm", j), [&s, j](std::size_t k) { return s.human_torque_nm[j][k]; }});
      write_table(data_path(dir, "fig9-disturbance-estimate", c), s, 0.0, 1e9, cols);
    }
  };
  const int n = static_cast<int>(cs.size());
  std::string sc = header((fs::path(dir) / job.spec.file).string(), 620 * n + 80, 820, 2, n,
                          fmt::format("Estimated disturbance and the torque of subject {}", subject));
  for (int j = 0; j < 2; ++j) {
    for (const auto& c : cs) {
      const std::string d = q(data_path(dir, "fig9-disturbance-estimate", c));
      sc += fmt::format("set title '{}' noenhanced\nset xlabel 'time (s)'\nset xrange [{}:{}]\n", display_name(c), from, to);
      sc += fmt::format("set ylabel 'torque about {} (N m)'\n", kAxisName[j]);
      sc += fmt::format("plot {} u 1:{} w l lc rgb '#d62728' t 'estimated {{/Symbol t}}_d', "
                        "{} u 1:{} w l lc rgb '#000000' dt 2 lw 1.5 t 'subject (actual)'\n",
                        d, 2 + j, d, 4 + j);
    }
  }
  sc += "unset multiplot\n";
  job.script = sc;
  return job;
}

// Figure 10: the control output (pressure commands), whole window and a 2-s zoom.
FigureJob control_figure(const ReproduceResult& r, const std::string& dir, Experiment e, int subject) {
  FigureJob job;
  const std::string what = e == Experiment::kSineSubject ? fmt::format("with subject {}", subject) : "without subject";
  job.spec = {"fig10-control-output", "figures/fig10-control-output.png",
              fmt::format("Control output (paper Figure 10): the pressure commands of the three valves on the sine {}; "
                          "below, a 2-s zoom where chattering shows.",
                          what)};
  const auto& cs = r.options.controllers;
  const double from = r.protocol.approach_s, to = sine_duration_s(r.protocol);
  const auto [z0, z1] = zoom_window_s(r.protocol);
  std::vector<std::pair<std::string, const RunRecord*>> runs;
  for (const auto& c : cs) runs.emplace_back(c, find_run(r, e, c, subject));
  job.write_data = [runs, dir]() {
    for (const auto& [c, run] : runs) {
      const Series& s = run->series;
      std::vector<Column> cols;
      for (std::size_t i = 0; i < 3; ++i) cols.push_back({fmt::format("p{}_cmd_bar", i + 1), [&s, i](std::size_t k) { return s.pressure_cmd_bar[i][k]; }});
      write_table(data_path(dir, "fig10-control-output", c), s, 0.0, 1e9, cols);
      // The zoom at every control period.
      Series z;
      z.t_s = s.zoom_t_s;
      std::vector<Column> zc;
      for (std::size_t i = 0; i < 3; ++i) zc.push_back({fmt::format("p{}_cmd_bar", i + 1), [&s, i](std::size_t k) { return s.zoom_pressure_cmd_bar[i][k]; }});
      write_table(data_path(dir, "fig10-control-output", c + "-zoom"), z, 0.0, 1e9, zc);
    }
  };
  const int n = static_cast<int>(cs.size());
  std::string sc = header((fs::path(dir) / job.spec.file).string(), 560 * n + 80, 820, 2, n,
                          "Control output: valve pressure commands (sine " + what + ")");
  for (int row = 0; row < 2; ++row) {
    for (const auto& c : cs) {
      const std::string d = q(data_path(dir, "fig10-control-output", row == 0 ? c : c + "-zoom"));
      sc += fmt::format("set title '{}{}' noenhanced\nset xlabel 'time (s)'\nset xrange [{}:{}]\n", display_name(c),
                        row == 0 ? "" : " (zoom, every control period)", row == 0 ? from : z0, row == 0 ? to : z1);
      sc += "set ylabel 'pressure command (bar)'\nplot ";
      for (int i = 0; i < 3; ++i) {
        sc += fmt::format("{} u 1:{} w l lc rgb '{}' t 'p_{{{},cmd}}'{}", d, 2 + i, kActuatorColour[i], i + 1,
                          i < 2 ? ", " : "\n");
      }
    }
  }
  sc += "unset multiplot\n";
  job.script = sc;
  return job;
}

// Figure 11: the sudden-resistance test.
FigureJob disturbance_figure(const ReproduceResult& r, const std::string& dir) {
  FigureJob job;
  job.spec = {"fig11-disturbance", "figures/fig11-disturbance.png",
              "Sudden resistance (paper Figure 11): desired (dashed) and measured actuator positions; below, the "
              "actuator errors with the force at the toe (right axis)."};
  const auto& cs = r.options.controllers;
  const double to = disturbance_duration_s(r.protocol), from = r.protocol.approach_s;
  std::vector<std::pair<std::string, const RunRecord*>> runs;
  for (const auto& c : cs) runs.emplace_back(c, find_run(r, Experiment::kDisturbance, c));
  job.write_data = [runs, dir]() {
    for (const auto& [c, run] : runs) {
      const Series& s = run->series;
      std::vector<Column> cols;
      for (std::size_t i = 0; i < 3; ++i) cols.push_back({fmt::format("x{}_d_mm", i + 1), [&s, i](std::size_t k) { return s.x_desired_mm[i][k]; }});
      for (std::size_t i = 0; i < 3; ++i) cols.push_back({fmt::format("x{}_mm", i + 1), [&s, i](std::size_t k) { return s.x_mm[i][k]; }});
      for (std::size_t i = 0; i < 3; ++i) {
        cols.push_back({fmt::format("e{}_mm", i + 1), [&s, i](std::size_t k) { return s.x_mm[i][k] - s.x_desired_mm[i][k]; }});
      }
      cols.push_back({"f_ext_N", [&s](std::size_t k) { return s.external_force_n[k]; }});
      write_table(data_path(dir, "fig11-disturbance", c), s, 0.0, 1e9, cols);
    }
  };
  const int n = static_cast<int>(cs.size());
  std::string sc = header((fs::path(dir) / job.spec.file).string(), 600 * n + 80, 820, 2, n,
                          "Sudden resistance at the toe");
  for (int row = 0; row < 2; ++row) {
    for (const auto& c : cs) {
      const std::string d = q(data_path(dir, "fig11-disturbance", c));
      sc += fmt::format("set title '{}' noenhanced\nset xlabel 'time (s)'\nset xrange [{}:{}]\n", display_name(c), from, to);
      if (row == 0) {
        sc += "unset y2tics\nunset y2label\nset ylabel 'actuator position (mm)'\nplot ";
        for (int i = 0; i < 3; ++i) {
          sc += fmt::format("{} u 1:{} w l lc rgb '{}' dt 2 t 'x_{{{},d}}', {} u 1:{} w l lc rgb '{}' t 'x_{}'{}", d, 2 + i,
                            kActuatorColour[i], i + 1, d, 5 + i, kActuatorColour[i], i + 1, i < 2 ? ", " : "\n");
        }
      } else {
        sc += "set ylabel 'error x - x_d (mm)'\nset y2label 'force at the toe (N)'\nset y2tics\nset y2range [0:*]\n";
        sc += fmt::format("plot {} u 1:11 axes x1y2 w filledcurves y1=0 fs transparent solid 0.15 noborder lc rgb '#555555' "
                          "t 'force', ",
                          d);
        for (int i = 0; i < 3; ++i) {
          sc += fmt::format("{} u 1:{} w l lc rgb '{}' t 'e_{}'{}", d, 8 + i, kActuatorColour[i], i + 1, i < 2 ? ", " : "\n");
        }
      }
    }
  }
  sc += "unset multiplot\n";
  job.script = sc;
  return job;
}

std::string sweep_script(const SweepResult& s, const std::string& png, const std::string& data) {
  std::vector<std::string> cs;
  for (const auto& [c, f] : s.breakdown_hz) cs.push_back(c);
  double fmin = 1e9, fmax = 0.0;
  for (const auto& p : s.points) {
    fmin = std::min(fmin, p.frequency_hz);
    fmax = std::max(fmax, p.frequency_hz);
  }
  std::string sc = header(png, 1100, 460, 1, 2, "Frequency sweep of the sine without subject");
  sc += fmt::format("set xlabel 'frequency (Hz)'\nset logscale x\nset format x '%g'\nset xrange [{}:{}]\n"
                    "set key top left reverse Left\n",
                    fmin / 1.25, fmax * 1.25);
  sc += fmt::format("set ylabel 'worst-axis ME (% of peak-to-peak)'\nset title 'maximum error'\n"
                    "set arrow 1 from graph 0,first {0} to graph 1,first {0} nohead dt 3 lc rgb '#888888'\nplot ",
                    s.breakdown_me_pct);
  for (std::size_t k = 0; k < cs.size(); ++k) {
    sc += fmt::format("{} index {} u 1:2 w lp pt 7 ps 0.7 lc rgb '{}' t '{}' noenhanced{}", q(data), k,
                      kSubjectColour[k % 5], display_name(cs[k]), k + 1 < cs.size() ? ", " : "\n");
  }
  sc += "unset arrow 1\nset ylabel 'amplitude ratio |q| / |q_d|'\nset title 'amplitude ratio ({/Symbol f})'\n"
        "set arrow 2 from graph 0,first 1 to graph 1,first 1 nohead dt 3 lc rgb '#888888'\nplot ";
  for (std::size_t k = 0; k < cs.size(); ++k) {
    sc += fmt::format("{} index {} u 1:4 w lp pt 7 ps 0.7 lc rgb '{}' t '{}' noenhanced{}", q(data), k,
                      kSubjectColour[k % 5], display_name(cs[k]), k + 1 < cs.size() ? ", " : "\n");
  }
  sc += "unset multiplot\n";
  return sc;
}

void write_sweep_data(const SweepResult& s, const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) throw std::runtime_error("cannot write " + path);
  bool first = true;
  for (const auto& [c, bd] : s.breakdown_hz) {
    if (!first) std::fputs("\n\n", f);
    first = false;
    std::fprintf(f, "# %s: frequency_hz me_pct rmsd_deg amplitude_ratio_phi phase_lag_phi_deg\n", c.c_str());
    for (const auto& p : s.points) {
      if (p.controller != c || !p.ok) continue;
      std::fprintf(f, "%.6g %.6g %.6g %.6g %.6g\n", p.frequency_hz, p.percent.me_pct, p.percent.rmsd_deg,
                   p.amplitude_ratio[1], p.phase_lag_deg[1]);
    }
  }
  const bool ok = std::ferror(f) == 0;
  if (std::fclose(f) != 0 || !ok) throw std::runtime_error("cannot write " + path);
}

// reproduce --uncertainty: the distribution of each controller's Table-7 figures over the calibrated sample.
FigureJob uncertainty_figure(const ReproduceResult& r, const std::string& dir) {
  FigureJob job;
  job.spec = {"table7-uncertainty", "figures/table7-uncertainty.png",
              "Table 7 over the calibrated sample: each robot-seed pair's worst-axis ME and AE (% of the desired "
              "peak-to-peak range) and RMSD (deg), without and with subjects (points), their median and 90 % interval "
              "(bars), and the default robot's figure (black cross)."};
  const UncertaintyResult u = *r.uncertainty;
  std::vector<std::pair<std::string, Table7Row>> defaults;
  for (const auto& c : u.controllers) defaults.emplace_back(c.controller, table7_row(r, c.controller));
  const std::string points = data_path(dir, "table7-uncertainty", "points");
  const std::string bars = data_path(dir, "table7-uncertainty", "bars");
  static const char* const kMetric[3] = {"me_pct", "ae_pct", "rmsd_deg"};
  job.write_data = [u, defaults, points, bars]() {
    std::FILE* fp = std::fopen(points.c_str(), "w");
    std::FILE* fb = std::fopen(bars.c_str(), "w");
    if (fp == nullptr || fb == nullptr) {
      if (fp != nullptr) std::fclose(fp);
      if (fb != nullptr) std::fclose(fb);
      throw std::runtime_error("cannot write " + points);
    }
    std::fputs("# metric condition controller value\n", fp);
    std::fputs("# metric condition controller median p05 p95 default\n", fb);
    for (std::size_t ci = 0; ci < u.controllers.size(); ++ci) {
      const auto& c = u.controllers[ci];
      for (std::size_t m = 0; m < 3; ++m) {
        for (int cond = 0; cond < 2; ++cond) {
          const std::string key = std::string(cond == 0 ? "no_subject." : "with_subject.") + kMetric[m];
          for (const auto& [k, values] : c.table7_values) {
            if (k != key) continue;
            for (double v : values) std::fprintf(fp, "%zu %d %zu %.6g\n", m, cond, ci, v);
          }
          for (const auto& [k, iv] : c.table7) {
            if (k != key) continue;
            const Table7Row& t = defaults[ci].second;
            const PercentMetrics& pm = cond == 0 ? t.no_subject : t.with_subject;
            const double def = m == 0 ? pm.me_pct : m == 1 ? pm.ae_pct : pm.rmsd_deg;
            std::fprintf(fb, "%zu %d %zu %.6g %.6g %.6g %.6g\n", m, cond, ci, iv.median, iv.p05, iv.p95, def);
          }
        }
      }
    }
    const bool ok = std::fclose(fp) == 0;
    if (std::fclose(fb) != 0 || !ok) throw std::runtime_error("cannot write " + points);
  };
  const std::size_t n = u.controllers.size();
  std::string sc = header((fs::path(dir) / job.spec.file).string(), 1500, 520, 1, 3,
                          fmt::format("Table 7 over the calibrated sample ({} robots x {} seed{})", u.sets, u.seeds,
                                      u.seeds == 1 ? "" : "s"));
  static const char* const kTitle[3] = {"ME (% of the range)", "AE (% of the range)", "RMSD (deg)"};
  for (std::size_t m = 0; m < 3; ++m) {
    sc += fmt::format("set title '{}'\nset xtics ('no subject' 0, 'with subjects' 1)\nset xrange [-0.5:1.5]\n"
                      "set yrange [0:*]\nplot ",
                      kTitle[m]);
    std::vector<std::string> parts;
    for (std::size_t ci = 0; ci < n; ++ci) {
      const double off = (static_cast<double>(ci) - 0.5 * static_cast<double>(n - 1)) * 0.3;
      const char* colour = kSeriesColour[ci % kSeriesColour.size()];
      // Both coordinates of the other panels' rows are undefined, so that they do not count in the autoscale.
      const std::string sel = fmt::format("($1=={} && $3=={})", m, ci);
      parts.push_back(fmt::format("{} u ({} ? $2 + {} + 0.14 * (rand(0) - 0.5) : 1/0):({} ? $4 : 1/0) w p pt 7 "
                                  "ps 0.4 lc rgb '#90{}' notitle",
                                  q(points), sel, off, sel, colour + 1));
      parts.push_back(fmt::format("{} u ({} ? $2 + {} : 1/0):({} ? $4 : 1/0):({} ? $5 : 1/0):({} ? $6 : 1/0) w yerrorbars pt 5 ps 1.1 lw 3 "
                                  "lc rgb '{}' t '{}: median, 90 %' noenhanced",
                                  q(bars), sel, off, sel, sel, sel, colour,
                                  display_name(u.controllers[ci].controller)));
      parts.push_back(fmt::format("{} u ({} ? $2 + {} : 1/0):({} ? $7 : 1/0) w p pt 2 ps 1.8 lw 2 lc rgb 'black' "
                                  "t '{}'",
                                  q(bars), sel, off, sel, ci == 0 ? "default robot" : ""));
    }
    for (std::size_t k = 0; k < parts.size(); ++k) sc += parts[k] + (k + 1 < parts.size() ? ", " : "\n");
  }
  sc += "unset multiplot\n";
  job.script = sc;
  return job;
}

std::vector<FigureJob> figure_jobs(const ReproduceResult& r, const std::string& dir) {
  std::vector<FigureJob> jobs;
  const auto& cs = r.options.controllers;
  auto all = [&](Experiment e, int subject) {
    for (const auto& c : cs) {
      if (r.find(e, c, subject) == nullptr) return false;
    }
    return !cs.empty();
  };
  if (all(Experiment::kStep, 0)) jobs.push_back(step_figure(r, dir));
  if (all(Experiment::kSineNoSubject, 0)) {
    jobs.push_back(sine_figure(r, dir, false));
    jobs.push_back(sine_figure(r, dir, true));
  }
  bool subjects = !r.options.subjects.empty();
  for (int s : r.options.subjects) subjects = subjects && all(Experiment::kSineSubject, s);
  if (subjects) {
    jobs.push_back(subjects_figure(r, dir));
    const int first = r.options.subjects.front();
    std::vector<std::string> with_estimate;
    for (const auto& c : cs) {
      if (has_estimate(*r.find(Experiment::kSineSubject, c, first))) with_estimate.push_back(c);
    }
    if (!with_estimate.empty()) jobs.push_back(estimate_figure(r, dir, with_estimate, first));
    jobs.push_back(control_figure(r, dir, Experiment::kSineSubject, first));
  } else if (all(Experiment::kSineNoSubject, 0)) {
    jobs.push_back(control_figure(r, dir, Experiment::kSineNoSubject, 0));
  }
  if (all(Experiment::kDisturbance, 0)) jobs.push_back(disturbance_figure(r, dir));
  if (r.sweep && !r.sweep->points.empty()) {
    FigureJob j;
    j.spec = {"sweep", "figures/sweep.png",
              "Frequency sweep: worst-axis maximum error (% of the peak-to-peak range) and the amplitude ratio of phi "
              "against the sine's frequency; the dotted line is the breakdown criterion."};
    const std::string data = (fs::path(dir) / "figures" / "data" / "sweep.dat").string();
    const SweepResult sw = *r.sweep;
    j.write_data = [sw, data]() { write_sweep_data(sw, data); };
    j.script = sweep_script(sw, (fs::path(dir) / j.spec.file).string(), data);
    jobs.push_back(j);
  }
  if (r.uncertainty && !r.uncertainty->controllers.empty()) jobs.push_back(uncertainty_figure(r, dir));
  return jobs;
}

}  // namespace

std::vector<FigureSpec> figure_list(const ReproduceResult& r) {
  std::vector<FigureSpec> out;
  for (const auto& j : figure_jobs(r, r.options.out_dir)) out.push_back(j.spec);
  return out;
}

std::vector<std::string> write_figures(const ReproduceResult& r, const std::string& out_dir, unsigned jobs,
                                       std::vector<std::string>* warnings) {
  std::error_code ec;
  fs::create_directories(fs::path(out_dir) / "figures" / "data", ec);
  if (ec) {
    if (warnings) warnings->push_back("figures skipped: cannot create " + (fs::path(out_dir) / "figures").string());
    return {};
  }
  const std::vector<FigureJob> fj = figure_jobs(r, out_dir);
  std::vector<std::string> errors(fj.size());
  std::vector<char> ok(fj.size(), 0);
  parallel_for(fj.size(), jobs, [&](std::size_t k) {
    try {
      fj[k].write_data();
      std::string err;
      if (run_gnuplot(fj[k].script, &err)) {
        ok[k] = 1;
      } else {
        errors[k] = err;
      }
    } catch (const std::exception& e) {
      errors[k] = e.what();
    }
  });
  std::vector<std::string> written;
  bool missing_reported = false;
  for (std::size_t k = 0; k < fj.size(); ++k) {
    if (ok[k]) {
      written.push_back(fj[k].spec.file);
      continue;
    }
    if (warnings == nullptr) continue;
    const bool missing = errors[k].find("not installed") != std::string::npos;
    if (missing && missing_reported) continue;
    missing_reported = missing_reported || missing;
    warnings->push_back(missing ? "figures skipped: " + errors[k] : fj[k].spec.file + " not drawn: " + errors[k]);
  }
  return written;
}

bool write_sweep_figure(const SweepResult& s, const std::string& out_dir, const std::string& file,
                        std::vector<std::string>* warnings) {
  std::error_code ec;
  fs::create_directories(fs::path(out_dir) / "figures" / "data", ec);
  const std::string data = (fs::path(out_dir) / "figures" / "data" / "sweep.dat").string();
  try {
    write_sweep_data(s, data);
  } catch (const std::exception& e) {
    if (warnings) warnings->push_back(e.what());
    return false;
  }
  std::string err;
  const fs::path png = fs::path(out_dir) / file;
  fs::create_directories(png.parent_path(), ec);
  if (!run_gnuplot(sweep_script(s, png.string(), data), &err)) {
    if (warnings) warnings->push_back(file + " not drawn: " + err);
    return false;
  }
  return true;
}

}  // namespace softankle::experiment
