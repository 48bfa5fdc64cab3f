// The experiment metrics against signals whose answers are computed by hand.
#include "softankle/experiment/metrics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "softankle/core/types.hpp"

using namespace softankle;
using namespace softankle::experiment;

namespace {
std::vector<double> times(double t0, double t1, double dt) {
  std::vector<double> t;
  const auto n = static_cast<std::size_t>(std::llround((t1 - t0) / dt));
  for (std::size_t k = 0; k <= n; ++k) t.push_back(t0 + static_cast<double>(k) * dt);
  return t;
}
}  // namespace

TEST(ExperimentMetrics, ErrorStatsByHand) {
  const std::vector<double> e{3.0, -4.0, 0.0, 1.0};
  const ErrorStats s = error_stats(e);
  EXPECT_DOUBLE_EQ(s.me, 4.0);
  EXPECT_DOUBLE_EQ(s.ae, 2.0);                  // (3 + 4 + 0 + 1) / 4
  EXPECT_DOUBLE_EQ(s.rmsd, std::sqrt(26.0 / 4.0));  // (9 + 16 + 0 + 1) / 4
  const ErrorStats empty = error_stats({});
  EXPECT_EQ(empty.me, 0.0);
  EXPECT_EQ(empty.rmsd, 0.0);
}

TEST(ExperimentMetrics, TrackingMetricsUseTheWindowAndTheUnits) {
  std::vector<runtime::LogRecord> rows(4);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    rows[k].t_s = static_cast<double>(k);
    const double kk = static_cast<double>(k);
    rows[k].q_d = {0.0, 0.0};
    rows[k].q = {deg2rad(1.0) * kk, -deg2rad(2.0) * kk};  // 0, 1, 2, 3 deg (theta)
    rows[k].x_d = {0.01, 0.0, 0.0};
    rows[k].x = {0.01 + 0.001 * kk, 0.0, -0.002};
  }
  const TrackingMetrics m = tracking_metrics(rows, 1.0, 3.0);  // rows 1 and 2 only
  EXPECT_EQ(m.samples, 2u);
  EXPECT_NEAR(m.angle_me_deg[0], 2.0, 1e-12);
  EXPECT_NEAR(m.angle_ae_deg[0], 1.5, 1e-12);
  EXPECT_NEAR(m.angle_me_deg[1], 4.0, 1e-12);
  EXPECT_NEAR(m.angle_rmsd_deg[1], std::sqrt((4.0 + 16.0) / 2.0), 1e-12);
  EXPECT_NEAR(m.actuator_me_mm[0], 2.0, 1e-9);
  EXPECT_NEAR(m.actuator_ae_mm[0], 1.5, 1e-9);
  EXPECT_NEAR(m.actuator_ae_mm[2], 2.0, 1e-9);
  EXPECT_EQ(m.actuator_me_mm[1], 0.0);
}

TEST(ExperimentMetrics, TheSinkOnTheFlyGivesTheSameFiguresAndLeavesOutWhatTheControllerDidNotDrive) {
  std::vector<runtime::LogRecord> rows(2000);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const double t = 1e-3 * static_cast<double>(k);
    rows[k].t_s = t;
    rows[k].q_d = {0.1 * std::sin(t), 0.1 * std::cos(t)};
    rows[k].q = {0.1 * std::sin(t - 0.01), 0.1 * std::cos(t - 0.02)};
    rows[k].x_d = {0.01 * std::sin(3 * t), 0.0, 0.002};
    rows[k].x = {0.01 * std::sin(3 * t - 0.05), 0.0001, 0.002};
  }
  // Cycles the controller did not drive: a ramp-down and the stop, with errors that would dominate.
  for (std::size_t k = 1500; k < 1700; ++k) {
    rows[k].safety_state = 1;
    rows[k].q[0] = 1.0;
  }
  for (std::size_t k = 1900; k < 2000; ++k) {
    rows[k].loop_flags = runtime::kLoopFlagStopping;
    rows[k].x[0] = 1.0;
  }
  TrackingMetricsSink sink(0.2, 2.5);
  for (const auto& r : rows) sink.record(r);
  const TrackingMetrics a = sink.metrics();
  const TrackingMetrics b = tracking_metrics(rows, 0.2, 2.5);
  EXPECT_EQ(a.samples, 1300u + 200u) << "0.2-1.5 s and 1.7-1.9 s";
  EXPECT_EQ(b.samples, a.samples);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(a.actuator_me_mm[i], b.actuator_me_mm[i]);
    EXPECT_EQ(a.actuator_ae_mm[i], b.actuator_ae_mm[i]);
    EXPECT_EQ(a.actuator_rmsd_mm[i], b.actuator_rmsd_mm[i]);
  }
  EXPECT_LT(a.angle_me_deg[0], 1.0) << "the ramp-down's 1 rad error is not the controller's";
  EXPECT_LT(a.actuator_me_mm[0], 1.0) << "nor is the stop's";
  EXPECT_EQ(runtime::controlled_rows(rows).size(), 1500u) << "the rows before the first intervention";
}

TEST(ExperimentMetrics, DesiredRangeOfThePapersSineIsTwentyDegrees) {
  std::vector<runtime::LogRecord> rows;
  for (double t : times(0.0, 12.0, 0.001)) {
    runtime::LogRecord r;
    r.t_s = t;
    r.q_d = {deg2rad(10.0 * std::sin(2 * kPi * 0.1 * t)), deg2rad(10.0 * std::cos(2 * kPi * 0.1 * t))};
    rows.push_back(r);
  }
  const auto range = desired_range_deg(rows, 2.0, 12.0);
  EXPECT_NEAR(range[0], 20.0, 1e-4);
  EXPECT_NEAR(range[1], 20.0, 1e-4);
  EXPECT_EQ(peak_to_peak(std::vector<double>{2.0, -1.0, 5.0}), 6.0);
}

TEST(ExperimentMetrics, PercentMetricsFollowTable7sDefinition) {
  // The paper's published BS-SMC rows: Table 2 (no subject) and two rows of Table 5 (with subjects).
  TrackingMetrics none;
  none.angle_me_deg = {1.48, 1.41};
  none.angle_ae_deg = {0.44, 0.44};
  none.angle_rmsd_deg = {0.5, 0.6};
  const std::array<double, 2> r20{20.0, 20.0};
  const auto p0 = percent_metrics(std::span<const TrackingMetrics>(&none, 1), std::span(&r20, 1));
  EXPECT_NEAR(p0.me_pct, 7.40, 1e-12);  // 1.48 / 20
  EXPECT_NEAR(p0.ae_pct, 2.20, 1e-12);
  EXPECT_NEAR(p0.rmsd_deg, 0.6, 1e-12);
  EXPECT_NEAR(p0.mean_me_pct, (7.40 + 7.05) / 2.0, 1e-12);
  EXPECT_EQ(p0.terms, 2u);

  std::vector<TrackingMetrics> subj(2);
  subj[0].angle_me_deg = {2.04, 2.50};
  subj[0].angle_ae_deg = {0.54, 0.75};
  subj[1].angle_me_deg = {3.32, 2.75};
  subj[1].angle_ae_deg = {0.63, 0.66};
  const std::vector<std::array<double, 2>> ranges{r20, r20};
  const auto p1 = percent_metrics(subj, ranges);
  EXPECT_NEAR(p1.me_pct, 16.6, 1e-12);   // 3.32 / 20: worst subject, worst axis
  EXPECT_NEAR(p1.ae_pct, 3.75, 1e-12);   // 0.75 / 20
  EXPECT_NEAR(p1.mean_ae_pct, 100.0 * (0.54 + 0.75 + 0.63 + 0.66) / 4.0 / 20.0, 1e-12);

  // An axis that does not move (disturbance-test theta) is left out instead of dividing by zero.
  const std::array<double, 2> only_phi{0.0, 20.0};
  const auto p2 = percent_metrics(std::span<const TrackingMetrics>(&none, 1), std::span(&only_phi, 1));
  EXPECT_EQ(p2.terms, 1u);
  EXPECT_NEAR(p2.me_pct, 7.05, 1e-12);
}

TEST(ExperimentMetrics, StepOfAFirstOrderLag) {
  const double tau = 0.5, ts = 1.0;
  const auto t = times(0.0, 10.0, 0.0005);
  std::vector<double> y;
  for (double tk : t) y.push_back(tk < ts ? 0.0 : 1.0 - std::exp(-(tk - ts) / tau));
  const StepMetrics m = step_metrics(t, y, ts, 0.0, 1.0);
  EXPECT_TRUE(m.reached);
  EXPECT_TRUE(m.settled);
  EXPECT_NEAR(m.delay_s, tau * std::log(1.0 / 0.9), 1e-3);      // 10 % of the way
  EXPECT_NEAR(m.response_time_s, tau * std::log(20.0), 1e-3);   // into the 5 % band
  EXPECT_TRUE(m.entered);
  EXPECT_NEAR(m.first_in_band_s, m.response_time_s, 1e-9) << "a monotonic approach stays once in";
  EXPECT_EQ(m.overshoot, 0.0);
  EXPECT_NEAR(m.steady_max_error, std::exp(-(5.0 - ts) / tau), 1e-6);  // the last 5 s start at t = 5
  EXPECT_NEAR(m.band, 0.05, 1e-15);
}

TEST(ExperimentMetrics, StepOvershootOfAnUnderdampedSecondOrder) {
  // y = 1 - e^{-z w t} (cos wd t + z / sqrt(1 - z^2) sin wd t): peak overshoot e^{-pi z / sqrt(1 - z^2)}.
  const double z = 0.5, wn = 4.0, wd = wn * std::sqrt(1.0 - z * z), ts = 2.0, step = -3.0;
  const auto t = times(0.0, 12.0, 0.0005);
  std::vector<double> y;
  for (double tk : t) {
    const double u = tk - ts;
    const double r = u < 0.0 ? 0.0
                             : 1.0 - std::exp(-z * wn * u) * (std::cos(wd * u) + z / std::sqrt(1.0 - z * z) *
                                                                                     std::sin(wd * u));
    y.push_back(1.0 + step * r);  // from 1 down to -2
  }
  const StepMetrics m = step_metrics(t, y, ts, 1.0, -2.0);
  EXPECT_NEAR(m.overshoot, 3.0 * std::exp(-kPi * z / std::sqrt(1.0 - z * z)), 1e-4);
  EXPECT_GT(m.response_time_s, 1.0);
  EXPECT_TRUE(m.settled);
  // With a band twice as wide (10 % of a reference of 3) it settles sooner.
  StepOptions wide;
  wide.band_reference = 6.0;
  const StepMetrics w = step_metrics(t, y, ts, 1.0, -2.0, wide);
  EXPECT_NEAR(w.band, 0.3, 1e-12);
  EXPECT_LT(w.response_time_s, m.response_time_s);
}

TEST(ExperimentMetrics, StepThatNeverSettlesOrNeverMoves) {
  const auto t = times(0.0, 10.0, 0.01);
  std::vector<double> osc, flat(t.size(), 0.0);
  for (double tk : t) osc.push_back(tk < 1.0 ? 0.0 : 1.0 + 0.2 * std::cos(2 * kPi * tk));  // ends at 1.2, outside
  const StepMetrics m = step_metrics(t, osc, 1.0, 0.0, 1.0);
  EXPECT_FALSE(m.settled);
  EXPECT_NEAR(m.response_time_s, 9.0, 1e-9);
  // 1 + 0.2 cos(2 pi t) first comes within 0.05 of 1 where cos = 0.25 going down: t = 1 + acos(0.25) / (2 pi).
  EXPECT_TRUE(m.entered);
  EXPECT_NEAR(m.first_in_band_s, std::acos(0.25) / (2 * kPi), 0.011);
  EXPECT_NEAR(m.steady_max_error, 0.2, 1e-3);
  const StepMetrics f = step_metrics(t, flat, 1.0, 0.0, 1.0);
  EXPECT_FALSE(f.reached);
  EXPECT_FALSE(f.entered);
  EXPECT_NEAR(f.first_in_band_s, 9.0, 1e-9);
  EXPECT_NEAR(f.delay_s, 9.0, 1e-9);
  EXPECT_NEAR(f.steady_max_error, 1.0, 1e-12);
}

TEST(ExperimentMetrics, PhaseRecoveryOfADecayingError) {
  // e = 5 e^{-(t - 12)/0.8} from the onset at 12 s: back inside 1 mm after 0.8 ln 5 s.
  const auto t = times(10.0, 22.0, 0.001);
  std::vector<double> e;
  for (double tk : t) e.push_back(tk < 12.0 ? 0.3 : 5.0 * std::exp(-(tk - 12.0) / 0.8));
  const PhaseMetrics m = phase_metrics(t, e, 12.0, 22.0, 1.0);
  EXPECT_TRUE(m.recovered);
  EXPECT_NEAR(m.max_error, 5.0, 1e-12);
  EXPECT_NEAR(m.recovery_time_s, 0.8 * std::log(5.0), 2e-3);
  // Before the onset the error does not count; a window that ends outside the band is not recovered.
  const PhaseMetrics late = phase_metrics(t, e, 12.0, 12.5, 1.0);
  EXPECT_FALSE(late.recovered);
  EXPECT_NEAR(late.recovery_time_s, 0.5, 1e-12);
  const PhaseMetrics calm = phase_metrics(t, e, 10.0, 11.9, 1.0);
  EXPECT_TRUE(calm.recovered);
  EXPECT_EQ(calm.recovery_time_s, 0.0);
  EXPECT_NEAR(calm.max_error, 0.3, 1e-12);
}

TEST(ExperimentMetrics, PercentChangeAsThePaperStatesIt) {
  EXPECT_NEAR(percent_change(9.61, 9.61 * 1.209), 20.9, 1e-9);
  EXPECT_NEAR(percent_change(2.0, 1.5), -25.0, 1e-12);
  EXPECT_TRUE(std::isnan(percent_change(0.0, 1.0)));
  EXPECT_TRUE(std::isnan(percent_change(1.0, std::nan(""))));
}

TEST(ExperimentMetrics, SecondDifferenceOfKnownSequences) {
  std::vector<double> sq, alt;
  for (int k = 0; k < 10; ++k) {
    sq.push_back(static_cast<double>(k * k));
    alt.push_back(k % 2 == 0 ? 1.0 : -1.0);
  }
  EXPECT_NEAR(mean_abs_second_difference(sq), 2.0, 1e-12);
  EXPECT_NEAR(mean_abs_second_difference(alt), 4.0, 1e-12);  // |(-1) - 2 (1) + (-1)|
  EXPECT_EQ(mean_abs_second_difference(std::vector<double>{1.0, 2.0}), 0.0);
}

TEST(ExperimentMetrics, HighFrequencyPowerOfTwoSines) {
  const double dt = 0.001;
  const auto t = times(0.0, 10.0, dt);
  std::vector<double> both, slow;
  for (double tk : t) {
    slow.push_back(2.0 + std::sin(2 * kPi * 1.0 * tk));
    both.push_back(slow.back() + 0.1 * std::sin(2 * kPi * 20.0 * tk));
  }
  EXPECT_NEAR(high_frequency_power(both, dt, 5.0), 0.1 * 0.1 / 2.0, 0.1 * 0.1 / 2.0 * 0.03);
  EXPECT_LT(high_frequency_power(slow, dt, 5.0), 1e-7);
  // Below the cutoff everything counts: the whole variance of the 1 Hz sine (1/2).
  EXPECT_NEAR(high_frequency_power(slow, dt, 0.2), 0.5, 0.01);
}

TEST(ExperimentMetrics, ChatteringIndexSeesABangBangValve) {
  std::vector<runtime::LogRecord> smooth, chatter;
  for (double tk : times(0.0, 4.0, 0.001)) {
    runtime::LogRecord r;
    r.t_s = tk;
    const double u = 2.0 + 0.5 * std::sin(2 * kPi * 0.1 * tk);
    r.u_ctrl = {u, u, u};
    r.p_cmd = {bar2pa(u), bar2pa(u), bar2pa(u)};
    smooth.push_back(r);
    const double sw = (static_cast<long>(std::llround(tk / 0.001)) % 2 == 0) ? 0.05 : -0.05;
    r.u_ctrl = {u + sw, u + sw, u + sw};
    r.p_cmd = {bar2pa(u + sw), bar2pa(u + sw), bar2pa(u + sw)};
    chatter.push_back(r);
  }
  const ChatteringIndex a = chattering_index(smooth, 1.0, 4.0);
  const ChatteringIndex b = chattering_index(chatter, 1.0, 4.0);
  EXPECT_LT(a.mean_valve_second_difference_v, 1e-6);
  EXPECT_NEAR(b.mean_valve_second_difference_v, 0.2, 1e-6);      // |0.05 + 0.1 + 0.05| each step
  EXPECT_NEAR(b.mean_pressure_hf_power_bar2, 0.05 * 0.05, 1e-4);  // a +-0.05 bar square wave at 500 Hz
  EXPECT_LT(a.mean_pressure_hf_power_bar2, 1e-8);
}

TEST(ExperimentMetrics, SineFitRecoversAmplitudeAndPhase) {
  const auto t = times(2.0, 42.0, 0.01);
  std::vector<double> y;
  for (double tk : t) y.push_back(3.0 + 2.0 * std::sin(2 * kPi * 0.1 * tk + 0.5));
  const SineFit f = fit_sine(t, y, 0.1);
  EXPECT_NEAR(f.amplitude, 2.0, 1e-9);
  EXPECT_NEAR(f.phase_rad, 0.5, 1e-9);
  EXPECT_NEAR(f.offset, 3.0, 1e-9);
}

TEST(ExperimentMetrics, CorrelationAndGainOfALinearRelation) {
  std::vector<double> x, y, z;
  for (int k = 0; k < 50; ++k) {
    x.push_back(std::sin(0.3 * k));
    y.push_back(1.0 - 2.0 * x.back());
    z.push_back(0.0);
  }
  EXPECT_NEAR(correlation(x, y), -1.0, 1e-12);
  EXPECT_NEAR(regression_gain(x, y), -2.0, 1e-12);
  EXPECT_EQ(correlation(x, z), 0.0);
  EXPECT_EQ(regression_gain(z, x), 0.0);
}
