#pragma once
// What the loop asks of the safety stage between the controller and the valves (docs/runtime.md). The loop talks to
// this small interface only; the safety supervisor (supervisor.hpp, docs/safety.md) is adapted to it
// (SupervisorFilter), and tests put their own filters behind it (a pass-through, or one that faults on cue).
//
// check() is called once per cycle after the controller, with everything the controller saw and produced; it
// returns the command that may go to the valves (the controller's, limited, or a ramp-down, or a vent) and updates
// the state. kVented is latched: it lasts until acknowledge() succeeds.
#include <array>
#include <cstdint>
#include <memory>

#include "softankle/control/controller.hpp"
#include "softankle/core/measurements.hpp"
#include "softankle/model/params.hpp"
#include "softankle/model/subject.hpp"
#include "softankle/runtime/supervisor.hpp"

namespace softankle::runtime {

enum class SafetyLevel : std::uint8_t {
  kOk = 0,    ///< the controller's command passes (possibly limited)
  kRampDown,  ///< a fault was seen: the muscles are being ramped down
  kVented,    ///< faulted and latched: every valve vents until acknowledged
};
/// "ok", "ramp-down", "vented".
const char* to_string(SafetyLevel s) noexcept;

/// One cycle's inputs to the safety stage.
struct SafetyInput {
  const Measurements& meas;           ///< the sample the controller used
  const control::Reference& ref;      ///< the reference of this cycle
  const control::ControlOutput& ctrl; ///< the controller's output, command included
  double t_s;                         ///< loop time [s]
  double dt_s;                        ///< measured period [s]
  bool estop;                         ///< emergency stop input
  bool comm_ok;                       ///< this cycle's sample is fresh
  std::uint32_t lost_cycles;          ///< consecutive cycles without a fresh sample
};

class SafetyFilter {
 public:
  virtual ~SafetyFilter() = default;
  /// Clears every state (latched faults included) from a first measurement. Real-time safe.
  virtual void reset(const Measurements& first) noexcept = 0;
  /// The command that may go to the valves; updates the state.
  virtual ValveCommand check(const SafetyInput& in) noexcept = 0;
  virtual SafetyLevel state() const noexcept = 0;
  /// Leaves a latched fault if its cause is gone; true when the state is kOk afterwards.
  virtual bool acknowledge() noexcept = 0;
  /// Name of the present (or last) fault, "" if none; a string that lives as long as the filter.
  virtual const char* fault_name() const noexcept = 0;
};

/// Passes the controller's command unchanged and never faults (tests; the hardware interface still vents
/// non-finite commands). Not for driving a robot.
class PassThroughFilter final : public SafetyFilter {
 public:
  void reset(const Measurements&) noexcept override {}
  ValveCommand check(const SafetyInput& in) noexcept override { return in.ctrl.command; }
  SafetyLevel state() const noexcept override { return SafetyLevel::kOk; }
  bool acknowledge() noexcept override { return true; }
  const char* fault_name() const noexcept override { return ""; }
};

/// The safety supervisor (supervisor.hpp) behind the loop's interface. fault_name() gives the latched rule with
/// what tripped it, e.g. "angle-limit theta=-0.2275 limit=-0.2094" (SI units), "" when none.
class SupervisorFilter final : public SafetyFilter {
 public:
  /// Throws std::invalid_argument when the configuration is not usable.
  explicit SupervisorFilter(const SupervisorConfig& config);
  void reset(const Measurements& first) noexcept override { supervisor_.reset(first); }
  ValveCommand check(const SafetyInput& in) noexcept override;
  SafetyLevel state() const noexcept override;
  bool acknowledge() noexcept override;
  const char* fault_name() const noexcept override { return name_.data(); }
  const Supervisor& supervisor() const noexcept { return supervisor_; }

 private:
  void describe() noexcept;

  Supervisor supervisor_;
  std::array<char, 64> name_{};
  FaultCode described_ = FaultCode::kNone;
};

/// The safety stage of a run: the supervisor for the nominal robot and the range of motion, with the
/// tracking-error rule off when `tracking` is false (open-loop runs have no reference to track), and the comm
/// watchdog's SupervisorConfig::comm_max_lost_cycles when `comm_max_lost_cycles` >= 0 (< 0: the default, 5).
std::unique_ptr<SafetyFilter> make_safety_filter(const model::RobotParams& nominal, const model::RangeOfMotion& rom,
                                                 bool tracking, int comm_max_lost_cycles = -1);

}  // namespace softankle::runtime
