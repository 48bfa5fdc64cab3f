#pragma once
// Runs a shell command line for the tests that drive the `softankle` command: its exit code and its output.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace softankle::test {

struct ShellResult {
  int code;         ///< the exit status, -1 when the command did not exit (a signal)
  std::string out;  ///< what it wrote to the pipe (stdout, and stderr where the command line redirects it there)
};

/// popen(command) to its end, then pclose().
inline ShellResult run_shell(const std::string& command) {
  ShellResult r{-1, {}};
  std::FILE* p = ::popen(command.c_str(), "r");
  if (p == nullptr) return r;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p) != nullptr) r.out += buf.data();
  const int st = ::pclose(p);
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

}  // namespace softankle::test
