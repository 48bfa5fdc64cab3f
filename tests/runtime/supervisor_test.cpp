#include "softankle/runtime/supervisor.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <limits>

#include "softankle/model/kinematics.hpp"
#include "softankle/model/muscle.hpp"
#include "softankle/model/valve.hpp"
#include "softankle/runtime/faults.hpp"
#include "softankle/sim/sensors.hpp"
#include "support/alloc_counter.hpp"

using namespace softankle;
using namespace softankle::runtime;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kP = 1e-3;

/// A synthetic robot for the supervisor alone: the platform follows an analytic motion, the sensors are the
/// simulated chain (noise, quantisation), the muscle pressures follow the supervisor's own output through the
/// nominal valve model (as a healthy valve does), the F/T sensor reads a passive ankle (-K q). Hooks corrupt
/// what the supervisor sees.
struct Bench {
  explicit Bench(const SupervisorConfig& c = SupervisorConfig{}) : cfg(c), sup(c) {
    sensors.reset(7);
    motion = [](double s) {
      return Vec2(deg2rad(10.0) * std::sin(2 * kPi * 0.1 * s), deg2rad(10.0) * std::cos(2 * kPi * 0.1 * s));
    };
    pressure_cmd = [](double s, int i) { return 2e5 + 0.4e5 * std::sin(2 * kPi * 0.5 * s + 2.1 * i); };
    for (int i = 0; i < 3; ++i) {
      p_true[i] = pressure_cmd(0.0, i);
      delay[static_cast<std::size_t>(i)].reset(p_true[i]);
    }
    sample();
    sup.reset(meas);
  }

  /// The noise-free values at time t, then the sensor chain, then the hook.
  void sample() {
    sim::SensorTruth tr;
    tr.angles_rad = motion(t);
    tr.actuator_m = model::home_lengths(cfg.robot.geometry) - model::wire_lengths(cfg.robot.geometry, tr.angles_rad);
    tr.pressure_pa = p_true;
    tr.torque_nm = Vec3(-15.0 * tr.angles_rad[0], -30.0 * tr.angles_rad[1], 0.0);
    tr.supply_pa = 7e5;
    sim::measure(cfg.robot.sensors, tr, t, seq, &sensors, &meas);
    if (meas_hook) meas_hook(meas, t);
  }

  /// One period: the truth advances with the last command, the supervisor checks.
  SupervisorReport step() {
    const model::ValveParams& v = cfg.robot.valve;
    for (int i = 0; i < 3; ++i) {
      const auto iu = static_cast<std::size_t>(i);
      const double pc = cmd.vent ? 0.0 : model::valve_pressure_from_voltage(v, cmd.voltage_v[i]);
      delay[iu].push(pc);
      const double target = model::valve_target_pressure(
          v, delay[iu].delayed(model::valve_dead_time(v, p_true[i]) / kP), v.supply_pressure_pa);
      p_true[i] = target + (p_true[i] - target) * std::exp(-kP / model::valve_time_constant(v, p_true[i]));
    }
    t += kP;
    ++seq;
    sample();
    ref.q = motion(t);
    ref.qd = (motion(t + 1e-4) - motion(t - 1e-4)) / 2e-4;
    ref.qdd.setZero();
    for (int i = 0; i < 3; ++i) ctrl.command.voltage_v[i] = model::valve_voltage_from_pressure(v, pressure_cmd(t, i));
    ctrl.command.vent = false;
    ctrl.tau_d_hat = Vec2(0.5, -0.5);
    if (ctrl_hook) ctrl_hook(ctrl, t);
    if (ref_hook) ref_hook(ref, t);
    const SupervisorInput in{meas, ref, ctrl, t_loop_offset + t, dt, estop, comm_ok, lost_cycles};
    cmd = sup.check(in, &rep);
    return rep;
  }

  /// Steps for `seconds`; returns the number of periods until the state first left kOk (-1 if it did not).
  long run(double seconds) {
    const auto n = static_cast<long>(std::lround(seconds / kP));
    long first = -1;
    for (long k = 0; k < n; ++k) {
      step();
      if (rep.state != SafetyState::kOk && first < 0) first = k + 1;
    }
    return first;
  }

  /// After changing the motion or the sensors: samples afresh and resets the supervisor on it.
  void restart() {
    sample();
    sup.reset(meas);
  }

  SupervisorConfig cfg;
  Supervisor sup;
  sim::SensorState sensors;
  std::function<Vec2(double)> motion;
  std::function<double(double, int)> pressure_cmd;
  std::function<void(Measurements&, double)> meas_hook;
  std::function<void(control::ControlOutput&, double)> ctrl_hook;
  std::function<void(control::Reference&, double)> ref_hook;
  std::array<model::DelayLine, 3> delay;
  Vec3 p_true = Vec3::Zero();
  double t = 0.0;
  double dt = kP;
  double t_loop_offset = 0.0;
  std::uint64_t seq = 0;
  bool estop = false;
  bool comm_ok = true;
  std::uint32_t lost_cycles = 0;
  Measurements meas;
  control::Reference ref;
  control::ControlOutput ctrl;
  ValveCommand cmd;
  SupervisorReport rep;
};

/// Runs 1 s of nominal data, then installs the fault and runs up to `seconds`; returns the latched fault.
FaultCode trip(Bench& b, const std::function<void(Bench&)>& inject, double seconds = 2.0) {
  EXPECT_EQ(b.run(1.0), -1) << "false alarm before the injection: " << b.rep.rule << " " << b.rep.signal;
  inject(b);
  b.run(seconds);
  return b.sup.fault();
}

void set_after(Bench& b, sim::Channel c, double value) {
  const double t0 = b.t;
  b.meas_hook = [=](Measurements& m, double t) {
    if (t > t0) sim::set_channel_value(&m, c, value);
  };
}

}  // namespace

// ---- names and configuration ------------------------------------------------------------------------------------

TEST(Supervisor, FaultNamesRoundTrip) {
  for (int i = 0; i < kFaultCodeCount; ++i) {
    const auto c = static_cast<FaultCode>(i);
    FaultCode back = FaultCode::kCount;
    ASSERT_TRUE(parse_fault_code(to_string(c), &back)) << to_string(c);
    EXPECT_EQ(back, c);
  }
  FaultCode untouched = FaultCode::kEstop;
  EXPECT_FALSE(parse_fault_code("no-such-rule", &untouched));
  EXPECT_EQ(untouched, FaultCode::kEstop);
  EXPECT_STREQ(to_string(SafetyState::kVented), "vented");
}

TEST(Supervisor, ConfigDerivesLimitsFromTheRobotAndValidates) {
  model::RobotParams r;
  r.muscle.max_pressure_pa = 5e5;
  r.muscle.rated_force_n = 1200.0;
  r.integrator.control_period_s = 2e-3;
  const SupervisorConfig c(r, model::RangeOfMotion{});
  EXPECT_DOUBLE_EQ(c.pressure_command_max_pa, 5e5);
  EXPECT_DOUBLE_EQ(c.force_command_max_n, 1200.0);
  EXPECT_DOUBLE_EQ(c.period_s, 2e-3);
  EXPECT_STREQ(validate(c), "");

  SupervisorConfig bad;
  bad.ramp_down_s = 0.31;
  EXPECT_STRNE(validate(bad), "");
  EXPECT_THROW(Supervisor{bad}, std::invalid_argument);
  bad = SupervisorConfig{};
  bad.angle_margin_rad = deg2rad(20.0);  // eversion 15 deg: nothing left
  EXPECT_STRNE(validate(bad), "");
  bad = SupervisorConfig{};
  bad.velocity_limit_rad_s = kNaN;
  EXPECT_STRNE(validate(bad), "");
}

// ---- no false alarms ----------------------------------------------------------------------------------------------

TEST(Supervisor, NominalNoisyBenchRaisesNothingAndPassesTheController) {
  Bench b;
  EXPECT_EQ(b.run(20.0), -1) << b.rep.rule << " " << b.rep.signal << " " << b.rep.value;
  EXPECT_EQ(b.rep.state, SafetyState::kOk);
  EXPECT_EQ(b.rep.clipped, kClipNone);
  // The command is the controller's, unchanged, when nothing limits it.
  EXPECT_NEAR(b.cmd.voltage_v[0], b.ctrl.command.voltage_v[0], 1e-12);
  EXPECT_FALSE(b.cmd.vent);
}

TEST(Supervisor, StillPlatformOnOneQuantisationCodeIsNotStuck) {
  // No noise, the platform at rest, constant commands: every reading stays bit-identical for 5 s. A stuck rule
  // that only counted unchanged samples would trip; the witness (FK, IK, valve model) does not move either.
  Bench b;
  b.sensors.noise = false;
  b.motion = [](double) { return Vec2(deg2rad(2.0), deg2rad(-3.0)); };
  b.pressure_cmd = [](double, int) { return 2e5; };
  b.restart();
  EXPECT_EQ(b.run(5.0), -1) << b.rep.rule << " " << b.rep.signal;
}

TEST(Supervisor, SixtySecondsOfTheSimulatedRobotWithASubjectRaiseNothing) {
  // The closed loop of the fault matrix (plant with every unmodelled effect, noisy sensors, ABS-SMC tracking the
  // paper's sine) without a fault, 60 s with subject 2 (the largest interaction torques of the five): no rule trips,
  // and every rule keeps headroom.
  FaultScenario s;
  s.name = "nominal-60s";
  s.expect = Expectation::kRideThrough;
  s.subject_id = 2;
  s.onset_s = 0.0;
  s.end_s = 60.0;
  const FaultCaseResult r = run_fault_scenario(s);
  EXPECT_TRUE(r.passed) << r.why;
  EXPECT_FALSE(r.detected) << r.fault << " " << r.signal;
  EXPECT_EQ(r.final_state, "ok");
  EXPECT_GT(r.peak_torque_nm, 5.0) << "the subject was there";
  // No rule reached its limit; the rules that noise could trip keep at least half of it as headroom (the angle
  // and reference rules are set by the trajectory: the sine comes within 2 deg of the eversion limit).
  const std::set<FaultCode> noise_driven = {FaultCode::kSensorSpike,    FaultCode::kSensorStuck,
                                            FaultCode::kFkDisagreement, FaultCode::kSensorDrift,
                                            FaultCode::kVelocityLimit,  FaultCode::kPressureTracking,
                                            FaultCode::kTrackingError,  FaultCode::kCommWatchdog};
  for (int i = 1; i < kFaultCodeCount; ++i) {
    const auto code = static_cast<FaultCode>(i);
    const double ratio = r.peak_ratio[static_cast<std::size_t>(i)];
    EXPECT_LT(ratio, 1.0) << to_string(code);
    if (noise_driven.count(code) != 0) {
      EXPECT_LT(ratio, 0.5) << to_string(code);
    }
  }
}

// The pose the supervisor computes from the displacement transducers each cycle (warm-started, stopped after a step
// below its 0.1-mm tolerance: one Gauss-Newton step in 99.5 % of the cycles of a sine run) against the same noisy
// measurements solved to 1e-12 m: within 1e-6 rad over 20 s of the bench's motion (10 deg sines on both axes).
TEST(Supervisor, TheTransducersPoseIsWithinItsTolerance) {
  Bench b;
  double worst = 0.0;
  for (int k = 0; k < 20000; ++k) {
    b.step();
    ASSERT_EQ(b.rep.state, SafetyState::kOk) << b.rep.rule;
    ASSERT_TRUE(b.sup.transducer_pose_ok()) << k;
    model::FkOptions o;
    o.tolerance_m = 1e-12;
    o.max_iterations = 50;
    o.initial_guess = b.meas.angles_rad;
    const model::FkResult exact = model::forward_kinematics(b.cfg.robot.geometry, b.meas.actuator_m, o);
    ASSERT_TRUE(exact.converged) << k;
    worst = std::max(worst, (b.sup.transducer_pose() - exact.q).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 1e-6);  // 2.6e-7 rad measured (0.000015 deg)
}

// ---- every rule trips on its fault --------------------------------------------------------------------------------

TEST(Supervisor, NonFiniteMeasurementsTripAtOnce) {
  const sim::Channel channels[] = {sim::Channel::kTheta,    sim::Channel::kPhi,     sim::Channel::kActuator2,
                                   sim::Channel::kPressure3, sim::Channel::kForceZ, sim::Channel::kTorqueY,
                                   sim::Channel::kSupply};
  for (sim::Channel c : channels) {
    for (double bad : {kNaN, kInf, -kInf}) {
      Bench b;
      EXPECT_EQ(trip(b, [&](Bench& x) { set_after(x, c, bad); }, 0.01), FaultCode::kNonFiniteMeasurement)
          << sim::to_string(c) << " = " << bad;
      EXPECT_EQ(b.rep.detect_cycle, 1001u) << "detected in the first bad period";
      EXPECT_EQ(b.rep.state, SafetyState::kRampDown);
      EXPECT_TRUE(b.cmd.voltage_v.allFinite());
    }
  }
  Bench b;
  EXPECT_EQ(trip(b, [](Bench& x) { x.meas_hook = [](Measurements& m, double) { m.t_s = kNaN; }; }, 0.01),
            FaultCode::kNonFiniteMeasurement);
}

TEST(Supervisor, NonFiniteReferenceControllerOutputAndTimingTrip) {
  {
    Bench b;
    EXPECT_EQ(trip(b, [](Bench& x) { x.ref_hook = [](control::Reference& r, double) { r.qd[1] = kNaN; }; }, 0.01),
              FaultCode::kNonFiniteReference);
  }
  for (int which = 0; which < 3; ++which) {
    Bench b;
    const FaultCode got = trip(
        b,
        [which](Bench& x) {
          x.ctrl_hook = [which](control::ControlOutput& c, double) {
            if (which == 0) c.command.voltage_v[2] = kNaN;
            if (which == 1) c.tau_d_hat[0] = kInf;
            if (which == 2) c.pressure_cmd_pa[1] = -kInf;
          };
        },
        0.01);
    EXPECT_EQ(got, FaultCode::kNonFiniteCommand) << which;
    EXPECT_TRUE(b.cmd.voltage_v.allFinite());
  }
  for (double bad_dt : {kNaN, 0.0, -1e-3}) {
    Bench b;
    EXPECT_EQ(trip(b, [bad_dt](Bench& x) { x.dt = bad_dt; }, 0.01), FaultCode::kTiming) << bad_dt;
  }
}

TEST(Supervisor, AngleBeyondTheShrunkRangeOfMotionTrips) {
  // Inversion: the range of motion ends at 35 deg, the limit is 32 deg. The platform creeps up to 33 deg at
  // 1 deg/s; the reference stays safe (31 deg) so that only the angle rule can trip.
  Bench b;
  b.motion = [](double t) { return Vec2(deg2rad(std::min(29.0 + 1.0 * t, 33.0)), 0.0); };
  b.ref_hook = [](control::Reference& r, double) {
    r.q = Vec2(deg2rad(31.0), 0.0);
    r.qd.setZero();
  };
  b.restart();
  b.run(5.0);
  EXPECT_EQ(b.sup.fault(), FaultCode::kAngleLimit);
  // The goniometer or the FK of the transducers, whichever crosses first (noise of 0.02 deg).
  EXPECT_TRUE(std::string(b.rep.signal) == "theta" || std::string(b.rep.signal) == "theta_fk") << b.rep.signal;
  EXPECT_NEAR(b.rep.limit, deg2rad(32.0), 1e-12);
  EXPECT_GT(b.rep.value, deg2rad(32.0));
  EXPECT_LT(b.rep.value, deg2rad(32.1));
  EXPECT_NEAR(b.rep.detect_t_s, 3.0, 0.03);

  // Dorsiflexion (phi < 0): the range ends at -20 deg, the limit is -17 deg.
  Bench d;
  d.motion = [](double t) { return Vec2(0.0, deg2rad(std::max(-15.0 - 1.0 * t, -18.0))); };
  d.ref_hook = [](control::Reference& r, double) {
    r.q = Vec2(0.0, deg2rad(-16.0));
    r.qd.setZero();
  };
  d.restart();
  d.run(5.0);
  EXPECT_EQ(d.sup.fault(), FaultCode::kAngleLimit);
  EXPECT_NEAR(d.rep.limit, deg2rad(-17.0), 1e-12);
}

TEST(Supervisor, SpeedFromSuccessiveAnglesTripsAboveTheLimitOnly) {
  // The window speed has a noise of about 0.06 rad/s (two samples of 0.024 deg over 10 ms): 1.1 rad/s is 7 sigma
  // below the 1.5 rad/s limit.
  for (double speed : {1.1, 1.8}) {
    Bench b;
    EXPECT_EQ(b.run(1.0), -1);
    const double t0 = b.t;
    const Vec2 q0 = b.motion(t0);
    // phi sweeps at `speed` for 0.15 s (about 10-15 deg), then holds; the reference follows (its speed is not
    // what is tested here).
    b.motion = [=](double t) { return Vec2(q0[0], q0[1] + speed * std::min(t - t0, 0.15)); };
    b.ref_hook = [&b](control::Reference& r, double t) {
      r.q = b.motion(t);
      r.qd.setZero();
    };
    b.run(0.5);
    if (speed < 1.5) {
      EXPECT_EQ(b.sup.fault(), FaultCode::kNone) << b.sup.fault_name() << " at " << speed << " rad/s";
    } else {
      EXPECT_EQ(b.sup.fault(), FaultCode::kVelocityLimit);
      EXPECT_STREQ(b.rep.signal, "phi_rate");
      EXPECT_GT(b.rep.value, 1.5);
      EXPECT_LT(b.rep.value, speed + 0.2);
    }
  }
}

TEST(Supervisor, ReferenceOutsideTheLimitsOrTooFastTrips) {
  {
    Bench b;
    EXPECT_EQ(trip(b, [](Bench& x) { x.ref_hook = [](control::Reference& r, double) { r.q[1] = deg2rad(48.0); }; },
                   0.01),
              FaultCode::kReferenceLimit);
    EXPECT_STREQ(b.rep.signal, "phi_ref");
  }
  Bench b;
  EXPECT_EQ(trip(b, [](Bench& x) { x.ref_hook = [](control::Reference& r, double) { r.qd[0] = 1.3; }; }, 0.01),
            FaultCode::kReferenceLimit);
  EXPECT_STREQ(b.rep.signal, "theta_ref_rate");
}

TEST(Supervisor, MeasuredPressureOutsideItsPlausibleRangeTrips) {
  // Other pressure rules relaxed so that only the range rule can see it: the monitor of muscle 2 reads 6.5 bar.
  SupervisorConfig c;
  c.spike_pressure_pa = 1e7;
  c.pressure_residual_limit_pa = 1e7;
  Bench b(c);
  EXPECT_EQ(trip(b, [](Bench& x) { set_after(x, sim::Channel::kPressure2, 6.5e5); }, 0.01), FaultCode::kPressureLimit);
  EXPECT_STREQ(b.rep.signal, "pressure2");
  EXPECT_DOUBLE_EQ(b.rep.limit, 6.3e5);
  EXPECT_EQ(b.rep.detect_cycle, 1000u + 3u) << "3 consecutive periods";
  // Below the plausible minimum too.
  Bench n(c);
  EXPECT_EQ(trip(n, [](Bench& x) { set_after(x, sim::Channel::kPressure1, -0.8e5); }, 0.01), FaultCode::kPressureLimit);
  // With the default rules the jump is caught at once as a spike.
  Bench d;
  EXPECT_EQ(trip(d, [](Bench& x) { set_after(x, sim::Channel::kPressure2, 6.5e5); }, 0.01), FaultCode::kSensorSpike);
}

TEST(Supervisor, PressureCommandsAreClippedNotFaulted) {
  Bench b;
  EXPECT_EQ(b.run(0.5), -1);
  b.ctrl_hook = [](control::ControlOutput& c, double) { c.command.voltage_v[1] = 5.0; };
  EXPECT_EQ(b.run(0.2), -1);
  const double v_max = model::valve_voltage_from_pressure(b.cfg.robot.valve, 6e5);
  EXPECT_NEAR(b.cmd.voltage_v[1], v_max, 1e-9) << "5 V requested, the 6 bar voltage sent";
  EXPECT_NE(b.rep.clipped & kClipPressure, 0u);
  b.ctrl_hook = [](control::ControlOutput& c, double) { c.command.voltage_v[0] = -2.0; };
  EXPECT_EQ(b.run(0.1), -1);
  EXPECT_DOUBLE_EQ(b.cmd.voltage_v[0], 0.0);
}

TEST(Supervisor, MuscleForceAtTheMeasuredContractionIsLimitedAndTrips) {
  // A low force limit makes the rule reachable on this bench: between 7 and 13 % contraction Sarosi's model gives
  // at most about 335 N at 2.4 bar (the bench's highest command) and at least about 555 N at 4.5 bar.
  SupervisorConfig c;
  c.force_command_max_n = 450.0;
  c.force_measured_max_n = 500.0;
  c.pressure_residual_limit_pa = 1e7;
  Bench b(c);
  EXPECT_EQ(b.run(1.0), -1);
  // 1. The command is capped at the pressure that gives 450 N at the measured contraction.
  b.ctrl_hook = [&](control::ControlOutput& o, double) {
    o.command.voltage_v[0] = model::valve_voltage_from_pressure(b.cfg.robot.valve, 5e5);
  };
  EXPECT_EQ(b.run(0.3), -1);
  EXPECT_NE(b.rep.clipped & kClipForce, 0u);
  const double kappa = b.cfg.robot.muscle.home_contraction + b.meas.actuator_m[0] / b.cfg.robot.muscle.nominal_length_m;
  const double p_sent = model::valve_pressure_from_voltage(b.cfg.robot.valve, b.cmd.voltage_v[0]);
  EXPECT_NEAR(model::muscle_force(b.cfg.robot.muscle, p_sent, kappa), 450.0, 1.0);
  // 2. A muscle that develops more than the limit anyway (its monitor rises to 4.5 bar at 5 bar/s, below the spike
  // rule) trips the force rule.
  const double t0 = b.t;
  const double p0 = b.meas.pressure_pa[0];
  b.meas_hook = [=](Measurements& m, double t) {
    if (t > t0) m.pressure_pa[0] = std::min(4.5e5, p0 + 5e5 * (t - t0));
  };
  b.run(0.5);
  EXPECT_EQ(b.sup.fault(), FaultCode::kForceLimit);
  EXPECT_STREQ(b.rep.signal, "force1");
  EXPECT_GT(b.rep.value, 500.0);
}

TEST(Supervisor, LowSupplyTripsAfterItsPersistence) {
  Bench b;
  EXPECT_EQ(trip(b, [](Bench& x) { set_after(x, sim::Channel::kSupply, 3e5); }, 0.1), FaultCode::kSupplyLow);
  EXPECT_EQ(b.rep.detect_cycle, 1000u + 20u);
}

TEST(Supervisor, PressureNotFollowingTheCommandsTrips) {
  // The monitor of muscle 3 drifts down at 0.5 bar/s (slow enough for no spike): the pressure no longer follows
  // the valve model of the commands.
  Bench b;
  const FaultCode got = trip(
      b,
      [](Bench& x) {
        const double t0 = x.t;
        x.meas_hook = [=](Measurements& m, double t) {
          if (t > t0) m.pressure_pa[2] -= 0.5e5 * (t - t0);
        };
      },
      3.0);
  EXPECT_EQ(got, FaultCode::kPressureTracking);
  EXPECT_STREQ(b.rep.signal, "pressure3");
  EXPECT_NEAR(b.rep.detect_t_s, 1.0 + 1.2 + 0.05, 0.1);
}

TEST(Supervisor, VoltageRateIsClippedAndOnlyPersistentClippingFaults) {
  Bench b;
  EXPECT_EQ(b.run(0.5), -1);
  // A single step of the command is rate limited, not a fault.
  const double v0 = b.cmd.voltage_v[0];
  b.ctrl_hook = [&](control::ControlOutput& c, double) { c.command.voltage_v[0] = v0 + 1.0; };
  b.step();
  EXPECT_NEAR(b.cmd.voltage_v[0] - v0, 100.0 * kP, 0.02) << "0.1 V per period at 100 V/s";
  EXPECT_NE(b.rep.clipped & kClipRate, 0u);
  EXPECT_EQ(b.run(0.2), -1);
  EXPECT_NEAR(b.cmd.voltage_v[0], v0 + 1.0, 1e-9) << "reached after 10 periods";
  // A controller that switches 0 <-> 3 V every period is clipped each period: a fault after 0.5 s of it.
  b.ctrl_hook = [](control::ControlOutput& c, double t) {
    c.command.voltage_v.setConstant(std::lround(t / kP) % 2 == 0 ? 3.0 : 0.0);
  };
  const long n = b.run(1.0);
  EXPECT_EQ(b.sup.fault(), FaultCode::kCommandRate);
  EXPECT_NEAR(static_cast<double>(n), 500.0, 2.0);
}

TEST(Supervisor, SpikesTripOnTheirChannel) {
  struct Case {
    sim::Channel c;
    double jump;
    const char* signal;
  };
  for (const Case& k : {Case{sim::Channel::kTheta, deg2rad(1.0), "theta"},
                        Case{sim::Channel::kActuator3, 1e-3, "actuator3"},
                        Case{sim::Channel::kPressure1, 0.6e5, "pressure1"}}) {
    Bench b;
    EXPECT_EQ(b.run(1.0), -1);
    const double t0 = b.t + 0.5 * kP;
    b.meas_hook = [=](Measurements& m, double t) {
      if (t > t0 && t < t0 + kP) sim::set_channel_value(&m, k.c, sim::channel_value(m, k.c) + k.jump);
    };
    b.run(0.01);
    EXPECT_EQ(b.sup.fault(), FaultCode::kSensorSpike) << k.signal;
    EXPECT_STREQ(b.rep.signal, k.signal);
    EXPECT_EQ(b.rep.detect_cycle, 1001u);
  }
}

TEST(Supervisor, StuckChannelsTripWhenTheirWitnessMoves) {
  for (sim::Channel c : {sim::Channel::kPhi, sim::Channel::kActuator1, sim::Channel::kPressure2,
                         sim::Channel::kTorqueX}) {
    Bench b;
    EXPECT_EQ(b.run(1.0), -1);
    double held = 0.0;
    bool have = false;
    b.meas_hook = [&](Measurements& m, double) {
      if (!have) {
        held = sim::channel_value(m, c);
        have = true;
      }
      sim::set_channel_value(&m, c, held);
    };
    b.run(3.0);
    EXPECT_EQ(b.sup.fault(), FaultCode::kSensorStuck) << sim::to_string(c);
    EXPECT_STREQ(b.rep.signal, sim::to_string(c));
    EXPECT_GT(b.rep.value, b.rep.limit);
  }
}

TEST(Supervisor, GoniometerDriftAgainstKinematicsTrips) {
  // theta drifts at 0.3 deg/s: the low-passed residual passes 1 deg well before the 2 deg disagreement.
  Bench b;
  const FaultCode got = trip(
      b,
      [](Bench& x) {
        const double t0 = x.t;
        x.meas_hook = [=](Measurements& m, double t) { m.angles_rad[0] += deg2rad(0.3) * std::max(0.0, t - t0); };
      },
      8.0);
  EXPECT_EQ(got, FaultCode::kSensorDrift);
  EXPECT_STREQ(b.rep.signal, "theta_drift");
  EXPECT_GT(b.rep.detect_t_s, 1.0 + 3.0);
  EXPECT_LT(b.rep.detect_t_s, 1.0 + 5.5);
}

TEST(Supervisor, GoniometerDisagreeingWithKinematicsTrips) {
  // phi departs from the FK of the transducers at 20 deg/s (below the spike rule): 2 deg after 0.1 s, too fast for
  // the drift filter; the disagreement rule trips 10 samples later.
  Bench b;
  const FaultCode got = trip(
      b,
      [](Bench& x) {
        const double t0 = x.t;
        x.meas_hook = [=](Measurements& m, double t) {
          m.angles_rad[1] += deg2rad(20.0) * std::min(0.2, std::max(0.0, t - t0));
        };
      },
      0.5);
  EXPECT_EQ(got, FaultCode::kFkDisagreement);
  EXPECT_STREQ(b.rep.signal, "phi_vs_fk");
  EXPECT_NEAR(b.rep.detect_t_s, 1.0 + 0.1 + 0.01, 0.01);
  // Transducers that fit no pose (one wire 5 mm off) make FK fail: the same rule.
  Bench f;
  EXPECT_EQ(trip(f,
                 [](Bench& x) {
                   const double t0 = x.t;
                   x.meas_hook = [=](Measurements& m, double t) {
                     m.actuator_m[0] += 5e-3 * std::min(1.0, std::max(0.0, t - t0) / 0.1);
                   };
                 },
                 0.5),
            FaultCode::kFkDisagreement);
}

TEST(Supervisor, CommunicationWatchdog) {
  // Up to 5 lost frames are ridden through (the last command is held); the 6th latches.
  {
    Bench b;
    EXPECT_EQ(b.run(1.0), -1);
    const Measurements frozen = b.meas;
    b.meas_hook = [&](Measurements& m, double) { m = frozen; };
    b.comm_ok = false;
    for (std::uint32_t k = 1; k <= 5; ++k) {
      b.lost_cycles = k;
      b.step();
      EXPECT_EQ(b.rep.state, SafetyState::kOk);
      EXPECT_TRUE(b.rep.held);
      EXPECT_FALSE(b.rep.fresh);
    }
    b.lost_cycles = 6;
    b.step();
    EXPECT_EQ(b.sup.fault(), FaultCode::kCommWatchdog);
  }
  {
    // The I/O layer's own count is enough.
    Bench b;
    EXPECT_EQ(trip(b, [](Bench& x) { x.lost_cycles = 6; }, 0.01), FaultCode::kCommWatchdog);
    EXPECT_STREQ(b.rep.signal, "lost_cycles");
  }
  {
    // Frames that stop advancing (same sequence and time) while comm_ok stays true are stale too.
    Bench b;
    EXPECT_EQ(b.run(1.0), -1);
    const Measurements frozen = b.meas;
    b.meas_hook = [&](Measurements& m, double) { m = frozen; };
    EXPECT_EQ(b.run(0.1), 6);
    EXPECT_EQ(b.sup.fault(), FaultCode::kCommWatchdog);
  }
  {
    // Late frames (older than 3 ms on the loop's clock) are held, then latch.
    Bench b;
    EXPECT_EQ(b.run(1.0), -1);
    b.t_loop_offset = 4e-3;
    EXPECT_EQ(b.run(0.1), 6);
    EXPECT_EQ(b.sup.fault(), FaultCode::kCommWatchdog);
  }
  {
    // One out-of-order frame is held and not used; the stream goes on without a fault.
    Bench b;
    EXPECT_EQ(b.run(1.0), -1);
    const Measurements old = b.meas;
    b.step();
    b.meas_hook = [&](Measurements& m, double) { m = old; };
    b.step();
    EXPECT_FALSE(b.rep.fresh);
    EXPECT_TRUE(b.rep.held);
    b.meas_hook = nullptr;
    EXPECT_EQ(b.run(1.0), -1);
  }
}

TEST(Supervisor, LoopStallsAndSustainedGrossOverrunsTrip) {
  {
    Bench b;  // 2x periods: fine
    EXPECT_EQ(trip(b, [](Bench& x) { x.dt = 2e-3; }, 1.0), FaultCode::kNone);
  }
  {
    Bench b;  // one 10x period: fine
    EXPECT_EQ(b.run(1.0), -1);
    b.dt = 10e-3;
    b.step();
    b.dt = kP;
    EXPECT_EQ(b.run(1.0), -1);
  }
  {
    Bench b;  // 10x periods, 3 in a row
    EXPECT_EQ(trip(b, [](Bench& x) { x.dt = 10e-3; }, 0.01), FaultCode::kLoopOverrun);
    EXPECT_EQ(b.rep.detect_cycle, 1003u);
  }
  {
    Bench b;  // one stall of 60 ms
    EXPECT_EQ(trip(b, [](Bench& x) { x.dt = 60e-3; }, 0.001), FaultCode::kLoopOverrun);
    EXPECT_EQ(b.rep.detect_cycle, 1001u);
  }
}

TEST(Supervisor, InteractionTorqueBudgetNeedsItsDuration) {
  {
    // 16 N m on the F/T sensor for 30 ms: below the 50 ms of the budget.
    Bench b;
    EXPECT_EQ(b.run(1.0), -1);
    const double t0 = b.t;
    b.meas_hook = [=](Measurements& m, double t) {
      if (t > t0 && t < t0 + 0.03) m.torque_nm[1] = 16.0;
    };
    EXPECT_EQ(b.run(0.5), -1);
  }
  {
    Bench b;
    EXPECT_EQ(trip(b, [](Bench& x) { set_after(x, sim::Channel::kTorqueY, 16.0); }, 0.2), FaultCode::kTorqueBudget);
    EXPECT_STREQ(b.rep.signal, "torque_y");
    EXPECT_NEAR(static_cast<double>(b.rep.detect_cycle), 1050.0, 1.0);
  }
  {
    Bench b;  // the controller's disturbance estimate
    EXPECT_EQ(trip(b, [](Bench& x) { x.ctrl_hook = [](control::ControlOutput& c, double) { c.tau_d_hat[0] = -16.0; }; },
                   0.3),
              FaultCode::kTorqueBudget);
    EXPECT_STREQ(b.rep.signal, "tau_d_hat_theta");
    EXPECT_NEAR(static_cast<double>(b.rep.detect_cycle), 1100.0, 1.0);
  }
}

TEST(Supervisor, TrackingErrorTripsAfterItsDuration) {
  Bench b;
  EXPECT_EQ(trip(b,
                 [](Bench& x) {
                   x.ref_hook = [&x](control::Reference& r, double t) { r.q[0] = x.motion(t)[0] + deg2rad(16.0); };
                 },
                 1.0),
            FaultCode::kTrackingError);
  EXPECT_NEAR(static_cast<double>(b.rep.detect_cycle), 1500.0, 1.0);
}

TEST(Supervisor, EstopTripsAtOnce) {
  Bench b;
  EXPECT_EQ(trip(b, [](Bench& x) { x.estop = true; }, 0.001), FaultCode::kEstop);
  EXPECT_EQ(b.rep.detect_cycle, 1001u);
}

// ---- what a fault does --------------------------------------------------------------------------------------------

TEST(Supervisor, RampDownIsLinearFromTheLastSafeVoltagesAndVentsWithin300ms) {
  Bench b;
  EXPECT_EQ(b.run(1.0), -1);
  const Vec3 last_safe = b.cmd.voltage_v;
  ASSERT_GT(last_safe.minCoeff(), 0.5);
  b.estop = true;
  // From the fault on, the controller asks for 4 V everywhere: it must never get through.
  b.ctrl_hook = [](control::ControlOutput& c, double) { c.command.voltage_v.setConstant(4.0); };
  int ramp_periods = 0;
  for (int k = 1; k <= 400; ++k) {
    b.step();
    if (b.rep.state == SafetyState::kRampDown) {
      ++ramp_periods;
      const double expected = 1.0 - k * kP / b.cfg.ramp_down_s;
      EXPECT_NEAR(b.rep.ramp_fraction, expected, 1e-9) << k;
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(b.cmd.voltage_v[i], expected * last_safe[i], 1e-9) << k;
      EXPECT_FALSE(b.cmd.vent);
    } else {
      ASSERT_EQ(b.rep.state, SafetyState::kVented) << k;
      EXPECT_TRUE(b.cmd.vent);
      EXPECT_EQ(b.cmd.voltage_v, Vec3::Zero());
      if (ramp_periods == k - 1) {
        EXPECT_LE(k * kP, 0.3 + 1e-12) << "vented within 300 ms";
        EXPECT_EQ(k, 250);
      }
    }
  }
  EXPECT_EQ(ramp_periods, 249);
  // The muscles followed the vent down.
  EXPECT_LT(b.p_true.maxCoeff(), 0.05e5);
}

TEST(Supervisor, RampEndsOnTimeEvenWhenTheMeasuredPeriodLies) {
  // dt reported 10x too small while the loop clock runs normally, then NaN: the ramp still ends after 250 periods.
  Bench b;
  EXPECT_EQ(b.run(1.0), -1);
  b.estop = true;
  b.dt = 1e-4;
  int n = 0;
  while (b.sup.state() != SafetyState::kVented && n < 1000) {
    b.step();
    ++n;
  }
  EXPECT_EQ(n, 250);
  Bench c;
  EXPECT_EQ(c.run(1.0), -1);
  c.dt = kNaN;
  n = 0;
  while (c.sup.state() != SafetyState::kVented && n < 1000) {
    c.step();
    ++n;
  }
  EXPECT_EQ(c.sup.fault(), FaultCode::kTiming);
  EXPECT_EQ(n, 250);
}

TEST(Supervisor, FaultLatchesUntilAcknowledgedAndOnlyOnceTheCauseIsGone) {
  Bench b;
  EXPECT_EQ(b.run(1.0), -1);
  b.estop = true;
  b.step();
  ASSERT_EQ(b.sup.state(), SafetyState::kRampDown);
  EXPECT_FALSE(b.sup.acknowledge()) << "not while ramping down";
  b.estop = false;  // the cause is gone at once, the fault stays
  b.run(0.5);
  EXPECT_EQ(b.sup.state(), SafetyState::kVented);
  EXPECT_EQ(b.sup.fault(), FaultCode::kEstop);
  EXPECT_STREQ(b.sup.fault_name(), "estop");
  b.run(2.0);
  EXPECT_EQ(b.sup.state(), SafetyState::kVented) << "latched: still vented 2 s later";
  // reset() re-initialises the filters but does not clear the fault.
  b.sup.reset(b.meas);
  b.step();
  EXPECT_EQ(b.sup.state(), SafetyState::kVented);
  // The e-stop pressed again: refused; released: refused for 100 periods, then accepted.
  b.estop = true;
  b.run(0.5);
  EXPECT_FALSE(b.sup.acknowledge());
  b.estop = false;
  b.run(0.05);
  EXPECT_FALSE(b.sup.acknowledge()) << "every rule must be quiet for 100 periods first";
  b.run(0.06);
  EXPECT_TRUE(b.sup.acknowledge());
  EXPECT_EQ(b.sup.state(), SafetyState::kOk);
  EXPECT_EQ(b.sup.fault(), FaultCode::kNone);
  EXPECT_STREQ(b.sup.fault_name(), "none");
  // Back in kOk, the controller's commands rise from 0 V at the rate limit.
  b.step();
  EXPECT_EQ(b.rep.state, SafetyState::kOk);
  EXPECT_FALSE(b.cmd.vent);
  EXPECT_NEAR(b.cmd.voltage_v.maxCoeff(), 100.0 * kP, 1e-9);
  EXPECT_TRUE(b.sup.acknowledge()) << "nothing to leave in kOk";
}

TEST(Supervisor, AcknowledgeRefusedWhileTheCausePersists) {
  // An angle beyond the limit (the platform stays there) keeps the rule active: acknowledge is refused.
  Bench b;
  b.motion = [](double) { return Vec2(deg2rad(33.0), 0.0); };
  b.ref_hook = [](control::Reference& r, double) {
    r.q = Vec2(deg2rad(30.0), 0.0);
    r.qd.setZero();
  };
  b.restart();
  b.run(1.0);
  ASSERT_EQ(b.sup.fault(), FaultCode::kAngleLimit);
  EXPECT_EQ(b.sup.state(), SafetyState::kVented);
  EXPECT_FALSE(b.sup.acknowledge());
  EXPECT_NE(b.rep.active & fault_bit(FaultCode::kAngleLimit), 0u);
  // Back inside: accepted after the quiet periods.
  b.motion = [](double) { return Vec2(deg2rad(30.0), 0.0); };
  b.run(0.2);
  EXPECT_TRUE(b.sup.acknowledge());
}

TEST(Supervisor, ControllerVentRequestIsPassed) {
  Bench b;
  EXPECT_EQ(b.run(0.5), -1);
  b.ctrl_hook = [](control::ControlOutput& c, double) { c.command.vent = true; };
  b.step();
  EXPECT_TRUE(b.cmd.vent);
  EXPECT_EQ(b.cmd.voltage_v, Vec3::Zero());
  EXPECT_EQ(b.rep.state, SafetyState::kOk);
}

TEST(Supervisor, CheckAllocatesNothing) {
  Bench b;
  EXPECT_EQ(b.run(0.5), -1);
  // Inputs prepared outside the scope: nominal, then a fault, the ramp, the vent, an acknowledge and kOk again.
  Supervisor& sup = b.sup;
  Measurements m = b.meas;
  control::Reference ref = b.ref;
  control::ControlOutput ctrl = b.ctrl;
  SupervisorReport rep;
  std::size_t allocations = 0;
  {
    test::AllocationScope scope;
    double t = b.t;
    for (int k = 0; k < 1000; ++k) {
      t += kP;
      m.t_s = t;
      ++m.sequence;
      m.angles_rad[0] += 1e-5 * ((k % 7) - 3);
      const bool estop = k >= 200 && k < 260;
      const SupervisorInput in{m, ref, ctrl, t, kP, estop, true, 0u};
      (void)sup.check(in, &rep);
      if (k == 700) (void)sup.acknowledge();
      if (k == 900) m.angles_rad[1] = kNaN;
    }
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_NE(sup.fault(), FaultCode::kNone) << "the run did go through a fault";
}

TEST(Supervisor, MissingMonitorsCanBeDeclared) {
  // A rig without pressure monitors and F/T sensor reads zeros there: with the monitors declared absent nothing
  // trips; declared present, the zero pressures do not follow the commands.
  SupervisorConfig c;
  c.pressure_monitors = false;
  c.ft_sensor = false;
  c.supply_min_pa = 0.0;
  Bench b(c);
  b.meas_hook = [](Measurements& m, double) {
    m.pressure_pa.setZero();
    m.torque_nm.setZero();
    m.supply_pa = 0.0;
  };
  b.restart();
  EXPECT_EQ(b.run(5.0), -1) << b.rep.rule << " " << b.rep.signal;
  Bench d;
  d.meas_hook = b.meas_hook;
  d.restart();
  d.run(1.0);
  EXPECT_NE(d.sup.fault(), FaultCode::kNone);
}
