#include "softankle/config/loader.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <set>
#include <utility>

#include "patient_keys.hpp"
#include "softankle/sim/plant.hpp"
#include "yaml_reader.hpp"

namespace softankle::config {

// ---- Problem, Error ---------------------------------------------------------------------------------------
// ---- where the configuration lives -----------------------------------------------------------------------------
std::string default_config_dir() {
  namespace fs = std::filesystem;
  // An explicit choice is taken as it is, existing or not: a wrong directory then fails loudly when a file is
  // loaded from it instead of silently falling back to the shipped files.
  if (const char* env = std::getenv("SOFTANKLE_CONFIG_DIR"); env != nullptr && *env != '\0') return env;
  std::error_code ec;
#ifdef SOFTANKLE_SOURCE_DIR
  const fs::path source = fs::path(SOFTANKLE_SOURCE_DIR) / "config";
  if (fs::is_directory(source, ec)) return source.string();
#endif
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = (exe.parent_path() / ".." / "share" / "softankle" / "config").lexically_normal();
    if (fs::is_directory(installed, ec)) return installed.string();
  }
#ifdef SOFTANKLE_SOURCE_DIR
  return source.string();  // nothing exists: name the source tree's directory in the errors that follow
#else
  return "config";
#endif
}

std::string config_path(const std::string& name) { return default_config_dir() + "/" + name; }

// ---- robot.yaml -------------------------------------------------------------------------------------------------
namespace {

double mm(double x) { return x / 1000.0; }
Vec3 mm(const Vec3& v) { return v / 1000.0; }
bool finite(const Vec3& v) { return v.allFinite(); }

/// Cross-check helper: reports `key` (with its value) unless `ok`; skipped when an input is already invalid.
void require(YamlReader& r, const Node& base, const std::string& key, bool inputs_valid, bool ok,
             const std::string& expected) {
  if (inputs_valid && !ok) r.problem(base, key, expected);
}

void read_points(YamlReader& r, const Node& g, const std::string& key, std::array<Vec3, 3>* out) {
  const std::vector<Node> pts = r.list(g, key, 3, 3);
  for (std::size_t i = 0; i < 3; ++i) {
    (*out)[i] = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
    if (i < pts.size()) (*out)[i] = mm(r.vec3(pts[i], "", closed(-1000.0, 1000.0)));
  }
  if (pts.size() == 3 && finite((*out)[0]) && finite((*out)[1]) && finite((*out)[2])) {
    const double area = 0.5 * ((*out)[1] - (*out)[0]).cross((*out)[2] - (*out)[0]).norm();
    require(r, g, key, true, area > 1e-6,
            "three points not on one line (triangle area > 1 mm^2; it is " + format_number(area * 1e6, 6) + " mm^2)");
  }
}

void read_geometry(YamlReader& r, const Node& g, model::Geometry* out) {
  read_points(r, g, "platform_points_mm", &out->b_moving);
  read_points(r, g, "base_points_mm", &out->B_fixed);
  out->P = mm(r.vec3(g, "joint_centre_mm", closed(-1000.0, 1000.0)));
  require(r, g, "joint_centre_mm[2]", std::isfinite(out->P.z()), out->P.z() > 0.0,
          "a height above the fixed platform: a number > 0 (the Hooke joint sits above O)");
  for (std::size_t i = 0; i < 3; ++i) {
    const Vec3 wire = out->b_moving[i] + out->P - out->B_fixed[i];
    require(r, g, "platform_points_mm[" + std::to_string(i) + "]", finite(wire), wire.norm() > 1e-3,
            "a point at least 1 mm from base_points_mm[" + std::to_string(i) + "] at the home pose (wire length " +
                format_number(wire.norm() * 1e3, 6) + " mm)");
  }
}

void read_body(YamlReader& r, const Node& b, model::RigidBody* out) {
  out->mass_kg = r.number(b, "mass_kg", left_open(0.0, 100.0));
  out->com = mm(r.vec3(b, "com_mm", closed(-500.0, 500.0)));
  out->inertia_O = r.spd_matrix(b, "inertia_kg_m2", closed(-10.0, 10.0));
  if (out->inertia_O.allFinite()) {
    // A real body's principal moments obey the triangle inequality I1 + I2 >= I3 about any point.
    Eigen::Vector3d l = Eigen::SelfAdjointEigenSolver<Mat3>(out->inertia_O, Eigen::EigenvaluesOnly).eigenvalues();
    const double tol = 1e-9 * l.sum();
    require(r, b, "inertia_kg_m2", true, l(0) + l(1) + tol >= l(2),
            "the inertia of a real body: principal moments with I1 + I2 >= I3 (they are " + format_number(l(0), 6) +
                ", " + format_number(l(1), 6) + ", " + format_number(l(2), 6) + ")");
  }
}

const std::vector<std::string> kMuscleModels{"sarosi", "tondu-lopez", "chou-hannaford"};

void read_muscle(YamlReader& r, const Node& m, model::MuscleParams* out) {
  const std::string kind = r.choice(m, "model", kMuscleModels);
  if (kind == "tondu-lopez") {
    out->kind = model::MuscleModelKind::kTonduLopez;
  } else if (kind == "chou-hannaford") {
    out->kind = model::MuscleModelKind::kChouHannaford;
  } else {
    out->kind = model::MuscleModelKind::kSarosi;
  }
  out->nominal_length_m = mm(r.number(m, "nominal_length_mm", left_open(0.0, 2000.0)));
  out->home_contraction = r.number(m, "home_contraction", right_open(0.0, 0.3));
  out->max_contraction = r.number(m, "max_contraction", open(0.0, 0.3));
  require(r, m, "home_contraction", std::isfinite(out->home_contraction) && std::isfinite(out->max_contraction),
          out->home_contraction < out->max_contraction,
          "a number below max_contraction (" + format_number(out->max_contraction) + ")");
  out->max_pressure_pa = bar2pa(r.number(m, "max_pressure_bar", left_open(0.0, 10.0)));
  out->rated_force_n = r.number(m, "rated_force_n", left_open(0.0, 1e5));

  const Node s = r.map(m, "sarosi");
  out->sarosi.a = r.number(s, "a", any_finite());
  out->sarosi.b = r.number(s, "b", any_finite());
  out->sarosi.c = r.number(s, "c", any_finite());
  out->sarosi.d = r.number(s, "d", any_finite());
  out->sarosi.e = r.number(s, "e", any_finite());
  out->sarosi.f = r.number(s, "f", any_finite());

  const Node t = r.map(m, "tondu_lopez");
  out->tondu.r0_m = mm(r.number(t, "r0_mm", left_open(0.0, 100.0)));
  // a = 3/tan^2 - 1/sin^2 > 0 (a positive force at zero contraction) needs alpha0 < 54.7356 deg.
  out->tondu.alpha0_rad = deg2rad(r.number(t, "alpha0_deg", left_open(0.0, 54.7)));
  out->tondu.k = r.number(t, "k", left_open(0.0, 10.0));

  const Node c = r.map(m, "chou_hannaford");
  out->chou.thread_length_m = mm(r.number(c, "thread_length_mm", left_open(0.0, 5000.0)));
  out->chou.turns = r.number(c, "turns", left_open(0.0, 100.0));
  require(r, c, "thread_length_mm", std::isfinite(out->chou.thread_length_m) && std::isfinite(out->nominal_length_m),
          out->chou.thread_length_m >= out->nominal_length_m,
          "a thread at least as long as muscle.nominal_length_mm (" + format_number(out->nominal_length_m * 1e3) +
              ")");
}

void read_valve(YamlReader& r, const Node& v, model::ValveParams* out) {
  out->voltage_min_v = r.number(v, "voltage_min_v", closed(-10.0, 10.0));
  out->voltage_max_v = r.number(v, "voltage_max_v", closed(-10.0, 10.0));
  require(r, v, "voltage_max_v", std::isfinite(out->voltage_min_v) && std::isfinite(out->voltage_max_v),
          out->voltage_min_v < out->voltage_max_v,
          "a number greater than voltage_min_v (" + format_number(out->voltage_min_v) + ")");
  const double p_min = r.number(v, "pressure_at_min_bar", closed(0.0, 10.0));
  const double p_max = r.number(v, "pressure_at_max_bar", closed(0.0, 10.0));
  require(r, v, "pressure_at_max_bar", std::isfinite(p_min) && std::isfinite(p_max), p_min < p_max,
          "a number greater than pressure_at_min_bar (" + format_number(p_min) + ")");
  out->pressure_at_min_pa = bar2pa(p_min);
  out->pressure_at_max_pa = bar2pa(p_max);
  out->supply_pressure_pa = bar2pa(r.number(v, "supply_pressure_bar", closed(0.0, 10.0)));
  out->muscle_clamp_pa = bar2pa(r.number(v, "muscle_clamp_bar", left_open(0.0, 10.0)));
  const std::array<double, 6> table = r.increasing<6>(v, "table_pressure_bar", closed(0.0, 10.0));
  for (std::size_t i = 0; i < 6; ++i) out->table_pressure_pa[i] = bar2pa(table[i]);
  out->time_constant_s = r.numbers<6>(v, "time_constant_s", left_open(0.0, 1.0));
  out->dead_time_s = r.numbers<6>(v, "dead_time_s", closed(0.0, 1.0));
  out->time_constant_scale = r.number(v, "time_constant_scale", left_open(0.0, 10.0));
  out->linearity_fs = r.number(v, "linearity_fs", closed(0.0, 0.1));
  out->hysteresis_fs = r.number(v, "hysteresis_fs", closed(0.0, 0.1));
  out->repeatability_fs = r.number(v, "repeatability_fs", closed(0.0, 0.1));
}

void read_effects(YamlReader& r, const Node& e, model::EffectsParams* out) {
  out->hysteresis = r.flag(e, "hysteresis");
  out->hysteresis_band = r.number(e, "hysteresis_band", closed(0.0, 0.5));
  out->hysteresis_width = r.number(e, "hysteresis_width", open(0.0, 0.3));
  out->muscle_damping = r.flag(e, "muscle_damping");
  out->muscle_damping_ns_per_m = r.number(e, "muscle_damping_ns_per_m", closed(0.0, 1e5));
  out->pulley_friction = r.flag(e, "pulley_friction");
  out->pulley_mu = r.number(e, "pulley_mu", closed(0.0, 1.0));
  out->pulley_wrap_rad = deg2rad(r.number(e, "pulley_wrap_deg", closed(0.0, 360.0)));
  out->pulley_velocity_scale_m_s = mm(r.number(e, "pulley_velocity_scale_mm_s", left_open(0.0, 1000.0)));
  out->joint_friction = r.flag(e, "joint_friction");
  out->joint_viscous = r.vec2(e, "joint_viscous_nms_per_rad", closed(0.0, 100.0));
  out->joint_coulomb = r.vec2(e, "joint_coulomb_nm", closed(0.0, 100.0));
  out->joint_velocity_scale_rad_s = r.number(e, "joint_velocity_scale_rad_s", left_open(0.0, 10.0));
  out->valve_accuracy = r.flag(e, "valve_accuracy");
}

void read_sensors(YamlReader& r, const Node& s, model::SensorParams* out) {
  out->goniometer_noise_rad = deg2rad(r.number(s, "goniometer_noise_deg", closed(0.0, 10.0)));
  out->goniometer_bits = r.integer(s, "goniometer_bits", 1, 32);
  out->goniometer_range_rad = deg2rad(r.number(s, "goniometer_range_deg", left_open(0.0, 180.0)));
  out->displacement_noise_m = mm(r.number(s, "displacement_noise_mm", closed(0.0, 10.0)));
  out->displacement_stroke_m = mm(r.number(s, "displacement_stroke_mm", left_open(0.0, 2000.0)));
  out->displacement_bits = r.integer(s, "displacement_bits", 1, 32);
  out->force_noise_n = r.number(s, "force_noise_n", closed(0.0, 100.0));
  out->torque_noise_nm = r.number(s, "torque_noise_nm", closed(0.0, 10.0));
  out->pressure_noise_pa = bar2pa(r.number(s, "pressure_noise_bar", closed(0.0, 1.0)));
}

constexpr double kMaxIntegratorStep = 0.5e-3;  // docs/model.md section 9: RK4 step <= 0.5 ms

void read_integrator(YamlReader& r, const Node& i, model::IntegratorParams* out) {
  out->control_period_s = r.number(i, "control_period_s", closed(1e-4, 0.1));
  out->substeps = r.integer(i, "substeps", 1, 100);
  if (std::isfinite(out->control_period_s) && out->substeps >= 1) {
    const int needed = static_cast<int>(std::ceil(out->control_period_s / kMaxIntegratorStep - 1e-9));
    require(r, i, "substeps", true, out->substeps >= needed,
            "at least " + std::to_string(needed) + " so that control_period_s / substeps <= 0.5 ms (it is " +
                format_number(out->control_period_s / out->substeps * 1e3, 6) + " ms)");
  }
}

}  // namespace

namespace {
model::RobotParams read_robot(YamlReader& r, const Overrides& overrides) {
  r.apply_overrides(overrides);
  const std::string& path = r.file();
  model::RobotParams p;
  try {
    const Node root = r.root();
    read_geometry(r, r.map(root, "geometry"), &p.geometry);
    read_body(r, r.map(root, "body"), &p.body);
    read_muscle(r, r.map(root, "muscle"), &p.muscle);
    p.muscle_force_scale = r.numbers<3>(root, "muscle_force_scale", left_open(0.0, 2.0));
    read_valve(r, r.map(root, "valve"), &p.valve);
    read_effects(r, r.map(root, "effects"), &p.effects);
    read_sensors(r, r.map(root, "sensors"), &p.sensors);
    read_integrator(r, r.map(root, "integrator"), &p.integrator);
  } catch (const YAML::Exception& e) {  // defensive: the reader does not throw, yaml-cpp might
    r.add({path, "", std::string("cannot be read: ") + e.what(), "a valid robot file", 0});
  }
  r.throw_if_problems();
  return p;
}
}  // namespace

model::RobotParams load_robot(const std::string& path, const Overrides& overrides) {
  YamlReader r(path);
  return read_robot(r, overrides);
}

model::RobotParams load_robot_text(const std::string& text, const std::string& name, const Overrides& overrides) {
  YamlReader r = YamlReader::from_text(text, name);
  return read_robot(r, overrides);
}

// ---- the patient's effort and spasticity (subjects.yaml and a scenario's override) --------------------------------
namespace {
void read_scalar(YamlReader& r, const Node& n, const std::string& key, const Range& range, KeyPresence presence,
                 std::optional<double>* out) {
  if (presence == KeyPresence::kRequired || r.has(n, key)) *out = r.number(n, key, range);
}
void read_pair(YamlReader& r, const Node& n, const std::string& key, const Range& range, KeyPresence presence,
               std::optional<Vec2>* out) {
  if (presence == KeyPresence::kRequired || r.has(n, key)) *out = r.vec2(n, key, range);
}
}  // namespace

void read_effort(YamlReader& r, const Node& n, KeyPresence presence, sim::EffortOverride* out) {
  read_scalar(r, n, "strength_fraction", closed(0.0, 1.0), presence, &out->strength_fraction);
  read_pair(r, n, "healthy_peak_nm", left_open(0.0, 500.0), presence, &out->healthy_peak_nm);
  read_scalar(r, n, "reaction_delay_s", closed(0.0, 1.0), presence, &out->reaction_delay_s);
  read_pair(r, n, "stiffness_nm_per_rad", closed(0.0, 1000.0), presence, &out->stiffness_nm_per_rad);
  read_pair(r, n, "damping_nms_per_rad", closed(0.0, 20.0), presence, &out->damping_nms_per_rad);
  read_scalar(r, n, "motor_noise_fraction", closed(0.0, 0.5), presence, &out->motor_noise_fraction);
  read_scalar(r, n, "noise_bandwidth_hz", left_open(0.0, 50.0), presence, &out->noise_bandwidth_hz);
}

void read_spasticity(YamlReader& r, const Node& n, KeyPresence presence, sim::SpasticityOverride* out) {
  read_pair(r, n, "threshold_speed_rad_s", closed(0.0, 10.0), presence, &out->threshold_speed_rad_s);
  read_pair(r, n, "gain_nms_per_rad", closed(0.0, 20.0), presence, &out->gain_nms_per_rad);
}

// ---- subjects.yaml ----------------------------------------------------------------------------------------------
namespace {

void read_ranges(YamlReader& r, const Node& n, model::ImpedanceRanges* out) {
  out->dp_stiffness_min = r.number(n, "dp_stiffness_min_nm_per_rad", closed(0.0, 1000.0));
  out->dp_stiffness_max = r.number(n, "dp_stiffness_max_nm_per_rad", closed(0.0, 1000.0));
  require(r, n, "dp_stiffness_max_nm_per_rad",
          std::isfinite(out->dp_stiffness_min) && std::isfinite(out->dp_stiffness_max),
          out->dp_stiffness_min <= out->dp_stiffness_max,
          "a number >= dp_stiffness_min_nm_per_rad (" + format_number(out->dp_stiffness_min) + ")");
  out->ie_stiffness_ratio = r.number(n, "ie_stiffness_ratio", left_open(0.0, 10.0));
  out->damping_min = r.number(n, "damping_min_nms_per_rad", closed(0.0, 100.0));
  out->damping_max = r.number(n, "damping_max_nms_per_rad", closed(0.0, 100.0));
  require(r, n, "damping_max_nms_per_rad", std::isfinite(out->damping_min) && std::isfinite(out->damping_max),
          out->damping_min <= out->damping_max,
          "a number >= damping_min_nms_per_rad (" + format_number(out->damping_min) + ")");
  out->end_stiffness_ratio = r.number(n, "end_stiffness_ratio", closed(0.0, 1000.0));
  out->reference_weight_kg = r.number(n, "reference_weight_kg", left_open(0.0, 300.0));
}

model::Subject read_subject(YamlReader& r, const Node& n) {
  model::Subject s;
  s.id = r.integer(n, "id", 0, 999);
  s.gender = r.choice(n, "gender", {"male", "female"});
  s.age_years = r.integer(n, "age_years", 1, 120);
  s.height_m = r.number(n, "height_cm", closed(50.0, 250.0)) / 100.0;
  s.weight_kg = r.number(n, "weight_kg", closed(10.0, 300.0));
  s.ankle_offset = mm(r.vec3(n, "ankle_offset_mm", closed(-100.0, 100.0)));
  s.tissue_stiffness_n_per_m = r.number(n, "tissue_stiffness_n_per_m", closed(0.0, 1e6));
  s.tissue_damping_ns_per_m = r.number(n, "tissue_damping_ns_per_m", closed(0.0, 1e4));
  s.ankle_from_heel_fraction = r.number(n, "ankle_from_heel_fraction", open(0.0, 1.0));
  s.sole_below_ankle_m = mm(r.number(n, "sole_below_ankle_mm", left_open(0.0, 300.0)));

  const Node rom = r.map(n, "range_of_motion");
  s.rom.inversion_rad = deg2rad(r.number(rom, "inversion_deg", left_open(0.0, 90.0)));
  s.rom.eversion_rad = deg2rad(r.number(rom, "eversion_deg", left_open(0.0, 90.0)));
  s.rom.plantarflexion_rad = deg2rad(r.number(rom, "plantarflexion_deg", left_open(0.0, 90.0)));
  s.rom.dorsiflexion_rad = deg2rad(r.number(rom, "dorsiflexion_deg", left_open(0.0, 90.0)));

  const Node imp = r.map(n, "impedance");
  s.impedance.end_width_rad = deg2rad(r.number(imp, "end_width_deg", left_open(0.0, 30.0)));
  const Vec2 neutral_deg = r.vec2(imp, "neutral_deg", closed(-90.0, 90.0));
  s.impedance.neutral = Vec2(deg2rad(neutral_deg.x()), deg2rad(neutral_deg.y()));
  const Vec2 lo = s.rom.lower();
  const Vec2 hi = s.rom.upper();
  for (Eigen::Index a = 0; a < 2; ++a) {
    require(r, imp, "neutral_deg[" + std::to_string(a) + "]", std::isfinite(s.impedance.neutral(a)) && lo.allFinite() && hi.allFinite(),
            lo(a) < s.impedance.neutral(a) && s.impedance.neutral(a) < hi(a),
            "an angle inside the range of motion (" + format_number(rad2deg(lo(a))) + ", " +
                format_number(rad2deg(hi(a))) + ") deg");
  }
  // Optional: a relaxed patient without spasticity (the defaults) when absent; every key required when present.
  if (r.has(n, "effort")) {
    sim::EffortOverride e;
    read_effort(r, r.map(n, "effort"), KeyPresence::kRequired, &e);
    e.apply(&s.effort);
  }
  if (r.has(n, "spasticity")) {
    sim::SpasticityOverride sp;
    read_spasticity(r, r.map(n, "spasticity"), KeyPresence::kRequired, &sp);
    sp.apply(&s.spasticity);
  }
  return s;
}

}  // namespace

namespace {
SubjectsConfig read_subjects(YamlReader& r, const Overrides& overrides) {
  r.apply_overrides(overrides);
  const std::string& path = r.file();
  SubjectsConfig c;
  try {
    const Node root = r.root();
    read_ranges(r, r.map(root, "impedance_ranges"), &c.ranges);
    std::set<int> ids;
    for (const Node& n : r.list(root, "subjects", 1, 1000)) {
      c.subjects.push_back(read_subject(r, n));
      const int id = c.subjects.back().id;
      if (id != 0 && !ids.insert(id).second) {
        r.problem(n, "id", "an id not used by another subject (0, for custom subjects, may repeat)");
      }
    }
  } catch (const YAML::Exception& e) {
    r.add({path, "", std::string("cannot be read: ") + e.what(), "a valid subjects file", 0});
  }
  r.throw_if_problems();
  return c;
}
}  // namespace

SubjectsConfig load_subjects(const std::string& path, const Overrides& overrides) {
  YamlReader r(path);
  return read_subjects(r, overrides);
}

SubjectsConfig load_subjects_text(const std::string& text, const std::string& name, const Overrides& overrides) {
  YamlReader r = YamlReader::from_text(text, name);
  return read_subjects(r, overrides);
}

// ---- truth.yaml -------------------------------------------------------------------------------------------------
namespace {
model::TruthOffsets read_truth(YamlReader& r, const Overrides& overrides) {
  r.apply_overrides(overrides);
  const std::string& path = r.file();
  model::TruthOffsets t;
  try {
    const Node root = r.root();
    t.mass_scale = r.number(root, "mass_scale", left_open(0.0, 10.0));
    t.muscle_force_scale = r.number(root, "muscle_force_scale", left_open(0.0, 10.0));
    t.valve_time_constant_scale = r.number(root, "valve_time_constant_scale", left_open(0.0, 10.0));
    t.com_offset = mm(r.vec3(root, "com_offset_mm", closed(-100.0, 100.0)));
    t.muscle_spread = r.number(root, "muscle_spread", right_open(0.0, 0.5));
    t.unmodelled_effects = r.flag(root, "unmodelled_effects");
  } catch (const YAML::Exception& e) {
    r.add({path, "", std::string("cannot be read: ") + e.what(), "a valid truth file", 0});
  }
  r.throw_if_problems();
  return t;
}
}  // namespace

model::TruthOffsets load_truth(const std::string& path, const Overrides& overrides) {
  YamlReader r(path);
  return read_truth(r, overrides);
}

model::TruthOffsets load_truth_text(const std::string& text, const std::string& name, const Overrides& overrides) {
  YamlReader r = YamlReader::from_text(text, name);
  return read_truth(r, overrides);
}

// ---- a run's setup ---------------------------------------------------------------------------------------------

sim::RunSetup prepare_run(const sim::Scenario& scenario, const Overrides& overrides) {
  sim::RunSetup s;
  s.scenario = scenario;
  s.robot_file = scenario.robot_file.empty() ? config_path("robot.yaml") : scenario.robot_file;
  const model::RobotParams loaded = load_robot(s.robot_file, overrides_of(overrides, "robot"));
  s.nominal = sim::make_nominal_robot(loaded);
  if (scenario.truth_file == "none") {
    s.truth_is_nominal = true;
    s.truth_file = "none";
    s.offsets = model::TruthOffsets{1.0, 1.0, 1.0, Vec3::Zero(), 0.0, false};
    s.truth = s.nominal;
  } else {
    s.truth_file = scenario.truth_file.empty() ? config_path("truth.yaml") : scenario.truth_file;
    s.offsets = load_truth(s.truth_file, overrides_of(overrides, "truth"));
    s.truth = sim::make_true_robot(loaded, s.offsets, scenario.seed);
  }
  if (scenario.subject_id) {
    s.subjects_file = config_path("subjects.yaml");
    const SubjectsConfig sc = load_subjects(s.subjects_file, overrides_of(overrides, "subjects"));
    for (const auto& sub : sc.subjects) {
      if (sub.id == *scenario.subject_id) {
        model::Subject chosen = sub;
        chosen.impedance = model::draw_impedance(sc.ranges, sub, scenario.seed);
        chosen.torque = scenario.subject_torque;
        scenario.subject_effort.apply(&chosen.effort);
        scenario.subject_spasticity.apply(&chosen.spasticity);
        s.subject = chosen;
      }
    }
    if (!s.subject) {
      throw Error(Problem{scenario.file, "subject.id", std::to_string(*scenario.subject_id),
                        "a subject id listed in " + s.subjects_file});
    }
  }
  if (scenario.cycle_resistance) {  // the forces per cycle, on this run's trajectory
    if (!scenario.trajectory) {
      throw Error(Problem{scenario.file, "resistance_cycles", "", "a closed-loop scenario with a periodic trajectory"});
    }
    const control::Trajectory tr =
        control::make_trajectory(*scenario.trajectory, scenario.initial_pose_rad, scenario.duration_s,
                                 s.subject ? s.subject->rom : model::RangeOfMotion{});
    try {
      for (const auto& w : sim::expand_cycle_resistance(*scenario.cycle_resistance, tr)) s.scenario.resistance.push_back(w);
    } catch (const Error& e) {
      std::vector<Problem> problems = e.problems();
      for (auto& p : problems) p.file = scenario.file;
      throw Error(problems);
    }
    s.scenario.cycle_resistance.reset();  // expanded
  }
  return s;
}

}  // namespace softankle::config
