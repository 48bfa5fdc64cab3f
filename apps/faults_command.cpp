// faults: the fault-injection matrix on the simulated robot (docs/safety.md). Exit 1 if any scenario fails.
#include <fmt/format.h>

#include <cstdio>
#include <memory>
#include <string>

#include "commands.hpp"
#include "validators.hpp"
#include "progress.hpp"
#include "softankle/runtime/faults.hpp"

namespace softankle::apps {

namespace {

// A table cell: a '|' in the text would end the cell.
std::string md_cell(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '|') out += '\\';
    out += c;
  }
  return out;
}

// The results table of docs/safety.md (between its fault-table markers; scripts/update-fault-table.sh rewrites it).
void print_markdown(const runtime::FaultMatrixResult& res) {
  fmt::print("| scenario | injected | expected | result | fault (signal) | detect | bound | exc [°] | lim [°] | "
             "τ [N·m] | final |\n");
  fmt::print("|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& c : res.cases) {
    const std::string fault = !c.detected ? "none" : c.signal.empty() ? c.fault : c.fault + " (" + c.signal + ")";
    const std::string detect = c.detect_cycles >= 0 ? std::to_string(c.detect_cycles) : "-";
    const std::string bound = c.expect == runtime::Expectation::kDetect ? std::to_string(c.detect_bound_cycles) : "-";
    fmt::print("| {} | {} | {} | {} | {} | {} | {} | {:.2f} | {:.2f} | {:.1f} | {} |\n", md_cell(c.name),
               md_cell(c.description), runtime::to_string(c.expect), c.passed ? "pass" : "FAIL", md_cell(fault), detect,
               bound, c.excursion_deg, c.limit_excursion_deg, c.peak_torque_nm, md_cell(c.final_state));
  }
  fmt::print("\n**{} of {} scenarios pass.**\n", res.passed, res.total);
}

int cmd_faults(const runtime::FaultMatrixOptions& opt, bool json, bool markdown, bool quiet, bool list) {
  if (list) {
    for (const auto& s : runtime::fault_scenarios_matching(opt.only)) {
      fmt::print("{:<26} {:<11} {:<12} {}\n", s.name, s.group, runtime::to_string(s.expect), s.description);
    }
    return 0;
  }
  ProgressLine bar("faults", quiet || json || markdown);
  const auto res = runtime::run_fault_matrix(opt, [&](std::size_t done, std::size_t total) {
    bar.update(static_cast<double>(done) / static_cast<double>(total));
  });
  bar.done();
  if (res.total == 0) throw Error("no scenario matches --only '" + opt.only + "' (see --list)");
  if (json) {
    std::puts(runtime::fault_matrix_json(res).c_str());
  } else if (markdown) {
    print_markdown(res);
  } else {
    fmt::print("{:<26} {:<12} {:<6} {:<22} {:>7} {:>6} {:>7} {:>7} {:>7} {:<9}\n", "scenario", "expected", "result",
               "fault", "detect", "bound", "exc_deg", "lim_deg", "tau_Nm", "final");
    for (const auto& c : res.cases) {
      const std::string detect = c.detect_cycles >= 0 ? std::to_string(c.detect_cycles) : "-";
      const std::string bound =
          c.expect == runtime::Expectation::kDetect ? std::to_string(c.detect_bound_cycles) : "-";
      fmt::print("{:<26} {:<12} {:<6} {:<22} {:>7} {:>6} {:>7.3f} {:>7.3f} {:>7.2f} {:<9}\n", c.name,
                 runtime::to_string(c.expect), c.passed ? "pass" : "FAIL", c.fault, detect, bound, c.excursion_deg,
                 c.limit_excursion_deg, c.peak_torque_nm, c.final_state);
      if (!c.passed) fmt::print("    {}\n", c.why);
    }
    fmt::print("{} of {} scenarios passed (subject {}, seed {}); detect and bound in periods of 1 ms from the onset; "
               "exc: beyond the range of motion, lim: beyond the supervisor's angle limits; tau: peak subject torque\n",
               res.passed, res.total, opt.subject_id, opt.seed);
  }
  return res.passed == res.total ? 0 : 1;
}

}  // namespace

void add_faults_command(CLI::App& app, Registry& reg) {
  auto* sub = app.add_subcommand("faults", "run the fault-injection matrix on the simulated robot with a subject "
                                           "(exit 1 if any scenario fails)");
  auto opt = std::make_shared<runtime::FaultMatrixOptions>();
  auto json = std::make_shared<bool>(false);
  auto markdown = std::make_shared<bool>(false);
  auto quiet = std::make_shared<bool>(false);
  auto list = std::make_shared<bool>(false);
  auto seed = std::make_shared<long long>(1);
  auto* json_flag = sub->add_flag("--json", *json, "print the results as one JSON object");
  sub->add_flag("--markdown", *markdown, "print the results as the Markdown table of docs/safety.md")
      ->excludes(json_flag);
  sub->add_option("--only", opt->only, "run only the scenarios whose name contains this");
  sub->add_option("--subject", opt->subject_id, "paper subject (1-5) for the scenarios")
      ->check(kFiniteNumber)
      ->check(CLI::Range(1, 5));
  sub->add_option("--seed", *seed, "seed of the plant and the subject")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0LL, 2147483647LL));
  sub->add_flag("--list", *list, "list the scenarios without running them");
  sub->add_flag("--quiet", *quiet, "no progress line");
  reg.on(sub, [=] {
    runtime::FaultMatrixOptions o = *opt;
    o.seed = static_cast<std::uint64_t>(*seed);
    return cmd_faults(o, *json, *markdown, *quiet, *list);
  });
}

}  // namespace softankle::apps
