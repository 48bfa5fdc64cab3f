// control subcommands of the softankle command line: gains-check.
#include <fmt/format.h>

#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>

#include "softankle/config/loader.hpp"
#include "commands.hpp"
#include "softankle/control/factory.hpp"

namespace softankle::apps {

namespace {
int cmd_gains_check(const std::string& file, bool json) {
  const std::vector<control::GainCondition> conds = config::gains_check(file);
  int failing = 0;
  for (const auto& c : conds) failing += c.holds ? 0 : 1;
  if (json) {
    nlohmann::json j;
    j["file"] = file;
    j["conditions"] = nlohmann::json::array();
    for (const auto& c : conds) {
      j["conditions"].push_back({{"condition", c.name}, {"gain", c.gain}, {"value", c.value}, {"holds", c.holds}});
    }
    j["all_hold"] = failing == 0;
    std::puts(j.dump(2).c_str());
  } else {
    fmt::print("{}: {} conditions\n", file, conds.size());
    for (const auto& c : conds) {
      fmt::print("  {:<5} {:<44} {:>14.6g}   ({})\n", c.holds ? "ok" : "FAIL", c.name, c.value, c.gain);
    }
    fmt::print("{}\n", failing == 0 ? "every condition holds" : fmt::format("{} condition(s) violated", failing));
  }
  return failing == 0 ? 0 : 1;
}
}  // namespace

void add_control_commands(CLI::App& app, Registry& reg) {
  auto* sub = app.add_subcommand("gains-check", "check a controller file's gains against the stability conditions "
                                                "(paper eq. 47 and the rest); exit 1 if one fails");
  auto file = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  sub->add_option("file", *file, "controller file, e.g. config/controllers/bs-smc.yaml")->required()->check(CLI::ExistingFile);
  sub->add_flag("--json", *json, "print one JSON object");
  reg.on(sub, [=] { return cmd_gains_check(*file, *json); });
}

}  // namespace softankle::apps
