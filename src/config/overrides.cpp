#include "softankle/config/overrides.hpp"

#include <algorithm>

#include "softankle/core/error.hpp"

namespace softankle::config {

const std::vector<std::string>& override_documents() {
  static const std::vector<std::string> kDocuments{"scenario", "robot", "truth", "subjects", "controller"};
  return kDocuments;
}

Override parse_override(const std::string& text) {
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw Error(Problem{"", "--set", text, "KEY=VALUE, e.g. truth.mass_scale=1.3"});
  }
  return {text.substr(0, eq), text.substr(eq + 1)};
}

namespace {
std::string document_of(const std::string& key) { return key.substr(0, key.find_first_of(".[")); }
}  // namespace

void check_overrides(const Overrides& all) {
  std::vector<Problem> problems;
  const auto& docs = override_documents();
  for (const Override& o : all) {
    const std::string doc = document_of(o.key);
    const bool known = std::find(docs.begin(), docs.end(), doc) != docs.end();
    if (!known || o.key.size() <= doc.size() + 1 || o.key[doc.size()] != '.') {
      problems.push_back(Problem{"", o.key, o.value,
                                 "a key <document>.<path> with the document one of scenario, robot, truth, "
                                 "subjects, controller (e.g. truth.mass_scale)"});
    }
  }
  if (!problems.empty()) throw Error(std::move(problems));
}

Overrides overrides_of(const Overrides& all, const std::string& document) {
  Overrides out;
  for (const Override& o : all) {
    if (o.key.size() > document.size() + 1 && o.key.compare(0, document.size(), document) == 0 &&
        o.key[document.size()] == '.') {
      out.push_back({o.key.substr(document.size() + 1), o.value});
    }
  }
  return out;
}

}  // namespace softankle::config
