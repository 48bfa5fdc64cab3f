#include "softankle/experiment/plot.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

namespace softankle::experiment {
namespace {
namespace fs = std::filesystem;

std::string read_file(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// TMPDIR set to a fresh directory for the test, restored after.
class TempDirEnv {
 public:
  explicit TempDirEnv(const fs::path& dir) {
    if (const char* old = std::getenv("TMPDIR")) old_ = old, had_ = true;
    ::setenv("TMPDIR", dir.c_str(), 1);
  }
  ~TempDirEnv() {
    if (had_) ::setenv("TMPDIR", old_.c_str(), 1);
    else ::unsetenv("TMPDIR");
  }

 private:
  std::string old_;
  bool had_ = false;
};

// The script went to TMPDIR/softankle-plot-<pid>-<n>.gp, a name anyone can plant a link under: writing it then
// overwrote whatever the link pointed at. It is made by mkstemp now.
TEST(Plot, TheScriptNeverFollowsALinkPlantedUnderAPredictableName) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("plot-test-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "tmp");
  const fs::path victim = dir / "victim.txt";
  std::ofstream(victim) << "precious\n";
  std::set<std::string> planted;
  for (int n = 1; n <= 64; ++n) {  // the old names of this process's first 64 scripts
    const fs::path link = dir / "tmp" / ("softankle-plot-" + std::to_string(::getpid()) + "-" + std::to_string(n) + ".gp");
    fs::create_symlink(victim, link);
    planted.insert(link.string());
  }
  TempDirEnv env(dir / "tmp");
  std::string error;
  EXPECT_TRUE(run_gnuplot("set print '-'\nprint 'drawn'\n", &error)) << error;
  EXPECT_EQ(read_file(victim), "precious\n");
  std::set<std::string> left;
  for (const auto& e : fs::directory_iterator(dir / "tmp")) left.insert(e.path().string());
  EXPECT_EQ(left, planted) << "the script is removed after the run";
  fs::remove_all(dir);
}

TEST(Plot, AFailingScriptSaysWhy) {
  std::string error;
  EXPECT_FALSE(run_gnuplot("this is not gnuplot\n", &error));
  EXPECT_NE(error.find("gnuplot failed"), std::string::npos) << error;
}

}  // namespace
}  // namespace softankle::experiment
