// Overrides (docs/configuration.md, "Overrides"): a value set by document and path before the loader reads it, with
// the loader's own validation; bad paths, values and documents refused with a message; a run's summary lists them.
#include "softankle/config/overrides.hpp"

#include <gtest/gtest.h>

#include <functional>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "support/problems.hpp"
#include "softankle/experiment/simulate.hpp"

namespace softankle::config {
namespace {

std::string shipped(const std::string& name) { return std::string(SOFTANKLE_SOURCE_DIR) + "/config/" + name; }

using test::problems_of;

TEST(Overrides, SetAScalarAListAndAnElementOfAList) {
  const model::RobotParams plain = load_robot(shipped("robot.yaml"));
  const model::RobotParams r = load_robot(shipped("robot.yaml"), {{"valve.time_constant_s[2]", "0.07"},
                                                                  {"muscle_force_scale", "[0.9, 1.0, 1.1]"},
                                                                  {"body.mass_kg", "2.5"}});
  EXPECT_EQ(r.valve.time_constant_s[2], 0.07);
  EXPECT_EQ(r.valve.time_constant_s[1], plain.valve.time_constant_s[1]);
  EXPECT_NE(plain.valve.time_constant_s[2], 0.07);
  EXPECT_EQ(r.muscle_force_scale[0], 0.9);
  EXPECT_EQ(r.muscle_force_scale[2], 1.1);
  EXPECT_EQ(r.body.mass_kg, 2.5);
  const auto t = load_truth(shipped("truth.yaml"), {{"mass_scale", "1.4"}});
  EXPECT_EQ(t.mass_scale, 1.4);
  const auto c = load_named_controller_config("abs-smc", {{"gains.k1", "[7, 8]"}});
  EXPECT_EQ(c.smc.gains.k1[0], 7.0);
  EXPECT_EQ(c.smc.gains.k1[1], 8.0);
}

TEST(Overrides, ABadValueIsValidatedAsInTheFileAndMarkedWithoutALine) {
  const auto ps = problems_of([] { load_truth(shipped("truth.yaml"), {{"mass_scale", "-1"}, {"muscle_spread", "3"}}); });
  ASSERT_EQ(ps.size(), 2u);
  for (const auto& p : ps) {
    EXPECT_EQ(p.line, 0) << p.message();
    EXPECT_NE(p.expected.find("(set by an override)"), std::string::npos) << p.message();
  }
  EXPECT_EQ(ps[0].message(), shipped("truth.yaml") + ": mass_scale = -1: expected a number in (0, 10] (set by an override)");
  // an element of an overridden list is marked too
  const auto list = problems_of([] { load_robot(shipped("robot.yaml"), {{"valve.time_constant_s", "[0.04, 0.05, 0.06, 0.07, 0.08, 9]"}}); });
  ASSERT_FALSE(list.empty());
  EXPECT_EQ(list[0].key, "valve.time_constant_s[5]");
  EXPECT_EQ(list[0].line, 0);
  // an unknown last key is reported as in a file
  const auto unknown = problems_of([] { load_truth(shipped("truth.yaml"), {{"mass_scal", "1"}}); });
  ASSERT_EQ(unknown.size(), 1u);
  EXPECT_NE(unknown[0].message().find("did you mean mass_scale?"), std::string::npos) << unknown[0].message();
}

TEST(Overrides, BadPathsAndValuesNameTheOverride) {
  const auto ps = problems_of([] {
    load_robot(shipped("robot.yaml"), {{"valve.time_constant_s[9]", "1"},
                                       {"valve.nope.x", "1"},
                                       {"body.mass_kg.x", "1"},
                                       {"valve[0]", "1"},
                                       {"body..mass_kg", "1"},
                                       {"body.mass_kg", "[1, 2"}});
  });
  ASSERT_EQ(ps.size(), 6u);
  EXPECT_NE(ps[0].message().find("valve.time_constant_s has 6 elements"), std::string::npos) << ps[0].message();
  EXPECT_NE(ps[1].message().find("valve.nope is not in it"), std::string::npos) << ps[1].message();
  EXPECT_NE(ps[2].message().find("body.mass_kg is not a mapping"), std::string::npos) << ps[2].message();
  EXPECT_NE(ps[3].message().find("valve is not a list"), std::string::npos) << ps[3].message();
  EXPECT_NE(ps[4].message().find("a dotted key path"), std::string::npos) << ps[4].message();
  EXPECT_NE(ps[5].message().find("a YAML value"), std::string::npos) << ps[5].message();
  for (const auto& p : ps) EXPECT_NE(p.message().find("(an override)"), std::string::npos) << p.message();
}

TEST(Overrides, DocumentsAreCheckedAndSplit) {
  EXPECT_NO_THROW(check_overrides({{"truth.mass_scale", "1"}, {"controller.gains.k1[0]", "2"}}));
  const auto ps = problems_of([] { check_overrides({{"trut.mass_scale", "1"}, {"truth", "1"}, {"truth.", "1"}}); });
  EXPECT_EQ(ps.size(), 3u);
  const Overrides all{{"truth.mass_scale", "1.2"}, {"robot.body.mass_kg", "2"}, {"truth.muscle_spread", "0"}};
  const Overrides t = overrides_of(all, "truth");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].key, "mass_scale");
  EXPECT_EQ(t[1].key, "muscle_spread");
  EXPECT_TRUE(overrides_of(all, "subjects").empty());
  EXPECT_EQ(parse_override("a.b=[1, 2]").value, "[1, 2]");
  EXPECT_THROW(parse_override("a.b"), Error);
  EXPECT_THROW(parse_override("=1"), Error);
}

TEST(Overrides, ARunWithOverridesDiffersListsThemAndOneWithoutKeepsItsSummary) {
  experiment::SimulateRequest req;
  req.scenario_path = std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/step.yaml";
  req.controller = "bs-smc";
  req.keep_records = false;
  const auto plain = experiment::simulate(req, default_controller_maker());
  req.overrides = {{"truth.mass_scale", "1.4"}, {"controller.gains.k1", "[7, 7]"}, {"scenario.duration_s", "14"}};
  const auto changed = experiment::simulate(req, default_controller_maker(req.overrides));
  EXPECT_EQ(plain.summary_json.find("\"overrides\""), std::string::npos);
  EXPECT_NE(changed.summary_json.find("\"truth.mass_scale\": \"1.4\""), std::string::npos);
  EXPECT_EQ(changed.setup.scenario.duration_s, 14.0);
  EXPECT_EQ(changed.setup.offsets.mass_scale, 1.4);
  EXPECT_NE(changed.metrics.angle_rmsd_deg[0], plain.metrics.angle_rmsd_deg[0]);
  // the same overrides give the same run
  const auto again = experiment::simulate(req, default_controller_maker(req.overrides));
  EXPECT_EQ(again.summary_json, changed.summary_json);
  // the text forms read a document as its file
  EXPECT_EQ(load_truth_text("mass_scale: 1.1\nmuscle_force_scale: 0.9\nvalve_time_constant_scale: 1.25\n"
                            "com_offset_mm: [5, 0, 0]\nmuscle_spread: 0.03\nunmodelled_effects: true\n",
                            "<text>")
                .mass_scale,
            1.1);
}

}  // namespace
}  // namespace softankle::config
