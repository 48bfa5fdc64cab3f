#include "softankle/runtime/fault_injector.hpp"

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace softankle::runtime {

namespace {
constexpr double kTimeTolerance = 1e-9;  // the robot's clock sums periods: its onset may land a rounding early [s]
}

const char* validate(const LinkFaults& f) noexcept {
  if (!std::isfinite(f.onset_s) || f.onset_s < 0.0) return "onset_s: a time >= 0 s";
  if (f.lost_frames < 0) return "lost_frames: a count >= 0";
  if (f.late_frames < 0 || f.late_frames > 63) return "late_frames: 0 to 63";
  if (!(f.late_window_s >= 0.0 && std::isfinite(f.late_window_s))) return "late_window_s: a time >= 0 s";
  if (!(f.reorder_window_s >= 0.0 && std::isfinite(f.reorder_window_s))) return "reorder_window_s: a time >= 0 s";
  if (f.corrupt_frames < 0) return "corrupt_frames: a count >= 0";
  if (f.corrupt_bit < 0 || f.corrupt_bit > 63) return "corrupt_bit: 0 to 63";
  if (!(f.stall_factor >= 1.0 && f.stall_factor <= 1000.0)) return "stall_factor: 1 to 1000";
  if (!(f.stall_window_s >= 0.0 && std::isfinite(f.stall_window_s))) return "stall_window_s: a time >= 0 s";
  return "";
}

FaultInjector::FaultInjector(std::unique_ptr<HardwareInterface> inner, Clock& clock, double period_s,
                             const LinkFaults& faults)
    : inner_(std::move(inner)), clock_(clock), period_s_(period_s), faults_(faults) {
  if (!inner_) throw std::invalid_argument("fault injector: no backend to wrap");
  const char* why = validate(faults_);
  if (why[0] != '\0') throw std::invalid_argument(std::string("link faults: ") + why);
  if (!(period_s_ > 0.0)) throw std::invalid_argument("fault injector: the period must be > 0 s");
}

FaultInjector::~FaultInjector() = default;

bool FaultInjector::on_configure(std::string* error) {
  if (inner_->state() != HardwareState::kUnconfigured) return true;
  if (inner_->configure()) return true;
  *error = inner_->error();
  return false;
}

bool FaultInjector::on_activate(std::string* error) {
  if (inner_->state() == HardwareState::kActive) return true;
  if (inner_->activate()) return true;
  *error = inner_->error();
  return false;
}

void FaultInjector::on_deactivate() {
  if (inner_->state() == HardwareState::kActive) inner_->deactivate();
}

bool FaultInjector::on_acknowledge(std::string* error) {
  if (inner_->state() != HardwareState::kFaulted) return true;
  if (inner_->acknowledge()) return true;
  *error = inner_->error();
  return false;
}

void FaultInjector::on_shutdown() { inner_->shutdown(); }

bool FaultInjector::on_read(Measurements* out) noexcept {
  Measurements m;
  const bool fresh = inner_->read(&m);  // always: the robot keeps moving whatever reaches the loop
  if (inner_->state() == HardwareState::kFaulted) backend_fault(inner_->fault_reason());
  if (!fresh) return false;
  history_[received_ % kHistory] = m;
  ++received_;
  sample_t_s_ = m.t_s;
  const bool after = m.t_s >= faults_.onset_s - kTimeTolerance;
  if (after) ++after_onset_;
  const double since = m.t_s - faults_.onset_s + kTimeTolerance;
  if (after && after_onset_ <= static_cast<std::uint64_t>(faults_.lost_frames)) {
    ++counts_.lost;
    return false;
  }
  if (after && after_onset_ <= static_cast<std::uint64_t>(faults_.corrupt_frames)) {
    Measurements c = m;
    std::uint64_t bits = 0;
    std::memcpy(&bits, &c.angles_rad[0], sizeof bits);
    bits ^= std::uint64_t{1} << faults_.corrupt_bit;
    std::memcpy(&c.angles_rad[0], &bits, sizeof bits);
    *out = c;
    ++counts_.corrupt;
    return true;
  }
  const auto late = static_cast<std::uint64_t>(faults_.late_frames);
  if (after && late > 0 && since < faults_.late_window_s && received_ > late) {
    *out = history_[(received_ - 1 - late) % kHistory];
    ++counts_.late;
    return true;
  }
  if (after && faults_.reorder_window_s > 0.0 && since < faults_.reorder_window_s && after_onset_ % 2 == 0 &&
      received_ > 2) {
    *out = history_[(received_ - 3) % kHistory];
    ++counts_.reordered;
    return true;
  }
  *out = m;
  return true;
}

bool FaultInjector::on_write(const ValveCommand& cmd) noexcept {
  const bool ok = inner_->write(cmd);
  if (inner_->state() == HardwareState::kFaulted) backend_fault(inner_->fault_reason());
  if (faults_.stall_factor > 1.0 && faults_.stall_window_s > 0.0 && received_ > 0 && sample_t_s_ >= faults_.onset_s - kTimeTolerance &&
      (sample_t_s_ - faults_.onset_s + kTimeTolerance < faults_.stall_window_s || counts_.stalled == 0)) {
    ++counts_.stalled;
    clock_.sleep_until_ns(clock_.now_ns() + period_ns(faults_.stall_factor * period_s_));
  }
  return ok;
}

}  // namespace softankle::runtime
