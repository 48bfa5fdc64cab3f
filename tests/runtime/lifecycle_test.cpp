// The hardware interface's lifecycle (src/runtime/hardware_interface.cpp): which transitions are allowed, that only
// the active state lets a command reach the valves, that a fault latches and vents until acknowledged, and that the
// same holds physically on the simulated robot (motion only when active).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "runtime/runtime_test_support.hpp"
#include "softankle/runtime/hardware_interface.hpp"
#include "softankle/runtime/sim_backend.hpp"

namespace softankle::runtime {
namespace {

using testing::RecordingBackend;

ValveCommand live(double v) { return ValveCommand{Vec3::Constant(v), false}; }

TEST(Lifecycle, AllowedTransitionsOnly) {
  RecordingBackend hw;
  EXPECT_EQ(hw.state(), HardwareState::kUnconfigured);
  EXPECT_FALSE(hw.activate());
  EXPECT_NE(std::string(hw.error()).find("unconfigured"), std::string::npos) << hw.error();
  EXPECT_FALSE(hw.deactivate());
  EXPECT_FALSE(hw.acknowledge());
  ASSERT_TRUE(hw.configure());
  EXPECT_EQ(hw.state(), HardwareState::kConfigured);
  EXPECT_FALSE(hw.configure());
  EXPECT_FALSE(hw.deactivate());
  ASSERT_TRUE(hw.activate());
  EXPECT_EQ(hw.state(), HardwareState::kActive);
  EXPECT_FALSE(hw.activate());
  ASSERT_TRUE(hw.deactivate());
  EXPECT_EQ(hw.state(), HardwareState::kConfigured);
  hw.shutdown();
  EXPECT_EQ(hw.state(), HardwareState::kUnconfigured);
  EXPECT_EQ(hw.configures, 1);
  EXPECT_EQ(hw.activates, 1);
  EXPECT_EQ(hw.deactivates, 1);
  EXPECT_EQ(hw.shutdowns, 1);
}

TEST(Lifecycle, RefusalKeepsTheStateAndSaysWhy) {
  RecordingBackend hw;
  hw.refuse_configure = true;
  EXPECT_FALSE(hw.configure());
  EXPECT_EQ(hw.state(), HardwareState::kUnconfigured);
  EXPECT_STREQ(hw.error(), "I/O box not found");
  hw.refuse_configure = false;
  ASSERT_TRUE(hw.configure());
  EXPECT_STREQ(hw.error(), "");
  hw.refuse_activate = true;
  EXPECT_FALSE(hw.activate());
  EXPECT_EQ(hw.state(), HardwareState::kConfigured);
  EXPECT_STREQ(hw.error(), "no supply pressure");
}

TEST(Lifecycle, OnlyActiveLetsACommandThrough) {
  RecordingBackend hw;
  EXPECT_FALSE(hw.write(live(2.0)));  // unconfigured: nothing reaches the backend
  EXPECT_EQ(hw.writes, 0);
  ASSERT_TRUE(hw.configure());
  EXPECT_TRUE(hw.last.vent) << "configure vents the valves";
  ASSERT_TRUE(hw.write(live(2.0)));
  EXPECT_TRUE(hw.last.vent) << "configured: vented whatever is asked";
  EXPECT_EQ(hw.last.voltage_v, Vec3::Zero());
  ASSERT_TRUE(hw.activate());
  ASSERT_TRUE(hw.write(live(2.0)));
  EXPECT_FALSE(hw.last.vent);
  EXPECT_EQ(hw.last.voltage_v, Vec3::Constant(2.0));
  EXPECT_EQ(hw.last_written().voltage_v, Vec3::Constant(2.0));
  ASSERT_TRUE(hw.deactivate());
  EXPECT_TRUE(hw.last.vent) << "deactivate vents at once, not at the next write";
  ASSERT_TRUE(hw.write(live(3.0)));
  EXPECT_TRUE(hw.last.vent);
  EXPECT_EQ(hw.health().vented_writes, 2u);
  EXPECT_EQ(hw.health().writes, 3u);
}

TEST(Lifecycle, NonFiniteCommandVentsEvenWhenActive) {
  RecordingBackend hw;
  ASSERT_TRUE(hw.configure());
  ASSERT_TRUE(hw.activate());
  ValveCommand c = live(1.0);
  c.voltage_v[1] = std::numeric_limits<double>::quiet_NaN();
  hw.write(c);
  EXPECT_TRUE(hw.last.vent);
  EXPECT_TRUE(hw.last.voltage_v.allFinite());
  c.voltage_v[1] = std::numeric_limits<double>::infinity();
  hw.write(c);
  EXPECT_TRUE(hw.last.vent);
  EXPECT_EQ(hw.state(), HardwareState::kActive);
}

TEST(Lifecycle, FaultLatchesAndVentsUntilAcknowledged) {
  RecordingBackend hw;
  ASSERT_TRUE(hw.configure());
  ASSERT_TRUE(hw.activate());
  hw.write(live(2.5));
  ASSERT_FALSE(hw.last.vent);
  hw.fault("pressure limit");
  EXPECT_EQ(hw.state(), HardwareState::kFaulted);
  EXPECT_TRUE(hw.last.vent) << "a fault vents at once";
  EXPECT_STREQ(hw.fault_reason(), "pressure limit");
  EXPECT_EQ(hw.health().faults, 1u);
  for (int i = 0; i < 5; ++i) {
    hw.write(live(2.5));
    EXPECT_TRUE(hw.last.vent);
  }
  // Latched: only acknowledge leaves it.
  EXPECT_FALSE(hw.activate());
  EXPECT_FALSE(hw.deactivate());
  EXPECT_FALSE(hw.configure());
  EXPECT_EQ(hw.state(), HardwareState::kFaulted);
  hw.fault("another");  // no effect while faulted
  EXPECT_STREQ(hw.fault_reason(), "pressure limit");
  EXPECT_EQ(hw.health().faults, 1u);
  // The cause is still present: acknowledge is refused.
  hw.cause_present = true;
  EXPECT_FALSE(hw.acknowledge());
  EXPECT_EQ(hw.state(), HardwareState::kFaulted);
  EXPECT_STREQ(hw.error(), "cause still present");
  hw.cause_present = false;
  ASSERT_TRUE(hw.acknowledge());
  EXPECT_EQ(hw.state(), HardwareState::kConfigured) << "acknowledge leads to configured, never to active";
  EXPECT_STREQ(hw.fault_reason(), "");
  hw.write(live(2.5));
  EXPECT_TRUE(hw.last.vent);
  ASSERT_TRUE(hw.activate());
  hw.write(live(2.5));
  EXPECT_FALSE(hw.last.vent);
}

TEST(Lifecycle, FaultFromConfiguredAndNotFromUnconfigured) {
  RecordingBackend hw;
  hw.fault("x");
  EXPECT_EQ(hw.state(), HardwareState::kUnconfigured);
  ASSERT_TRUE(hw.configure());
  hw.fault("sensor lost");
  EXPECT_EQ(hw.state(), HardwareState::kFaulted);
  hw.shutdown();
  EXPECT_EQ(hw.state(), HardwareState::kUnconfigured);
  EXPECT_TRUE(hw.last.vent);
}

TEST(Lifecycle, BackendFaultInsideWriteVentsWithoutReentry) {
  RecordingBackend hw;
  ASSERT_TRUE(hw.configure());
  ASSERT_TRUE(hw.activate());
  hw.fault_in_write = true;
  const int before = hw.writes;
  hw.write(live(2.0));
  EXPECT_EQ(hw.state(), HardwareState::kFaulted);
  EXPECT_EQ(hw.reentries, 0);
  EXPECT_EQ(hw.writes, before + 2) << "the live command, then the vent after the hook returned";
  EXPECT_TRUE(hw.last.vent);
  EXPECT_STREQ(hw.fault_reason(), "backend detected a fault");
}

TEST(Lifecycle, ReadsCountStaleSamplesAndHoldTheLast) {
  RecordingBackend hw;
  Measurements m;
  EXPECT_FALSE(hw.read(&m)) << "unconfigured: no sample";
  EXPECT_EQ(hw.reads, 0);
  ASSERT_TRUE(hw.configure());
  ASSERT_TRUE(hw.read(&m));
  EXPECT_EQ(m.sequence, 1u);
  EXPECT_EQ(hw.health().lost_cycles, 0u);
  hw.fresh = false;
  EXPECT_FALSE(hw.read(&m));
  EXPECT_FALSE(hw.read(&m));
  EXPECT_EQ(m.sequence, 1u) << "the last sample is held";
  EXPECT_EQ(hw.health().lost_cycles, 2u);
  EXPECT_EQ(hw.health().stale_reads, 3u);
  hw.fresh = true;
  EXPECT_TRUE(hw.read(&m));
  EXPECT_EQ(hw.health().lost_cycles, 0u);
}

// Physically, on the simulated robot: the muscles fill only when active, and empty on a fault.
double mean_pressure(const SimBackend& hw) { return hw.plant().state().x.pressure_pa.mean(); }

TEST(Lifecycle, SimulatedRobotMovesOnlyWhenActive) {
  SimulatedClock clock;
  SimBackend hw(testing::make_setup(3), clock);
  Measurements m;
  ASSERT_TRUE(hw.configure());
  const double p_start = mean_pressure(hw);  // pretension pressures of the reset pose
  ASSERT_GT(p_start, 0.3e5);
  const ValveCommand high = live(2.5);  // about 4.5 bar
  for (int k = 0; k < 600; ++k) {
    clock.sleep_until_ns(clock.now_ns() + period_ns(hw.period_s()));
    hw.read(&m);
    hw.write(high);
  }
  EXPECT_LT(mean_pressure(hw), 0.1 * p_start) << "configured: vented, the muscles empty";
  ASSERT_TRUE(hw.activate());
  for (int k = 0; k < 1500; ++k) {
    clock.sleep_until_ns(clock.now_ns() + period_ns(hw.period_s()));
    hw.read(&m);
    hw.write(high);
  }
  const double p_active = mean_pressure(hw);
  EXPECT_GT(p_active, 3.5e5) << "active: the muscles follow the command";
  EXPECT_NEAR(m.pressure_pa.mean(), p_active, 0.2e5) << "and the pressure monitors see it";
  hw.fault("test");
  for (int k = 0; k < 600; ++k) {
    clock.sleep_until_ns(clock.now_ns() + period_ns(hw.period_s()));
    hw.read(&m);
    hw.write(high);
  }
  EXPECT_LT(mean_pressure(hw), 0.1 * p_active) << "faulted: vented although 2.5 V is asked";
  ASSERT_TRUE(hw.acknowledge());
  for (int k = 0; k < 100; ++k) {
    clock.sleep_until_ns(clock.now_ns() + period_ns(hw.period_s()));
    hw.read(&m);
    hw.write(high);
  }
  EXPECT_LT(mean_pressure(hw), 0.1 * p_active) << "acknowledged: configured, still vented";
}

}  // namespace
}  // namespace softankle::runtime
