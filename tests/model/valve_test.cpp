#include "softankle/model/valve.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "support/alloc_counter.hpp"

namespace softankle::model {
namespace {

// ---- voltage <-> pressure ----------------------------------------------------------------------------------

TEST(ValveMap, EndPointsAndMidPoint) {
  const ValveParams v;
  EXPECT_DOUBLE_EQ(valve_pressure_from_voltage(v, 0.0), 5e3);
  EXPECT_DOUBLE_EQ(valve_pressure_from_voltage(v, 5.0), 9e5);
  EXPECT_NEAR(valve_pressure_from_voltage(v, 2.5), 452.5e3, 1e-6);
  EXPECT_NEAR(valve_voltage_from_pressure(v, 452.5e3), 2.5, 1e-12);
}

TEST(ValveMap, RoundTrip) {
  const ValveParams v;
  for (double u = 0.0; u <= 5.0; u += 0.05) {
    EXPECT_NEAR(valve_voltage_from_pressure(v, valve_pressure_from_voltage(v, u)), u, 1e-12);
  }
  for (double p = 5e3; p <= 9e5; p += 5e3) {
    EXPECT_NEAR(valve_pressure_from_voltage(v, valve_voltage_from_pressure(v, p)), p, 1e-6);
  }
}

TEST(ValveMap, Clamps) {
  const ValveParams v;
  EXPECT_DOUBLE_EQ(valve_pressure_from_voltage(v, -2.0), 5e3);
  EXPECT_DOUBLE_EQ(valve_pressure_from_voltage(v, 12.0), 9e5);
  EXPECT_DOUBLE_EQ(valve_voltage_from_pressure(v, 0.0), 0.0);
  EXPECT_DOUBLE_EQ(valve_voltage_from_pressure(v, 2e6), 5.0);
  EXPECT_TRUE(std::isnan(valve_voltage_from_pressure(v, std::nan(""))));
  EXPECT_TRUE(std::isnan(valve_pressure_from_voltage(v, std::nan(""))));
}

// ---- time constant and dead time ---------------------------------------------------------------------------

TEST(ValveTable, ExactAtTablePoints) {
  const ValveParams v;
  for (std::size_t i = 0; i < v.table_pressure_pa.size(); ++i) {
    EXPECT_DOUBLE_EQ(valve_time_constant(v, v.table_pressure_pa[i]), v.time_constant_s[i]);
    EXPECT_DOUBLE_EQ(valve_dead_time(v, v.table_pressure_pa[i]), v.dead_time_s[i]);
  }
}

TEST(ValveTable, LinearBetweenPointsAndHeldAtTheEnds) {
  const ValveParams v;
  EXPECT_NEAR(valve_time_constant(v, 2.5e5), 0.5 * (0.045 + 0.060), 1e-15);
  EXPECT_NEAR(valve_time_constant(v, 4.25e5), 0.066 + 0.25 * (0.094 - 0.066), 1e-15);
  EXPECT_NEAR(valve_dead_time(v, 4.5e5), 0.5 * (0.030 + 0.023), 1e-15);
  EXPECT_DOUBLE_EQ(valve_time_constant(v, 0.0), 0.043);
  EXPECT_DOUBLE_EQ(valve_time_constant(v, 9e5), 0.131);
  EXPECT_DOUBLE_EQ(valve_dead_time(v, 2e4), 0.038);
  EXPECT_DOUBLE_EQ(valve_dead_time(v, 8e5), 0.023);
}

TEST(ValveTable, ScaleMultipliesTimeConstantsOnly) {
  ValveParams v;
  v.time_constant_scale = 1.25;
  EXPECT_NEAR(valve_time_constant(v, 3e5), 1.25 * 0.060, 1e-15);
  EXPECT_NEAR(valve_time_constant(v, 2.5e5), 1.25 * 0.0525, 1e-15);
  EXPECT_DOUBLE_EQ(valve_dead_time(v, 3e5), 0.032);
}

// ---- target and rate ---------------------------------------------------------------------------------------

TEST(ValveTarget, ClampedToSupplyAndMuscleRelief) {
  const ValveParams v;  // supply 7 bar, relief 6 bar
  EXPECT_DOUBLE_EQ(valve_target_pressure(v, 4e5, 7e5), 4e5);
  EXPECT_DOUBLE_EQ(valve_target_pressure(v, 8e5, 7e5), 6e5);  // relief first
  EXPECT_DOUBLE_EQ(valve_target_pressure(v, 8e5, 3e5), 3e5);  // weak supply
  EXPECT_DOUBLE_EQ(valve_target_pressure(v, 5e5, 0.0), 0.0);  // supply lost
  EXPECT_DOUBLE_EQ(valve_target_pressure(v, -1e5, 7e5), 0.0);
  EXPECT_DOUBLE_EQ(valve_target_pressure(v, std::nan(""), 7e5), 0.0);
  EXPECT_DOUBLE_EQ(valve_target_pressure(v, 4e5, std::nan("")), 0.0);
  EXPECT_DOUBLE_EQ(valve_target_pressure(v, 4e5, -2e5), 0.0);
}

TEST(ValveRate, FirstOrderTowardTheTarget) {
  const ValveParams v;
  EXPECT_NEAR(valve_pressure_rate(v, 3e5, 4e5), 1e5 / 0.060, 1e-6);
  EXPECT_NEAR(valve_pressure_rate(v, 3e5, 2e5), -1e5 / 0.060, 1e-6);
  EXPECT_EQ(valve_pressure_rate(v, 3e5, 3e5), 0.0);
}

// ---- delay line --------------------------------------------------------------------------------------------

TEST(ValveDelayLine, ExactForIntegerDelays) {
  DelayLine d;
  d.reset(-1.0);
  for (int i = 0; i < 100; ++i) d.push(static_cast<double>(i));
  for (int k = 0; k < 100; ++k) EXPECT_DOUBLE_EQ(d.delayed(k), 99.0 - k);
  EXPECT_DOUBLE_EQ(d.delayed(100), -1.0);  // the reset value
}

TEST(ValveDelayLine, InterpolatesFractionalDelays) {
  DelayLine d;
  d.reset(0.0);
  for (int i = 0; i < 50; ++i) d.push(0.5 * i * i);  // a curve, so that interpolation is visible
  // between samples 49 - 3 = 46 and 45: values 1058 and 1012.5
  EXPECT_NEAR(d.delayed(3.25), 0.75 * 1058.0 + 0.25 * 1012.5, 1e-12);
  EXPECT_NEAR(d.delayed(0.5), 0.5 * (0.5 * 49 * 49 + 0.5 * 48 * 48), 1e-12);
}

TEST(ValveDelayLine, ClampedToItsHistoryAndWrapsAround) {
  DelayLine d;
  d.reset(7.0);
  for (int i = 0; i < 1000; ++i) d.push(static_cast<double>(i));  // wraps the ring several times
  EXPECT_DOUBLE_EQ(d.delayed(0.0), 999.0);
  EXPECT_DOUBLE_EQ(d.delayed(-5.0), 999.0);
  EXPECT_DOUBLE_EQ(d.delayed(std::nan("")), 999.0);
  const double oldest = 999.0 - static_cast<double>(DelayLine::kCapacity - 1);
  EXPECT_DOUBLE_EQ(d.delayed(static_cast<double>(DelayLine::kCapacity - 1)), oldest);
  EXPECT_DOUBLE_EQ(d.delayed(1e6), oldest);
  EXPECT_DOUBLE_EQ(d.delayed(200.5), 999.0 - 200.5);
}

TEST(ValveDelayLine, AllocationFree) {
  DelayLine* d = nullptr;
  DelayLine local;
  d = &local;
  double sum = 0.0;
  test::AllocationScope scope;
  d->reset(1.0);
  for (int i = 0; i < 1000; ++i) {
    d->push(0.001 * i);
    sum += d->delayed(32.4);
  }
  const ValveParams v;
  sum += valve_pressure_rate(v, 2e5, valve_target_pressure(v, 3e5, 7e5)) + valve_dead_time(v, 2e5) +
         valve_accuracy_error(v, 3e5, 0.001, 1) + valve_voltage_from_pressure(v, 2e5);
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_TRUE(std::isfinite(sum));
}

// ---- step response: first order plus dead time --------------------------------------------------------------

struct StepRun {
  std::vector<double> t;  ///< [s], every substep
  std::vector<double> p;  ///< [Pa]
};

// The valve alone, as the plant runs it: a 1 kHz command pushed into the delay line, the target held over each
// control period (zero-order hold), and the pressure integrated by RK4 in `sub` substeps of each period.
StepRun simulate_step(const ValveParams& v, double p0, double command, double supply, double duration,
                      int sub = 10) {
  constexpr double kDt = 1e-3;
  DelayLine line;
  line.reset(p0);
  double p = p0;
  StepRun run;
  run.t.push_back(0.0);
  run.p.push_back(p);
  const int ticks = static_cast<int>(std::lround(duration / kDt));
  const double h = kDt / sub;
  for (int k = 0; k < ticks; ++k) {
    line.push(command);  // the command at t = k dt
    const double target = valve_target_pressure(v, line.delayed(valve_dead_time(v, p) / kDt), supply);
    for (int s = 0; s < sub; ++s) {
      const double k1 = valve_pressure_rate(v, p, target);
      const double k2 = valve_pressure_rate(v, p + 0.5 * h * k1, target);
      const double k3 = valve_pressure_rate(v, p + 0.5 * h * k2, target);
      const double k4 = valve_pressure_rate(v, p + h * k3, target);
      p += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      run.t.push_back(k * kDt + (s + 1) * h);
      run.p.push_back(p);
    }
  }
  return run;
}

// First time the response crosses `level` (linear interpolation between samples); NaN if it never does.
double crossing_time(const StepRun& r, double level) {
  for (std::size_t i = 1; i < r.p.size(); ++i) {
    if ((r.p[i - 1] - level) * (r.p[i] - level) <= 0.0 && r.p[i] != r.p[i - 1]) {
      return r.t[i - 1] + (level - r.p[i - 1]) / (r.p[i] - r.p[i - 1]) * (r.t[i] - r.t[i - 1]);
    }
  }
  return std::nan("");
}

// Exact time for the lag dp/dt = (T - p) / tau(p) to go from p0 to p1: integral of tau(s) / (T - s) ds.
double exact_rise_time(const ValveParams& v, double p0, double p1, double target) {
  constexpr int kN = 200000;
  const double ds = (p1 - p0) / kN;
  double t = 0.0;
  for (int i = 0; i < kN; ++i) {
    const double s = p0 + (i + 0.5) * ds;
    t += valve_time_constant(v, s) / (target - s) * ds;
  }
  return t;
}

TEST(ValveStepResponse, SmallStepShowsDeadTimeAndTimeConstant) {
  const ValveParams v;
  const double p0 = 3e5, p1 = 3.1e5;  // around one table point: tau ~ 60 ms, dead time 32 ms
  const StepRun r = simulate_step(v, p0, p1, v.supply_pressure_pa, 0.5);
  const double dead = valve_dead_time(v, p0);
  ASSERT_DOUBLE_EQ(dead, 0.032);
  // Nothing moves during the dead time, and it moves right after.
  for (std::size_t i = 0; i < r.t.size() && r.t[i] <= dead - 1e-9; ++i) EXPECT_EQ(r.p[i], p0) << r.t[i];
  EXPECT_GT(crossing_time(r, p0 + 1.0), dead - 1e-9);
  EXPECT_LT(crossing_time(r, p0 + 1.0), dead + 1e-3);
  // 63.2 % at dead time + time constant.
  const double t63 = crossing_time(r, p0 + (1.0 - std::exp(-1.0)) * (p1 - p0));
  EXPECT_NEAR(t63, dead + valve_time_constant(v, p0), 1.5e-3);
  EXPECT_NEAR(t63, dead + exact_rise_time(v, p0, p0 + (1.0 - std::exp(-1.0)) * (p1 - p0), p1), 2e-5);
  // Settles without overshoot.
  for (const double p : r.p) EXPECT_LE(p, p1 + 1e-6);
  EXPECT_NEAR(r.p.back(), p1, 1e-3 * (p1 - p0));
}

TEST(ValveStepResponse, LargeStepMatchesTheExactSolution) {
  const ValveParams v;
  const double p0 = 1e5, p1 = 5e5;  // tau grows from 43 to 94 ms on the way
  const StepRun r = simulate_step(v, p0, p1, v.supply_pressure_pa, 1.0);
  const double dead = valve_dead_time(v, p0);
  for (double frac : {0.1, 0.5, 1.0 - std::exp(-1.0), 0.9}) {
    const double level = p0 + frac * (p1 - p0);
    EXPECT_NEAR(crossing_time(r, level), dead + exact_rise_time(v, p0, level, p1), 5e-5) << frac;
  }
  // The pressure dependence shows: slower than a lag with the start's time constant.
  const double t63 = crossing_time(r, p0 + (1.0 - std::exp(-1.0)) * (p1 - p0));
  EXPECT_GT(t63, dead + valve_time_constant(v, p0) + 5e-3);
}

TEST(ValveStepResponse, TimeConstantScaleStretchesTheRiseNotTheDelay) {
  ValveParams slow;
  slow.time_constant_scale = 1.25;
  const ValveParams nominal;
  const double p0 = 3e5, p1 = 3.1e5, level = p0 + (1.0 - std::exp(-1.0)) * (p1 - p0);
  const double t_nom = crossing_time(simulate_step(nominal, p0, p1, 7e5, 0.4), level);
  const double t_slow = crossing_time(simulate_step(slow, p0, p1, 7e5, 0.4), level);
  const double dead = 0.032;
  EXPECT_NEAR((t_slow - dead) / (t_nom - dead), 1.25, 1e-3);
}

TEST(ValveStepResponse, SupplyLimitsThePressure) {
  const ValveParams v;
  const StepRun weak = simulate_step(v, 1e5, 6e5, 3e5, 1.5);
  for (const double p : weak.p) EXPECT_LE(p, 3e5 + 1e-6);
  EXPECT_NEAR(weak.p.back(), 3e5, 10.0);
  // Supply lost: the muscle vents toward 0 instead of holding its pressure.
  const StepRun lost = simulate_step(v, 4e5, 4e5, 0.0, 1.5);
  EXPECT_LT(lost.p.back(), 1e3);
  EXPECT_GE(lost.p.back(), 0.0);
}

// ---- catalogue accuracy ------------------------------------------------------------------------------------

TEST(ValveAccuracy, LinearityIsABowThatVanishesAtTheEnds) {
  const ValveParams v;
  const double fs = valve_full_scale(v);
  EXPECT_DOUBLE_EQ(fs, 9e5);
  EXPECT_NEAR(valve_accuracy_error(v, 0.0, 0.0, 0), 0.0, 1e-9);
  EXPECT_NEAR(valve_accuracy_error(v, fs, 0.0, 0), fs, 1e-6);
  EXPECT_NEAR(valve_accuracy_error(v, 0.5 * fs, 0.0, 0) - 0.5 * fs, v.linearity_fs * fs, 1e-6);
}

TEST(ValveAccuracy, ErrorsStayInsideTheCatalogueBounds) {
  const ValveParams v;
  const double fs = valve_full_scale(v);
  const double bound = (v.linearity_fs + v.repeatability_fs + 0.5 * v.hysteresis_fs) * fs;
  double worst = 0.0;
  for (double p = 5e4; p <= 9e5; p += 1e4) {
    for (double r : {-0.02, -0.005, 0.0, 0.003, 0.02}) {
      for (int dir : {-1, 0, 1}) {
        const double err = valve_accuracy_error(v, p, r, dir) - p;
        EXPECT_LE(std::abs(err), bound + 1e-6);
        worst = std::max(worst, std::abs(err));
      }
    }
  }
  EXPECT_GT(worst, 0.9 * bound);  // and the bound is reached, not just respected
}

TEST(ValveAccuracy, RepeatabilityIsTheGivenOffsetClampedToTheCatalogue) {
  const ValveParams v;
  const double fs = valve_full_scale(v);
  const double p = 3e5;
  const double base = valve_accuracy_error(v, p, 0.0, 0);
  EXPECT_NEAR(valve_accuracy_error(v, p, 0.002, 0) - base, 0.002 * fs, 1e-6);
  EXPECT_NEAR(valve_accuracy_error(v, p, 0.5, 0) - base, v.repeatability_fs * fs, 1e-6);
  EXPECT_NEAR(valve_accuracy_error(v, p, -0.5, 0) - base, -v.repeatability_fs * fs, 1e-6);
}

TEST(ValveAccuracy, HysteresisBandDependsOnDirection) {
  const ValveParams v;
  const double fs = valve_full_scale(v);
  for (double p = 1e5; p <= 6e5; p += 1e5) {
    const double up = valve_accuracy_error(v, p, 0.001, +1);
    const double down = valve_accuracy_error(v, p, 0.001, -1);
    const double none = valve_accuracy_error(v, p, 0.001, 0);
    EXPECT_LT(up, none);  // a rising command lags below
    EXPECT_GT(down, none);
    EXPECT_NEAR(down - up, v.hysteresis_fs * fs, 1e-6);
  }
  EXPECT_GE(valve_accuracy_error(v, 0.0, -0.005, +1), 0.0);  // never below vacuum gauge zero
}

// The regulator's hysteresis as the plant runs it: a play of the band's width on the command.
TEST(ValveAccuracy, AMonotonicCommandRunsTheMajorLoop) {
  const ValveParams v;
  const double fs = valve_full_scale(v);
  const double band = v.hysteresis_fs * fs;
  double play = 1e5;
  // Rising from 1 bar: once the command is half a band above where the play started, the regulated pressure is
  // valve_accuracy_error's rising branch, and falling from the top its falling branch.
  for (double p = 1e5; p <= 6e5; p += 1e3) {
    const double out = valve_regulated_command(v, p, 0.001, &play);
    if (p >= 1e5 + 0.5 * band) {
      EXPECT_NEAR(out, valve_accuracy_error(v, p, 0.001, +1), 1e-6) << p;
    }
  }
  for (double p = 6e5; p >= 1e5; p -= 1e3) {
    const double out = valve_regulated_command(v, p, 0.001, &play);
    if (p <= 6e5 - band) {
      EXPECT_NEAR(out, valve_accuracy_error(v, p, 0.001, -1), 1e-6) << p;
    }
  }
}

TEST(ValveAccuracy, ACommandThatTurnsBackWithinTheBandMovesNothing) {
  const ValveParams v;
  const double fs = valve_full_scale(v);
  const double band = v.hysteresis_fs * fs;
  double play = 2e5;
  for (double p = 2e5; p <= 3e5; p += 1e3) valve_regulated_command(v, p, 0.0, &play);  // rising to 3 bar
  const double held = valve_regulated_command(v, 3e5, 0.0, &play);
  // A reversal by less than the band (and back): the play does not move; what changes is the bow at the command
  // only (its slope is linearity_fs pi, under 0.03 of the command's step).
  for (double dp : {-0.2 * band, -0.6 * band, -0.9 * band, -0.3 * band, 0.0}) {
    const double out = valve_regulated_command(v, 3e5 + dp, 0.0, &play);
    EXPECT_NEAR(out, held, 0.03 * std::abs(dp) + 1e-6) << dp;
  }
  // Beyond the band the pressure follows the falling branch.
  const double below = valve_regulated_command(v, 3e5 - 1.5 * band, 0.0, &play);
  EXPECT_NEAR(below, valve_accuracy_error(v, 3e5 - 1.5 * band, 0.0, -1), 1e-6);
  EXPECT_LT(below, held - 0.4 * band);
}

TEST(ValveAccuracy, AConstantCommandHoldsTheSideItCameFromAndNeverDrifts) {
  // The defect this replaces took the direction from the command against the last pressure after its errors, so a
  // constant command took the direction of its own error and, near half the band, chattered from one period to
  // the next. Held for 5000 periods from either side, the regulated pressure is one value, and the two sides
  // differ by the band.
  const ValveParams v;
  const double fs = valve_full_scale(v);
  for (double offset : {-0.004, -0.0025, 0.0, 0.0025, 0.004}) {
    double from_below = 1e5, from_above = 5e5;
    valve_regulated_command(v, 1e5, offset, &from_below);
    valve_regulated_command(v, 5e5, offset, &from_above);
    const double lo = valve_regulated_command(v, 3e5, offset, &from_below);
    const double hi = valve_regulated_command(v, 3e5, offset, &from_above);
    for (int k = 0; k < 5000; ++k) {
      ASSERT_EQ(valve_regulated_command(v, 3e5, offset, &from_below), lo) << offset << " period " << k;
      ASSERT_EQ(valve_regulated_command(v, 3e5, offset, &from_above), hi) << offset << " period " << k;
    }
    EXPECT_NEAR(hi - lo, v.hysteresis_fs * fs, 1e-6) << offset;
  }
}

TEST(ValveAccuracy, ANanCommandLeavesThePlayWhereItWas) {
  const ValveParams v;
  double play = 2.5e5;
  EXPECT_TRUE(std::isnan(valve_regulated_command(v, std::numeric_limits<double>::quiet_NaN(), 0.0, &play)));
  EXPECT_EQ(play, 2.5e5);
  // A play given as NaN starts at the command (no band error on the first call).
  play = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NEAR(valve_regulated_command(v, 2e5, 0.0, &play), valve_accuracy_error(v, 2e5, 0.0, 0), 1e-6);
  EXPECT_EQ(play, 2e5);
}

}  // namespace
}  // namespace softankle::model
