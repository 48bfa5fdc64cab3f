#pragma once
// Faults of the link and of the loop's timing, injected between the loop and any backend (docs/safety.md, "Fault
// matrix"). A FaultInjector is a HardwareInterface that owns another one and passes its lifecycle, samples and
// commands through, except where a fault is scheduled:
//
//   lost frames      the sample of a cycle does not arrive (read() is not fresh; the robot keeps moving)
//   late frames      each sample arrives n cycles late (its own time stamp, so the supervisor sees its age)
//   reordered frames every other sample is replaced by the one before it (out of order)
//   corrupt frames   a sample arrives with one bit of the goniometer's theta flipped (a link without an integrity
//                    check; the UDP protocol's CRC drops such frames, so there they are lost frames)
//   stalls           the write of each cycle blocks for `factor` periods on the loop's clock (on the simulated clock,
//                    where the cycle's own work takes no time, the cycle then lasts `factor` periods): the cycle
//                    overruns, and the loop measures and counts that exactly as it would a real overrun
//
// Times are the samples' own (the robot's clock), so that the same schedule hits the same cycles whatever the clock.
// The sensors' and actuators' own faults (drop-outs, stuck channels, leaks, a burst muscle, ...) are the simulated
// robot's (the scenario's events), not the link's.
#include <array>
#include <cstdint>
#include <memory>

#include "softankle/runtime/hardware_interface.hpp"
#include "softankle/runtime/loop_clock.hpp"

namespace softankle::runtime {

/// What to inject, from onset_s on (the robot's time).
struct LinkFaults {
  double onset_s = 0.0;             ///< when the faults start [s]
  int lost_frames = 0;              ///< consecutive samples lost from the onset [-]
  int late_frames = 0;              ///< each sample delivered this many cycles late (1..63) ... [-]
  double late_window_s = 0.0;       ///< ... for this long [s]
  double reorder_window_s = 0.0;    ///< every other sample replaced by the one before it, for this long [s]
  int corrupt_frames = 0;           ///< consecutive samples with theta's bit `corrupt_bit` flipped, from the onset [-]
  int corrupt_bit = 62;             ///< bit of the IEEE double flipped (62: the exponent's top bit) [-]
  double stall_factor = 1.0;        ///< each cycle's write blocks this many periods (1: no stall) ... [-]
  double stall_window_s = 0.0;      ///< ... for this long (a window shorter than a period stalls one cycle) [s]
};

/// "" when usable, else what is wrong (names the field).
const char* validate(const LinkFaults& f) noexcept;

/// Counters of what was injected.
struct InjectedCounts {
  std::uint64_t lost = 0, late = 0, reordered = 0, corrupt = 0, stalled = 0;
};

class FaultInjector final : public HardwareInterface {
 public:
  /// Wraps `inner` (configured and activated through this one). `clock` is the loop's; `period_s` the loop's
  /// period. Throws std::invalid_argument for faults that validate() refuses.
  FaultInjector(std::unique_ptr<HardwareInterface> inner, Clock& clock, double period_s, const LinkFaults& faults);
  ~FaultInjector() override;

  const char* name() const noexcept override { return inner_->name(); }
  bool ground_truth(GroundTruth* out) const noexcept override { return inner_->ground_truth(out); }
  HardwareInterface& inner() noexcept { return *inner_; }
  const HardwareInterface& inner() const noexcept { return *inner_; }
  const InjectedCounts& injected() const noexcept { return counts_; }

 protected:
  bool on_configure(std::string* error) override;
  bool on_activate(std::string* error) override;
  void on_deactivate() override;
  bool on_acknowledge(std::string* error) override;
  void on_shutdown() override;
  bool on_read(Measurements* out) noexcept override;
  bool on_write(const ValveCommand& cmd) noexcept override;

 private:
  static constexpr int kHistory = 64;
  bool in_window(double t, double window) const noexcept { return t >= faults_.onset_s && t < faults_.onset_s + window; }

  std::unique_ptr<HardwareInterface> inner_;
  Clock& clock_;
  double period_s_;
  LinkFaults faults_;
  InjectedCounts counts_;
  std::array<Measurements, kHistory> history_{};  // the inner samples, newest at head_
  std::uint64_t received_ = 0;                    // inner samples received
  std::uint64_t after_onset_ = 0;                 // samples received since the onset
  double sample_t_s_ = 0.0;                       // time of the newest inner sample
};

}  // namespace softankle::runtime
