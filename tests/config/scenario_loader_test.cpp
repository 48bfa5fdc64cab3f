#include "softankle/config/loader.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "softankle/config/loader.hpp"

using namespace softankle;
using namespace softankle::sim;
using softankle::config::load_scenario;
using softankle::config::prepare_run;

namespace {
std::filesystem::path temp_dir() {
  // Per process: ctest runs tests in parallel processes that must not share files.
  return std::filesystem::temp_directory_path() /
         ("softankle-scenario-test-" + std::to_string(static_cast<long>(::getpid())));
}

std::string write_temp(const std::string& name, const std::string& text) {
  const auto dir = temp_dir();
  std::filesystem::create_directories(dir);
  const auto p = dir / name;
  std::ofstream(p) << text;
  return p.string();
}

const char* kOpenLoop = R"(
name: t
duration_s: 2
open_loop:
  mode: pressure
  muscles:
    - {kind: constant, value: 1.5}
    - {kind: steps, initial: 1.0, steps: [{t_s: 0.5, value: 2.0}, {t_s: 1.0, value: 1.2}]}
    - {kind: ramp, start_s: 0.2, end_s: 1.2, from: 1.0, to: 2.0}
)";

std::vector<std::string> problem_keys(const std::string& text) {
  std::vector<std::string> keys;
  try {
    load_scenario(write_temp("bad.yaml", text));
  } catch (const softankle::Error& e) {
    for (const auto& p : e.problems()) keys.push_back(p.key);
  }
  return keys;
}
}  // namespace

TEST(Scenario, ProfilesEvaluate) {
  Profile c;
  c.value = 2.0;
  EXPECT_EQ(c.at(5.0), 2.0);
  Profile s;
  s.kind = Profile::Kind::kSteps;
  s.value = 1.0;
  s.times_s = {1.0, 2.0};
  s.values = {3.0, 4.0};
  EXPECT_EQ(s.at(0.5), 1.0);
  EXPECT_EQ(s.at(1.0), 3.0);
  EXPECT_EQ(s.at(2.5), 4.0);
  Profile r;
  r.kind = Profile::Kind::kRamp;
  r.start_s = 1.0;
  r.end_s = 3.0;
  r.from = 0.0;
  r.to = 4.0;
  EXPECT_EQ(r.at(0.0), 0.0);
  EXPECT_DOUBLE_EQ(r.at(2.0), 2.0);
  EXPECT_EQ(r.at(9.0), 4.0);
  Profile n;
  n.kind = Profile::Kind::kSine;
  n.offset = 1.0;
  n.amplitude = 0.5;
  n.frequency_hz = 0.25;
  EXPECT_NEAR(n.at(1.0), 1.5, 1e-12);
  Profile d;
  d.kind = Profile::Kind::kSamples;
  d.times_s = {0.0, 1.0, 3.0};
  d.values = {0.0, 2.0, 0.0};
  EXPECT_DOUBLE_EQ(d.at(0.5), 1.0);
  EXPECT_DOUBLE_EQ(d.at(2.0), 1.0);
  EXPECT_EQ(d.at(-1.0), 0.0);
}

TEST(Scenario, OpenLoopLoads) {
  const Scenario s = load_scenario(write_temp("ok.yaml", kOpenLoop));
  ASSERT_TRUE(s.open_loop.has_value());
  EXPECT_TRUE(s.open_loop->pressure_mode);
  EXPECT_DOUBLE_EQ(s.open_loop->muscles[1].at(0.7), 2.0);
  const RunSetup setup = prepare_run(s);
  EXPECT_EQ(setup.scenario.duration_s, 2.0);
  EXPECT_FALSE(setup.subject.has_value());
}

TEST(Scenario, ShippedScenariosLoad) {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios")) {
    if (e.path().extension() != ".yaml") continue;
    EXPECT_NO_THROW(load_scenario(e.path().string())) << e.path();
    ++n;
  }
  EXPECT_GE(n, 1);
}

TEST(Scenario, EveryProblemIsNamed) {
  const auto keys = problem_keys(R"(
name: bad
duration_s: -1
sed: 3
open_loop:
  mode: pressure
  muscles:
    - {kind: constant, value: 12}
    - {kind: wobble, value: 1}
    - {kind: ramp, start_s: 2, end_s: 1, from: 0, to: 1}
)");
  auto has = [&](const std::string& k) { return std::find(keys.begin(), keys.end(), k) != keys.end(); };
  EXPECT_TRUE(has("duration_s"));
  EXPECT_TRUE(has("sed"));                                 // unknown key
  EXPECT_TRUE(has("open_loop.muscles[0].value"));          // 12 bar out of range
  EXPECT_TRUE(has("open_loop.muscles[1].kind"));
  EXPECT_TRUE(has("open_loop.muscles[2].end_s"));
}

TEST(Scenario, NeedsExactlyOneDrive) {
  EXPECT_FALSE(problem_keys("name: x\nduration_s: 1\n").empty());
  EXPECT_FALSE(problem_keys(std::string(kOpenLoop) + "trajectory: {kind: sine, frequency_hz: 0.1, amplitude_deg: [10, 10]}\n").empty());
}

TEST(Scenario, MissingFileAndSyntaxErrorAreProblemsNotCrashes) {
  EXPECT_THROW(load_scenario("/nonexistent/scenario.yaml"), softankle::Error);
  EXPECT_THROW(load_scenario(write_temp("syntax.yaml", "name: [unclosed\n")), softankle::Error);
}

// A name that is not UTF-8 used to load, run the whole session and only then fail writing summary.json; it is
// refused at load now, with every other text of the file.
TEST(Scenario, TextThatIsNotUtf8IsRefusedAtLoad) {
  std::string text = kOpenLoop;
  text.replace(text.find("name: t"), 7, "name: t\xff");
  const std::string path = write_temp("latin1.yaml", text);
  try {
    load_scenario(path);
    FAIL() << "a name with byte 0xff loaded";
  } catch (const softankle::Error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": byte 0xff at line 2, column 8 is not valid UTF-8"),
              std::string::npos)
        << e.what();
  }
}

// A profile CSV the scenario names goes through the same file checks (a FIFO would block, /dev/zero never end).
TEST(Scenario, ProfileCsvMustBeARegularFile) {
  for (const std::string& csv : {std::string("/dev/zero"), temp_dir().string()}) {
    std::string text = kOpenLoop;
    text.replace(text.find("{kind: constant, value: 1.5}"), 28, "{kind: csv, file: " + csv + "}");
    try {
      load_scenario(write_temp("csv.yaml", text));
      FAIL() << csv << " loaded";
    } catch (const softankle::Error& e) {
      EXPECT_NE(std::string(e.what()).find("a regular CSV file (" + csv + " is a "), std::string::npos) << e.what();
    }
  }
}
