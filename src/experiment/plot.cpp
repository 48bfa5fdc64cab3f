#include "softankle/experiment/plot.hpp"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>

namespace softankle::experiment {

std::string gnuplot_quote(const std::string& path) {
  std::string out = "'";
  for (char c : path) {
    if (c == '\'') out += "''";
    else out += c;
  }
  return out + "'";
}

namespace {
std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += "'\\''";
    else out += c;
  }
  return out + "'";
}
}  // namespace

bool run_gnuplot(const std::string& script, std::string* error) {
  namespace fs = std::filesystem;
  std::error_code ec;
  // A fresh file of a name nobody can guess, created by mkstemp (mode 0600, O_EXCL: never an existing file or a
  // link planted under a predictable name).
  fs::path dir = fs::temp_directory_path(ec);
  if (ec) dir = "/tmp";
  std::string name = (dir / "softankle-plot-XXXXXX").string();
  const int fd = ::mkstemp(name.data());
  if (fd < 0) {
    if (error) *error = "cannot create a gnuplot script in " + dir.string();
    return false;
  }
  const fs::path file = name;
  std::size_t done = 0;
  while (done < script.size()) {
    const ssize_t n = ::write(fd, script.data() + done, script.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0 || done != script.size()) {
    if (error) *error = "cannot write a gnuplot script to " + file.string();
    fs::remove(file, ec);
    return false;
  }
  const std::string cmd = "gnuplot " + shell_quote(file.string()) + " 2>&1";
  std::FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) {
    if (error) *error = "cannot start gnuplot";
    fs::remove(file, ec);
    return false;
  }
  std::string output;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p) != nullptr) output += buf;
  const int status = ::pclose(p);
  fs::remove(file, ec);
  if (status != 0) {
    if (error) {
      *error = (WIFEXITED(status) && WEXITSTATUS(status) == 127)
                   ? "gnuplot is not installed (bash scripts/install-deps.sh installs it)"
                   : "gnuplot failed: " + output;
    }
    return false;
  }
  return true;
}

}  // namespace softankle::experiment
