// The one closed loop (src/runtime/loop.cpp): cycle order, the measured period passed on, its own supervisor between
// the controller and the valves, no allocation in a cycle, determinism and exact k x period times on the simulated
// clock, overruns on the simulated clock counted as in real time, the protective stop (ramp <= 300 ms, then vent),
// fault detection and latching with their times, acknowledge and re-activation with the re-approach, stale samples,
// a failing record stopping the robot, and the duration histogram.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "runtime/runtime_test_support.hpp"
#include "softankle/control/trajectory.hpp"
#include "softankle/runtime/fault_injector.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/sim_backend.hpp"
#include "support/alloc_counter.hpp"

namespace softankle::runtime {
namespace {

using testing::ActuatorPd;
using testing::CountingSink;
using testing::FixedVoltageController;
using testing::RecordingBackend;

SupervisorConfig default_supervisor() { return SupervisorConfig(model::RobotParams{}, model::RangeOfMotion{}); }

/// One cycle at k periods, with the simulated clock moved there first (what run() does on it).
void cycle_at(Loop& loop, SimulatedClock& clock, int k) {
  clock.sleep_until_ns(static_cast<std::int64_t>(k) * 1'000'000);
  loop.cycle(k * 1e-3, 1e-3);
}

control::Trajectory small_circle(double frequency_hz = 0.1, double approach_s = 0.5) {
  control::PaperSineParams sp;
  sp.amplitude_rad = deg2rad(5.0);
  sp.frequency_hz = frequency_hz;
  sp.duration_s = 20.0;
  return control::Trajectory::paper_sine(sp).with_approach(Vec2::Zero(), approach_s);
}

// ---- cycle order ------------------------------------------------------------------------------------------------

char g_trace[4096];
std::size_t g_trace_len = 0;
void mark(char c) { g_trace[g_trace_len++] = c; }

class TracingEstimator final : public Estimator {
 public:
  void reset(const Measurements&) noexcept override {}
  void update(const Measurements& raw, double, Measurements* est) noexcept override {
    mark('E');
    *est = raw;
    est->angles_rad[1] = 1e-3;  // visible downstream
  }
};

class TracingController final : public control::Controller {
 public:
  const char* name() const noexcept override { return "tracing"; }
  void reset(const Measurements&) noexcept override { mark('Z'); }
  Status step(const Measurements& m, const control::Reference&, double dt, control::ControlOutput* out) noexcept override {
    mark('C');
    seen_phi = m.angles_rad[1];
    dts.push_back(dt);
    out->command = ValveCommand{Vec3(3.0, 0.0, 0.0), false};  // a step the supervisor's rate limit must cut
    return Status::kOk;
  }
  double seen_phi = 0.0;
  std::vector<double> dts;
};

TEST(Loop, CycleOrderIsReadEstimateControlSuperviseWriteRecord) {
  g_trace_len = 0;
  RecordingBackend hw;
  hw.trace = g_trace;
  hw.trace_len = &g_trace_len;
  TracingEstimator est;
  TracingController ctrl;
  ctrl.dts.reserve(16);
  MemorySink sink(16);
  SimulatedClock clock;
  const SupervisorConfig sup = default_supervisor();
  Loop loop(LoopConfig{}, clock, hw, ctrl, sup, nullptr, &sink, &est);
  ASSERT_TRUE(loop.prepare(nullptr));
  g_trace_len = 0;  // forget configure's vent
  const double dts[3] = {1e-3, 1.2e-3, 0.9e-3};
  double t = 0.0;
  for (int k = 0; k < 3; ++k) {
    loop.cycle(t, dts[k]);
    t += dts[k];
    // Record: the sink holds this cycle's record, with this cycle's sample and what was written.
    ASSERT_EQ(sink.rows().size(), static_cast<std::size_t>(k + 1));
    const LogRecord& r = sink.rows().back();
    EXPECT_EQ(r.cycle, static_cast<std::uint64_t>(k));
    EXPECT_DOUBLE_EQ(r.sample_t_s, (hw.reads - 1) * 1e-3);
    EXPECT_DOUBLE_EQ(r.u[0], hw.last.voltage_v[0]);
    EXPECT_DOUBLE_EQ(r.u_ctrl[0], 3.0);
    // The supervisor sat between: the 3 V step is cut to its rate limit (100 V/s) from the 0 V it started at.
    EXPECT_LT(r.u[0], 3.0) << "cycle " << k;
    EXPECT_DOUBLE_EQ(r.period_s, dts[k]);
  }
  // The supervisor was reset from the first sample: in the first cycle that sample is not new, and it holds the
  // 0 V it started from; then the rate limit lets 100 V/s x the measured period through each cycle.
  EXPECT_EQ(sink.rows()[0].u[0], 0.0);
  EXPECT_NEAR(sink.rows()[1].u[0], 100.0 * 1.2e-3, 1e-12) << "the measured period sets the step";
  EXPECT_NEAR(sink.rows()[2].u[0], 100.0 * (1.2e-3 + 0.9e-3), 1e-12);
  EXPECT_NE(sink.rows()[2].clip_flags & kClipRate, 0u);
  EXPECT_EQ(std::string(g_trace, g_trace_len), "REZCWRECWRECW") << "Z: the reset from the first sample";
  EXPECT_DOUBLE_EQ(ctrl.seen_phi, 1e-3) << "the controller gets the estimate";
  ASSERT_EQ(ctrl.dts.size(), 3u);
  for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(ctrl.dts[static_cast<std::size_t>(k)], dts[k]) << "measured period";
  EXPECT_EQ(loop.stats().clipped_cycles[0], 2u);
  EXPECT_EQ(loop.stats().held_cycles, 1u);
}

TEST(Loop, PrepareBringsTheHardwareUpOrSaysWhy) {
  RecordingBackend hw;
  hw.refuse_activate = true;
  FixedVoltageController ctrl(Vec3::Zero());
  SimulatedClock clock;
  Loop loop(LoopConfig{}, clock, hw, ctrl, default_supervisor());
  std::string err;
  EXPECT_FALSE(loop.prepare(&err));
  EXPECT_NE(err.find("no supply pressure"), std::string::npos) << err;
  EXPECT_EQ(loop.run(), StopReason::kNotReady);
  EXPECT_EQ(hw.state(), HardwareState::kConfigured);
  hw.refuse_activate = false;
  EXPECT_TRUE(loop.prepare(&err));
  EXPECT_EQ(hw.state(), HardwareState::kActive);
  EXPECT_EQ(loop.stats().activations, 1u);
}

TEST(Loop, AnUnusableSupervisorConfigurationIsRefusedAtConstruction) {
  RecordingBackend hw;
  FixedVoltageController ctrl(Vec3::Zero());
  SimulatedClock clock;
  SupervisorConfig bad = default_supervisor();
  bad.velocity_limit_rad_s = std::nan("");
  EXPECT_THROW(Loop(LoopConfig{}, clock, hw, ctrl, bad), std::invalid_argument);
}

// ---- no allocation ----------------------------------------------------------------------------------------------

TEST(Loop, ACycleAllocatesNothing) {
  const sim::RunSetup setup = testing::make_setup(11);
  SimulatedClock clock;
  SimBackend hw(setup, clock);
  ActuatorPd ctrl(setup.nominal.geometry);
  MemorySink sink(4096);
  const control::Trajectory traj = small_circle();
  LoopConfig cfg;
  cfg.geometry = setup.nominal.geometry;
  cfg.duration_s = 2.0;
  Loop loop(cfg, clock, hw, ctrl, SupervisorConfig(setup.nominal, model::RangeOfMotion{}), &traj, &sink);
  ASSERT_TRUE(loop.prepare(nullptr));
  for (int k = 0; k < 10; ++k) cycle_at(loop, clock, k);  // warm up
  {
    softankle::test::AllocationScope scope;
    for (int k = 10; k < 2400 && !loop.finished(); ++k) cycle_at(loop, clock, k);  // through the stop ramp
    EXPECT_EQ(scope.count(), 0u);
  }
  EXPECT_TRUE(loop.finished());
  EXPECT_EQ(sink.dropped(), 0u);
  // The fault path (detection, ramp-down, latch, vent) allocates nothing either.
  SimulatedClock clock2;
  SimBackend hw2(setup, clock2);
  Loop loop2(cfg, clock2, hw2, ctrl, SupervisorConfig(setup.nominal, model::RangeOfMotion{}), &traj, nullptr);
  ASSERT_TRUE(loop2.prepare(nullptr));
  cycle_at(loop2, clock2, 0);
  {
    softankle::test::AllocationScope scope;
    for (int k = 1; k < 400; ++k) {
      if (k == 50) loop2.set_estop(true);
      cycle_at(loop2, clock2, k);
    }
    EXPECT_EQ(scope.count(), 0u);
  }
  EXPECT_EQ(hw2.state(), HardwareState::kFaulted);
}

// ---- the simulated clock ----------------------------------------------------------------------------------------

std::vector<LogRecord> simulated_run(std::uint64_t seed, double duration_s, const LinkFaults* faults = nullptr,
                                     LoopStats* stats = nullptr) {
  const sim::RunSetup setup = testing::make_setup(seed);
  SimulatedClock clock;
  std::unique_ptr<HardwareInterface> hw = std::make_unique<SimBackend>(setup, clock);
  if (faults != nullptr) hw = std::make_unique<FaultInjector>(std::move(hw), clock, 1e-3, *faults);
  ActuatorPd ctrl(setup.nominal.geometry);
  MemorySink sink(16384);
  const control::Trajectory traj = small_circle(0.5);
  LoopConfig cfg;
  cfg.duration_s = duration_s;
  cfg.geometry = setup.nominal.geometry;
  Loop loop(cfg, clock, *hw, ctrl, SupervisorConfig(setup.nominal, model::RangeOfMotion{}), &traj, &sink);
  EXPECT_TRUE(loop.prepare(nullptr));
  EXPECT_EQ(loop.run(), StopReason::kDuration);
  if (stats != nullptr) *stats = loop.stats();
  return {sink.rows().begin(), sink.rows().end()};
}

TEST(Loop, SimulatedTimeIsDeterministicAndExactlyKPeriods) {
  const auto a = simulated_run(5, 2.5);
  const auto b = simulated_run(5, 2.5);
  const auto c = simulated_run(6, 2.5);
  ASSERT_EQ(a.size(), 2800u) << "2.5 s at 1 kHz, then the stop ramp, vented 299 ms after the stop";
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(std::memcmp(&a[k], &b[k], sizeof(LogRecord)), 0) << "cycle " << k;
  }
  bool differs = false;
  for (std::size_t k = 0; k < std::min(a.size(), c.size()) && !differs; ++k) differs = a[k].q != c[k].q;
  EXPECT_TRUE(differs) << "another seed is another run";
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a[k].t_s, static_cast<double>(k) * 1e-3) << "on time: t is exactly k period";
    ASSERT_EQ(a[k].period_s, 1e-3);
    ASSERT_EQ(a[k].latency_s, 0.0);
    ASSERT_EQ(a[k].cycle, k);
    ASSERT_EQ(a[k].has_truth, 1);
    ASSERT_NEAR(a[k].sample_t_s, a[k].t_s, 1e-9) << "the simulated robot's sample is of the loop's time";
  }
  // The loop is closed: the measured angles move with the reference (a proportional controller, so with an
  // offset and a lag): their correlation over one period of the 0.5 Hz circle is high on both axes.
  for (std::size_t axis = 0; axis < 2; ++axis) {
    double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
    const double n = 2000.0;
    for (std::size_t k = 500; k < 2500; ++k) {
      const double x = a[k].q_d[axis], y = a[k].q[axis];
      sx += x, sy += y, sxx += x * x, syy += y * y, sxy += x * y;
    }
    const double corr = (n * sxy - sx * sy) / std::sqrt((n * sxx - sx * sx) * (n * syy - sy * sy));
    EXPECT_GT(corr, 0.7) << "axis " << axis;
  }
}

TEST(Loop, AStalledCycleOnTheSimulatedClockIsAnOverrunAsInRealTime) {
  // From 1 s on, for 0.1 s, each cycle's write blocks for two periods: the cycle ends after the next deadline
  // (an overrun), the deadline after it is past and skipped, the next cycle starts on time two periods later.
  LinkFaults f;
  f.onset_s = 1.0;
  f.stall_factor = 3.0;
  f.stall_window_s = 0.1;
  LoopStats st;
  const auto r = simulated_run(5, 2.0, &f, &st);
  std::size_t stalled = 0;
  for (std::size_t k = 1; k < r.size(); ++k) {
    ASSERT_NEAR(r[k].t_s, std::round(r[k].t_s * 1e3) * 1e-3, 1e-12) << "every cycle starts on a deadline";
    if (r[k].period_s > 1.5e-3) {
      ++stalled;
      EXPECT_EQ(r[k].period_s, 3e-3) << "the measured period: the stalled cycle plus the skipped deadlines";
      EXPECT_NE(r[k].loop_flags & kLoopFlagOverrun, 0u);
      EXPECT_NEAR(r[k].sample_t_s, r[k].t_s, 1e-9) << "the robot moved on meanwhile";
    }
  }
  EXPECT_GE(stalled, 30u);
  EXPECT_LE(stalled, 36u);
  EXPECT_EQ(st.overruns, stalled);
  EXPECT_EQ(st.missed_deadlines, 2 * stalled) << "two deadlines skipped per stalled cycle";
  EXPECT_DOUBLE_EQ(st.max_period_s, 3e-3);
  EXPECT_EQ(st.first_fault.any(), false) << "3x overruns are ridden through (the gross limit is 5x)";
}

TEST(Loop, ALateCycleOnTheSimulatedClockHasItsLatency) {
  // A stall of half a period: the cycle ends half a period after the next deadline, which is not skipped; the next
  // cycle starts at once, half a period late, and its period is measured as 1.5 periods.
  LinkFaults f;
  f.onset_s = 1.0;
  f.stall_factor = 1.5;
  f.stall_window_s = 1e-4;  // one cycle
  LoopStats st;
  const auto r = simulated_run(5, 1.5, &f, &st);
  std::size_t late = 0;
  for (const auto& rec : r) {
    if (rec.latency_s > 0.0) {
      ++late;
      EXPECT_NEAR(rec.latency_s, 0.5e-3, 1e-12);
      EXPECT_NEAR(rec.period_s, 1.5e-3, 1e-12);
    }
  }
  EXPECT_EQ(late, 1u);
  EXPECT_EQ(st.overruns, 1u);
  EXPECT_EQ(st.missed_deadlines, 0u);
}

// ---- protective stop --------------------------------------------------------------------------------------------

TEST(Loop, StopRampsDownWithin300msThenVents) {
  const sim::RunSetup setup = testing::make_setup(2);
  SimulatedClock clock;
  SimBackend hw(setup, clock);
  FixedVoltageController ctrl(Vec3(2.0, 1.5, 1.0));
  MemorySink sink(4096);
  SupervisorConfig sup(setup.nominal, model::RangeOfMotion{});
  sup.tracking_error_limit_rad = 0.0;  // fixed voltages track nothing
  Loop loop(LoopConfig{}, clock, hw, ctrl, sup, nullptr, &sink);
  ASSERT_TRUE(loop.prepare(nullptr));
  int k = 0;
  for (; k < 500; ++k) cycle_at(loop, clock, k);
  loop.request_stop();
  for (; k < 2000 && !loop.finished(); ++k) cycle_at(loop, clock, k);
  ASSERT_TRUE(loop.finished());
  EXPECT_EQ(loop.stop_reason(), StopReason::kRequested);
  const auto recs = sink.rows();
  ASSERT_GT(recs.size(), 500u);
  EXPECT_EQ(recs[499].u[0], 2.0) << "reached through the rate limit long before";
  const double t_stop = recs[500].t_s;
  EXPECT_NE(recs[500].loop_flags & kLoopFlagStopping, 0u);
  for (std::size_t i = 501; i < recs.size(); ++i) {
    for (std::size_t j = 0; j < 3; ++j) EXPECT_LE(recs[i].u[j], recs[i - 1].u[j]) << "cycle " << i;
  }
  EXPECT_NEAR(recs[650].u[0], 2.0 * (1.0 - 0.15 / 0.299), 1e-9) << "a linear ramp, not a hold";
  const LogRecord& last = recs.back();
  EXPECT_EQ(last.vent, 1);
  EXPECT_LE(last.t_s - t_stop, 0.3 + 1e-9);
  EXPECT_NEAR(loop.stats().vented_at_s - loop.stats().stop_started_s, 0.299, 1e-9) << "one period of margin";
  EXPECT_EQ(ctrl.steps, static_cast<int>(recs.size()));
  loop.cycle(5.0, 1e-3);  // finished: no more cycles
  EXPECT_EQ(ctrl.steps, static_cast<int>(recs.size()));
  EXPECT_FALSE(loop.stats().first_fault.any());
}

TEST(Loop, RunEndsAtTheDurationWithAProtectiveStop) {
  RecordingBackend hw;
  FixedVoltageController ctrl(Vec3::Zero());
  SimulatedClock clock;
  LoopConfig cfg;
  cfg.duration_s = 0.05;
  Loop loop(cfg, clock, hw, ctrl, default_supervisor());
  ASSERT_TRUE(loop.prepare(nullptr));
  EXPECT_EQ(loop.run(), StopReason::kDuration);
  EXPECT_EQ(loop.stats().stop_started_s, 0.05);
  EXPECT_EQ(loop.stats().cycles, 50u + 300u) << "50 cycles, then the stop: vented in the 300th";
  EXPECT_TRUE(hw.last.vent);
  EXPECT_EQ(hw.state(), HardwareState::kConfigured) << "run() leaves the hardware configured (vented)";
}

// ---- faults -----------------------------------------------------------------------------------------------------

TEST(Loop, ADetectedFaultRampsDownLatchesAtTheVentAndEndsAfterTheHoldTime) {
  const sim::RunSetup setup = testing::make_setup(3);
  SimulatedClock clock;
  SimBackend hw(setup, clock);
  ActuatorPd ctrl(setup.nominal.geometry);
  MemorySink sink(4096);
  const control::Trajectory traj = small_circle();
  LoopConfig cfg;
  cfg.geometry = setup.nominal.geometry;
  cfg.after_fault_s = 0.2;
  Loop loop(cfg, clock, hw, ctrl, SupervisorConfig(setup.nominal, model::RangeOfMotion{}), &traj, &sink);
  ASSERT_TRUE(loop.prepare(nullptr));
  int k = 0;
  for (; k < 1000 && !loop.finished(); ++k) {
    loop.set_estop(k >= 300);
    cycle_at(loop, clock, k);
  }
  ASSERT_TRUE(loop.finished());
  EXPECT_EQ(loop.stop_reason(), StopReason::kFault);
  const LoopStats& st = loop.stats();
  ASSERT_TRUE(st.first_fault.any());
  EXPECT_EQ(st.first_fault.rule, FaultCode::kEstop);
  EXPECT_EQ(st.first_fault.detect_t_s, 0.3) << "detected in the cycle the e-stop was pressed";
  EXPECT_EQ(st.first_fault.detect_cycle, 300u);
  EXPECT_NEAR(st.first_fault.vented_t_s, 0.3 + 0.25, 1.5e-3) << "the supervisor's ramp-down of 0.25 s, then vent";
  EXPECT_EQ(st.faults, 1u);
  EXPECT_EQ(st.detections, 1u);
  EXPECT_EQ(hw.state(), HardwareState::kFaulted);
  const auto recs = sink.rows();
  std::size_t detected = 0, latched = 0;
  for (const auto& r : recs) {
    if ((r.loop_flags & kLoopFlagFaultDetected) != 0) {
      ++detected;
      EXPECT_EQ(r.cycle, 300u);
    }
    if ((r.loop_flags & kLoopFlagFaultLatched) != 0) {
      ++latched;
      EXPECT_EQ(r.t_s, st.first_fault.vented_t_s);
      EXPECT_EQ(r.vent, 1);
      EXPECT_EQ(r.fault_t_s, 0.3) << "the record of the latch carries the detection's time";
      EXPECT_EQ(r.fault_cycle, 300u);
      EXPECT_EQ(std::string(r.fault.data()), "estop estop=1 limit=0");
    }
    if (r.cycle >= 300) {
      EXPECT_NE(r.safety_state, 0) << "cycle " << r.cycle;
    }
  }
  EXPECT_EQ(detected, 1u);
  EXPECT_EQ(latched, 1u);
  EXPECT_NEAR(recs.back().t_s - st.first_fault.vented_t_s, 0.2, 1.5e-3) << "after_fault_s of logging, vented";
}

TEST(Loop, AHardwareFaultOfItsOwnIsTheDetectionAndTheLatch) {
  RecordingBackend hw;
  FixedVoltageController ctrl(Vec3::Zero());
  SimulatedClock clock;
  LoopConfig cfg;
  cfg.after_fault_s = 0.0;
  Loop loop(cfg, clock, hw, ctrl, default_supervisor());
  ASSERT_TRUE(loop.prepare(nullptr));
  for (int k = 0; k < 5; ++k) loop.cycle(k * 1e-3, 1e-3);
  hw.fault_in_write = true;
  loop.cycle(5e-3, 1e-3);  // the backend faults inside this write
  loop.cycle(6e-3, 1e-3);  // seen here
  EXPECT_EQ(hw.state(), HardwareState::kFaulted);
  EXPECT_TRUE(loop.finished());
  EXPECT_EQ(loop.stop_reason(), StopReason::kFault);
  EXPECT_EQ(std::string(loop.stats().first_fault.text.data()), "backend detected a fault");
  EXPECT_EQ(loop.stats().first_fault.rule, FaultCode::kNone);
  EXPECT_EQ(hw.reentries, 0);
  EXPECT_TRUE(hw.last.vent);
}

TEST(Loop, AcknowledgeThenActivateResumesWithAReapproach) {
  const sim::RunSetup setup = testing::make_setup(4);
  SimulatedClock clock;
  SimBackend hw(setup, clock);
  ActuatorPd ctrl(setup.nominal.geometry);
  MemorySink sink(8192);
  const control::Trajectory traj = small_circle();
  LoopConfig cfg;
  cfg.geometry = setup.nominal.geometry;
  cfg.after_fault_s = -1.0;  // wait for the operator
  cfg.reapproach_s = 1.0;
  // Vented, the platform sags to about 8 deg of plantarflexion; this test's PD, re-pressurising the muscles, pulls it
  // back faster than the default 1.5 rad/s limit (a controller's matter: the fault matrix's estop-acknowledge shows the
  // SMC resuming within it). Here the loop's part is under test.
  SupervisorConfig sup(setup.nominal, model::RangeOfMotion{});
  sup.velocity_limit_rad_s = 5.0;
  Loop loop(cfg, clock, hw, ctrl, sup, &traj, &sink);
  ASSERT_TRUE(loop.prepare(nullptr));
  int k = 0;
  auto run_to = [&](int end) {
    for (; k < end; ++k) cycle_at(loop, clock, k);
  };
  loop.set_estop(true);
  run_to(400);  // detected, ramped down, vented: faulted
  EXPECT_EQ(hw.state(), HardwareState::kFaulted);
  loop.request_acknowledge();  // the e-stop is still pressed
  run_to(401);
  EXPECT_EQ(loop.stats().acknowledge_refused, 1u);
  EXPECT_EQ(hw.state(), HardwareState::kFaulted);
  loop.set_estop(false);
  loop.request_activate();  // not before the acknowledge
  run_to(450);
  EXPECT_EQ(hw.state(), HardwareState::kFaulted);
  loop.request_acknowledge();  // released, but not quiet for ack_clean_cycles yet
  run_to(451);
  EXPECT_EQ(loop.stats().acknowledge_refused, 2u);
  run_to(600);
  loop.request_acknowledge();
  loop.request_activate();
  const int resumed = k;
  run_to(601);
  EXPECT_EQ(loop.stats().acknowledged, 1u);
  EXPECT_EQ(hw.state(), HardwareState::kActive);
  EXPECT_EQ(loop.stats().activations, 2u);
  EXPECT_EQ(ctrl.resets, 2) << "the controller is reset from the sample of the re-activation";
  // The reference starts at the measured pose, at rest, and joins the trajectory after reapproach_s.
  const LogRecord& first = sink.rows()[static_cast<std::size_t>(resumed)];
  EXPECT_NE(first.loop_flags & kLoopFlagReapproach, 0u);
  EXPECT_EQ(first.q_d, first.q) << "the re-approach starts where the platform is";
  run_to(resumed + 1100);
  const LogRecord& joined = sink.rows().back();
  EXPECT_EQ(joined.loop_flags & kLoopFlagReapproach, 0u);
  const control::Reference on = traj.evaluate(joined.t_s);
  EXPECT_EQ(joined.q_d[0], on.q[0]);
  EXPECT_EQ(joined.q_d[1], on.q[1]);
  EXPECT_EQ(joined.safety_state, 0) << joined.fault.data();
}

TEST(Loop, StaleSamplesReachTheSupervisor) {
  LinkFaults f;
  f.onset_s = 0.5;
  f.lost_frames = 8;  // more than the 5 the supervisor tolerates
  const sim::RunSetup setup = testing::make_setup(7);
  SimulatedClock clock;
  FaultInjector hw(std::make_unique<SimBackend>(setup, clock), clock, 1e-3, f);
  ActuatorPd ctrl(setup.nominal.geometry);
  const control::Trajectory traj = small_circle();
  LoopConfig cfg;
  cfg.geometry = setup.nominal.geometry;
  cfg.duration_s = 1.0;
  Loop loop(cfg, clock, hw, ctrl, SupervisorConfig(setup.nominal, model::RangeOfMotion{}), &traj);
  ASSERT_TRUE(loop.prepare(nullptr));
  EXPECT_EQ(loop.run(), StopReason::kFault);
  EXPECT_EQ(loop.stats().first_fault.rule, FaultCode::kCommWatchdog);
  EXPECT_EQ(loop.stats().stale_reads, 8u);
  EXPECT_EQ(hw.injected().lost, 8u);
  EXPECT_NEAR(loop.stats().first_fault.detect_t_s, 0.5 + 5e-3, 1e-9) << "the 6th lost frame in a row";
}

TEST(Loop, AFailingRecordStopsTheRobot) {
  const sim::RunSetup setup = testing::make_setup(8);
  SimulatedClock clock;
  SimBackend hw(setup, clock);
  ActuatorPd ctrl(setup.nominal.geometry);
  CountingSink sink;
  const control::Trajectory traj = small_circle();
  LoopConfig cfg;
  cfg.geometry = setup.nominal.geometry;
  Loop loop(cfg, clock, hw, ctrl, SupervisorConfig(setup.nominal, model::RangeOfMotion{}), &traj, &sink);
  ASSERT_TRUE(loop.prepare(nullptr));
  int k = 0;
  for (; k < 200; ++k) cycle_at(loop, clock, k);
  sink.failing = true;  // e.g. the disk filled up
  for (; k < 2000 && !loop.finished(); ++k) cycle_at(loop, clock, k);
  EXPECT_TRUE(loop.finished());
  EXPECT_EQ(loop.stop_reason(), StopReason::kFault);
  EXPECT_EQ(loop.stats().first_fault.rule, FaultCode::kRecordFailure);
  EXPECT_EQ(loop.stats().first_fault.detect_cycle, 200u);
  EXPECT_EQ(hw.state(), HardwareState::kFaulted);
  EXPECT_TRUE(hw.last_written().vent);
}

TEST(Loop, RealTimeRunsOnTheMonotonicClockAndMeasuresThePeriod) {
  // No timing assertion: only that the real-time path runs, ends, and passes positive measured periods on.
  RecordingBackend hw;
  FixedVoltageController ctrl(Vec3::Zero());
  MonotonicClock clock;
  LoopConfig cfg;
  cfg.duration_s = 0.02;
  cfg.stop_ramp_s = 0.01;
  cfg.collect_timing = true;
  SupervisorConfig sup = default_supervisor();
  sup.max_sample_age_s = 0.0;  // the recording backend's time stamps are not the wall clock's
  sup.stall_s = 10.0;          // nor is this machine real time
  sup.overrun_factor = 1e6;
  Loop loop(cfg, clock, hw, ctrl, sup);
  ASSERT_TRUE(loop.prepare(nullptr));
  EXPECT_EQ(loop.run(), StopReason::kDuration);
  EXPECT_GE(loop.stats().cycles, 20u);
  EXPECT_GT(ctrl.last_dt, 0.0);
  EXPECT_GT(loop.stats().min_period_s, 0.0);
  EXPECT_EQ(loop.latency_histogram().count(), loop.stats().cycles - 1);
}

// ---- histogram --------------------------------------------------------------------------------------------------

TEST(DurationHistogram, QuantilesOfKnownSamples) {
  DurationHistogram h(1e-7, 1e-3);
  EXPECT_EQ(h.quantile(0.5), 0.0);
  for (int i = 1; i <= 1000; ++i) h.add(i * 1e-7);  // 0.1 .. 100 us
  EXPECT_EQ(h.count(), 1000u);
  EXPECT_NEAR(h.quantile(0.5), 50e-6, 1.01e-7);
  EXPECT_NEAR(h.quantile(0.99), 99e-6, 1.01e-7);
  EXPECT_NEAR(h.quantile(1.0), 100e-6, 1.01e-7);
  h.add(5e-3);  // beyond the range: last bin, exact maximum kept
  EXPECT_DOUBLE_EQ(h.max_s(), 5e-3);
  EXPECT_DOUBLE_EQ(h.quantile(1.0), 5e-3);
  h.add(std::nan(""));  // counted as 0, never a NaN quantile
  EXPECT_FALSE(std::isnan(h.quantile(0.0)));
  h.clear();
  EXPECT_EQ(h.count(), 0u);
}

}  // namespace
}  // namespace softankle::runtime

// The live fault text: a reader on another thread sees one whole text or another, never a mix or a torn one, while
// the loop's thread changes it (in the ThreadSanitizer pass: no data race either); an unchanged text writes nothing.
TEST(LiveText, AReaderSeesWholeTextsWhileTheWriterChangesThem) {
  softankle::runtime::LiveText text;
  EXPECT_EQ(text.load(), "");
  const char* a = "velocity-limit phi_rate=1.534 limit=1.5";
  const char* b = "comm-watchdog stale_frames=21 limit=20";
  std::atomic<bool> done{false};
  std::atomic<int> reads{0};
  // The writer keeps changing the text until the reader has read it 1000 times: on a loaded machine the reader's
  // thread may start only after 20000 stores (a loaded run of the suite once saw no read at all).
  std::thread writer([&] {
    for (int i = 0; i < 20000 || reads.load() < 1000; ++i) text.store((i % 3 == 0) ? a : (i % 3 == 1) ? b : "");
    done.store(true);
  });
  int seen_a = 0, seen_b = 0, seen_empty = 0, other = 0;
  while (!done.load()) {
    const std::string s = text.load();
    reads.fetch_add(1);
    if (s == a) {
      ++seen_a;
    } else if (s == b) {
      ++seen_b;
    } else if (s.empty()) {
      ++seen_empty;
    } else {
      ++other;
      ADD_FAILURE() << "a torn text: " << s;
    }
  }
  writer.join();
  EXPECT_EQ(other, 0);
  EXPECT_GE(seen_a + seen_b + seen_empty, 1000);
  // a text longer than the capacity is cut; the same text again leaves it as it is
  const std::string long_text(100, 'x');
  text.store(long_text.c_str());
  EXPECT_EQ(text.load(), std::string(softankle::runtime::LiveText::kCapacity - 1, 'x'));
  text.store(long_text.c_str());
  EXPECT_EQ(text.load().size(), softankle::runtime::LiveText::kCapacity - 1);
  text.store("short");
  EXPECT_EQ(text.load(), "short");
  text.store("");
  EXPECT_EQ(text.load(), "");
}
