// The identification protocols (scenarios/ident-*.yaml, docs/identification.md) and the profile kinds they use: a
// pseudo-random binary sequence with the properties of a maximum-length sequence, a linear chirp whose frequency
// goes from one end to the other, triangle sweeps through their vertices; and each shipped protocol runs to its end
// through the one loop without the supervisor stopping it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "softankle/config/loader.hpp"
#include "softankle/config/study.hpp"
#include "softankle/core/types.hpp"
#include "softankle/experiment/simulate.hpp"

namespace softankle {
namespace {

sim::Profile muscle1(const std::string& profile, double duration = 30.0) {
  const std::string text = "name: p\nduration_s: " + std::to_string(duration) +
                           "\nseed: 1\nopen_loop:\n  mode: pressure\n  muscles:\n    - " + profile +
                           "\n    - {kind: constant, value: 1.3}\n    - {kind: constant, value: 1.3}\n";
  const sim::Scenario sc = config::load_scenario_text(text, "p.yaml");
  EXPECT_TRUE(sc.open_loop.has_value());
  return sc.open_loop->muscles[0];
}

TEST(IdentProfiles, APrbsIsAMaximumLengthSequenceOfItsTwoLevels) {
  const sim::Profile p = muscle1("{kind: prbs, initial: 3.0, low: 2.8, high: 3.2, start_s: 1.0, end_s: 12.0, "
                                 "bit_s: 0.01, seed: 7}");
  // 1100 bits, then the initial value again
  ASSERT_EQ(p.times_s.size(), 1101u);
  EXPECT_DOUBLE_EQ(p.at(0.5), 3.0);
  EXPECT_DOUBLE_EQ(p.at(12.5), 3.0);
  std::vector<int> bits;
  for (std::size_t i = 0; i + 1 < p.values.size(); ++i) {
    ASSERT_TRUE(p.values[i] == 2.8 || p.values[i] == 3.2) << p.values[i];
    bits.push_back(p.values[i] == 3.2 ? 1 : 0);
    EXPECT_NEAR(p.times_s[i], 1.0 + 0.01 * static_cast<double>(i), 1e-9);
  }
  // a 9-bit maximum-length sequence: period 511, 256 ones and 255 zeros per period, and no shorter period
  int ones = 0;
  for (int i = 0; i < 511; ++i) ones += bits[static_cast<std::size_t>(i)];
  EXPECT_EQ(ones, 256);
  for (std::size_t i = 0; i + 511 < bits.size(); ++i) ASSERT_EQ(bits[i], bits[i + 511]) << i;
  for (std::size_t period : {std::size_t{7}, std::size_t{73}, std::size_t{255}}) {
    bool same = true;
    for (std::size_t i = 0; i + period < 511 && same; ++i) same = bits[i] == bits[i + period];
    EXPECT_FALSE(same) << period;
  }
  // another seed: the same sequence from another point of it
  const sim::Profile q = muscle1("{kind: prbs, initial: 3.0, low: 2.8, high: 3.2, start_s: 1.0, end_s: 12.0, "
                                 "bit_s: 0.01, seed: 8}");
  EXPECT_NE(q.values, p.values);
}

TEST(IdentProfiles, AChirpsFrequencyGoesLinearlyFromOneEndToTheOther) {
  const sim::Profile p = muscle1("{kind: chirp, offset: 3.0, amplitude: 0.3, start_s: 2.0, end_s: 22.0, "
                                 "from_hz: 0.5, to_hz: 4.5}");
  EXPECT_DOUBLE_EQ(p.at(1.0), 3.0);
  EXPECT_DOUBLE_EQ(p.at(23.0), 3.0);
  // upward zero crossings in 2-s windows: the mean frequency of the window, f(t) = 0.5 + 0.2 (t - 2)
  for (double a : {2.0, 10.0, 18.0}) {
    int crossings = 0;
    double prev = p.at(a) - 3.0;
    for (double t = a + 1e-4; t < a + 2.0; t += 1e-4) {
      const double v = p.at(t) - 3.0;
      if (prev < 0.0 && v >= 0.0) ++crossings;
      prev = v;
    }
    const double f_mid = 0.5 + 0.2 * (a + 1.0 - 2.0);
    EXPECT_NEAR(crossings, 2.0 * f_mid, 1.0) << "window from " << a;
  }
  double peak = 0.0;
  for (double t = 2.0; t < 22.0; t += 1e-3) peak = std::max(peak, std::abs(p.at(t) - 3.0));
  EXPECT_NEAR(peak, 0.3, 1e-3);
}

TEST(IdentProfiles, ATriangleGoesThroughItsVerticesAndBadKeysAreNamed) {
  const sim::Profile p = muscle1("{kind: triangle, base: 1.0, peaks: [1.8, 1.4], start_s: 1.0, ramp_s: 5.0}");
  EXPECT_DOUBLE_EQ(p.at(0.0), 1.0);
  EXPECT_DOUBLE_EQ(p.at(6.0), 1.8);
  EXPECT_DOUBLE_EQ(p.at(8.5), 1.4);   // halfway down
  EXPECT_DOUBLE_EQ(p.at(11.0), 1.0);
  EXPECT_DOUBLE_EQ(p.at(16.0), 1.4);
  EXPECT_DOUBLE_EQ(p.at(30.0), 1.0);
  try {
    muscle1("{kind: prbs, initial: 3.0, low: 3.2, high: 2.8, start_s: 5.0, end_s: 1.0, bit_s: 0.01, seed: 600}");
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string m = e.what();
    for (const char* k : {"high", "end_s", "seed"}) EXPECT_NE(m.find(std::string("].") + k), std::string::npos) << k << "\n" << m;
  }
}

// Each protocol runs to its end on the simulated robot, the supervisor never stopping it, within the motion its file
// states.
TEST(IdentProtocols, EachRunsToItsEndWithinItsStatedMotion) {
  const std::string dir = config::default_scenario_dir() + "/";
  const std::vector<std::pair<std::string, double>> protocols{
      {"ident-valve-steps", 16.0}, {"ident-valve-prbs", 5.0}, {"ident-chirp", 3.0},
      {"ident-static-triangle", 10.0}, {"ident-friction", 8.0}, {"ident-roll-triangle", 10.0}};
  for (const auto& [name, max_deg] : protocols) {
    experiment::SimulateRequest req;
    req.scenario_path = dir + name + ".yaml";
    const auto out = experiment::simulate(req, config::default_controller_maker());
    EXPECT_TRUE(out.completed()) << name << ": " << out.supervisor.text;
    double largest = 0.0;
    for (const auto& r : out.active_rows()) {
      largest = std::max({largest, std::abs(rad2deg(r.q[0])), std::abs(rad2deg(r.q[1]))});
    }
    EXPECT_LT(largest, max_deg) << name;
    EXPECT_GT(out.active_rows().size(), 10000u) << name;
  }
}

}  // namespace
}  // namespace softankle
