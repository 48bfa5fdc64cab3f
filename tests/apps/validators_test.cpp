// The finite-number check of every numeric command-line option: the validator itself, then every numeric option of
// every subcommand given NaN or an infinity at the command line (exit code 2, the option named, nothing run).
#include "../../apps/validators.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>
#include "support/shell.hpp"

namespace {

std::string check(std::string text) { return softankle::apps::finite_number_check(text); }

TEST(FiniteNumber, RefusesNanAndInfinitiesInEverySpelling) {
  for (const char* s : {"nan", "NaN", "-nan", "nan(0x1)", "inf", "-inf", "+Inf", "infinity", "1e999", "-1e309",
                        "0x1p1024"}) {
    const std::string e = check(s);
    EXPECT_NE(e.find("is not a finite number"), std::string::npos) << s;
    EXPECT_NE(e.find(s), std::string::npos) << "names the value: " << e;
  }
}

TEST(FiniteNumber, LetsFiniteNumbersAndNonNumbersThrough) {
  for (const char* s : {"0", "-60", "1e-8", "1.7976931348623157e308", "-4.9e-324", "42", "0x10"}) {
    EXPECT_EQ(check(s), "") << s;
  }
  EXPECT_EQ(check("abc"), "") << "not a number at all: CLI11's conversion reports it";
  EXPECT_EQ(check(""), "");
}

using Result = softankle::test::ShellResult;
Result run(const std::string& args) {
  return softankle::test::run_shell("timeout -k 5 120 " + std::string(SOFTANKLE_CLI) + " " + args +
                                    " </dev/null 2>&1");
}

// Every numeric option, in a command that is valid but for it ("X" is replaced by the value).
struct NumericOption {
  std::string option;
  std::string command;
};
std::vector<NumericOption> numeric_options(const std::string& out) {
  const std::string step = std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/step.yaml";
  return {
      {"--theta-deg", "ik --theta-deg X --phi-deg 0"},
      {"--phi-deg", "ik --theta-deg 0 --phi-deg X"},
      {"--actuator-mm", "fk --actuator-mm 0 X 0"},
      {"--range-deg", "workspace --range-deg X"},
      {"--step-deg", "workspace --step-deg X"},
      {"--seed", "simulate " + step + " --controller pid --quiet --out " + out + " --seed X"},
      {"--rate", "run " + step + " --fast --no-rt --quiet --out " + out + " --rate X"},
      {"--duration", "run " + step + " --fast --no-rt --quiet --out " + out + " --duration X"},
      {"--port", "serve-sim --no-rt --duration-s 0.2 --port X"},
      {"--loss", "serve-sim --no-rt --duration-s 0.2 --port 0 --loss X"},
      {"--delay-ticks", "serve-sim --no-rt --duration-s 0.2 --port 0 --delay-ticks X"},
      {"--reorder", "serve-sim --no-rt --duration-s 0.2 --port 0 --reorder X"},
      {"--duration-s", "serve-sim --no-rt --port 0 --duration-s X"},
      {"--rate", "serve-sim --no-rt --duration-s 0.2 --port 0 --rate X"},
      {"--seed", "serve-sim --no-rt --duration-s 0.2 --port 0 --seed X"},
      {"--hold-ticks", "serve-sim --no-rt --duration-s 0.2 --port 0 --hold-ticks X"},
      {"--frequency-hz", "reproduce --quiet --no-figures --out " + out + " --frequency-hz X"},
      {"--seed", "reproduce --quiet --no-figures --out " + out + " --seed X"},
      {"--periods", "reproduce --quiet --no-figures --out " + out + " --periods X"},
      {"--jobs", "reproduce --quiet --no-figures --out " + out + " --jobs X"},
      {"--breakdown-me-pct", "sweep --quiet --no-figures --out " + out + " --breakdown-me-pct X"},
      {"--subject", "faults --quiet --list --subject X"},
      {"--seed", "faults --quiet --list --seed X"},
  };
}

TEST(FiniteNumber, EveryNumericOptionRefusesNanAndInfinity) {
  const std::filesystem::path out =
      std::filesystem::path(::testing::TempDir()) / ("finite-number-" + std::to_string(::getpid()));
  std::filesystem::remove_all(out);
  for (const auto& o : numeric_options(out.string())) {
    for (const std::string value : {"nan", "inf", "-inf", "1e999"}) {
      std::string args = o.command;
      args.replace(args.find(" X"), 2, " " + value);
      const Result r = run(args);
      EXPECT_EQ(r.code, 2) << args << "\n" << r.out;
      EXPECT_NE(r.out.find(o.option), std::string::npos) << args << ": the message names the option\n" << r.out;
      EXPECT_FALSE(std::filesystem::exists(out)) << args << ": nothing written";
    }
  }
}

// The two cases as first seen: a table of nan with exit 0, and a server silently at 1 kHz.
TEST(FiniteNumber, IkAndServeSimRefuseNan) {
  const Result ik = run("ik --theta-deg nan --phi-deg 0");
  EXPECT_EQ(ik.code, 2) << ik.out;
  EXPECT_NE(ik.out.find("--theta-deg: value nan is not a finite number"), std::string::npos) << ik.out;
  EXPECT_EQ(ik.out.find("wire"), std::string::npos) << "no table: " << ik.out;
  const Result serve = run("serve-sim --no-rt --port 0 --duration-s 0.2 --rate nan");
  EXPECT_EQ(serve.code, 2) << serve.out;
  EXPECT_NE(serve.out.find("--rate: value nan is not a finite number"), std::string::npos) << serve.out;
}

}  // namespace
