// The compiled part of the Python package `softankle` (docs/python.md): the C++ library's calls with numpy arrays in
// and out. The package's __init__.py wraps these in the documented functions (shapes, defaults, dicts); nothing here
// runs inside a real-time loop, and every long call (a run, a reproduction, a vectorised pose loop) releases the GIL.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <limits>
#include <string_view>
#include <tuple>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "softankle/config/loader.hpp"
#include "softankle/console/console.hpp"
#include "softankle/config/overrides.hpp"
#include "softankle/config/study.hpp"
#include "softankle/control/controller.hpp"
#include "softankle/control/factory.hpp"
#include "softankle/core/error.hpp"
#include "softankle/core/input_file.hpp"
#include "softankle/core/types.hpp"
#include "softankle/experiment/report.hpp"
#include "softankle/config/uncertainty.hpp"
#include "softankle/experiment/calibrate.hpp"
#include "softankle/experiment/reproduce.hpp"
#include "softankle/experiment/simulate.hpp"
#include "softankle/experiment/identify.hpp"
#include "softankle/experiment/study.hpp"
#include "softankle/model/dynamics.hpp"
#include "softankle/model/kinematics.hpp"
#include "softankle/runtime/record.hpp"
#include "softankle/session/assessment.hpp"
#include "softankle/session/database.hpp"
#include "softankle/session/session.hpp"
#include "softankle/sim/plant.hpp"
#include "softankle/sim/scenario.hpp"

namespace py = pybind11;
using namespace softankle;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

// ---- arrays -----------------------------------------------------------------------------------------------------
/// The rows of an (N, k) array (already checked by the Python side; checked again here).
std::size_t rows_of(const Array& a, py::ssize_t k, const char* what) {
  if (a.ndim() != 2 || a.shape(1) != k) {
    throw py::value_error(std::string(what) + " must be an array of shape (N, " + std::to_string(k) + ")");
  }
  return static_cast<std::size_t>(a.shape(0));
}

Array new_array(std::vector<py::ssize_t> shape) { return Array(shape); }

// ---- the log as numpy columns -------------------------------------------------------------------------------------
// Every column of the run's records, SI units in the names (docs/python.md lists them). The columns are views into
// two blocks (float64 and int64), each allocated once: numpy backs a large block with huge pages, so that filling
// 42 000 rows faults in a few pages instead of thousands (docs/performance.md, "Python").
using Row = runtime::LogRecord;

template <typename Visitor>
void visit_columns(Visitor& v) {
  v.integer("cycle", &Row::cycle);
  v.scalar("t_s", &Row::t_s);
  v.scalar("sample_t_s", &Row::sample_t_s);
  v.scalar("period_s", &Row::period_s);
  v.integer("hw_state", &Row::hw_state);
  v.integer("safety_state", &Row::safety_state);
  v.integer("vent", &Row::vent);
  v.integer("loop_flags", &Row::loop_flags);
  v.integer("ctrl_flags", &Row::ctrl_flags);
  v.integer("clip_flags", &Row::clip_flags);
  v.integer("lost_cycles", &Row::lost_cycles);
  v.column("q_rad", &Row::q);
  v.column("q_d_rad", &Row::q_d);
  v.column("x_m", &Row::x);
  v.column("x_d_m", &Row::x_d);
  v.column("p_pa", &Row::p);
  v.column("u_ctrl_v", &Row::u_ctrl);
  v.column("u_v", &Row::u);
  v.column("p_cmd_pa", &Row::p_cmd);
  v.column("f_cmd_n", &Row::f_cmd);
  v.column("s_rad_s", &Row::s);
  v.column("tau_nm", &Row::tau);
  v.column("tau_achieved_nm", &Row::tau_achieved);
  v.column("tau_d_hat_nm", &Row::tau_d_hat);
  v.column("beta_hat", &Row::beta_hat);
  v.column("q_true_rad", &Row::q_true);
  v.column("p_true_pa", &Row::p_true);
  v.column("f_true_n", &Row::f_true);
  v.column("tau_human_nm", &Row::tau_human);
  v.column("tau_voluntary_nm", &Row::tau_voluntary);
  v.column("tau_ext_nm", &Row::tau_ext);
  v.scalar("f_ext_n", &Row::f_ext);
  v.scalar("fault_t_s", &Row::fault_t_s);
}

/// Counts the columns' widths.
struct CountColumns {
  py::ssize_t doubles = 0, integers = 0;
  template <typename T>
  void integer(const char*, T Row::*) { ++integers; }
  void scalar(const char*, double Row::*) { ++doubles; }
  template <std::size_t K>
  void column(const char*, std::array<double, K> Row::*) { doubles += static_cast<py::ssize_t>(K); }
};

/// Fills each column into its place in the blocks and puts its view into the dict.
struct FillColumns {
  std::span<const Row> rows;
  py::dict& out;
  Array doubles;
  py::array_t<std::int64_t> integers;
  double* next_double;
  std::int64_t* next_integer;
  py::ssize_t n() const { return static_cast<py::ssize_t>(rows.size()); }
  template <typename T>
  void integer(const char* name, T Row::*field) {
    py::array_t<std::int64_t> a({n()}, next_integer, integers);
    for (std::size_t i = 0; i < rows.size(); ++i) next_integer[i] = static_cast<std::int64_t>(rows[i].*field);
    next_integer += n();
    out[name] = a;
  }
  void scalar(const char* name, double Row::*field) {
    Array a({n()}, next_double, doubles);
    for (std::size_t i = 0; i < rows.size(); ++i) next_double[i] = rows[i].*field;
    next_double += n();
    out[name] = a;
  }
  template <std::size_t K>
  void column(const char* name, std::array<double, K> Row::*field) {
    Array a({n(), static_cast<py::ssize_t>(K)}, next_double, doubles);
    for (std::size_t i = 0; i < rows.size(); ++i) {
      for (std::size_t k = 0; k < K; ++k) next_double[i * K + k] = (rows[i].*field)[k];
    }
    next_double += n() * static_cast<py::ssize_t>(K);
    out[name] = a;
  }
};

py::dict log_columns(std::span<const Row> rows) {
  CountColumns count;
  visit_columns(count);
  py::dict d;
  const auto n = static_cast<py::ssize_t>(rows.size());
  FillColumns fill{rows, d, Array({std::max<py::ssize_t>(1, count.doubles * n)}),
                   py::array_t<std::int64_t>({std::max<py::ssize_t>(1, count.integers * n)}), nullptr, nullptr};
  fill.next_double = fill.doubles.mutable_data();
  fill.next_integer = fill.integers.mutable_data();
  visit_columns(fill);
  // the rows while the controller drove the robot (before the protective stop and any intervention)
  py::array_t<bool> controlled(n);
  bool* c = controlled.mutable_data();
  for (std::size_t i = 0; i < rows.size(); ++i) c[i] = runtime::controlled(rows[i]);
  d["controlled"] = controlled;
  return d;
}

config::Overrides to_overrides(const std::vector<std::pair<std::string, std::string>>& pairs) {
  config::Overrides o;
  o.reserve(pairs.size());
  for (const auto& [k, v] : pairs) o.push_back({k, v});
  return o;
}

// ---- the simulated robot ------------------------------------------------------------------------------------------
/// A simulated robot on its own: the true robot of a run's setup, stepped by the caller one control period at a time.
class SimRobot {
 public:
  SimRobot(const sim::Scenario& scenario, const config::Overrides& overrides, std::uint64_t seed)
      : setup_((config::check_overrides(overrides), config::prepare_run(scenario, overrides))) {
    build(seed);
  }
  void reset(std::optional<std::uint64_t> seed, const Vec2& q0, double pretension_n) {
    if (seed) build(*seed);
    plant_->reset(q0, pretension_n);
  }
  void step(const Vec3& voltage_v, bool vent) {
    ValveCommand c;
    c.voltage_v = voltage_v;
    c.vent = vent;
    plant_->step(c);
  }
  Measurements measure() {
    Measurements m;
    plant_->measure(&m);
    return m;
  }
  py::dict true_state() const {
    const auto& s = plant_->state();
    py::dict d;
    d["t_s"] = s.t_s;
    d["q_rad"] = s.x.q;
    d["qd_rad_s"] = s.x.qd;
    d["pressure_pa"] = s.x.pressure_pa;
    d["muscle_force_n"] = s.muscle_force_n;
    d["wire_tension_n"] = s.wire_tension_n;
    d["human_torque_nm"] = s.human_torque;
    d["voluntary_torque_nm"] = s.voluntary_torque;
    d["mechanical_energy_j"] = plant_->mechanical_energy();
    return d;
  }
  double period_s() const { return setup_.truth.integrator.control_period_s; }
  std::uint64_t seed() const { return seed_; }
  const sim::RunSetup& setup() const { return setup_; }

 private:
  void build(std::uint64_t seed) {
    sim::PlantConfig pc;
    pc.robot = setup_.truth;
    pc.subject = setup_.subject;
    pc.seed = seed;
    pc.sensor_noise = setup_.scenario.sensor_noise;
    plant_ = std::make_unique<sim::Plant>(pc);
    plant_->reset(setup_.scenario.initial_pose_rad, setup_.scenario.pretension_n);
    seed_ = seed;
  }
  sim::RunSetup setup_;
  std::unique_ptr<sim::Plant> plant_;
  std::uint64_t seed_ = 1;
};

// ---- runs ---------------------------------------------------------------------------------------------------------
runtime::ControllerMaker maker_for(const std::optional<control::ControllerConfig>& cfg,
                                   const config::Overrides& overrides) {
  if (!cfg) return config::default_controller_maker(overrides);
  return [cfg](const std::string& name, const std::string&, const sim::RunSetup& setup) {
    const bool oracle = cfg->oracle || control::parse_controller_name(name).oracle;
    return control::make_controller(name, *cfg, oracle ? setup.truth : setup.nominal);
  };
}

py::tuple simulate(const std::optional<std::string>& scenario_path, const std::optional<sim::Scenario>& scenario,
                   const std::string& controller, const std::string& controller_file,
                   const std::optional<control::ControllerConfig>& controller_config,
                   std::optional<std::uint64_t> seed,
                   const std::vector<std::pair<std::string, std::string>>& overrides, const std::string& out_dir,
                   bool overwrite, bool keep_log) {
  experiment::SimulateRequest req;
  req.scenario_path = scenario_path.value_or("");
  req.controller = controller;
  req.controller_file = controller_file;
  req.out_dir = out_dir;
  req.overwrite = overwrite;
  req.keep_records = keep_log;
  req.overrides = to_overrides(overrides);
  if (seed) {
    req.has_seed_override = true;
    req.seed_override = *seed;
  }
  experiment::SimulateOutcome out;
  {
    py::gil_scoped_release release;
    config::check_overrides(req.overrides);
    const auto maker = maker_for(controller_config, req.overrides);
    out = scenario ? experiment::simulate(*scenario, req, maker) : experiment::simulate(req, maker);
  }
  py::dict log = keep_log ? log_columns(std::span<const runtime::LogRecord>(out.rows)) : py::dict();
  return py::make_tuple(out.summary_json, log);
}

std::string reproduce(const std::string& out_dir, bool overwrite, const std::vector<std::string>& controllers,
                      const std::vector<int>& subjects, const std::vector<std::string>& experiments,
                      std::optional<std::uint64_t> seed, std::optional<double> frequency_hz,
                      std::optional<int> periods, unsigned jobs, bool figures, bool write_logs,
                      const std::string& uncertainty_dir, int uncertainty_seeds) {
  experiment::ReproduceOptions o;
  o.out_dir = out_dir;
  o.overwrite = overwrite;
  o.controllers = controllers;
  o.subjects = subjects;
  o.experiments.clear();
  for (const auto& e : experiments) {
    bool found = false;
    for (auto x : {experiment::Experiment::kStep, experiment::Experiment::kSineNoSubject,
                   experiment::Experiment::kSineSubject, experiment::Experiment::kDisturbance}) {
      if (e == experiment::to_string(x)) {
        o.experiments.push_back(x);
        found = true;
      }
    }
    if (!found) {
      throw Error(Problem{"", "experiments", e, "one of step, sine-no-subject, sine-subject, disturbance"});
    }
  }
  if (seed) o.overrides.seed = *seed;
  if (frequency_hz) o.overrides.frequency_hz = *frequency_hz;
  if (periods) o.overrides.periods = *periods;
  o.jobs = jobs;
  o.figures = figures;
  o.write_logs = write_logs;
  o.uncertainty_dir = uncertainty_dir;
  o.uncertainty_seeds = uncertainty_seeds;
  py::gil_scoped_release release;
  const auto r = experiment::reproduce(o, config::default_controller_maker());
  return r.summary_path;
}

// ---- the kinematics and dynamics over many poses -------------------------------------------------------------------
py::dict ik(const model::RobotParams& robot, const Array& q) {
  const std::size_t n = rows_of(q, 2, "q");
  const auto N = static_cast<py::ssize_t>(n);
  // The four arrays are views into one block: numpy backs a large block with huge pages, so that filling it
  // faults in a few pages instead of thousands (1e5 poses: 12 MB; docs/performance.md, "Python").
  Array block = new_array({15 * N});
  double* b = block.mutable_data();
  Array lengths({N, py::ssize_t{3}}, b, block), actuator({N, py::ssize_t{3}}, b + 3 * N, block),
      contraction({N, py::ssize_t{3}}, b + 6 * N, block), jac({N, py::ssize_t{3}, py::ssize_t{2}}, b + 9 * N, block);
  py::array_t<bool> feasible(N);
  const double* in = q.data();
  double *l = lengths.mutable_data(), *a = actuator.mutable_data(), *c = contraction.mutable_data();
  double* j = jac.mutable_data();
  bool* f = feasible.mutable_data();
  {
    py::gil_scoped_release release;
    model::inverse_kinematics_rows(robot.geometry, robot.muscle, in, n, l, a, c, j, f);
  }
  py::dict d;
  d["wire_length_m"] = lengths;
  d["actuator_mm"] = actuator;
  d["contraction_pct"] = contraction;
  d["jacobian_m_per_rad"] = jac;
  d["tension_feasible"] = feasible;
  return d;
}

py::dict fk(const model::RobotParams& robot, const Array& actuator_mm) {
  const std::size_t n = rows_of(actuator_mm, 3, "actuator_mm");
  const auto N = static_cast<py::ssize_t>(n);
  auto q = new_array({N, 2}), residual = new_array({N});
  py::array_t<std::int64_t> iterations(N);
  py::array_t<bool> converged(N);
  const double* in = actuator_mm.data();
  double *qo = q.mutable_data(), *r = residual.mutable_data();
  std::int64_t* it = iterations.mutable_data();
  bool* ok = converged.mutable_data();
  {
    py::gil_scoped_release release;
    const Vec3 home = model::home_lengths(robot.geometry);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3 x(in[3 * i] * 1e-3, in[3 * i + 1] * 1e-3, in[3 * i + 2] * 1e-3);
      const model::FkResult res = model::forward_kinematics(robot.geometry, home, x, model::FkOptions{});
      qo[2 * i] = res.q[0];
      qo[2 * i + 1] = res.q[1];
      r[i] = res.residual_m;
      it[i] = res.iterations;
      ok[i] = res.converged;
    }
  }
  py::dict d;
  d["q_rad"] = q;
  d["residual_m"] = residual;
  d["iterations"] = iterations;
  d["converged"] = converged;
  return d;
}

/// fn(q_i, qd_i, tau_i) -> K doubles, over N rows; the GIL released.
template <int K, typename Fn>
Array over_poses(const Array& q, const Array* qd, const Array* tau, std::vector<py::ssize_t> shape, Fn fn) {
  const std::size_t n = rows_of(q, 2, "q");
  if (qd && rows_of(*qd, 2, "qd") != n) throw py::value_error("qd must have as many rows as q");
  if (tau && rows_of(*tau, 2, "tau") != n) throw py::value_error("tau must have as many rows as q");
  shape.insert(shape.begin(), static_cast<py::ssize_t>(n));
  Array out = new_array(shape);
  const double* qp = q.data();
  const double* qdp = qd ? qd->data() : nullptr;
  const double* tp = tau ? tau->data() : nullptr;
  double* o = out.mutable_data();
  py::gil_scoped_release release;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2 qi(qp[2 * i], qp[2 * i + 1]);
    const Vec2 qdi = qdp ? Vec2(qdp[2 * i], qdp[2 * i + 1]) : Vec2::Zero();
    const Vec2 ti = tp ? Vec2(tp[2 * i], tp[2 * i + 1]) : Vec2::Zero();
    fn(qi, qdi, ti, o + K * i);
  }
  return out;
}

template <typename M>
void put_matrix(const M& m, double* o) {
  for (int r = 0; r < m.rows(); ++r) {
    for (int c = 0; c < m.cols(); ++c) o[r * m.cols() + c] = m(r, c);  // row-major, as numpy
  }
}

// ---- the session layer: patients, sessions and assessments on the simulated robot and patient -------------------
session::SessionRequest session_request(const std::string& data_dir, const std::string& patient, int subject,
                                        std::optional<double> strength) {
  session::SessionRequest r;
  r.data_dir = data_dir;
  r.patient = patient;
  r.backend = "sim";  // from Python: the simulated robot and patient only, on simulated time
  r.fast = true;
  r.realtime_setup = false;
  r.subject = subject;
  if (strength) r.simulated_strength = *strength;
  return r;
}

std::string add_patient(const std::string& data_dir, const std::string& fields_json) {
  std::string code;
  const session::PatientChanges c = console::patient_fields(fields_json, &code);
  if (code.empty()) throw Error(Problem{"", "code", "", "the patient's code: 1-32 of A-Z a-z 0-9 - _"});
  session::Database db(data_dir);
  if (db.find_patient(code)) throw Error(Problem{"", "code", code, "", 0, "a patient with this code exists already"});
  session::Patient p;
  p.code = code;
  c.apply(&p, /*adding=*/true);
  return console::patient_json_text(db.add_patient(p));
}

std::string edit_patient(const std::string& data_dir, const std::string& code, const std::string& fields_json) {
  std::string given = code;
  const session::PatientChanges c = console::patient_fields(fields_json, &given);
  if (given != code) throw Error(Problem{"", "code", given, code, 0, "a patient's code cannot change"});
  session::Database db(data_dir);
  session::Patient p = db.patient(code);
  c.apply(&p, /*adding=*/false);
  return console::patient_json_text(db.update_patient(p));
}

std::vector<std::string> list_patients(const std::string& data_dir, const std::string& search) {
  session::Database db(data_dir);
  std::vector<std::string> out;
  for (const auto& p : db.patients(search)) out.push_back(console::patient_json_text(p));
  return out;
}

std::string run_session(const std::string& data_dir, const std::string& patient, const std::string& protocol,
                        int subject, std::optional<double> strength, const session::ProtocolAdjust& adjust) {
  session::SessionRequest r = session_request(data_dir, patient, subject, strength);
  r.protocol = protocol;
  r.adjust = adjust;
  py::gil_scoped_release release;
  return session::run_session(r).json;
}

std::string assess(const std::string& kind, const std::string& data_dir, const std::string& patient, int subject,
                   std::optional<double> strength, double threshold_nm, double speed_deg_s, int sweeps,
                   const std::string& controller, bool update_patient) {
  session::AssessRequest a;
  a.run = session_request(data_dir, patient, subject, strength);
  a.threshold_nm = threshold_nm;
  a.speed_deg_s = speed_deg_s;
  a.sweeps = sweeps;
  a.controller = controller;
  a.update_patient = update_patient;
  py::gil_scoped_release release;
  if (kind == "rom") return session::assess_rom(a).json;
  if (kind == "stiffness") return session::assess_stiffness(a).json;
  throw Error(Problem{"", "kind", kind, "rom or stiffness"});
}

// ---- a run's CSV log as numpy columns --------------------------------------------------------------------------
/// Every column of the log (runtime/record.hpp's CSV form): numbers as float64 (an empty cell, a truth column of a real
/// robot, is NaN), the text columns (those whose first row is not a number: hw_state, safety_state; and fault) as
/// lists of str. A last line cut short by a crash (fewer cells) is left out.
py::dict read_log(const std::string& path) {
  std::string text;
  InputFileError error;
  if (!read_input_file(path, "CSV", kMaxLogFileBytes, &text, &error)) {
    throw Error(Problem{path, "", error.what, error.expected});
  }
  std::vector<std::string> header;
  std::size_t at = text.find('\n');
  if (at == std::string::npos) throw Error(Problem{path, "", "", "a CSV log with a header line", 1, "no header"});
  {
    std::string line = text.substr(0, at);
    std::size_t start = 0;
    for (;;) {
      const std::size_t c = line.find(',', start);
      header.push_back(line.substr(start, c == std::string::npos ? std::string::npos : c - start));
      if (c == std::string::npos) break;
      start = c + 1;
    }
  }
  const std::size_t width = header.size();
  std::vector<std::vector<double>> numbers(width);
  std::vector<std::vector<std::string>> texts(width);
  std::vector<int> kind(width, -1);  // -1 unknown, 0 number, 1 text
  std::vector<std::string_view> cells(width);
  ++at;
  while (at < text.size()) {
    std::size_t end = text.find('\n', at);
    if (end == std::string::npos) break;  // no newline: cut short
    const std::string_view line(text.data() + at, end - at);
    at = end + 1;
    std::size_t n = 0, start = 0;
    while (n + 1 < width) {  // the last column takes the rest of the line (a fault's text)
      const std::size_t c = line.find(',', start);
      if (c == std::string_view::npos) break;
      cells[n++] = line.substr(start, c - start);
      start = c + 1;
    }
    if (n + 1 != width) continue;  // fewer cells: cut short
    cells[n] = line.substr(start);
    for (std::size_t k = 0; k < width; ++k) {
      const std::string_view c = cells[k];
      double v = std::numeric_limits<double>::quiet_NaN();
      bool number = c.empty();
      if (!c.empty()) {
        const auto [p, ec] = std::from_chars(c.data(), c.data() + c.size(), v);
        number = ec == std::errc() && p == c.data() + c.size();
      }
      if (kind[k] < 0 && (!c.empty() || header[k] == "fault")) {
        kind[k] = number && header[k] != "fault" ? 0 : 1;
        if (kind[k] == 1) texts[k].assign(numbers[k].size(), std::string());  // the empty cells before it
      }
      if (kind[k] == 1) {
        texts[k].emplace_back(c);
      } else {
        numbers[k].push_back(number ? v : std::numeric_limits<double>::quiet_NaN());
      }
    }
  }
  py::dict d;
  for (std::size_t k = 0; k < width; ++k) {
    if (kind[k] == 1) {
      d[py::str(header[k])] = texts[k];
    } else {
      py::array_t<double> a(static_cast<py::ssize_t>(numbers[k].size()));
      std::copy(numbers[k].begin(), numbers[k].end(), a.mutable_data());
      d[py::str(header[k])] = a;
    }
  }
  return d;
}

void translate_error(const Error& e, const py::object& type) {
  py::list problems;
  for (const Problem& p : e.problems()) {
    py::dict d;
    d["file"] = p.file;
    d["key"] = p.key;
    d["value"] = p.value;
    d["expected"] = p.expected;
    d["line"] = p.line;
    d["issue"] = p.issue;
    d["message"] = p.message();
    problems.append(d);
  }
  py::object instance = type(e.what());
  instance.attr("problems") = problems;
  PyErr_SetObject(type.ptr(), instance.ptr());
}

}  // namespace

PYBIND11_MODULE(_softankle, m) {
  m.doc() = "softankle's C++ library (the package softankle wraps it; docs/python.md)";

  // softankle::Error, the one error type: softankle.Error (also softankle.ConfigError) with .problems.
  static py::exception<Error> error_type(m, "Error", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Error& e) {
      translate_error(e, error_type);
    }
  });

  m.def("default_config_dir", &config::default_config_dir, "the directory of the shipped configuration");

  // ---- configuration
  py::class_<model::RobotParams>(m, "RobotParams", "a robot's parameters (config/robot.yaml), validated")
      .def_property_readonly("control_period_s", [](const model::RobotParams& r) {
        return r.integrator.control_period_s;
      }, "the control period [s]")
      .def_property_readonly("platform_mass_kg", [](const model::RobotParams& r) { return r.body.mass_kg; },
                             "the moving platform's mass, without a foot [kg]")
      .def_property_readonly("nominal_length_m", [](const model::RobotParams& r) {
        return r.muscle.nominal_length_m;
      }, "the muscles' relaxed length [m]")
      .def_property_readonly("supply_pressure_pa", [](const model::RobotParams& r) {
        return r.valve.supply_pressure_pa;
      }, "the supply pressure [Pa]")
      .def_property_readonly("valve_time_constants_s", [](const model::RobotParams& r) {
        std::vector<double> t;
        for (double x : r.valve.time_constant_s) t.push_back(x * r.valve.time_constant_scale);
        return t;
      }, "the valves' time constants at the table's pressures, with time_constant_scale [s]");
  py::class_<model::TruthOffsets>(m, "TruthOffsets", "how the simulated robot differs from the nominal one")
      .def_readonly("mass_scale", &model::TruthOffsets::mass_scale)
      .def_readonly("muscle_force_scale", &model::TruthOffsets::muscle_force_scale)
      .def_readonly("valve_time_constant_scale", &model::TruthOffsets::valve_time_constant_scale)
      .def_readonly("com_offset_m", &model::TruthOffsets::com_offset)
      .def_readonly("muscle_spread", &model::TruthOffsets::muscle_spread)
      .def_readonly("unmodelled_effects", &model::TruthOffsets::unmodelled_effects);
  py::class_<model::Subject>(m, "Subject", "a subject of config/subjects.yaml")
      .def_readonly("id", &model::Subject::id)
      .def_readonly("gender", &model::Subject::gender)
      .def_readonly("age_years", &model::Subject::age_years)
      .def_readonly("height_m", &model::Subject::height_m)
      .def_readonly("weight_kg", &model::Subject::weight_kg);
  py::class_<config::SubjectsConfig>(m, "SubjectsConfig", "config/subjects.yaml: the subjects and impedance ranges")
      .def_readonly("subjects", &config::SubjectsConfig::subjects);
  py::class_<sim::Scenario>(m, "Scenario", "a scenario file, validated (docs/scenarios.md)")
      .def_readonly("name", &sim::Scenario::name)
      .def_readonly("file", &sim::Scenario::file)
      .def_readonly("description", &sim::Scenario::description)
      .def_readonly("duration_s", &sim::Scenario::duration_s)
      .def_readonly("seed", &sim::Scenario::seed)
      .def_readonly("subject_id", &sim::Scenario::subject_id)
      .def_readonly("controller", &sim::Scenario::controller);
  py::class_<control::ControllerConfig>(m, "ControllerConfig", "a controller file, validated (docs/controllers.md)")
      .def_readonly("kind", &control::ControllerConfig::kind)
      .def_readonly("oracle", &control::ControllerConfig::oracle)
      .def_property_readonly("gains", [](const control::ControllerConfig& c) {
        py::dict d;  // the SMC's gains per axis [theta, phi] (empty for the PIDs)
        if (c.kind == "bs-smc" || c.kind == "abs-smc") {
          d["c1"] = c.smc.gains.c1;
          d["k1"] = c.smc.gains.k1;
          d["h"] = c.smc.gains.h;
          d["beta"] = c.smc.gains.beta;
        }
        return d;
      }, "the sliding-mode gains c1, k1, h [1/s] and beta [rad/s], each [theta, phi] (empty for the PIDs)");

  using OverridePairs = std::vector<std::pair<std::string, std::string>>;
  m.def("load_robot", [](const std::string& path, const OverridePairs& o) {
    return config::load_robot(path, to_overrides(o));
  }, py::arg("path"), py::arg("overrides"));
  m.def("load_robot_text", [](const std::string& text, const std::string& name, const OverridePairs& o) {
    return config::load_robot_text(text, name, to_overrides(o));
  }, py::arg("text"), py::arg("name"), py::arg("overrides"));
  m.def("load_truth", [](const std::string& path, const OverridePairs& o) {
    return config::load_truth(path, to_overrides(o));
  }, py::arg("path"), py::arg("overrides"));
  m.def("load_truth_text", [](const std::string& text, const std::string& name, const OverridePairs& o) {
    return config::load_truth_text(text, name, to_overrides(o));
  }, py::arg("text"), py::arg("name"), py::arg("overrides"));
  m.def("load_subjects", [](const std::string& path, const OverridePairs& o) {
    return config::load_subjects(path, to_overrides(o));
  }, py::arg("path"), py::arg("overrides"));
  m.def("load_subjects_text", [](const std::string& text, const std::string& name, const OverridePairs& o) {
    return config::load_subjects_text(text, name, to_overrides(o));
  }, py::arg("text"), py::arg("name"), py::arg("overrides"));
  m.def("load_scenario", [](const std::string& path, const OverridePairs& o) {
    return config::load_scenario(path, to_overrides(o));
  }, py::arg("path"), py::arg("overrides"));
  m.def("load_scenario_text", [](const std::string& text, const std::string& name, const OverridePairs& o) {
    return config::load_scenario_text(text, name, to_overrides(o));
  }, py::arg("text"), py::arg("name"), py::arg("overrides"));
  m.def("load_controller_config", [](const std::string& path, const OverridePairs& o) {
    return config::load_controller_config(path, to_overrides(o));
  }, py::arg("path"), py::arg("overrides"));
  m.def("load_controller_config_text", [](const std::string& text, const std::string& name, const OverridePairs& o) {
    return config::load_controller_config_text(text, name, to_overrides(o));
  }, py::arg("text"), py::arg("name"), py::arg("overrides"));
  m.def("load_named_controller_config", [](const std::string& name, const OverridePairs& o) {
    return config::load_named_controller_config(name, to_overrides(o));
  }, py::arg("name"), py::arg("overrides"));
  m.def("controller_names", &control::controller_names);
  m.def("bare_scenario", [] {
    sim::Scenario s;  // the shipped robot and truth, no subject, at rest at home: SimRobot's default
    s.name = "sim-robot";
    return s;
  });
  m.def("check_overrides", [](const OverridePairs& o) { config::check_overrides(to_overrides(o)); });

  // ---- the model over N poses (the Python side shapes one pose into N = 1)
  m.def("ik", &ik, py::arg("robot"), py::arg("q"));
  m.def("fk", &fk, py::arg("robot"), py::arg("actuator_mm"));
  m.def("wire_jacobian", [](const model::RobotParams& r, const Array& q) {
    return over_poses<6>(q, nullptr, nullptr, {3, 2}, [&](const Vec2& qi, const Vec2&, const Vec2&, double* o) {
      put_matrix(model::wire_jacobian(r.geometry, qi), o);
    });
  });
  m.def("mass_matrix", [](const model::RobotParams& r, const Array& q) {
    return over_poses<4>(q, nullptr, nullptr, {2, 2}, [&](const Vec2& qi, const Vec2&, const Vec2&, double* o) {
      put_matrix(model::mass_matrix(r.body, qi), o);
    });
  });
  m.def("coriolis", [](const model::RobotParams& r, const Array& q, const Array& qd) {
    return over_poses<4>(q, &qd, nullptr, {2, 2}, [&](const Vec2& qi, const Vec2& qdi, const Vec2&, double* o) {
      put_matrix(model::coriolis_matrix(r.body, qi, qdi), o);
    });
  });
  m.def("gravity", [](const model::RobotParams& r, const Array& q) {
    return over_poses<2>(q, nullptr, nullptr, {2}, [&](const Vec2& qi, const Vec2&, const Vec2&, double* o) {
      put_matrix(model::gravity_vector(r.body, qi), o);
    });
  });
  m.def("forward_dynamics", [](const model::RobotParams& r, const Array& q, const Array& qd, const Array& tau) {
    return over_poses<2>(q, &qd, &tau, {2}, [&](const Vec2& qi, const Vec2& qdi, const Vec2& ti, double* o) {
      put_matrix(model::forward_dynamics(r.body, qi, qdi, ti), o);
    });
  });
  m.def("energy", [](const model::RobotParams& r, const Array& q, const Array& qd) {
    return over_poses<2>(q, &qd, nullptr, {2}, [&](const Vec2& qi, const Vec2& qdi, const Vec2&, double* o) {
      o[0] = model::kinetic_energy(r.body, qi, qdi);
      o[1] = model::potential_energy(r.body, qi);
    });
  });

  // ---- measurements, references, controllers
  py::class_<Measurements>(m, "Measurements", "one sample of every sensor, SI units")
      .def(py::init<>())
      .def_readwrite("t_s", &Measurements::t_s, "sample time [s]")
      .def_readwrite("sequence", &Measurements::sequence, "sample counter")
      .def_readwrite("angles_rad", &Measurements::angles_rad, "goniometers [theta, phi] [rad]")
      .def_readwrite("actuator_m", &Measurements::actuator_m, "actuator positions x_i, + when contracting [m]")
      .def_readwrite("pressure_pa", &Measurements::pressure_pa, "muscle pressures [Pa]")
      .def_readwrite("force_n", &Measurements::force_n, "force/torque sensor, forces (moving frame) [N]")
      .def_readwrite("torque_nm", &Measurements::torque_nm, "force/torque sensor, torques (moving frame) [N m]")
      .def_readwrite("supply_pa", &Measurements::supply_pa, "supply pressure [Pa]");
  py::class_<control::Reference>(m, "Reference", "a desired trajectory sample")
      .def(py::init([](const Vec2& q, const Vec2& qd, const Vec2& qdd) {
             return control::Reference{q, qd, qdd};
           }),
           py::arg("q_rad"), py::arg("qd_rad_s") = Vec2::Zero(), py::arg("qdd_rad_s2") = Vec2::Zero())
      .def_readwrite("q_rad", &control::Reference::q)
      .def_readwrite("qd_rad_s", &control::Reference::qd)
      .def_readwrite("qdd_rad_s2", &control::Reference::qdd);
  py::class_<control::ControlOutput>(m, "ControlOutput", "everything a controller computes in one step")
      .def_property_readonly("voltage_v", [](const control::ControlOutput& o) -> Vec3 { return o.command.voltage_v; },
                             "the valve command [V]")
      .def_property_readonly("vent", [](const control::ControlOutput& o) { return o.command.vent; })
      .def_readonly("q_hat", &control::ControlOutput::q_hat, "angles used [rad]")
      .def_readonly("qd_hat", &control::ControlOutput::qd_hat, "estimated angular velocity [rad/s]")
      .def_readonly("e1", &control::ControlOutput::e1, "q - q_d [rad]")
      .def_readonly("s", &control::ControlOutput::s, "sliding variable [rad/s]")
      .def_readonly("tau", &control::ControlOutput::tau, "demanded joint torque [N m]")
      .def_readonly("tau_achieved", &control::ControlOutput::tau_achieved, "torque of the commanded forces [N m]")
      .def_readonly("tau_d_hat", &control::ControlOutput::tau_d_hat, "disturbance estimate [N m]")
      .def_readonly("beta_hat", &control::ControlOutput::beta_hat, "switching gain in use [-]")
      .def_readonly("force_n", &control::ControlOutput::force_n, "muscle force commands [N]")
      .def_readonly("pressure_cmd_pa", &control::ControlOutput::pressure_cmd_pa, "pressure commands [Pa]")
      .def_readonly("flags", &control::ControlOutput::flags, "ControlFlag bits");
  py::class_<control::Controller>(m, "Controller", "a controller (docs/controllers.md)")
      .def_property_readonly("name", [](const control::Controller& c) { return std::string(c.name()); })
      .def("reset", &control::Controller::reset, py::arg("first"),
           "clears every internal state and starts from a first measurement")
      .def("step", [](control::Controller& c, const Measurements& meas, const control::Reference& ref, double dt) {
             control::ControlOutput out;
             const Status s = c.step(meas, ref, dt, &out);
             return std::make_pair(out, std::string(to_string(s)));
           }, py::arg("meas"), py::arg("ref"), py::arg("dt_s"));
  m.def("make_controller", [](const std::string& name, const control::ControllerConfig& cfg,
                              const model::RobotParams& robot) {
    return control::make_controller(name, cfg, robot);
  }, py::arg("name"), py::arg("config"), py::arg("robot"));

  // ---- the simulated robot
  py::class_<SimRobot>(m, "SimRobot", "the simulated robot (the true robot of a run's setup)")
      .def(py::init([](const sim::Scenario& scenario, const OverridePairs& o, std::uint64_t seed) {
             return std::make_unique<SimRobot>(scenario, to_overrides(o), seed);
           }),
           py::arg("scenario"), py::arg("overrides"), py::arg("seed"))
      .def("reset", &SimRobot::reset, py::arg("seed"), py::arg("q0_rad"), py::arg("pretension_n"))
      .def("step", &SimRobot::step, py::arg("voltage_v"), py::arg("vent") = false)
      .def("measure", &SimRobot::measure)
      .def("true_state", &SimRobot::true_state)
      .def_property_readonly("period_s", &SimRobot::period_s)
      .def_property_readonly("seed", &SimRobot::seed)
      .def_property_readonly("nominal", [](const SimRobot& r) { return r.setup().nominal; })
      .def_property_readonly("truth", [](const SimRobot& r) { return r.setup().truth; });

  // ---- the session layer
  m.def("default_data_dir", &session::default_data_dir);
  m.def("resolve_data_dir", &session::resolve_data_dir);
  m.def("add_patient", &add_patient, py::arg("data_dir"), py::arg("fields_json"));
  m.def("edit_patient", &edit_patient, py::arg("data_dir"), py::arg("code"), py::arg("fields_json"));
  m.def("list_patients", &list_patients, py::arg("data_dir"), py::arg("search"));
  m.def("patient_record", [](const std::string& data_dir, const std::string& code) {
    session::Database db(data_dir);
    return console::patient_record_json_text(db, code);
  }, py::arg("data_dir"), py::arg("code"));
  m.def("run_session", [](const std::string& data_dir, const std::string& patient, const std::string& protocol,
                          int subject, std::optional<double> strength, std::optional<double> range_fraction,
                          std::optional<double> speed, std::optional<int> repetitions,
                          std::optional<double> assistance) {
    session::ProtocolAdjust adj;
    adj.range_fraction = range_fraction;
    adj.peak_speed_deg_s = speed;
    adj.repetitions = repetitions;
    adj.assistance_level = assistance;
    return run_session(data_dir, patient, protocol, subject, strength, adj);
  }, py::arg("data_dir"), py::arg("patient"), py::arg("protocol"), py::arg("subject"), py::arg("strength"),
     py::arg("range_fraction"), py::arg("speed_deg_s"), py::arg("repetitions"), py::arg("assistance_level"));
  m.def("assess", &assess, py::arg("kind"), py::arg("data_dir"), py::arg("patient"), py::arg("subject"),
        py::arg("strength"), py::arg("threshold_nm"), py::arg("speed_deg_s"), py::arg("sweeps"),
        py::arg("controller"), py::arg("update_patient"));

  // ---- runs
  m.def("sweep", [](const std::vector<double>& frequencies_hz, const std::vector<std::string>& controllers,
                    std::optional<std::uint64_t> seed, std::optional<int> periods, double breakdown_me_pct,
                    unsigned jobs) {
    experiment::ReproduceOptions o;
    o.sweep_frequencies_hz = frequencies_hz;
    o.controllers = controllers;
    if (seed) o.overrides.seed = *seed;
    if (periods) o.overrides.periods = *periods;
    o.breakdown_me_pct = breakdown_me_pct;
    o.jobs = jobs;
    experiment::validate(o);
    py::gil_scoped_release release;
    return experiment::render_sweep_json(experiment::sweep_frequency(o, config::default_controller_maker()));
  }, py::arg("frequencies_hz"), py::arg("controllers"), py::arg("seed"), py::arg("periods"),
     py::arg("breakdown_me_pct"), py::arg("jobs"));
  m.def("parse_frequency_list", &experiment::parse_frequency_list, py::arg("spec"));
  m.def("run_study", [](const std::string& file, const std::string& out_dir, unsigned jobs, bool overwrite) {
    const config::StudySpec spec = config::load_study(file);
    experiment::StudyOptions o;
    o.out_dir = out_dir;
    o.jobs = jobs;
    o.overwrite = overwrite;
    experiment::StudyOutcome r;
    {
      py::gil_scoped_release release;
      r = experiment::run_study(spec, o);
    }
    py::dict d;
    d["study"] = spec.name;
    d["tasks"] = r.tasks;
    d["ran"] = r.ran;
    d["skipped"] = r.skipped;
    d["failed"] = r.failed;
    d["stopped"] = r.stopped;
    d["results"] = r.results_csv;
    d["database"] = r.database;
    d["wall_s"] = r.wall_s;
    return d;
  }, py::arg("file"), py::arg("out_dir"), py::arg("jobs"), py::arg("overwrite"));
  m.def("identify", [](const std::vector<std::string>& logs, const std::vector<std::string>& validate,
                       const std::string& model, const std::string& robot, double holdout, int jobs,
                       const std::string& out_dir, bool overwrite, const std::string& law, double mass_kg,
                       const std::vector<double>& com_mm) {
    experiment::IdentifyRequest req;
    req.logs = logs;
    req.validation_logs = validate;
    req.model = model;
    req.robot_file = robot;
    req.holdout_fraction = holdout;
    req.threads = jobs;
    req.law = law;
    if (!std::isnan(mass_kg)) req.mass_kg = mass_kg;
    if (com_mm.size() == 3) {
      req.com_mm = Vec3(com_mm[0], com_mm[1], com_mm[2]);
    } else if (!com_mm.empty()) {
      throw Error(Problem{"", "com_mm", std::to_string(com_mm.size()) + " values", "three values X, Y, Z [mm]"});
    }
    py::gil_scoped_release release;
    const experiment::IdentifyResult r = experiment::identify(req);
    if (!out_dir.empty()) (void)experiment::write_identification(r, out_dir, overwrite);
    return experiment::identification_json(r);
  }, py::arg("logs"), py::arg("validate"), py::arg("model"), py::arg("robot"), py::arg("holdout"), py::arg("jobs"),
     py::arg("out_dir"), py::arg("overwrite"), py::arg("law"), py::arg("mass_kg"), py::arg("com_mm"));
  m.def("read_log", &read_log, py::arg("path"));
  m.def("simulate", &simulate, py::arg("scenario_path"), py::arg("scenario"), py::arg("controller"),
        py::arg("controller_file"), py::arg("controller_config"), py::arg("seed"), py::arg("overrides"),
        py::arg("out_dir"), py::arg("overwrite"), py::arg("keep_log"));
  m.def("reproduce", &reproduce, py::arg("out_dir"), py::arg("overwrite"), py::arg("controllers"),
        py::arg("subjects"), py::arg("experiments"), py::arg("seed"), py::arg("frequency_hz"), py::arg("periods"),
        py::arg("jobs"), py::arg("figures"), py::arg("write_logs"), py::arg("uncertainty_dir"),
        py::arg("uncertainty_seeds"));
  m.def("shipped_calibration_dir", &experiment::shipped_calibration_dir);
  m.def("uncertain_parameters", [](const std::string& ranges) {
    const std::vector<config::SampledParameter> ps =
        ranges.empty() ? experiment::uncertain_parameters() : config::load_uncertainty(ranges);
    py::list out;
    for (const auto& p : ps) {
      py::dict d;
      d["key"] = p.key;
      d["from"] = p.from;
      d["to"] = p.to;
      d["scale"] = p.log_scale ? "log" : "uniform";
      d["repeat"] = p.repeat;
      d["unit"] = p.unit;
      d["source"] = p.source;
      out.append(d);
    }
    return out;
  }, py::arg("ranges"));
  m.def("calibrate", [](const std::string& out_dir, bool overwrite, std::size_t sets, double accept,
                        std::uint64_t seed, std::optional<int> periods, const std::string& ranges, unsigned jobs) {
    experiment::CalibrationOptions o;
    o.out_dir = out_dir;
    o.overwrite = overwrite;
    o.sets = sets;
    o.accept_fraction = accept;
    o.seed = seed;
    if (periods) o.overrides.periods = *periods;
    if (!ranges.empty()) o.parameters = config::load_uncertainty(ranges);
    o.jobs = jobs;
    py::gil_scoped_release release;
    const experiment::CalibrationResult r = experiment::calibrate(o, config::default_controller_maker());
    return std::make_tuple(r.json, r.report_path, r.sample_path);
  }, py::arg("out_dir"), py::arg("overwrite"), py::arg("sets"), py::arg("accept"), py::arg("seed"),
     py::arg("periods"), py::arg("ranges"), py::arg("jobs"));
}
