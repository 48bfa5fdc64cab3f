#include "softankle/config/loader.hpp"

#include "support/problems.hpp"

#include <gtest/gtest.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace softankle::config {
namespace {

namespace fs = std::filesystem;

std::string shipped(const std::string& name) { return std::string(SOFTANKLE_SOURCE_DIR) + "/config/" + name; }

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

using test::problems_of;

const Problem* find_key(const std::vector<Problem>& problems, const std::string& key) {
  for (const auto& p : problems) {
    if (p.key == key) return &p;
  }
  return nullptr;
}

std::string expected_of(const std::vector<Problem>& problems, const std::string& key) {
  const Problem* p = find_key(problems, key);
  return p != nullptr ? p->expected : "(no problem with key " + key + ")";
}

std::string value_of(const std::vector<Problem>& problems, const std::string& key) {
  const Problem* p = find_key(problems, key);
  return p != nullptr ? p->value : "(no problem with key " + key + ")";
}

std::string all_messages(const std::vector<Problem>& problems) {
  std::string s;
  for (const auto& p : problems) s += p.message() + "\n";
  return s;
}

// ---- every field of the structs, so that a test can compare two of them field by field ----------------------
#define SOFTANKLE_FIELD(x) f(#x, a.x, b.x)

template <class F>
void robot_fields(const model::RobotParams& a, const model::RobotParams& b, F&& f) {
  for (int i = 0; i < 3; ++i) {
    SOFTANKLE_FIELD(geometry.b_moving[i]);
    SOFTANKLE_FIELD(geometry.B_fixed[i]);
  }
  SOFTANKLE_FIELD(geometry.P);
  SOFTANKLE_FIELD(body.mass_kg);
  SOFTANKLE_FIELD(body.com);
  SOFTANKLE_FIELD(body.inertia_O);
  SOFTANKLE_FIELD(muscle.nominal_length_m);
  SOFTANKLE_FIELD(muscle.home_contraction);
  SOFTANKLE_FIELD(muscle.max_contraction);
  SOFTANKLE_FIELD(muscle.max_pressure_pa);
  SOFTANKLE_FIELD(muscle.rated_force_n);
  SOFTANKLE_FIELD(muscle.sarosi.a);
  SOFTANKLE_FIELD(muscle.sarosi.b);
  SOFTANKLE_FIELD(muscle.sarosi.c);
  SOFTANKLE_FIELD(muscle.sarosi.d);
  SOFTANKLE_FIELD(muscle.sarosi.e);
  SOFTANKLE_FIELD(muscle.sarosi.f);
  SOFTANKLE_FIELD(muscle.tondu.r0_m);
  SOFTANKLE_FIELD(muscle.tondu.alpha0_rad);
  SOFTANKLE_FIELD(muscle.tondu.k);
  SOFTANKLE_FIELD(muscle.chou.thread_length_m);
  SOFTANKLE_FIELD(muscle.chou.turns);
  SOFTANKLE_FIELD(muscle_force_scale);
  SOFTANKLE_FIELD(valve.voltage_min_v);
  SOFTANKLE_FIELD(valve.voltage_max_v);
  SOFTANKLE_FIELD(valve.pressure_at_min_pa);
  SOFTANKLE_FIELD(valve.pressure_at_max_pa);
  SOFTANKLE_FIELD(valve.supply_pressure_pa);
  SOFTANKLE_FIELD(valve.muscle_clamp_pa);
  SOFTANKLE_FIELD(valve.table_pressure_pa);
  SOFTANKLE_FIELD(valve.time_constant_s);
  SOFTANKLE_FIELD(valve.dead_time_s);
  SOFTANKLE_FIELD(valve.time_constant_scale);
  SOFTANKLE_FIELD(valve.linearity_fs);
  SOFTANKLE_FIELD(valve.hysteresis_fs);
  SOFTANKLE_FIELD(valve.repeatability_fs);
  SOFTANKLE_FIELD(effects.hysteresis);
  SOFTANKLE_FIELD(effects.hysteresis_band);
  SOFTANKLE_FIELD(effects.hysteresis_width);
  SOFTANKLE_FIELD(effects.muscle_damping);
  SOFTANKLE_FIELD(effects.muscle_damping_ns_per_m);
  SOFTANKLE_FIELD(effects.pulley_friction);
  SOFTANKLE_FIELD(effects.pulley_mu);
  SOFTANKLE_FIELD(effects.pulley_wrap_rad);
  SOFTANKLE_FIELD(effects.pulley_velocity_scale_m_s);
  SOFTANKLE_FIELD(effects.joint_friction);
  SOFTANKLE_FIELD(effects.joint_viscous);
  SOFTANKLE_FIELD(effects.joint_coulomb);
  SOFTANKLE_FIELD(effects.joint_velocity_scale_rad_s);
  SOFTANKLE_FIELD(effects.valve_accuracy);
  SOFTANKLE_FIELD(sensors.goniometer_noise_rad);
  SOFTANKLE_FIELD(sensors.goniometer_bits);
  SOFTANKLE_FIELD(sensors.goniometer_range_rad);
  SOFTANKLE_FIELD(sensors.displacement_noise_m);
  SOFTANKLE_FIELD(sensors.displacement_stroke_m);
  SOFTANKLE_FIELD(sensors.displacement_bits);
  SOFTANKLE_FIELD(sensors.force_noise_n);
  SOFTANKLE_FIELD(sensors.torque_noise_nm);
  SOFTANKLE_FIELD(sensors.pressure_noise_pa);
  SOFTANKLE_FIELD(integrator.control_period_s);
  SOFTANKLE_FIELD(integrator.substeps);
}

/// The fields of a Subject that subjects.yaml holds (the drawn stiffness/damping and the torque profile are not).
template <class F>
void subject_fields(const model::Subject& a, const model::Subject& b, F&& f) {
  SOFTANKLE_FIELD(id);
  SOFTANKLE_FIELD(age_years);
  SOFTANKLE_FIELD(height_m);
  SOFTANKLE_FIELD(weight_kg);
  SOFTANKLE_FIELD(ankle_offset);
  SOFTANKLE_FIELD(tissue_stiffness_n_per_m);
  SOFTANKLE_FIELD(tissue_damping_ns_per_m);
  SOFTANKLE_FIELD(ankle_from_heel_fraction);
  SOFTANKLE_FIELD(sole_below_ankle_m);
  SOFTANKLE_FIELD(impedance.end_width_rad);
  SOFTANKLE_FIELD(impedance.neutral);
  SOFTANKLE_FIELD(rom.inversion_rad);
  SOFTANKLE_FIELD(rom.eversion_rad);
  SOFTANKLE_FIELD(rom.plantarflexion_rad);
  SOFTANKLE_FIELD(rom.dorsiflexion_rad);
  SOFTANKLE_FIELD(effort.strength_fraction);
  SOFTANKLE_FIELD(effort.healthy_peak_nm);
  SOFTANKLE_FIELD(effort.reaction_delay_s);
  SOFTANKLE_FIELD(effort.stiffness_nm_per_rad);
  SOFTANKLE_FIELD(effort.damping_nms_per_rad);
  SOFTANKLE_FIELD(effort.motor_noise_fraction);
  SOFTANKLE_FIELD(effort.noise_bandwidth_hz);
  SOFTANKLE_FIELD(spasticity.threshold_speed_rad_s);
  SOFTANKLE_FIELD(spasticity.gain_nms_per_rad);
}

template <class F>
void ranges_fields(const model::ImpedanceRanges& a, const model::ImpedanceRanges& b, F&& f) {
  SOFTANKLE_FIELD(dp_stiffness_min);
  SOFTANKLE_FIELD(dp_stiffness_max);
  SOFTANKLE_FIELD(ie_stiffness_ratio);
  SOFTANKLE_FIELD(damping_min);
  SOFTANKLE_FIELD(damping_max);
  SOFTANKLE_FIELD(end_stiffness_ratio);
  SOFTANKLE_FIELD(reference_weight_kg);
}

template <class F>
void truth_fields(const model::TruthOffsets& a, const model::TruthOffsets& b, F&& f) {
  SOFTANKLE_FIELD(mass_scale);
  SOFTANKLE_FIELD(muscle_force_scale);
  SOFTANKLE_FIELD(valve_time_constant_scale);
  SOFTANKLE_FIELD(com_offset);
  SOFTANKLE_FIELD(muscle_spread);
  SOFTANKLE_FIELD(unmodelled_effects);
}
#undef SOFTANKLE_FIELD

/// Same numbers to 1e-12 relative (the files are in mm, deg and bar, the structs in SI), same ints and flags.
struct ExpectSame {
  void operator()(const std::string& name, double x, double y) const {
    EXPECT_NEAR(x, y, 1e-12 * std::abs(y)) << name;
  }
  void operator()(const std::string& name, int x, int y) const { EXPECT_EQ(x, y) << name; }
  void operator()(const std::string& name, bool x, bool y) const { EXPECT_EQ(x, y) << name; }
  template <class D>
  void operator()(const std::string& name, const Eigen::MatrixBase<D>& x, const Eigen::MatrixBase<D>& y) const {
    for (Eigen::Index i = 0; i < x.size(); ++i) (*this)(name + "(" + std::to_string(i) + ")", x(i), y(i));
  }
  template <class T, std::size_t N>
  void operator()(const std::string& name, const std::array<T, N>& x, const std::array<T, N>& y) const {
    for (std::size_t i = 0; i < N; ++i) (*this)(name + "[" + std::to_string(i) + "]", x[i], y[i]);
  }
};

/// Every number, int and flag differs (shows that the loader sets the field from the file).
struct ExpectDiffer {
  void operator()(const std::string& name, double x, double y) const { EXPECT_NE(x, y) << name; }
  void operator()(const std::string& name, int x, int y) const { EXPECT_NE(x, y) << name; }
  void operator()(const std::string& name, bool x, bool y) const { EXPECT_NE(x, y) << name; }
  template <class D>
  void operator()(const std::string& name, const Eigen::MatrixBase<D>& x, const Eigen::MatrixBase<D>& y) const {
    for (Eigen::Index i = 0; i < x.size(); ++i) (*this)(name + "(" + std::to_string(i) + ")", x(i), y(i));
  }
  template <class T, std::size_t N>
  void operator()(const std::string& name, const std::array<T, N>& x, const std::array<T, N>& y) const {
    for (std::size_t i = 0; i < N; ++i) (*this)(name + "[" + std::to_string(i) + "]", x[i], y[i]);
  }
};

// ---- YAML tree helpers --------------------------------------------------------------------------------------
/// The dotted keys of every mapping entry of the document (sections and leaves).
void collect_keys(const YAML::Node& n, const std::string& prefix, std::vector<std::string>* out) {
  if (n.IsMap()) {
    for (auto it = n.begin(); it != n.end(); ++it) {
      const std::string key = prefix.empty() ? it->first.Scalar() : prefix + "." + it->first.Scalar();
      out->push_back(key);
      collect_keys(it->second, key, out);
    }
  } else if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i) collect_keys(n[i], prefix + "[" + std::to_string(i) + "]", out);
  }
}

/// Removes the entry at a dotted key ("a.b", "subjects[2].id"): walks to its parent mapping.
void remove_key(YAML::Node root, const std::string& key) {
  YAML::Node cur = root;
  std::string rest = key;
  while (true) {
    const std::size_t dot = rest.find('.');
    std::string step = rest.substr(0, dot);
    std::optional<std::size_t> index;
    if (const std::size_t br = step.find('['); br != std::string::npos) {
      index = std::stoul(step.substr(br + 1));
      step = step.substr(0, br);
    }
    if (dot == std::string::npos && !index) {
      ASSERT_TRUE(cur.remove(step)) << key;
      return;
    }
    cur.reset(cur[step]);  // (plain assignment would write into the document)
    if (index) cur.reset(cur[*index]);
    ASSERT_NE(dot, std::string::npos) << key;
    rest = rest.substr(dot + 1);
  }
}

/// Changes every value: flags flip, integers + 1, numbers x 1.01 (0 becomes 0.001), words stay.
void perturb(YAML::Node n) {
  if (n.IsMap()) {
    for (auto it = n.begin(); it != n.end(); ++it) perturb(it->second);
  } else if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i) perturb(n[i]);
  } else if (n.IsScalar()) {
    const std::string s = n.Scalar();
    long long i = 0;
    double d = 0.0;
    if (s == "true" || s == "false") {
      n = (s == "false");
    } else if (auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), i);
               ec == std::errc() && p == s.data() + s.size()) {
      n = i + 1;
    } else if (auto [q, ec2] = std::from_chars(s.data(), s.data() + s.size(), d);
               ec2 == std::errc() && q == s.data() + s.size()) {
      n = d == 0.0 ? 0.001 : d * 1.01;
    }
  }
}

class ConfigLoader : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("softankle_config_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string write(const std::string& name, const std::string& text) const {
    const std::string path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }
  std::string write(const std::string& name, const YAML::Node& doc) const {
    YAML::Emitter e;
    e << doc;
    return write(name, std::string(e.c_str()) + "\n");
  }
  /// The shipped file with each `from` replaced once by `to` (a test failure when `from` is not in it).
  std::string variant(const std::string& name, const std::vector<std::pair<std::string, std::string>>& edits) const {
    std::string text = read_text(shipped(name));
    for (const auto& [from, to] : edits) {
      const std::size_t at = text.find(from);
      EXPECT_NE(at, std::string::npos) << "'" << from << "' is not in " << name;
      if (at != std::string::npos) text.replace(at, from.size(), to);
    }
    return write(name, text);
  }
  std::vector<Problem> robot_problems(const std::vector<std::pair<std::string, std::string>>& edits) const {
    const std::string path = variant("robot.yaml", edits);
    return problems_of([&] { load_robot(path); });
  }

  fs::path dir_;
};

// ---- the shipped files -------------------------------------------------------------------------------------------
TEST_F(ConfigLoader, ShippedRobotEqualsTheDefaultRobot) {
  const model::RobotParams loaded = load_robot(shipped("robot.yaml"));
  const model::RobotParams defaults;
  robot_fields(loaded, defaults, ExpectSame{});
  EXPECT_EQ(loaded.muscle.kind, defaults.muscle.kind);
}

TEST_F(ConfigLoader, ShippedSubjectsAreThePapersTable3) {
  const SubjectsConfig c = load_subjects(shipped("subjects.yaml"));
  ranges_fields(c.ranges, model::ImpedanceRanges{}, ExpectSame{});
  struct Row {
    int id;
    const char* gender;
    int age;
    double height_m, weight_kg;
  };
  const Row table3[] = {{1, "male", 23, 1.75, 65.0},
                        {2, "male", 22, 1.78, 64.0},
                        {3, "female", 23, 1.60, 49.0},
                        {4, "female", 24, 1.65, 50.0},
                        {5, "male", 25, 1.80, 70.0}};
  ASSERT_EQ(c.subjects.size(), 5u);
  for (std::size_t i = 0; i < 5; ++i) {
    model::Subject expected;  // the defaults of subject.hpp with the row of Table 3
    expected.id = table3[i].id;
    expected.gender = table3[i].gender;
    expected.age_years = table3[i].age;
    expected.height_m = table3[i].height_m;
    expected.weight_kg = table3[i].weight_kg;
    SCOPED_TRACE("subject " + std::to_string(table3[i].id));
    subject_fields(c.subjects[i], expected, ExpectSame{});
    EXPECT_EQ(c.subjects[i].gender, expected.gender);
  }
}

TEST_F(ConfigLoader, ShippedSubjectsEqualTheModelsPaperSubjects) {
  const SubjectsConfig c = load_subjects(shipped("subjects.yaml"));
  const std::vector<model::Subject> paper = model::paper_subjects();
  ASSERT_EQ(c.subjects.size(), paper.size());
  for (std::size_t i = 0; i < paper.size(); ++i) {
    SCOPED_TRACE("subject " + std::to_string(paper[i].id));
    subject_fields(c.subjects[i], paper[i], ExpectSame{});
    EXPECT_EQ(c.subjects[i].gender, paper[i].gender);
  }
}

TEST_F(ConfigLoader, ShippedTruthEqualsTheDefaultOffsets) {
  truth_fields(load_truth(shipped("truth.yaml")), model::TruthOffsets{}, ExpectSame{});
}

TEST_F(ConfigLoader, ShippedFilesConvertUnitsToSi) {
  const model::RobotParams p = load_robot(shipped("robot.yaml"));
  EXPECT_DOUBLE_EQ(p.geometry.P.z(), 0.200);               // 200 mm
  EXPECT_DOUBLE_EQ(p.valve.supply_pressure_pa, 7e5);       // 7 bar
  EXPECT_DOUBLE_EQ(p.effects.pulley_wrap_rad, kPi / 2.0);  // 90 deg
  EXPECT_DOUBLE_EQ(p.sensors.pressure_noise_pa, 500.0);    // 0.005 bar
  EXPECT_DOUBLE_EQ(load_subjects(shipped("subjects.yaml")).subjects[2].height_m, 1.60);  // 160 cm
  EXPECT_DOUBLE_EQ(load_truth(shipped("truth.yaml")).com_offset.x(), 0.005);             // 5 mm
}

// ---- every key is read and every key is required ----------------------------------------------------------------
TEST_F(ConfigLoader, EveryRobotFieldComesFromTheFile) {
  YAML::Node doc = YAML::LoadFile(shipped("robot.yaml"));
  perturb(doc);
  const model::RobotParams loaded = load_robot(write("robot.yaml", doc));
  robot_fields(loaded, model::RobotParams{}, ExpectDiffer{});
  EXPECT_NEAR(loaded.body.mass_kg, 1.5 * 1.01, 1e-12);
  EXPECT_NEAR(loaded.geometry.P.z(), 0.202, 1e-12);
}

TEST_F(ConfigLoader, EverySubjectAndTruthFieldComesFromTheFile) {
  YAML::Node subjects = YAML::LoadFile(shipped("subjects.yaml"));
  perturb(subjects);
  const SubjectsConfig c = load_subjects(write("subjects.yaml", subjects));
  ranges_fields(c.ranges, model::ImpedanceRanges{}, ExpectDiffer{});
  ASSERT_EQ(c.subjects.size(), 5u);
  model::Subject unchanged = model::Subject{};
  unchanged.id = 1;
  unchanged.age_years = 23;
  unchanged.height_m = 1.75;
  unchanged.weight_kg = 65.0;
  subject_fields(c.subjects[0], unchanged, ExpectDiffer{});

  YAML::Node truth = YAML::LoadFile(shipped("truth.yaml"));
  perturb(truth);
  truth_fields(load_truth(write("truth.yaml", truth)), model::TruthOffsets{}, ExpectDiffer{});
}

TEST_F(ConfigLoader, EveryKeyOfEveryShippedFileIsRequired) {
  struct File {
    const char* name;
    std::function<void(const std::string&)> load;
  };
  const File files[] = {{"robot.yaml", [](const std::string& p) { load_robot(p); }},
                        {"subjects.yaml", [](const std::string& p) { load_subjects(p); }},
                        {"truth.yaml", [](const std::string& p) { load_truth(p); }}};
  for (const File& f : files) {
    std::vector<std::string> keys;
    collect_keys(YAML::LoadFile(shipped(f.name)), "", &keys);
    ASSERT_GT(keys.size(), 5u);
    for (const std::string& key : keys) {
      if (key.rfind("subjects[", 0) == 0 && key.rfind("subjects[0]", 0) != 0) continue;  // subject 1 stands for all
      // The two documented optional mappings (every key inside them is required): EffortAndSpasticityAreOptional.
      if (key == "subjects[0].effort" || key == "subjects[0].spasticity") continue;
      YAML::Node doc = YAML::LoadFile(shipped(f.name));
      remove_key(doc, key);
      const std::string path = write(f.name, doc);
      const std::vector<Problem> problems = problems_of([&] { f.load(path); });
      const Problem* p = find_key(problems, key);
      ASSERT_NE(p, nullptr) << f.name << ": removing " << key << " gave\n" << all_messages(problems);
      EXPECT_EQ(p->file, path);
      EXPECT_EQ(p->value, "");
      EXPECT_NE(p->message().find(key + " is missing: expected "), std::string::npos) << p->message();
    }
  }
}

// A subject without effort: is a relaxed patient, without spasticity: has none (the defaults); the shipped subject 1
// writes both out with the defaults, the others leave them out.
TEST_F(ConfigLoader, EffortAndSpasticityAreOptionalPerSubject) {
  YAML::Node doc = YAML::LoadFile(shipped("subjects.yaml"));
  ASSERT_TRUE(doc["subjects"][0]["effort"]) << "the shipped subject 1 writes out the effort";
  ASSERT_TRUE(doc["subjects"][0]["spasticity"]);
  EXPECT_FALSE(doc["subjects"][1]["effort"]);
  remove_key(doc, "subjects[0].effort");
  remove_key(doc, "subjects[0].spasticity");
  const SubjectsConfig without = load_subjects(write("subjects.yaml", doc));
  const SubjectsConfig shipped_file = load_subjects(shipped("subjects.yaml"));
  subject_fields(without.subjects[0], shipped_file.subjects[0], ExpectSame{});
  EXPECT_FALSE(model::effort_active(without.subjects[0].effort));
  EXPECT_FALSE(model::spasticity_active(without.subjects[0].spasticity));
}

// ---- each kind of bad input --------------------------------------------------------------------------------------
TEST_F(ConfigLoader, MissingFileIsOneProblemNamingTheFile) {
  const std::string path = (dir_ / "no_such_robot.yaml").string();
  const std::vector<Problem> problems = problems_of([&] { load_robot(path); });
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].file, path);
  EXPECT_EQ(problems[0].message(), path + ": no such file: expected an existing YAML file");
  const std::vector<Problem> dir_problems = problems_of([&] { load_truth(dir_.string()); });
  ASSERT_EQ(dir_problems.size(), 1u);
  EXPECT_NE(dir_problems[0].message().find("is a directory"), std::string::npos);
}

TEST_F(ConfigLoader, SyntaxErrorGivesTheLine) {
  const std::string text = read_text(shipped("robot.yaml"));
  const std::size_t at = text.find("  mass_kg: 1.5");
  ASSERT_NE(at, std::string::npos);
  const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
  const std::vector<Problem> problems = robot_problems({{"  mass_kg: 1.5", "  mass_kg: [1.5"}});
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_GE(problems[0].line, line);        // yaml-cpp notices the unclosed list where it ends
  EXPECT_LE(problems[0].line, line + 2);
  EXPECT_EQ(problems[0].expected, "valid YAML");
  EXPECT_NE(problems[0].message().find("robot.yaml:" + std::to_string(problems[0].line) + ": YAML syntax error"),
            std::string::npos)
      << problems[0].message();
}

TEST_F(ConfigLoader, EmptyFileAndNonMappingDocumentAreProblems) {
  const std::string empty = write("empty.yaml", "# nothing here\n");
  const std::vector<Problem> p1 = problems_of([&] { load_truth(empty); });
  ASSERT_EQ(p1.size(), 1u);
  EXPECT_NE(p1[0].message().find("the document is empty"), std::string::npos);
  const std::string list = write("list.yaml", "- 1\n- 2\n");
  const std::vector<Problem> p2 = problems_of([&] { load_robot(list); });
  ASSERT_EQ(p2.size(), 1u);
  EXPECT_EQ(p2[0].expected, "a mapping of keys to values at the top level");
}

TEST_F(ConfigLoader, MissingKeyNamesKeyLineAndRange) {
  const std::string path = variant("robot.yaml", {{"  mass_kg: 1.5 ", "  # mass_kg removed "}});
  const std::vector<Problem> problems = problems_of([&] { load_robot(path); });
  ASSERT_EQ(problems.size(), 1u) << all_messages(problems);
  EXPECT_EQ(problems[0].key, "body.mass_kg");
  EXPECT_EQ(problems[0].expected, "a number in (0, 100]");
  EXPECT_GT(problems[0].line, 0);  // the line of the body mapping
  EXPECT_EQ(problems[0].message(),
            path + ":" + std::to_string(problems[0].line) + ": body.mass_kg is missing: expected a number in (0, 100]");
}

TEST_F(ConfigLoader, UnknownKeyIsNamedWithTheAcceptedKeys) {
  const std::vector<Problem> problems =
      robot_problems({{"  mass_kg: 1.5 ", "  mass_kgg: 1.5 "}, {"sensors:", "sensor_noise: 1\nsensors:"}});
  ASSERT_EQ(problems.size(), 3u) << all_messages(problems);
  const Problem* typo = find_key(problems, "body.mass_kgg");
  ASSERT_NE(typo, nullptr);
  EXPECT_EQ(typo->value, "1.5");
  EXPECT_EQ(typo->expected, "a known key of body, one of: com_mm, inertia_kg_m2, mass_kg (did you mean mass_kg?)");
  EXPECT_NE(find_key(problems, "body.mass_kg"), nullptr);  // and the real key is missing
  const Problem* top = find_key(problems, "sensor_noise");
  ASSERT_NE(top, nullptr);
  EXPECT_NE(top->expected.find("a known key of the top level, one of: body, effects, geometry, integrator, muscle"),
            std::string::npos)
      << top->expected;
}

TEST_F(ConfigLoader, DuplicateKeyIsAProblem) {
  const std::vector<Problem> problems = robot_problems({{"  mass_kg: 1.5 ", "  mass_kg: 1.5\n  mass_kg: 2.5 "}});
  const Problem* p = find_key(problems, "body.mass_kg");
  ASSERT_NE(p, nullptr) << all_messages(problems);
  EXPECT_EQ(p->expected, "each key only once in a mapping");
}

TEST_F(ConfigLoader, WrongTypesAreNamed) {
  const std::vector<Problem> problems = robot_problems({{"  mass_kg: 1.5 ", "  mass_kg: heavy "},
                                                        {"  hysteresis: true ", "  hysteresis: 1 "},
                                                        {"goniometer_bits: 12 ", "goniometer_bits: 12.5 "},
                                                        {"model: sarosi ", "model: mckibben "},
                                                        {"rated_force_n: 1500.0 ", "rated_force_n: \"1500\" "},
                                                        {"com_mm: [0.0, 0.0, 30.0]", "com_mm: [0.0, 30.0]"},
                                                        {"substeps: 2 ", "substeps: {n: 2} "}});
  ASSERT_EQ(problems.size(), 7u) << all_messages(problems);
  struct Want {
    const char* key;
    const char* value;
    const char* expected;
  };
  const Want wants[] = {
      {"body.mass_kg", "heavy", "a number in (0, 100]"},
      {"effects.hysteresis", "1", "true or false"},
      {"sensors.goniometer_bits", "12.5", "an integer in [1, 32]"},
      {"muscle.model", "mckibben", "one of: sarosi, tondu-lopez, chou-hannaford"},
      {"muscle.rated_force_n", "\"1500\"", "a number in (0, 100000]"},
      {"body.com_mm", "[0.0, 30.0]", "a list of 3 numbers, each in [-500, 500]"},
      {"integrator.substeps", "{n: 2}", "an integer in [1, 100]"},
  };
  for (const Want& w : wants) {
    const Problem* p = find_key(problems, w.key);
    ASSERT_NE(p, nullptr) << w.key << "\n" << all_messages(problems);
    EXPECT_EQ(p->value, w.value) << w.key;
    EXPECT_EQ(p->expected, w.expected) << w.key;
    EXPECT_GT(p->line, 0) << w.key;
  }
}

TEST_F(ConfigLoader, OutOfRangeValuesNameTheRange) {
  const std::vector<Problem> problems =
      robot_problems({{"pulley_mu: 0.1 ", "pulley_mu: 2 "},
                      {"home_contraction: 0.10 ", "home_contraction: 0.3 "},
                      {"control_period_s: 0.001 ", "control_period_s: 1.0 "},
                      {"supply_pressure_bar: 7.0 ", "supply_pressure_bar: 11 "},
                      {"force_noise_n: 0.05 ", "force_noise_n: -0.01 "},
                      {"time_constant_s: [0.043, 0.045, 0.060", "time_constant_s: [0.043, 0.0, 0.060"}});
  ASSERT_EQ(problems.size(), 6u) << all_messages(problems);
  EXPECT_EQ(expected_of(problems, "effects.pulley_mu"), "a number in [0, 1]");
  EXPECT_EQ(expected_of(problems, "muscle.home_contraction"), "a number in [0, 0.3)");
  EXPECT_EQ(expected_of(problems, "integrator.control_period_s"), "a number in [0.0001, 0.1]");
  EXPECT_EQ(value_of(problems, "valve.supply_pressure_bar"), "11");
  EXPECT_EQ(expected_of(problems, "sensors.force_noise_n"), "a number in [0, 100]");
  const Problem* tc = find_key(problems, "valve.time_constant_s[1]");
  ASSERT_NE(tc, nullptr);
  EXPECT_EQ(tc->value, "0.0");
  EXPECT_EQ(tc->expected, "a number in (0, 1]");
  EXPECT_EQ(find_key(problems, "effects.pulley_mu")->message().substr(0, dir_.string().size()), dir_.string());
}

TEST_F(ConfigLoader, NanAndInfinityAreRejected) {
  const std::vector<Problem> problems =
      robot_problems({{"  mass_kg: 1.5 ", "  mass_kg: .nan "},
                      {"torque_noise_nm: 0.0025 ", "torque_noise_nm: .inf "},
                      {"    a: -4.35573 ", "    a: .NaN "}});
  ASSERT_EQ(problems.size(), 3u) << all_messages(problems);
  EXPECT_EQ(value_of(problems, "body.mass_kg"), ".nan");
  EXPECT_EQ(expected_of(problems, "body.mass_kg"), "a number in (0, 100]");
  EXPECT_EQ(value_of(problems, "sensors.torque_noise_nm"), ".inf");
  EXPECT_EQ(expected_of(problems, "muscle.sarosi.a"), "a finite number");
}

TEST_F(ConfigLoader, NonIncreasingTableNamesTheElement) {
  const std::vector<Problem> problems =
      robot_problems({{"table_pressure_bar: [1.0, 2.0, 3.0, 4.0", "table_pressure_bar: [1.0, 2.0, 4.0, 4.0"}});
  ASSERT_EQ(problems.size(), 1u) << all_messages(problems);
  EXPECT_EQ(problems[0].key, "valve.table_pressure_bar[3]");
  EXPECT_EQ(problems[0].value, "4.0");
  EXPECT_EQ(problems[0].expected,
            "a strictly increasing list: a number greater than valve.table_pressure_bar[2] = 4");
}

TEST_F(ConfigLoader, InertiaMustBeSymmetricPositiveDefiniteAndPhysical) {
  const std::string row0 = "    - [0.012, 0.0, 0.0]";
  const std::string row2 = "    - [0.0, 0.0, 0.020]";
  auto asym = robot_problems({{row0, "    - [0.012, 0.001, 0.0]"}});
  ASSERT_EQ(asym.size(), 1u) << all_messages(asym);
  EXPECT_EQ(asym[0].key, "body.inertia_kg_m2");
  EXPECT_EQ(asym[0].expected, "a symmetric matrix: element [0][1] = 0.001 differs from [1][0] = 0");

  auto indefinite = robot_problems({{row2, "    - [0.0, 0.0, -0.020]"}});
  ASSERT_EQ(indefinite.size(), 1u) << all_messages(indefinite);
  EXPECT_EQ(indefinite[0].expected, "a positive definite matrix (its smallest eigenvalue is -0.02)");
  EXPECT_EQ(indefinite[0].value, "[[0.012, 0.0, 0.0], [0.0, 0.015, 0.0], [0.0, 0.0, -0.020]]");

  auto unphysical = robot_problems({{row2, "    - [0.0, 0.0, 0.040]"}});  // 0.012 + 0.015 < 0.040
  ASSERT_EQ(unphysical.size(), 1u) << all_messages(unphysical);
  EXPECT_NE(unphysical[0].expected.find("I1 + I2 >= I3"), std::string::npos);

  auto shape = robot_problems({{row2, ""}});
  ASSERT_EQ(shape.size(), 1u) << all_messages(shape);
  EXPECT_NE(shape[0].expected.find("3 lists of 3 numbers"), std::string::npos);
}

TEST_F(ConfigLoader, CrossChecksBetweenKeys) {
  const std::vector<Problem> problems =
      robot_problems({{"home_contraction: 0.10 ", "home_contraction: 0.26 "},
                      {"substeps: 2 ", "substeps: 1 "},
                      {"thread_length_mm: 500.0 ", "thread_length_mm: 300 "},
                      {"voltage_max_v: 5.0 ", "voltage_max_v: 0.0 "},
                      {"    - [-10.418890660015824, -59.088465180732484, 0.0]", "    - [-10.418890660015824, 59.088465180732484, 0.0]"}});
  ASSERT_EQ(problems.size(), 5u) << all_messages(problems);
  EXPECT_EQ(expected_of(problems, "muscle.home_contraction"), "a number below max_contraction (0.25)");
  EXPECT_EQ(expected_of(problems, "integrator.substeps"),
            "at least 2 so that control_period_s / substeps <= 0.5 ms (it is 1 ms)");
  EXPECT_NE(find_key(problems, "muscle.chou_hannaford.thread_length_mm"), nullptr);
  EXPECT_EQ(expected_of(problems, "valve.voltage_max_v"), "a number greater than voltage_min_v (0)");
  const Problem* line = find_key(problems, "geometry.base_points_mm");
  ASSERT_NE(line, nullptr);
  EXPECT_NE(line->expected.find("not on one line"), std::string::npos);
}

TEST_F(ConfigLoader, OtherMuscleModelsAreSelected) {
  EXPECT_EQ(load_robot(variant("robot.yaml", {{"model: sarosi ", "model: tondu-lopez "}})).muscle.kind,
            model::MuscleModelKind::kTonduLopez);
  EXPECT_EQ(load_robot(variant("robot.yaml", {{"model: sarosi ", "model: chou-hannaford "}})).muscle.kind,
            model::MuscleModelKind::kChouHannaford);
}

TEST_F(ConfigLoader, SeveralProblemsAreAllReportedAtOnce) {
  try {
    load_robot(variant("robot.yaml", {{"  mass_kg: 1.5 ", "  mass_kg: -1 "},
                                      {"pulley_mu: 0.1 ", "pulley_mu: lots "},
                                      {"goniometer_bits: 12 ", "goniometer_bitz: 12 "},
                                      {"dead_time_s: [0.038", "dead_time_s: [.nan"}}));
    FAIL() << "expected a Error";
  } catch (const Error& e) {
    const std::vector<Problem>& p = e.problems();
    ASSERT_EQ(p.size(), 5u) << e.what();  // the typo is both unknown and missing
    for (const char* key : {"body.mass_kg", "effects.pulley_mu", "sensors.goniometer_bits",
                            "sensors.goniometer_bitz", "valve.dead_time_s[0]"}) {
      EXPECT_NE(find_key(p, key), nullptr) << key;
    }
    const std::string what = e.what();
    EXPECT_EQ(std::count(what.begin(), what.end(), '\n'), 4);  // one line per problem
    EXPECT_NE(what.find(p[0].message()), std::string::npos);
  }
}

TEST_F(ConfigLoader, SubjectProblemsNameTheSubject) {
  std::string text = read_text(shipped("subjects.yaml"));
  const auto replace_nth = [&](const std::string& from, const std::string& to, int nth) {
    std::size_t at = 0;
    for (int i = 0; i <= nth; ++i) {
      at = text.find(from, i == 0 ? 0 : at + 1);
      ASSERT_NE(at, std::string::npos) << from;
    }
    text.replace(at, from.size(), to);
  };
  replace_nth("weight_kg: 49.0", "weight_kg: 4.9", 0);      // subjects[2]
  replace_nth("id: 4", "id: 3", 0);                         // subjects[3] repeats id 3
  replace_nth("gender: male", "gender: unknown", 2);        // subjects[4]
  replace_nth("neutral_deg: [0.0, 0.0]", "neutral_deg: [0.0, 60.0]", 1);  // subjects[1]: beyond plantarflexion
  const std::string path = write("subjects.yaml", text);
  const std::vector<Problem> problems = problems_of([&] { load_subjects(path); });
  ASSERT_EQ(problems.size(), 4u) << all_messages(problems);
  EXPECT_EQ(expected_of(problems, "subjects[2].weight_kg"), "a number in [10, 300]");
  EXPECT_NE(find_key(problems, "subjects[3].id"), nullptr);
  EXPECT_EQ(expected_of(problems, "subjects[4].gender"), "one of: male, female");
  EXPECT_EQ(expected_of(problems, "subjects[1].impedance.neutral_deg[1]"),
            "an angle inside the range of motion (-20, 50) deg");
}

TEST_F(ConfigLoader, BadEffortAndSpasticityNameFileKeyValueAndRange) {
  const std::string path = variant("subjects.yaml", {{"strength_fraction: 0.0 ", "strength_fraction: 1.5 "},
                                                     {"healthy_peak_nm: [20.0, 35.0]", "healthy_peak_nm: [0.0, 35.0]"},
                                                     {"reaction_delay_s: 0.18", "reaction_delay_s: -0.1"},
                                                     {"noise_bandwidth_hz: 5.0", "noise_bandwidth_hz: .nan"},
                                                     {"gain_nms_per_rad: [0.0, 0.0]", "gain_nms_per_rad: [0.0, 25]"}});
  const std::vector<Problem> problems = problems_of([&] { load_subjects(path); });
  ASSERT_EQ(problems.size(), 5u) << all_messages(problems);
  for (const Problem& p : problems) EXPECT_EQ(p.file, path) << p.message();
  const Problem* strength = find_key(problems, "subjects[0].effort.strength_fraction");
  ASSERT_NE(strength, nullptr) << all_messages(problems);
  EXPECT_EQ(strength->value, "1.5");
  EXPECT_EQ(strength->expected, "a number in [0, 1]");
  EXPECT_NE(strength->message().find(path), std::string::npos) << strength->message();
  EXPECT_EQ(value_of(problems, "subjects[0].effort.healthy_peak_nm[0]"), "0.0");
  EXPECT_EQ(expected_of(problems, "subjects[0].effort.healthy_peak_nm[0]"), "a number in (0, 500]");
  EXPECT_EQ(value_of(problems, "subjects[0].effort.reaction_delay_s"), "-0.1");
  EXPECT_EQ(expected_of(problems, "subjects[0].effort.reaction_delay_s"), "a number in [0, 1]");
  EXPECT_EQ(expected_of(problems, "subjects[0].effort.noise_bandwidth_hz"), "a number in (0, 50]");
  EXPECT_EQ(value_of(problems, "subjects[0].spasticity.gain_nms_per_rad[1]"), "25");
  EXPECT_EQ(expected_of(problems, "subjects[0].spasticity.gain_nms_per_rad[1]"), "a number in [0, 20]");
  // An unknown key inside the mapping is named with the accepted ones.
  const std::vector<Problem> typo =
      problems_of([&] { load_subjects(variant("subjects.yaml", {{"strength_fraction:", "strenght_fraction:"}})); });
  EXPECT_NE(find_key(typo, "subjects[0].effort.strenght_fraction"), nullptr) << all_messages(typo);
  EXPECT_NE(find_key(typo, "subjects[0].effort.strength_fraction"), nullptr) << "and the required key is missing";
}

TEST_F(ConfigLoader, SubjectListAndRangesAreChecked) {
  const std::vector<Problem> problems = problems_of([&] {
    load_subjects(write("subjects.yaml",
                        "impedance_ranges:\n  dp_stiffness_min_nm_per_rad: 50\n  dp_stiffness_max_nm_per_rad: 20\n"
                        "  ie_stiffness_ratio: 0.5\n  damping_min_nms_per_rad: 0.1\n  damping_max_nms_per_rad: 0.5\n"
                        "  end_stiffness_ratio: 10\n  reference_weight_kg: 65\nsubjects: []\n"));
  });
  ASSERT_EQ(problems.size(), 2u) << all_messages(problems);
  EXPECT_EQ(expected_of(problems, "impedance_ranges.dp_stiffness_max_nm_per_rad"),
            "a number >= dp_stiffness_min_nm_per_rad (50)");
  EXPECT_EQ(expected_of(problems, "subjects"), "a list of 1 to 1000 items");
}

TEST_F(ConfigLoader, TruthProblems) {
  const std::string path = variant("truth.yaml", {{"mass_scale: 1.15 ", "mass_scale: 0 "},
                                                  {"muscle_spread: 0.03 ", "muscle_spread: 0.5 "},
                                                  {"unmodelled_effects: true ", "unmodelled_effects: yes "}});
  const std::vector<Problem> problems = problems_of([&] { load_truth(path); });
  ASSERT_EQ(problems.size(), 3u) << all_messages(problems);
  EXPECT_EQ(expected_of(problems, "mass_scale"), "a number in (0, 10]");
  EXPECT_EQ(expected_of(problems, "muscle_spread"), "a number in [0, 0.5)");
  EXPECT_EQ(expected_of(problems, "unmodelled_effects"), "true or false");
}

// ---- messages ----------------------------------------------------------------------------------------------------
TEST(ConfigProblem, MessageFormats) {
  EXPECT_EQ((Problem{"robot.yaml", "valve.dead_time_s[2]", "-1", "a number in [0, 1]", 40}).message(),
            "robot.yaml:40: valve.dead_time_s[2] = -1: expected a number in [0, 1]");
  EXPECT_EQ((Problem{"robot.yaml", "body.mass_kg", "", "a number in (0, 100]", 0}).message(),
            "robot.yaml: body.mass_kg is missing: expected a number in (0, 100]");
  EXPECT_EQ((Problem{"x.yaml", "", "no such file", "an existing YAML file", 0}).message(),
            "x.yaml: no such file: expected an existing YAML file");
  const Error e({{"a.yaml", "k", "1", "2", 3}, {"a.yaml", "j", "", "a flag", 0}});
  EXPECT_STREQ(e.what(), "a.yaml:3: k = 1: expected 2\na.yaml: j is missing: expected a flag");
  EXPECT_EQ(e.problems().size(), 2u);
}

// ---- where the configuration is found ------------------------------------------------------------------------
class ConfigDir : public ::testing::Test {
 protected:
  void SetUp() override {
    if (const char* v = std::getenv("SOFTANKLE_CONFIG_DIR")) saved_ = v;
  }
  void TearDown() override {
    if (saved_) {
      ::setenv("SOFTANKLE_CONFIG_DIR", saved_->c_str(), 1);
    } else {
      ::unsetenv("SOFTANKLE_CONFIG_DIR");
    }
  }
  std::optional<std::string> saved_;
};

TEST_F(ConfigDir, EnvironmentVariableWins) {
  ::setenv("SOFTANKLE_CONFIG_DIR", "/some/where/else", 1);
  EXPECT_EQ(default_config_dir(), "/some/where/else");  // taken as given: a wrong one fails loudly on loading
  EXPECT_EQ(config_path("robot.yaml"), "/some/where/else/robot.yaml");
}

TEST_F(ConfigDir, SourceTreeOtherwise) {
  ::unsetenv("SOFTANKLE_CONFIG_DIR");
  EXPECT_EQ(fs::path(default_config_dir()), fs::path(SOFTANKLE_SOURCE_DIR) / "config");
  EXPECT_NO_THROW(load_robot(config_path("robot.yaml")));
  ::setenv("SOFTANKLE_CONFIG_DIR", "", 1);  // empty counts as unset
  EXPECT_EQ(fs::path(default_config_dir()), fs::path(SOFTANKLE_SOURCE_DIR) / "config");
}

}  // namespace
}  // namespace softankle::config
