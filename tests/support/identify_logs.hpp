#pragma once
// The identification tests' logs and lookups: a protocol run on the simulated robot, and a fitted parameter by name.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <stdexcept>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/experiment/identify.hpp"
#include "softankle/experiment/simulate.hpp"
#include "support/temp_dir.hpp"

namespace softankle::test {

/// Runs scenarios/ident-NAME.yaml on the simulated robot with `seed` into DIR/NAME-SEED; returns its log.
inline std::string protocol_log(const TempDir& d, const std::string& name, std::uint64_t seed) {
  experiment::SimulateRequest req;
  req.scenario_path = std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/ident-" + name + ".yaml";
  req.out_dir = (d.path / fmt::format("{}-{}", name, seed)).string();
  req.seed_override = seed;
  req.has_seed_override = true;
  const auto out = experiment::simulate(req, config::default_controller_maker());
  EXPECT_TRUE(out.completed()) << name;
  return req.out_dir + "/log.csv";
}

/// The fitted parameter `name` of a result; throws when there is none.
inline const experiment::IdentifiedParameter& param(const experiment::IdentifyResult& r, const std::string& name) {
  for (const auto& p : r.parameters) {
    if (p.name == name) return p;
  }
  throw std::runtime_error("no parameter " + name);
}

}  // namespace softankle::test
