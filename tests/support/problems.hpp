#pragma once
// The problems of a call that must throw softankle::Error (a loader, a check): for tests that assert on each one.
#include <gtest/gtest.h>

#include <functional>
#include <vector>

#include "softankle/core/error.hpp"

namespace softankle::test {

/// Runs `f`, which must throw Error; returns its problems (empty, with a test failure, when it did not throw).
inline std::vector<Problem> problems_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    EXPECT_FALSE(e.problems().empty());
    return e.problems();
  }
  ADD_FAILURE() << "expected softankle::Error, nothing was thrown";
  return {};
}

}  // namespace softankle::test
