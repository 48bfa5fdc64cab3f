#pragma once
// The loop's time (docs/runtime.md, "Clocks"): the one closed loop sleeps to absolute deadlines on a Clock and
// measures its periods on it. Two clocks:
//
//   MonotonicClock  CLOCK_MONOTONIC and clock_nanosleep(TIMER_ABSTIME): real time (`softankle run`).
//   SimulatedClock  a counter in nanoseconds that sleeping moves forward at once: as fast as possible on simulated
//                   time (`simulate`, `reproduce`, the fault matrix, `run --fast`), bit-deterministic.
//
// Everything that takes time in the loop takes it on this clock: the simulated robot advances by what the clock says
// has passed (sim_backend.hpp), and a stalled I/O call (fault_injector.hpp) sleeps on it. So an overrun in simulated
// time is the same event, counted by the same code, as one in real time.
#include <cstdint>

namespace softankle::runtime {

class Clock {
 public:
  virtual ~Clock() = default;
  /// Now [ns], on a monotonic time base of the clock's own.
  virtual std::int64_t now_ns() noexcept = 0;
  /// Returns at `deadline_ns` or later (at once when it is past).
  virtual void sleep_until_ns(std::int64_t deadline_ns) noexcept = 0;
  /// True for a clock on which no time passes unless somebody sleeps (SimulatedClock).
  virtual bool simulated() const noexcept = 0;
};

/// CLOCK_MONOTONIC; sleeps with clock_nanosleep(TIMER_ABSTIME), restarted after a signal.
class MonotonicClock final : public Clock {
 public:
  std::int64_t now_ns() noexcept override;
  void sleep_until_ns(std::int64_t deadline_ns) noexcept override;
  bool simulated() const noexcept override { return false; }
};

/// Simulated time: starts at `start_ns`; sleep_until_ns() sets it to the deadline when that is later.
class SimulatedClock final : public Clock {
 public:
  explicit SimulatedClock(std::int64_t start_ns = 0) noexcept : now_(start_ns) {}
  std::int64_t now_ns() noexcept override { return now_; }
  void sleep_until_ns(std::int64_t deadline_ns) noexcept override {
    if (deadline_ns > now_) now_ = deadline_ns;
  }
  bool simulated() const noexcept override { return true; }

 private:
  std::int64_t now_;
};

/// Nanoseconds of a period in seconds, rounded (1 ns at least).
std::int64_t period_ns(double period_s) noexcept;

}  // namespace softankle::runtime
