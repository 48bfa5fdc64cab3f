// The supervisor's rule families one at a time (supervisor_rules.hpp): for each, a healthy input raises nothing,
// and breaking one thing on purpose trips that family's rule with the expected signal.
#include "softankle/runtime/supervisor_rules.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "softankle/model/kinematics.hpp"
#include "softankle/model/muscle.hpp"

using namespace softankle;
using namespace softankle::runtime;
using namespace softankle::runtime::detail;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A consistent frame of a healthy platform at pose q: transducers from the IK, 2 bar in every muscle, 7 bar supply.
Measurements healthy(const SupervisorConfig& cfg, const Vec2& q, double t, std::uint64_t seq = 1) {
  Measurements m;
  m.t_s = t;
  m.sequence = seq;
  m.angles_rad = q;
  m.actuator_m = model::home_lengths(cfg.robot.geometry) - model::wire_lengths(cfg.robot.geometry, q);
  m.pressure_pa = Vec3::Constant(2e5);
  m.torque_nm = Vec3(1.0, -1.0, 0.0);
  m.supply_pa = 7e5;
  return m;
}

AngleLimits limits_of(const SupervisorConfig& cfg) {
  AngleLimits l;
  l.lo = cfg.rom.lower() + Vec2::Constant(cfg.angle_margin_rad);
  l.hi = cfg.rom.upper() - Vec2::Constant(cfg.angle_margin_rad);
  return l;
}

void expect_trip(const RuleVerdict& v, FaultCode code, const std::string& signal) {
  EXPECT_EQ(v.first.code, code) << to_string(v.first.code);
  EXPECT_STREQ(to_string(v.first.code), to_string(code));
  EXPECT_EQ(std::string(v.first.signal), signal);
  EXPECT_NE(v.active & fault_bit(code), 0u);
}

struct Inputs {
  Measurements meas;
  control::Reference ref;
  control::ControlOutput ctrl;
  SupervisorInput in() const { return SupervisorInput{meas, ref, ctrl, meas.t_s, 1e-3, false, true, 0, true}; }
};

}  // namespace

TEST(SupervisorRules, SinkKeepsTheFirstTripAndTheLargestRatio) {
  RuleVerdict v;
  RuleSink s = v.sink();
  s.note(FaultCode::kAngleLimit, 0.5);
  s.note(FaultCode::kAngleLimit, 0.2);
  s.raise(FaultCode::kAngleLimit, "theta", 1.0, 0.5);
  s.raise(FaultCode::kVelocityLimit, "phi_rate", 2.0, 1.5);
  s.note(FaultCode::kSensorSpike, kNaN);
  expect_trip(v, FaultCode::kAngleLimit, "theta");
  EXPECT_NE(v.active & fault_bit(FaultCode::kVelocityLimit), 0u);
  EXPECT_DOUBLE_EQ(v.peak_ratio[static_cast<int>(FaultCode::kAngleLimit)], 0.5);
  EXPECT_DOUBLE_EQ(v.peak_ratio[static_cast<int>(FaultCode::kSensorSpike)], 1e300);
}

TEST(SupervisorRules, InputRulesPassAHealthyInputAndTripOnEachBrokenOne) {
  const SupervisorConfig cfg;
  Inputs x;
  x.meas = healthy(cfg, Vec2::Zero(), 1.0);
  {
    RuleVerdict v;
    RuleSink s = v.sink();
    const InputValidity ok = input_rules(x.in(), s);
    EXPECT_TRUE(v.quiet());
    EXPECT_TRUE(ok.measurement_finite && ok.reference_finite);
  }
  auto trip = [&](auto&& brk, FaultCode code, const char* signal) {
    Inputs y = x;
    SupervisorInput in = y.in();
    brk(y, in);
    RuleVerdict v;
    RuleSink s = v.sink();
    (void)input_rules(in, s);
    expect_trip(v, code, signal);
  };
  trip([](Inputs&, SupervisorInput& in) { in.estop = true; }, FaultCode::kEstop, "estop");
  trip([](Inputs&, SupervisorInput& in) { in.dt_s = 0.0; }, FaultCode::kTiming, "dt_s");
  trip([](Inputs&, SupervisorInput& in) { in.t_s = kNaN; }, FaultCode::kTiming, "t_s");
  trip([](Inputs& y, SupervisorInput&) { y.meas.pressure_pa[1] = kNaN; }, FaultCode::kNonFiniteMeasurement,
       "measurement");
  trip([](Inputs& y, SupervisorInput&) { y.ref.qd[0] = kNaN; }, FaultCode::kNonFiniteReference, "reference");
  trip([](Inputs& y, SupervisorInput&) { y.ctrl.tau_d_hat[1] = kNaN; }, FaultCode::kNonFiniteCommand,
       "controller_output");
  trip([](Inputs&, SupervisorInput& in) { in.record_ok = false; }, FaultCode::kRecordFailure, "record");
}

TEST(SupervisorRules, CommRulesRideThroughFiveStaleFramesAndTripOnTheSixth) {
  const SupervisorConfig cfg;
  RuleVerdict ok;
  RuleSink s = ok.sink();
  comm_rules(cfg, true, 0, 0, s);
  EXPECT_TRUE(ok.quiet());
  RuleVerdict five;
  RuleSink s5 = five.sink();
  comm_rules(cfg, false, 5, 0, s5);
  EXPECT_EQ(five.first.code, FaultCode::kNone);
  EXPECT_NE(five.active & fault_bit(FaultCode::kCommWatchdog), 0u);  // active: blocks acknowledge()
  RuleVerdict six;
  RuleSink s6 = six.sink();
  comm_rules(cfg, false, 6, 0, s6);
  expect_trip(six, FaultCode::kCommWatchdog, "stale_frames");
  RuleVerdict lost;
  RuleSink sl = lost.sink();
  comm_rules(cfg, true, 0, 6, sl);
  expect_trip(lost, FaultCode::kCommWatchdog, "lost_cycles");
}

TEST(SupervisorRules, OverrunRulesTripOnAStallOrOverrunsInARow) {
  const SupervisorConfig cfg;
  int count = 0;
  RuleVerdict ok;
  RuleSink s = ok.sink();
  overrun_rules(cfg, 2 * cfg.period_s, &count, s);
  EXPECT_TRUE(ok.quiet());
  RuleVerdict stall;
  RuleSink ss = stall.sink();
  overrun_rules(cfg, 1.2 * cfg.stall_s, &count, ss);
  expect_trip(stall, FaultCode::kLoopOverrun, "dt_s");
  count = 0;
  RuleVerdict gross;
  for (int k = 0; k < cfg.overrun_cycles; ++k) {
    RuleSink sg = gross.sink();
    EXPECT_EQ(gross.first.code, FaultCode::kNone) << k;
    overrun_rules(cfg, 10 * cfg.period_s, &count, sg);
  }
  expect_trip(gross, FaultCode::kLoopOverrun, "dt_s");
  EXPECT_DOUBLE_EQ(gross.first.limit, cfg.overrun_factor * cfg.period_s);
}

TEST(SupervisorRules, ReferenceRulesTripOutsideTheLimitsAndWhenTooFast) {
  const SupervisorConfig cfg;
  const AngleLimits lim = limits_of(cfg);
  control::Reference ref;
  RuleVerdict ok;
  RuleSink s = ok.sink();
  reference_rules(cfg, lim, ref, s);
  EXPECT_TRUE(ok.quiet());
  ref.q[1] = lim.hi[1] + 0.01;
  RuleVerdict out;
  RuleSink so = out.sink();
  reference_rules(cfg, lim, ref, so);
  expect_trip(out, FaultCode::kReferenceLimit, "phi_ref");
  ref = control::Reference{};
  ref.qd[0] = 1.1 * cfg.reference_speed_limit_rad_s;
  RuleVerdict fast;
  RuleSink sf = fast.sink();
  reference_rules(cfg, lim, ref, sf);
  expect_trip(fast, FaultCode::kReferenceLimit, "theta_ref_rate");
}

TEST(SupervisorRules, SpikeRulesTripOnAJumpBeyondNoiseAndMotion) {
  const SupervisorConfig cfg;
  const Measurements last = healthy(cfg, Vec2(0.1, 0.05), 1.0);
  Measurements m = healthy(cfg, Vec2(0.1005, 0.05), 1.001, 2);
  RuleVerdict ok;
  RuleSink s = ok.sink();
  spike_rules(cfg, m, last, 1e-3, s);
  EXPECT_TRUE(ok.quiet());
  m.actuator_m[2] += 3e-3;
  RuleVerdict spike;
  RuleSink ss = spike.sink();
  spike_rules(cfg, m, last, 1e-3, ss);
  expect_trip(spike, FaultCode::kSensorSpike, "actuator3");
}

TEST(SupervisorRules, StuckRulesNeedAWitnessThatMoved) {
  SupervisorConfig cfg;
  cfg.check_ft_stuck = true;
  const Vec3 home = model::home_lengths(cfg.robot.geometry);
  const Vec3 p_model = Vec3::Constant(2e5);
  const Measurements m = healthy(cfg, Vec2(0.1, 0.05), 1.0);
  double values[kStuckChannels], witness[kStuckChannels];
  stuck_channels(m, m.angles_rad, p_model, values, witness);
  StuckState st;
  restart_stuck(values, witness, m.angles_rad, &st);
  // Every reading bit-identical, the witnesses still: a still platform is not stuck.
  RuleVerdict still;
  for (int k = 0; k < 2 * cfg.stuck_min_cycles; ++k) {
    RuleSink s = still.sink();
    stuck_rules(cfg, values, witness, m.angles_rad, home, true, &st, s);
  }
  EXPECT_TRUE(still.quiet());
  // The pressure witness (the valve model) moves while pressure2 holds its value.
  StuckState pst = st;
  double moved[kStuckChannels];
  stuck_channels(m, m.angles_rad, Vec3(2e5, 2e5 + 2 * cfg.stuck_pressure_witness_pa, 2e5), values, moved);
  RuleVerdict stuck;
  RuleSink s = stuck.sink();
  stuck_rules(cfg, values, moved, m.angles_rad, home, true, &pst, s);
  expect_trip(stuck, FaultCode::kSensorStuck, "pressure2");
  // The transducers' witness, the IK of the goniometers, moves while their readings hold: a transducer is stuck
  // (the goniometers' own witness, FK, is not valid here).
  RuleVerdict ik;
  RuleSink si = ik.sink();
  stuck_rules(cfg, values, witness, m.angles_rad + Vec2(0.05, 0.0), home, false, &st, si);
  EXPECT_EQ(ik.first.code, FaultCode::kSensorStuck);
  EXPECT_EQ(std::string(ik.first.signal).rfind("actuator", 0), 0u) << ik.first.signal;
}

TEST(SupervisorRules, FkRulesTripOnDisagreementAfterTheirSamplesAndOnDrift) {
  const SupervisorConfig cfg;
  model::FkResult fk;
  fk.converged = true;
  fk.q = Vec2(0.1, 0.05);
  FkAgreement st;
  RuleVerdict ok;
  RuleSink s = ok.sink();
  fk_rules(cfg, fk, fk.q, 1e-3, &st, s);
  EXPECT_TRUE(ok.quiet());
  const Vec2 off = fk.q + Vec2(0.0, 1.5 * cfg.fk_disagreement_rad);
  RuleVerdict bad;
  for (int k = 0; k < cfg.fk_disagreement_cycles; ++k) {
    EXPECT_EQ(bad.first.code, FaultCode::kNone) << k;
    RuleSink sb = bad.sink();
    fk_rules(cfg, fk, off, 1e-3, &st, sb);
  }
  expect_trip(bad, FaultCode::kFkDisagreement, "phi_vs_fk");
  FkAgreement drifting;
  drifting.drift = Vec2(1.01 * cfg.drift_limit_rad, 0.0);
  RuleVerdict drift;
  RuleSink sd = drift.sink();
  fk_rules(cfg, fk, fk.q + drifting.drift, 1e-3, &drifting, sd);
  expect_trip(drift, FaultCode::kSensorDrift, "theta_drift");
  model::FkResult failed;
  failed.residual_m = 2 * cfg.fk_residual_limit_m;
  FkAgreement none;
  RuleVerdict fail;
  for (int k = 0; k < cfg.fk_disagreement_cycles; ++k) {
    RuleSink sf = fail.sink();
    fk_rules(cfg, failed, fk.q, 1e-3, &none, sf);
  }
  expect_trip(fail, FaultCode::kFkDisagreement, "fk_residual");
}

TEST(SupervisorRules, AngleRulesTripOnTheGoniometerAndOnTheFkAngle) {
  const SupervisorConfig cfg;
  const AngleLimits lim = limits_of(cfg);
  RuleVerdict ok;
  RuleSink s = ok.sink();
  angle_rules(lim, Vec2(0.1, 0.1), true, Vec2(0.1, 0.1), s);
  EXPECT_TRUE(ok.quiet());
  RuleVerdict gonio;
  RuleSink sg = gonio.sink();
  angle_rules(lim, Vec2(lim.hi[0] + 0.01, 0.0), true, Vec2::Zero(), sg);
  expect_trip(gonio, FaultCode::kAngleLimit, "theta");
  EXPECT_DOUBLE_EQ(gonio.first.limit, lim.hi[0]);
  RuleVerdict fk;
  RuleSink sf = fk.sink();
  angle_rules(lim, Vec2::Zero(), true, Vec2(0.0, lim.lo[1] - 0.01), sf);
  expect_trip(fk, FaultCode::kAngleLimit, "phi_fk");
  RuleVerdict no_fk;
  RuleSink sn = no_fk.sink();
  angle_rules(lim, Vec2::Zero(), false, Vec2(0.0, lim.lo[1] - 0.01), sn);  // FK failed: its angle is not used
  EXPECT_TRUE(no_fk.quiet());
}

TEST(SupervisorRules, VelocityRulesTripAboveTheLimitOverTheWindow) {
  const SupervisorConfig cfg;
  auto run = [&](double rate) {
    VelocityWindow w;
    w.restart(Vec2::Zero(), 0.0);
    RuleVerdict v;
    for (int k = 1; k <= 2 * cfg.velocity_window_cycles; ++k) {
      RuleSink s = v.sink();
      velocity_rules(cfg, Vec2(0.0, rate * k * 1e-3), k * 1e-3, &w, s);
    }
    return v;
  };
  EXPECT_TRUE(run(0.7 * cfg.velocity_limit_rad_s).quiet());
  expect_trip(run(1.2 * cfg.velocity_limit_rad_s), FaultCode::kVelocityLimit, "phi_rate");
}

TEST(SupervisorRules, MuscleRulesTripOnPressureForceSupplyAndTracking) {
  const SupervisorConfig cfg;
  const Measurements m = healthy(cfg, Vec2::Zero(), 1.0);
  const Vec3 p_model = m.pressure_pa;
  {
    MuscleState st;
    RuleVerdict ok;
    for (int k = 0; k < 100; ++k) {
      RuleSink s = ok.sink();
      muscle_rules(cfg, m, p_model, 1e-3, &st, s);
    }
    EXPECT_TRUE(ok.quiet());
  }
  auto persist = [&](const Measurements& bad, const Vec3& model, int cycles) {
    MuscleState st;
    RuleVerdict v;
    for (int k = 0; k < cycles; ++k) {
      RuleSink s = v.sink();
      muscle_rules(cfg, bad, model, 1e-3, &st, s);
    }
    return v;
  };
  Measurements high = m;
  high.pressure_pa[0] = cfg.pressure_measured_max_pa + 0.2e5;
  EXPECT_EQ(persist(high, high.pressure_pa, cfg.pressure_limit_cycles - 1).first.code, FaultCode::kNone);
  expect_trip(persist(high, high.pressure_pa, cfg.pressure_limit_cycles), FaultCode::kPressureLimit, "pressure1");
  Measurements low_supply = m;
  low_supply.supply_pa = 0.5 * cfg.supply_min_pa;
  expect_trip(persist(low_supply, p_model, cfg.supply_low_cycles), FaultCode::kSupplyLow, "supply");
  const Vec3 off_model = p_model + Vec3(0.0, 0.0, 2 * cfg.pressure_residual_limit_pa);
  expect_trip(persist(m, off_model, static_cast<int>(cfg.pressure_residual_time_s / 1e-3) + 1),
              FaultCode::kPressureTracking, "pressure3");
}

TEST(SupervisorRules, MuscleRulesTripOnTheForceAtTheMeasuredContraction) {
  SupervisorConfig cfg;
  cfg.force_measured_max_n = cfg.force_command_max_n = 100.0;  // 2 bar in a muscle gives far more
  cfg.pressure_measured_max_pa = cfg.pressure_command_max_pa;
  const Measurements m = healthy(cfg, Vec2::Zero(), 1.0);
  MuscleState st;
  RuleVerdict v;
  for (int k = 0; k < cfg.force_limit_cycles; ++k) {
    RuleSink s = v.sink();
    muscle_rules(cfg, m, m.pressure_pa, 1e-3, &st, s);
  }
  EXPECT_EQ(v.first.code, FaultCode::kForceLimit);
  EXPECT_EQ(std::string(v.first.signal).rfind("force", 0), 0u);
}

TEST(SupervisorRules, TheFramesMuscleLawIsTheModelsForceAndPressureBitForBit) {
  // The supervisor evaluates the nominal law once per frame and writes muscle_force and muscle_pressure on its
  // coefficients: every value, a clamped (negative) force and the no-pressure-dependence NaN included, must be the
  // model's own.
  model::MuscleParams m;
  const auto same = [](double got, double want) { return std::isnan(want) ? std::isnan(got) : got == want; };
  for (const double x : {-0.12, -0.05, 0.0, 0.02, 0.06, 0.09, 0.2, 1.0}) {  // far beyond the stroke too
    const Vec3 actuator(x, -0.5 * x, 0.25 * x);
    const MeasuredMuscleLaw law = measured_muscle_law(m, actuator);
    const Vec3 kappa = Vec3::Constant(m.home_contraction) + actuator / m.nominal_length_m;
    for (int i = 0; i < 3; ++i) {
      for (const double p : {-1e4, 0.0, 0.3e5, 2e5, 6e5, kNaN}) {
        EXPECT_TRUE(same(law_force(law, i, p), model::muscle_force(m, p, kappa[i]))) << x << " " << i << " " << p;
      }
      for (const double f : {0.0, 100.0, 400.0, 2000.0}) {
        EXPECT_TRUE(same(law_pressure(law, i, f), model::muscle_pressure(m, f, kappa[i]))) << x << " " << i << " " << f;
      }
    }
  }
}

TEST(SupervisorRules, TheDriftFilterFollowsAChangedFrameInterval) {
  // Its gain is kept while the interval stays the same; a frame that comes later must use its own interval's gain.
  const SupervisorConfig cfg;
  model::FkResult fk;
  fk.converged = true;
  const Vec2 off(0.5 * cfg.drift_limit_rad, 0.0);
  FkAgreement st;
  const double dts[] = {1e-3, 1e-3, 5e-3, 1e-3, 20e-3};
  double want = 0.0;
  for (const double dt : dts) {
    RuleVerdict v;
    RuleSink s = v.sink();
    fk_rules(cfg, fk, off, dt, &st, s);
    want += (1.0 - std::exp(-dt / cfg.drift_time_constant_s)) * (off[0] - want);
    EXPECT_EQ(st.drift[0], want) << dt;
  }
}

TEST(SupervisorRules, InteractionTorqueTripsAfterItsTime) {
  const SupervisorConfig cfg;
  double time_over = 0.0;
  RuleVerdict ok;
  RuleSink s = ok.sink();
  interaction_torque_rules(cfg, Vec3(5.0, -5.0, 0.0), 1e-3, &time_over, s);
  EXPECT_TRUE(ok.quiet());
  RuleVerdict v;
  const int n = static_cast<int>(cfg.interaction_torque_time_s / 1e-3) + 1;
  for (int k = 0; k < n; ++k) {
    RuleSink sv = v.sink();
    interaction_torque_rules(cfg, Vec3(1.0, -1.1 * cfg.interaction_torque_budget_nm, 0.0), 1e-3, &time_over, sv);
  }
  expect_trip(v, FaultCode::kTorqueBudget, "torque_y");
}

TEST(SupervisorRules, ControllerUseRulesTripOnTheObserverBudgetAndTheTrackingError) {
  const SupervisorConfig cfg;
  Inputs x;
  x.meas = healthy(cfg, Vec2::Zero(), 1.0);
  const InputValidity valid{true, true};
  {
    ControllerUseState st;
    RuleVerdict ok;
    RuleSink s = ok.sink();
    controller_use_rules(cfg, x.in(), 1e-3, true, valid, &st, s);
    EXPECT_TRUE(ok.quiet());
  }
  auto persist = [&](const Inputs& y, double seconds) {
    ControllerUseState st;
    RuleVerdict v;
    for (int k = 0; k <= static_cast<int>(seconds / 1e-3); ++k) {
      RuleSink s = v.sink();
      controller_use_rules(cfg, y.in(), 1e-3, true, valid, &st, s);
    }
    return v;
  };
  Inputs td = x;
  td.ctrl.tau_d_hat[1] = 1.1 * cfg.disturbance_budget_nm;
  expect_trip(persist(td, cfg.disturbance_time_s), FaultCode::kTorqueBudget, "tau_d_hat_phi");
  Inputs err = x;
  err.ref.q[0] = 1.1 * cfg.tracking_error_limit_rad;
  expect_trip(persist(err, cfg.tracking_error_time_s), FaultCode::kTrackingError, "theta_error");
}

TEST(SupervisorRules, CommandRateTripsOnPersistentClippingOnly) {
  const SupervisorConfig cfg;
  const Vec3 last = Vec3::Zero();
  double clip_time = 0.0;
  RuleVerdict some;
  for (int k = 0; k < 2000; ++k) {  // clipped every other period: the leaky time does not grow
    RuleSink s = some.sink();
    command_rate_rules(cfg, k % 2 == 0, 1e-3, Vec3(0.0, 3.0, 0.0), last, &clip_time, s);
  }
  EXPECT_EQ(some.first.code, FaultCode::kNone);
  clip_time = 0.0;
  RuleVerdict v;
  for (int k = 0; k <= static_cast<int>(cfg.rate_clip_fault_time_s / 1e-3); ++k) {
    RuleSink s = v.sink();
    command_rate_rules(cfg, true, 1e-3, Vec3(0.5, 3.0, -1.0), last, &clip_time, s);
  }
  expect_trip(v, FaultCode::kCommandRate, "voltage2");
}
