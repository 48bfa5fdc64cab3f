#include "softankle/runtime/safety_filter.hpp"

#include <cstdio>
#include <stdexcept>

namespace softankle::runtime {

const char* to_string(SafetyLevel s) noexcept {
  switch (s) {
    case SafetyLevel::kOk: return "ok";
    case SafetyLevel::kRampDown: return "ramp-down";
    case SafetyLevel::kVented: return "vented";
  }
  return "unknown";
}

SupervisorFilter::SupervisorFilter(const SupervisorConfig& config) : supervisor_(config) {}

ValveCommand SupervisorFilter::check(const SafetyInput& in) noexcept {
  const SupervisorInput si{in.meas, in.ref, in.ctrl, in.t_s, in.dt_s, in.estop, in.comm_ok, in.lost_cycles};
  const ValveCommand cmd = supervisor_.check(si, nullptr);
  if (supervisor_.fault() != described_) describe();
  return cmd;
}

void SupervisorFilter::describe() noexcept {
  described_ = supervisor_.fault();
  if (described_ == FaultCode::kNone) {
    name_[0] = '\0';
    return;
  }
  const SupervisorReport& r = supervisor_.last_report();
  if (r.signal != nullptr && r.signal[0] != '\0') {
    std::snprintf(name_.data(), name_.size(), "%s %s=%.6g limit=%.6g", to_string(described_), r.signal, r.value,
                  r.limit);
  } else {
    std::snprintf(name_.data(), name_.size(), "%s", to_string(described_));
  }
}

SafetyLevel SupervisorFilter::state() const noexcept {
  switch (supervisor_.state()) {
    case SafetyState::kOk: return SafetyLevel::kOk;
    case SafetyState::kRampDown: return SafetyLevel::kRampDown;
    case SafetyState::kVented: return SafetyLevel::kVented;
  }
  return SafetyLevel::kVented;
}

bool SupervisorFilter::acknowledge() noexcept {
  const bool ok = supervisor_.acknowledge();
  if (ok && described_ != FaultCode::kNone) describe();
  return ok;
}

std::unique_ptr<SafetyFilter> make_safety_filter(const model::RobotParams& nominal, const model::RangeOfMotion& rom,
                                                 bool tracking, int comm_max_lost_cycles) {
  SupervisorConfig cfg(nominal, rom);
  if (!tracking) cfg.tracking_error_limit_rad = 0.0;
  if (comm_max_lost_cycles >= 0) cfg.comm_max_lost_cycles = comm_max_lost_cycles;
  return std::make_unique<SupervisorFilter>(cfg);
}

}  // namespace softankle::runtime
