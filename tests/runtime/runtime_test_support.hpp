#pragma once
// Test doubles shared by the runtime tests: a run set up in code, two small controllers (fixed voltages; a PD on the
// actuator positions), and a backend that records every call and delivers the samples of a robot at rest (plausible
// to the supervisor) until told otherwise.
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "softankle/config/loader.hpp"
#include "softankle/control/controller.hpp"
#include "softankle/model/kinematics.hpp"
#include "softankle/runtime/hardware_interface.hpp"
#include "softankle/runtime/record.hpp"
#include "softankle/sim/scenario.hpp"

namespace softankle::runtime::testing {

/// A run of the shipped robot (true robot offset from nominal), no subject, built without a scenario file.
inline sim::RunSetup make_setup(std::uint64_t seed = 1, bool sensor_noise = true) {
  sim::Scenario sc;
  sc.name = "runtime-test";
  sc.duration_s = 10.0;
  sc.seed = seed;
  sc.sensor_noise = sensor_noise;
  return config::prepare_run(sc);
}

/// Always the same voltages.
class FixedVoltageController final : public control::Controller {
 public:
  explicit FixedVoltageController(const Vec3& v) : v_(v) {}
  const char* name() const noexcept override { return "fixed-voltage"; }
  void reset(const Measurements&) noexcept override { ++resets; }
  Status step(const Measurements& m, const control::Reference& ref, double dt,
              control::ControlOutput* out) noexcept override {
    out->command.voltage_v = v_;
    out->command.vent = false;
    out->q_hat = m.angles_rad;
    last_dt = dt;
    last_ref = ref;
    ++steps;
    return Status::kOk;
  }
  Vec3 v_;
  int resets = 0;
  int steps = 0;
  double last_dt = 0.0;
  control::Reference last_ref;
};

/// u_i = u0 + kp (x_d,i - x_i) - kd (x_i - x_i,prev) / dt, x_d from the nominal inverse kinematics of q_d.
class ActuatorPd final : public control::Controller {
 public:
  explicit ActuatorPd(const model::Geometry& g, double u0 = 1.5, double kp = 60.0, double kd = 1.0)
      : g_(g), l_home_(model::home_lengths(g)), u0_(u0), kp_(kp), kd_(kd) {}
  const char* name() const noexcept override { return "actuator-pd-test"; }
  void reset(const Measurements& first) noexcept override {
    x_prev_ = first.actuator_m;
    ++resets;
  }
  Status step(const Measurements& m, const control::Reference& ref, double dt,
              control::ControlOutput* out) noexcept override {
    const Vec3 x_d = l_home_ - model::wire_lengths(g_, ref.q);
    const Vec3 xdot = dt > 0.0 ? Vec3((m.actuator_m - x_prev_) / dt) : Vec3::Zero();
    x_prev_ = m.actuator_m;
    out->command.voltage_v = (Vec3::Constant(u0_) + kp_ * (x_d - m.actuator_m) - kd_ * xdot).cwiseMax(0.0).cwiseMin(5.0);
    out->command.vent = false;
    out->q_hat = m.angles_rad;
    out->e1 = m.angles_rad - ref.q;
    return Status::kOk;
  }
  int resets = 0;

 private:
  model::Geometry g_;
  Vec3 l_home_;
  double u0_, kp_, kd_;
  Vec3 x_prev_ = Vec3::Zero();
};

/// A backend that records what reaches it. Its samples are those of a robot at rest at the home pose, vented,
/// with the supply on (t_s = (reads - 1) period, sequence = reads), so that the supervisor has nothing to object to
/// until `nan_from_read` (a NaN goniometer from that read on) or `fresh = false`.
class RecordingBackend final : public HardwareInterface {
 public:
  const char* name() const noexcept override { return "recording"; }
  bool refuse_configure = false;
  bool refuse_activate = false;
  bool cause_present = false;     ///< acknowledge refused while set
  bool fault_in_write = false;    ///< the next on_write calls backend_fault()
  bool fresh = true;              ///< on_read delivers a sample
  int nan_from_read = -1;         ///< from this read on, theta is NaN (-1: never)
  double period_s = 1e-3;
  int configures = 0, activates = 0, deactivates = 0, shutdowns = 0, reads = 0, writes = 0;
  int reentries = 0;              ///< on_write entered while already inside on_write
  ValveCommand last;              ///< the last command that reached the backend
  std::array<ValveCommand, 64> history{};  ///< the first 64 commands
  /// Optional event trace shared with other test doubles: appends `tag` (no allocation).
  char* trace = nullptr;
  std::size_t* trace_len = nullptr;

 protected:
  bool on_configure(std::string* error) override {
    ++configures;
    if (refuse_configure) *error = "I/O box not found";
    return !refuse_configure;
  }
  bool on_activate(std::string* error) override {
    ++activates;
    if (refuse_activate) *error = "no supply pressure";
    return !refuse_activate;
  }
  void on_deactivate() override { ++deactivates; }
  bool on_acknowledge(std::string* error) override {
    if (cause_present) *error = "cause still present";
    return !cause_present;
  }
  void on_shutdown() override { ++shutdowns; }
  bool on_read(Measurements* out) noexcept override {
    mark('R');
    ++reads;
    if (!fresh) return false;
    *out = Measurements{};
    out->t_s = static_cast<double>(reads - 1) * period_s;
    out->sequence = static_cast<std::uint64_t>(reads);
    out->supply_pa = 6e5;
    if (nan_from_read >= 0 && reads >= nan_from_read) out->angles_rad[0] = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  bool on_write(const ValveCommand& cmd) noexcept override {
    mark('W');
    if (in_write_) ++reentries;
    in_write_ = true;
    if (writes < static_cast<int>(history.size())) history[static_cast<std::size_t>(writes)] = cmd;
    ++writes;
    last = cmd;
    if (fault_in_write) {
      fault_in_write = false;
      backend_fault("backend detected a fault");
    }
    in_write_ = false;
    return true;
  }

 private:
  void mark(char c) noexcept {
    if (trace != nullptr && trace_len != nullptr) trace[(*trace_len)++] = c;
  }
  bool in_write_ = false;
};

/// A sink that keeps only the count and the last record, and can be told to fail.
class CountingSink final : public RecordSink {
 public:
  void record(const LogRecord& r) noexcept override {
    last = r;
    ++count;
  }
  bool healthy() const noexcept override { return !failing; }
  LogRecord last{};
  std::uint64_t count = 0;
  bool failing = false;
};

}  // namespace softankle::runtime::testing
