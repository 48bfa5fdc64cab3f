#include "softankle/core/error.hpp"

#include <algorithm>

namespace softankle {

std::string Problem::message() const {
  std::string s;
  if (!file.empty()) {
    s += file;
    if (line > 0) {
      s += ':';
      s += std::to_string(line);
    }
    s += ": ";
  } else if (line > 0) {
    s += "line ";
    s += std::to_string(line);
    s += ": ";
  }
  bool subject = true;
  if (key.empty()) {
    if (value.empty()) {
      subject = false;
    } else {
      s += value;
    }
  } else if (value.empty() && issue.empty()) {
    s += key + " is missing";
  } else if (value.empty()) {
    s += key;
  } else {
    s += key + " = " + value;
  }
  if (!issue.empty()) {
    if (subject) s += ": ";
    s += issue;
  }
  if (!expected.empty()) {
    s += issue.empty() ? (subject ? ": expected " : "expected ") : "; expected ";
    s += expected;
  }
  return s;
}

std::string join_messages(const std::vector<Problem>& problems, std::size_t max_listed) {
  if (problems.empty()) return "bad input";
  std::string s;
  const std::size_t n = std::min(problems.size(), max_listed);
  for (std::size_t i = 0; i < n; ++i) {
    if (!s.empty()) s += '\n';
    s += problems[i].message();
  }
  if (problems.size() > n) {
    s += "\n... and ";
    s += std::to_string(problems.size() - n);
    s += " more";
  }
  return s;
}

Error::Error(std::vector<Problem> problems)
    : std::runtime_error(join_messages(problems)), problems_(std::move(problems)) {}

Error::Error(Problem problem) : Error(std::vector<Problem>{std::move(problem)}) {}

Error::Error(const std::string& message) : Error(Problem{"", "", "", "", 0, message}) {}

}  // namespace softankle
