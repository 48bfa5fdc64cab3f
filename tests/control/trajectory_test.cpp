#include "softankle/control/trajectory.hpp"

#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "support/alloc_counter.hpp"

using namespace softankle;
using namespace softankle::control;

namespace {

const model::RangeOfMotion kRom{};  // inversion 35, eversion 15, plantarflexion 50, dorsiflexion 20 deg

/// A named trajectory and the times (inside smooth pieces) at which its derivatives are checked.
struct Case {
  std::string name;
  Trajectory tr;
  std::vector<double> times;
};

std::vector<double> spread(double t0, double t1, int n) {
  std::vector<double> t;
  for (int k = 0; k < n; ++k) t.push_back(t0 + (t1 - t0) * (k + 0.37) / n);
  return t;
}

/// Samples of a smooth curve at 100 Hz over [0, 2] s.
Trajectory sampled_curve(Interpolation interp) {
  std::vector<double> t;
  std::vector<Vec2> q;
  for (int k = 0; k <= 200; ++k) {
    const double tk = 0.01 * k;
    t.push_back(tk);
    q.emplace_back(0.1 * std::sin(2.0 * tk), 0.05 * tk * tk - 0.1);
  }
  return Trajectory::from_samples(t, q, interp);
}

std::vector<Case> all_cases() {
  std::vector<Case> c;
  HoldParams hold;
  hold.q_rad = Vec2(0.1, -0.05);
  c.push_back({"hold", Trajectory::hold(hold), spread(0.0, 10.0, 7)});
  StepParams step;
  c.push_back({"step", Trajectory::step(step), {1.0, 5.0, 9.5, 10.5, 15.0, 19.0}});
  SineParams sine;
  sine.amplitude_rad = Vec2(0.1, -0.2);
  sine.frequency_hz = Vec2(0.3, 0.7);
  sine.phase_rad = Vec2(0.4, -1.1);
  sine.offset_rad = Vec2(0.02, 0.05);
  c.push_back({"sine", Trajectory::sine(sine), spread(0.0, 40.0, 11)});
  c.push_back({"paper-sine", Trajectory::paper_sine({}), spread(0.0, 40.0, 11)});
  c.push_back({"disturbance-sine", Trajectory::disturbance_sine({}), spread(0.0, 40.0, 11)});
  AxisExerciseParams ex;
  ex.centre_rad = deg2rad(5.0);
  ex.amplitude_rad = deg2rad(15.0);
  ex.frequency_hz = 0.25;
  ex.phase_rad = 0.3;
  ex.other_axis_rad = deg2rad(2.0);
  c.push_back({"dorsi-plantarflexion", Trajectory::dorsi_plantarflexion(ex), spread(0.0, 40.0, 11)});
  c.push_back({"inversion-eversion", Trajectory::inversion_eversion(ex), spread(0.0, 40.0, 11)});
  CircumductionParams circ;
  circ.centre_rad = Vec2(deg2rad(3.0), deg2rad(8.0));
  circ.radius_rad = Vec2(deg2rad(12.0), deg2rad(20.0));
  circ.frequency_hz = 0.2;
  circ.reverse = true;
  c.push_back({"circumduction", Trajectory::circumduction(circ), spread(0.0, 40.0, 11)});
  // Off-knot times (knots every 0.01 s).
  c.push_back({"sampled-hermite", sampled_curve(Interpolation::kCubicHermite), {0.0033, 0.4567, 1.2345, 1.9951}});
  c.push_back({"sampled-linear", sampled_curve(Interpolation::kLinear), {0.0033, 0.4567, 1.2345, 1.9951}});

  // Every kind again, preceded by a 2 s approach from an off-home pose (checked inside the approach and after).
  const std::size_t n = c.size();
  for (std::size_t i = 0; i < n; ++i) {
    Case a{c[i].name + "+approach", c[i].tr.with_approach(Vec2(deg2rad(-4.0), deg2rad(6.0)), 2.0), {0.3, 1.1, 1.7}};
    for (double t : c[i].times) a.times.push_back(t + 2.0);
    c.push_back(a);
  }
  return c;
}

Vec2 deg2(double a, double b) { return Vec2(deg2rad(a), deg2rad(b)); }

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

/// Loads text that must fail; returns the error (fails the test if nothing is thrown).
Error load_fails(const std::string& text, const CsvOptions& opts = {}) {
  try {
    Trajectory::from_csv_text(text, "bad.csv", kRom, opts);
  } catch (const Error& e) {
    return e;
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return Error(std::vector<Problem>{});
}

/// The problem of the error at the given row, or nullptr.
const Problem* at_row(const Error& e, int row) {
  for (const Problem& p : e.problems())
    if (p.line == row) return &p;
  return nullptr;
}

/// A good 100 Hz file: theta = 5 sin(t) deg, phi = 2 + t deg for 1 s.
std::string good_csv() {
  std::string s = "t_s,theta_deg,phi_deg\n";
  for (int k = 0; k <= 100; ++k) {
    const double t = 0.01 * k;
    char line[96];
    std::snprintf(line, sizeof line, "%.2f,%.9f,%.9f\n", t, 5.0 * std::sin(t), 2.0 + t);
    s += line;
  }
  return s;
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// Derivatives

TEST(Trajectory, DerivativesMatchFiniteDifferencesForEveryKind) {
  const double h = 1e-5;
  for (const Case& c : all_cases()) {
    for (double t : c.times) {
      const Reference r = c.tr.evaluate(t);
      const Reference rp = c.tr.evaluate(t + h);
      const Reference rm = c.tr.evaluate(t - h);
      const Vec2 qd_fd = (rp.q - rm.q) / (2 * h);
      const Vec2 qdd_fd = (rp.qd - rm.qd) / (2 * h);
      EXPECT_LT((qd_fd - r.qd).norm(), 1e-7 * (1.0 + r.qd.norm())) << c.name << " t = " << t;
      EXPECT_LT((qdd_fd - r.qdd).norm(), 1e-6 * (1.0 + r.qdd.norm())) << c.name << " t = " << t;
    }
  }
}

TEST(Trajectory, MovingKindsReallyMove) {
  // Guards the derivative test against kinds that would pass it by being constant.
  for (const Case& c : all_cases()) {
    if (c.name.rfind("hold", 0) == 0 || c.name.rfind("step", 0) == 0) continue;
    double max_qd = 0.0;
    for (double t : c.times) max_qd = std::max(max_qd, c.tr.evaluate(t).qd.norm());
    EXPECT_GT(max_qd, 1e-3) << c.name;
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Known values

TEST(Trajectory, PaperSineKnownValues) {
  PaperSineParams p;  // 10 deg, 0.1 Hz, 40 s
  const Trajectory tr = Trajectory::paper_sine(p);
  EXPECT_EQ(tr.kind(), TrajectoryKind::kPaperSine);
  EXPECT_DOUBLE_EQ(tr.duration_s(), 40.0);
  EXPECT_DOUBLE_EQ(tr.period_s(), 10.0);
  const double A = deg2rad(10.0);
  const double w = 2 * kPi * 0.1;
  struct Known { double t, theta, phi; };
  for (const Known& k : {Known{0.0, 0.0, A}, Known{2.5, A, 0.0}, Known{5.0, 0.0, -A}, Known{7.5, -A, 0.0},
                         Known{10.0, 0.0, A}, Known{1.25, A * std::sqrt(0.5), A * std::sqrt(0.5)}}) {
    const Vec2 q = tr.evaluate(k.t).q;
    EXPECT_NEAR(q[0], k.theta, 1e-12) << "t = " << k.t;
    EXPECT_NEAR(q[1], k.phi, 1e-12) << "t = " << k.t;
  }
  const Reference r0 = tr.evaluate(0.0);
  EXPECT_NEAR(r0.qd[0], A * w, 1e-12);
  EXPECT_NEAR(r0.qd[1], 0.0, 1e-12);
  EXPECT_NEAR(r0.qdd[1], -A * w * w, 1e-12);

  // After a 2 s approach the sine runs on its own clock t - 2.
  const Trajectory ap = tr.with_approach(Vec2::Zero(), 2.0);
  EXPECT_DOUBLE_EQ(ap.duration_s(), 42.0);
  EXPECT_DOUBLE_EQ(ap.evaluated_window_start_s(), 2.0);
  EXPECT_DOUBLE_EQ(ap.window_duration_s(), 40.0);
  EXPECT_NEAR(ap.evaluate(4.5).q[0], A, 1e-12);
  EXPECT_NEAR(ap.evaluate(4.5).q[1], 0.0, 1e-12);
}

TEST(Trajectory, DisturbanceSineHoldsThetaAtZero) {
  const Trajectory tr = Trajectory::disturbance_sine({});
  const double A = deg2rad(10.0);
  for (double t : spread(0.0, 40.0, 23)) {
    const Reference r = tr.evaluate(t);
    EXPECT_EQ(r.q[0], 0.0);
    EXPECT_EQ(r.qd[0], 0.0);
    EXPECT_NEAR(r.q[1], A * std::cos(2 * kPi * 0.1 * t), 1e-12);
  }
  EXPECT_DOUBLE_EQ(tr.period_s(), 10.0);
}

TEST(Trajectory, StepIsATrueStep) {
  const Trajectory tr = Trajectory::step({});  // 0 -> (10, 10) deg at 10 s, 20 s
  EXPECT_DOUBLE_EQ(tr.step_time_s(), 10.0);
  EXPECT_EQ(tr.evaluate(9.999).q, Vec2::Zero());
  EXPECT_EQ(tr.evaluate(10.0).q, deg2(10, 10));
  EXPECT_EQ(tr.evaluate(20.0).q, deg2(10, 10));
  for (double t : {0.0, 9.999, 10.0, 10.001, 20.0}) {
    EXPECT_EQ(tr.evaluate(t).qd, Vec2::Zero());
    EXPECT_EQ(tr.evaluate(t).qdd, Vec2::Zero());
  }
  EXPECT_DOUBLE_EQ(tr.period_s(), 0.0);
  EXPECT_TRUE(std::isnan(Trajectory::paper_sine({}).step_time_s()));
  EXPECT_DOUBLE_EQ(tr.with_approach(Vec2::Zero(), 3.0).step_time_s(), 13.0);
}

TEST(Trajectory, ExercisesMoveTheirAxisOnly) {
  AxisExerciseParams p;
  p.centre_rad = deg2rad(10.0);
  p.amplitude_rad = deg2rad(20.0);  // phi in [-10, 30] deg
  p.other_axis_rad = deg2rad(3.0);
  p.frequency_hz = 0.5;
  p.duration_s = 4.0;
  const Trajectory dp = Trajectory::dorsi_plantarflexion(p);
  const Trajectory ie = Trajectory::inversion_eversion(p);
  double lo = 1e9, hi = -1e9;
  for (double t = 0.0; t <= 4.0; t += 0.001) {
    const Vec2 a = dp.evaluate(t).q;
    const Vec2 b = ie.evaluate(t).q;
    EXPECT_DOUBLE_EQ(a[0], deg2rad(3.0));
    EXPECT_DOUBLE_EQ(b[1], deg2rad(3.0));
    EXPECT_NEAR(a[1], b[0], 1e-15);
    lo = std::min(lo, a[1]);
    hi = std::max(hi, a[1]);
  }
  EXPECT_NEAR(lo, deg2rad(-10.0), 1e-6);
  EXPECT_NEAR(hi, deg2rad(30.0), 1e-6);
  EXPECT_NEAR(dp.evaluate(0.0).q[1], deg2rad(10.0), 1e-15);
  EXPECT_GT(dp.evaluate(0.0).qd[1], 0.0);  // phase 0: from the centre toward plantarflexion
  EXPECT_DOUBLE_EQ(dp.period_s(), 2.0);
}

TEST(Trajectory, CircumductionTracesItsEllipseInBothSenses) {
  CircumductionParams p;
  p.centre_rad = deg2(2, 5);
  p.radius_rad = deg2(8, 15);
  const Trajectory fwd = Trajectory::circumduction(p);
  p.reverse = true;
  const Trajectory rev = Trajectory::circumduction(p);
  for (double t : spread(0.0, 40.0, 17)) {
    for (const Trajectory* tr : {&fwd, &rev}) {
      const Vec2 d = tr->evaluate(t).q - p.centre_rad;
      EXPECT_NEAR(std::pow(d[0] / p.radius_rad[0], 2) + std::pow(d[1] / p.radius_rad[1], 2), 1.0, 1e-12);
    }
  }
  // Both start at the plantarflexion crest; the paper's sense goes toward inversion, the reverse toward eversion.
  EXPECT_NEAR(fwd.evaluate(0.0).q[1], deg2rad(20.0), 1e-12);
  EXPECT_GT(fwd.evaluate(0.0).qd[0], 0.0);
  EXPECT_LT(rev.evaluate(0.0).qd[0], 0.0);
  // The paper's sine is the circle of radius A about home in the paper's sense.
  CircumductionParams c;
  const Trajectory circle = Trajectory::circumduction(c);
  const Trajectory paper = Trajectory::paper_sine({});
  for (double t : spread(0.0, 40.0, 13)) EXPECT_LT((circle.evaluate(t).q - paper.evaluate(t).q).norm(), 1e-15);
}

TEST(Trajectory, OutsideItsTimeLineItHoldsAtRest) {
  const Trajectory tr = Trajectory::paper_sine({}).with_approach(deg2(1, 2), 2.0);
  for (double t : {-1.0, -1e-9, std::nan("")}) {
    const Reference r = tr.evaluate(t);
    EXPECT_EQ(r.q, deg2(1, 2)) << t;
    EXPECT_EQ(r.qd, Vec2::Zero());
    EXPECT_EQ(r.qdd, Vec2::Zero());
  }
  const Reference end = tr.evaluate(1e3);
  EXPECT_LT((end.q - tr.end_pose()).norm(), 1e-15);
  EXPECT_LT((end.q - deg2(0, 10)).norm(), 1e-12);  // 4 whole periods: back at the crest
  EXPECT_EQ(end.qd, Vec2::Zero());
  EXPECT_EQ(tr.start_pose(), deg2(1, 2));
}

// ---------------------------------------------------------------------------------------------------------------
// Minimum-jerk approach

TEST(TrajectoryApproach, StartsAtRestAtTheStartPose) {
  const Vec2 start = deg2(-3, 4);
  const Trajectory tr = Trajectory::paper_sine({}).with_approach(start, 2.0);
  const Reference r0 = tr.evaluate(0.0);
  EXPECT_EQ(r0.q, start);
  EXPECT_EQ(r0.qd, Vec2::Zero());
  EXPECT_EQ(r0.qdd, Vec2::Zero());
  // At rest to first and second order: q - start = O(t^3).
  const double t = 1e-3;
  EXPECT_LT((tr.evaluate(t).q - start).norm(), 1e-6);
  EXPECT_LT(tr.evaluate(t).qd.norm(), 1e-4);
}

TEST(TrajectoryApproach, JoinsContinuouslyInPositionVelocityAcceleration) {
  const Vec2 start = deg2(-3, 4);
  for (const Trajectory& base : {Trajectory::paper_sine({}), Trajectory::circumduction({}),
                                 sampled_curve(Interpolation::kCubicHermite), Trajectory::step({})}) {
    const double T = 2.0;
    const Trajectory tr = base.with_approach(start, T);
    const Reference join = base.evaluate(0.0);
    const Reference at = tr.evaluate(T);
    EXPECT_LT((at.q - join.q).norm(), 1e-15);
    // Just before the join, the approach agrees with the trajectory's Taylor expansion about the join.
    const double e = 1e-4;
    const Reference before = tr.evaluate(T - e);
    EXPECT_LT((before.q - (join.q - e * join.qd + 0.5 * e * e * join.qdd)).norm(), 1e-10);
    EXPECT_LT((before.qd - (join.qd - e * join.qdd)).norm(), 1e-6);
    EXPECT_LT((before.qdd - join.qdd).norm(), 100.0 * e);  // |jerk| < 100 rad/s^3 on both sides
    // Central differences straddling the join agree with the values at it: no jump in q, qd or qdd there
    // (a jump of qdd by d would put the second one off by d/2; the jerk may jump, which costs h |jerk| at most).
    const double h = 1e-6;
    const Reference p = tr.evaluate(T + h);
    const Reference m = tr.evaluate(T - h);
    EXPECT_LT(((p.q - m.q) / (2 * h) - at.qd).norm(), 1e-8);
    EXPECT_LT(((p.qd - m.qd) / (2 * h) - at.qdd).norm(), 1e-4);
  }
}

TEST(TrajectoryApproach, JoinVelocityOfThePaperSineIsMatched) {
  // The paper's sine starts moving (theta speed A 2 pi f); the approach must arrive with that speed.
  const Trajectory tr = Trajectory::paper_sine({}).with_approach(Vec2::Zero(), 2.0);
  const double A = deg2rad(10.0), w = 2 * kPi * 0.1;
  const Reference r = tr.evaluate(2.0 - 1e-9);
  EXPECT_NEAR(r.qd[0], A * w, 1e-9);
  EXPECT_NEAR(r.qdd[1], -A * w * w, 1e-7);
}

TEST(TrajectoryApproach, RestToRestIsTheClassicMinimumJerkWithoutOvershoot) {
  HoldParams hold;
  hold.q_rad = deg2(12, -8);
  const Vec2 start = deg2(-5, 20);
  const double T = 3.0;
  const Trajectory tr = Trajectory::hold(hold).with_approach(start, T);
  const Vec2 h = hold.q_rad - start;
  Vec2 prev = start;
  for (int k = 0; k <= 3000; ++k) {
    const double t = T * k / 3000.0;
    const Vec2 q = tr.evaluate(t).q;
    const double s = t / T;
    const Vec2 expected = start + h * (10 * std::pow(s, 3) - 15 * std::pow(s, 4) + 6 * std::pow(s, 5));
    EXPECT_LT((q - expected).norm(), 1e-12);
    for (int a = 0; a < 2; ++a) {
      EXPECT_LE(std::min(start[a], hold.q_rad[a]) - 1e-15, q[a]);
      EXPECT_LE(q[a], std::max(start[a], hold.q_rad[a]) + 1e-15);
      EXPECT_GE((q[a] - prev[a]) * h[a], -1e-18);  // monotone toward the target
    }
    prev = q;
  }
  EXPECT_LT((tr.evaluate(T / 2).q - (start + hold.q_rad) / 2).norm(), 1e-14);
  const Reference end = tr.evaluate(T);
  EXPECT_EQ(end.qd, Vec2::Zero());
  EXPECT_EQ(end.qdd, Vec2::Zero());
}

TEST(TrajectoryApproach, ZeroLengthRemovesItAndBadLengthsThrow) {
  const Trajectory base = Trajectory::paper_sine({});
  const Trajectory tr = base.with_approach(deg2(1, 1), 2.0).with_approach(Vec2::Zero(), 0.0);
  EXPECT_DOUBLE_EQ(tr.approach_s(), 0.0);
  EXPECT_DOUBLE_EQ(tr.duration_s(), 40.0);
  EXPECT_EQ(tr.evaluate(1.0).q, base.evaluate(1.0).q);
  EXPECT_THROW(base.with_approach(Vec2::Zero(), -1.0), Error);
  EXPECT_THROW(base.with_approach(Vec2::Zero(), std::nan("")), Error);
  EXPECT_THROW(base.with_approach(Vec2(std::nan(""), 0.0), 1.0), Error);
}

// ---------------------------------------------------------------------------------------------------------------
// Parameter validation

TEST(Trajectory, FactoriesRejectBadParametersNamingTheField) {
  auto message_of = [](auto&& make) -> std::string {
    try {
      make();
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  SineParams s;
  s.frequency_hz[1] = -1.0;
  EXPECT_TRUE(contains(message_of([&] { Trajectory::sine(s); }), "SineParams.frequency_hz[1] = -1"));
  StepParams st;
  st.t_step_s = 30.0;
  EXPECT_TRUE(contains(message_of([&] { Trajectory::step(st); }), "StepParams.t_step_s = 30"));
  HoldParams h;
  h.duration_s = 0.0;
  EXPECT_TRUE(contains(message_of([&] { Trajectory::hold(h); }), "HoldParams.duration_s"));
  PaperSineParams p;
  p.amplitude_rad = std::nan("");
  EXPECT_TRUE(contains(message_of([&] { Trajectory::paper_sine(p); }), "amplitude_rad"));
  AxisExerciseParams ex;
  ex.amplitude_rad = -0.1;
  ex.frequency_hz = 0.0;
  try {
    Trajectory::dorsi_plantarflexion(ex);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.problems().size(), 2u);  // every problem at once
  }
  CircumductionParams c;
  c.radius_rad[0] = -0.1;
  EXPECT_THROW(Trajectory::circumduction(c), Error);
  EXPECT_THROW(Trajectory::from_samples({0.0, 0.0}, {Vec2::Zero(), Vec2::Zero()}), Error);
  EXPECT_THROW(Trajectory::from_samples({0.0}, {Vec2::Zero()}), Error);
  EXPECT_NO_THROW(Trajectory::sine({}));
}

TEST(Trajectory, KindNamesRoundTrip) {
  for (TrajectoryKind k : {TrajectoryKind::kHold, TrajectoryKind::kStep, TrajectoryKind::kSine,
                           TrajectoryKind::kPaperSine, TrajectoryKind::kDisturbanceSine,
                           TrajectoryKind::kDorsiPlantarflexion, TrajectoryKind::kInversionEversion,
                           TrajectoryKind::kCircumduction, TrajectoryKind::kSampled}) {
    TrajectoryKind out = TrajectoryKind::kHold;
    ASSERT_TRUE(parse_trajectory_kind(to_string(k), &out)) << to_string(k);
    EXPECT_EQ(out, k);
  }
  TrajectoryKind out = TrajectoryKind::kStep;
  EXPECT_FALSE(parse_trajectory_kind("square", &out));
  EXPECT_EQ(out, TrajectoryKind::kStep);
}

TEST(Trajectory, DescribeNamesKindParametersAndApproach) {
  const std::string d = Trajectory::paper_sine({}).with_approach(Vec2::Zero(), 2.0).describe();
  EXPECT_TRUE(contains(d, "paper-sine")) << d;
  EXPECT_TRUE(contains(d, "0.1 Hz")) << d;
  EXPECT_TRUE(contains(d, "2 s minimum-jerk approach")) << d;
}

// ---------------------------------------------------------------------------------------------------------------
// CSV

TEST(TrajectoryCsv, GoodFileLoadsAndInterpolates) {
  const Trajectory tr = Trajectory::from_csv_text(good_csv(), "good.csv", kRom);
  EXPECT_EQ(tr.kind(), TrajectoryKind::kSampled);
  EXPECT_EQ(tr.sample_count(), 101u);
  EXPECT_NEAR(tr.duration_s(), 1.0, 1e-12);
  EXPECT_NEAR(tr.evaluate(0.5).q[0], deg2rad(5.0 * std::sin(0.5)), 1e-10);
  EXPECT_NEAR(tr.evaluate(0.505).q[0], deg2rad(5.0 * std::sin(0.505)), 1e-8);  // between samples
  EXPECT_NEAR(tr.evaluate(0.505).qd[1], deg2rad(1.0), 1e-9);                  // phi = 2 + t deg
  EXPECT_NEAR(tr.evaluate(0.505).qd[0], deg2rad(5.0 * std::cos(0.505)), 1e-6);
  EXPECT_TRUE(contains(tr.describe(), "good.csv"));
}

TEST(TrajectoryCsv, RoundTripsThroughAFile) {
  const Trajectory src = Trajectory::paper_sine({}).with_approach(Vec2::Zero(), 2.0);
  const std::string path = testing::TempDir() + "trajectory_roundtrip.csv";
  write_csv(src, path, 100.0);
  const Trajectory back = Trajectory::from_csv(path, kRom);
  std::remove(path.c_str());
  EXPECT_EQ(back.sample_count(), 4201u);
  EXPECT_NEAR(back.duration_s(), src.duration_s(), 1e-12);
  for (int k = 0; k <= 4200; k += 7) {  // at the samples: the same values
    const double t = k / 100.0;
    EXPECT_LT((back.evaluate(t).q - src.evaluate(t).q).norm(), 1e-12) << t;
  }
  for (double t : spread(0.0, 42.0, 31)) {  // between them: close to the analytic curve
    EXPECT_LT((back.evaluate(t).q - src.evaluate(t).q).norm(), 1e-5) << t;
    EXPECT_LT((back.evaluate(t).qd - src.evaluate(t).qd).norm(), 1e-3) << t;
  }
  // The text form and the file agree.
  const Trajectory again = Trajectory::from_csv_text(to_csv_text(src, 100.0), "mem", kRom);
  EXPECT_EQ(again.evaluate(12.345).q, back.evaluate(12.345).q);
}

TEST(TrajectoryCsv, ExtraColumnsCommentsAndColumnOrderAreAccepted) {
  const std::string text =
      "# recorded session\n"
      "phi_deg, note, t_s ,theta_deg\r\n"
      "1.0,start,0.00,0.5\r\n"
      "1.1,,0.01,0.5\r\n"
      "\n"
      "1.2,end,0.02,0.5\r\n";
  const Trajectory tr = Trajectory::from_csv_text(text, "x.csv", kRom, {.interpolation = Interpolation::kLinear});
  EXPECT_EQ(tr.sample_count(), 3u);
  EXPECT_NEAR(tr.evaluate(0.015).q[1], deg2rad(1.15), 1e-12);
  EXPECT_NEAR(tr.evaluate(0.015).qd[1], deg2rad(10.0), 1e-9);
  EXPECT_NEAR(tr.evaluate(0.015).q[0], deg2rad(0.5), 1e-15);
}

TEST(TrajectoryCsv, MissingHeaderIsNamed) {
  const Error e = load_fails("0.00,0,0\n0.01,0,0\n0.02,0,0\n");
  ASSERT_EQ(e.problems().size(), 1u);
  EXPECT_EQ(e.problems()[0].line, 1);
  EXPECT_TRUE(contains(e.what(), "bad.csv:1")) << e.what();
  EXPECT_TRUE(contains(e.what(), "missing header")) << e.what();
  const Error e2 = load_fails("t_s,theta_rad,phi_deg\n0.00,0,0\n0.01,0,0\n");
  EXPECT_TRUE(contains(e2.what(), "theta_deg: missing column (found 'theta_rad'")) << e2.what();
}

TEST(TrajectoryCsv, NonNumericCellIsNamedWithRowColumnAndValue) {
  const Error e = load_fails("t_s,theta_deg,phi_deg\n0.00,0,0\n0.01,abc,0\n0.02,0,nan\n0.03,0,0\n");
  const Problem* p = at_row(e, 3);
  ASSERT_NE(p, nullptr) << e.what();
  EXPECT_EQ(p->key, "theta_deg");
  EXPECT_TRUE(contains(p->message(), "bad.csv:3: theta_deg = 'abc': not a number")) << p->message();
  const Problem* q = at_row(e, 4);
  ASSERT_NE(q, nullptr) << e.what();
  EXPECT_TRUE(contains(q->message(), "phi_deg = 'nan': not a finite number")) << q->message();
  EXPECT_EQ(e.problems().size(), 2u) << e.what();  // the bad rows do not cascade into time problems
}

TEST(TrajectoryCsv, NonMonotoneTimeIsNamed) {
  const Error e = load_fails("t_s,theta_deg,phi_deg\n0.00,0,0\n0.01,0,0\n0.02,0,0\n0.02,0,0\n0.04,0,0\n");
  const Problem* p = at_row(e, 5);
  ASSERT_NE(p, nullptr) << e.what();
  EXPECT_EQ(p->key, "t_s");
  EXPECT_EQ(p->value, "0.02");
  EXPECT_TRUE(contains(p->issue, "not strictly increasing")) << p->message();
  EXPECT_TRUE(contains(p->expected, "> 0.02 s")) << p->message();
}

TEST(TrajectoryCsv, IrregularRateIsNamed) {
  const Error e =
      load_fails("t_s,theta_deg,phi_deg\n0.00,0,0\n0.01,0,0\n0.02,0,0\n0.035,0,0\n0.045,0,0\n0.055,0,0\n");
  const Problem* p = at_row(e, 5);
  ASSERT_NE(p, nullptr) << e.what();
  EXPECT_EQ(p->value, "0.035");
  EXPECT_TRUE(contains(p->issue, "irregular rate: time step 0.015 s")) << p->message();
  EXPECT_TRUE(contains(p->expected, "[0.0099, 0.0101] s")) << p->message();
  EXPECT_EQ(e.problems().size(), 1u) << e.what();
}

TEST(TrajectoryCsv, RateOutOfRangeIsNamed) {
  // One row per second: 1 Hz, below the 10 Hz minimum (e.g. times written in the wrong unit).
  const Error e = load_fails("t_s,theta_deg,phi_deg\n0,0,0\n1,0,0\n2,0,0\n");
  ASSERT_EQ(e.problems().size(), 1u) << e.what();
  EXPECT_TRUE(contains(e.what(),
                       "t_s = 1 Hz (median time step 1 s): sample rate out of range; expected [10, 10000] Hz"))
      << e.what();
}

TEST(TrajectoryCsv, AngleOutOfRangeIsNamedWithTheAcceptedRange) {
  const Error e = load_fails("t_s,theta_deg,phi_deg\n0.00,34.99,0\n0.01,35.01,0\n0.02,34.99,-20.5\n",
                                       {.max_speed_rad_s = 100.0, .max_acceleration_rad_s2 = 1e6});
  const Problem* p = at_row(e, 3);
  ASSERT_NE(p, nullptr) << e.what();
  EXPECT_EQ(p->key, "theta_deg");
  EXPECT_EQ(p->value, "35.01");
  EXPECT_TRUE(contains(p->expected, "[-15, 35] deg")) << p->message();
  bool phi_named = false;
  for (const Problem& q : e.problems())
    phi_named |= q.line == 4 && q.key == "phi_deg" && q.value == "-20.5" && contains(q.expected, "[-20, 50] deg");
  EXPECT_TRUE(phi_named) << e.what();
  // The margin shrinks the accepted range.
  const Error m =
      load_fails("t_s,theta_deg,phi_deg\n0.00,33.5,0\n0.01,33.5,0\n", {.rom_margin_rad = deg2rad(2)});
  EXPECT_TRUE(contains(m.what(), "[-13, 33] deg")) << m.what();
}

TEST(TrajectoryCsv, JumpIsNamedWithRowAndValue) {
  const Error e =
      load_fails("t_s,theta_deg,phi_deg\n0.00,0,1\n0.01,0,1\n0.02,0,1\n0.03,0,6\n0.04,0,6\n0.05,0,6\n");
  ASSERT_EQ(e.problems().size(), 1u) << e.what();  // no acceleration problems cascade from the jump
  const Problem& p = e.problems()[0];
  EXPECT_EQ(p.line, 5);
  EXPECT_EQ(p.key, "phi_deg");
  EXPECT_EQ(p.value, "6");
  EXPECT_TRUE(contains(p.issue, "jump of 5 deg")) << p.message();
  EXPECT_TRUE(contains(p.expected, "max speed 114.592 deg/s")) << p.message();
}

TEST(TrajectoryCsv, AccelerationLimitIsChecked) {
  // A kink: 0.5 deg per row then flat (50 deg/s -> 0 in 0.01 s = 5000 deg/s^2 > 40 rad/s^2 = 2292 deg/s^2).
  const Error e = load_fails("t_s,theta_deg,phi_deg\n0.00,0,0\n0.01,0.5,0\n0.02,1.0,0\n0.03,1.0,0\n");
  const Problem* p = at_row(e, 4);
  ASSERT_NE(p, nullptr) << e.what();
  EXPECT_EQ(p->key, "theta_deg");
  EXPECT_TRUE(contains(p->issue, "acceleration -5000 deg/s^2")) << p->message();
}

TEST(TrajectoryCsv, OtherBadFilesGiveClearErrors) {
  EXPECT_TRUE(contains(load_fails("").what(), "the file is empty"));
  EXPECT_TRUE(contains(load_fails("t_s,theta_deg,phi_deg\n0,0,0\n").what(), "too few data rows"));
  const Error cells = load_fails("t_s,theta_deg,phi_deg\n0.00,0,0\n0.01,0\n0.02,0,0\n");
  ASSERT_NE(at_row(cells, 3), nullptr) << cells.what();
  EXPECT_TRUE(contains(at_row(cells, 3)->issue, "2 cell(s), the header has 3"));
  EXPECT_TRUE(contains(load_fails("t_s,t_s,theta_deg,phi_deg\n0,0,0,0\n").what(), "column named twice"));
  try {
    Trajectory::from_csv("/nonexistent/dir/traj.csv", kRom);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), "/nonexistent/dir/traj.csv: no such file; expected an existing CSV file")) << e.what();
  }
  EXPECT_THROW(Trajectory::from_csv_text(good_csv(), "o.csv", kRom, {.min_rate_hz = 100.0, .max_rate_hz = 50.0}),
               Error);
}

TEST(TrajectoryCsv, ManyProblemsAreAllCountedButWhatIsBounded) {
  std::string text = "t_s,theta_deg,phi_deg\n";
  for (int k = 0; k < 500; ++k) text += std::to_string(0.01 * k) + ",x,0\n";
  const Error e = load_fails(text);
  EXPECT_LE(e.problems().size(), 201u);
  EXPECT_TRUE(contains(e.problems().back().issue, "further problem(s) not listed")) << e.problems().back().message();
  EXPECT_TRUE(contains(e.what(), "... and "));
}

// ---------------------------------------------------------------------------------------------------------------
// Range of motion, speed and acceleration

TEST(TrajectoryChecks, RangeOfMotionPassesThePaperSine) {
  const Trajectory tr = Trajectory::paper_sine({}).with_approach(Vec2::Zero(), 2.0);
  const TrajectoryCheck c = check_range_of_motion(tr, kRom, 0.0, 1e-3);
  EXPECT_TRUE(c.ok) << c.message();
  EXPECT_TRUE(static_cast<bool>(c));
  EXPECT_EQ(c.message(), "ok");
  EXPECT_NO_THROW(require_safe(tr, kRom));
}

TEST(TrajectoryChecks, RangeOfMotionFindsTheFirstViolation) {
  // theta = 20 sin(w t) deg first reaches -15 deg (eversion) at w t = pi + asin(0.75).
  PaperSineParams p;
  p.amplitude_rad = deg2rad(20.0);
  const Trajectory tr = Trajectory::paper_sine(p);
  const double dt = 1e-3;
  const TrajectoryCheck c = check_range_of_motion(tr, kRom, 0.0, dt);
  ASSERT_FALSE(c.ok);
  EXPECT_EQ(c.quantity, "angle");
  EXPECT_EQ(c.axis, 0);
  EXPECT_EQ(c.limit_name, "eversion");
  EXPECT_DOUBLE_EQ(c.limit, -deg2rad(15.0));
  EXPECT_LT(c.value, c.limit);
  const double t_first = (kPi + std::asin(0.75)) / (2 * kPi * 0.1);
  EXPECT_NEAR(c.t_s, t_first, dt);
  EXPECT_GE(c.t_s, t_first);
  EXPECT_TRUE(contains(c.message(), "beyond the eversion limit -15 deg")) << c.message();

  // The margin shrinks the range: the 10 deg paper sine fails with a 6 deg margin (eversion -15 + 6 = -9 deg).
  const TrajectoryCheck m = check_range_of_motion(Trajectory::paper_sine({}), kRom, deg2rad(6.0), dt);
  ASSERT_FALSE(m.ok);
  EXPECT_EQ(m.limit_name, "eversion");
  EXPECT_NEAR(m.limit, -deg2rad(9.0), 1e-15);
  EXPECT_TRUE(contains(m.message(), "range of motion -15 deg, margin 6 deg")) << m.message();

  // The approach is part of the check: a start pose beyond plantarflexion fails at t = 0.
  const TrajectoryCheck a =
      check_range_of_motion(Trajectory::hold({}).with_approach(deg2(0, 55), 2.0), kRom, 0.0, dt);
  ASSERT_FALSE(a.ok);
  EXPECT_EQ(a.t_s, 0.0);
  EXPECT_EQ(a.axis, 1);
  EXPECT_EQ(a.limit_name, "plantarflexion");

  try {
    require_safe(tr, kRom);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), "eversion")) << e.what();
  }
  EXPECT_THROW(check_range_of_motion(tr, kRom, 0.0, 0.0), Error);
  EXPECT_THROW(check_range_of_motion(tr, kRom, -0.1, dt), Error);
}

TEST(TrajectoryChecks, ApproachOvershootIsCaught) {
  // Joining a target that moves fast the other way makes the quintic overshoot the target: the check sees it.
  // theta = 10 sin(2 pi t + pi) deg starts at 0 moving toward eversion at 63 deg/s; approached from -14 deg in 1.5 s
  // the approach swings up to about 16 deg, beyond an inversion limit of 15 deg that the sine itself respects.
  AxisExerciseParams p;
  p.amplitude_rad = deg2rad(10.0);
  p.frequency_hz = 1.0;
  p.phase_rad = kPi;
  const Trajectory tr = Trajectory::inversion_eversion(p).with_approach(deg2(-14, 0), 1.5);
  model::RangeOfMotion rom;
  rom.inversion_rad = deg2rad(15.0);
  double highest = -1e9;
  for (double t = 0.0; t <= 1.5; t += 1e-4) highest = std::max(highest, tr.evaluate(t).q[0]);
  ASSERT_GT(highest, deg2rad(15.0));  // the premise: the approach does overshoot
  EXPECT_TRUE(check_range_of_motion(Trajectory::inversion_eversion(p), rom, 0.0, 1e-3).ok);
  const TrajectoryCheck c = check_range_of_motion(tr, rom, 0.0, 1e-3);
  ASSERT_FALSE(c.ok);
  EXPECT_EQ(c.axis, 0);
  EXPECT_EQ(c.limit_name, "inversion");
  EXPECT_LT(c.t_s, 1.5);
}

TEST(TrajectoryChecks, SpeedAndAccelerationLimits) {
  PaperSineParams p;
  p.frequency_hz = 1.0;  // speed A w = 1.097 rad/s, acceleration A w^2 = 6.89 rad/s^2
  const Trajectory tr = Trajectory::paper_sine(p);
  EXPECT_TRUE(check_motion_limits(tr, {}, 1e-3).ok);
  const TrajectoryCheck v = check_motion_limits(tr, {.max_speed_rad_s = 1.0, .max_acceleration_rad_s2 = 100.0}, 1e-3);
  ASSERT_FALSE(v.ok);
  EXPECT_EQ(v.quantity, "speed");
  EXPECT_EQ(v.axis, 0);  // theta starts at full speed
  EXPECT_EQ(v.t_s, 0.0);
  EXPECT_GT(std::abs(v.value), 1.0);
  const TrajectoryCheck a = check_motion_limits(tr, {.max_speed_rad_s = 10.0, .max_acceleration_rad_s2 = 6.0}, 1e-3);
  ASSERT_FALSE(a.ok);
  EXPECT_EQ(a.quantity, "acceleration");
  EXPECT_EQ(a.axis, 1);  // phi starts at full acceleration
  EXPECT_TRUE(contains(a.message(), "exceeds the max acceleration")) << a.message();
  try {
    require_safe(tr, kRom, {.motion = {.max_speed_rad_s = 1.0, .max_acceleration_rad_s2 = 6.0}});
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.problems().size(), 1u) << e.what();  // one problem per failed check; speed is the first found
    EXPECT_TRUE(contains(e.what(), "speed")) << e.what();
  }
  // A step is a true step: its reference speed is zero (the jump is the controller's business).
  EXPECT_TRUE(check_motion_limits(Trajectory::step({}), {}, 1e-3).ok);
}

// ---------------------------------------------------------------------------------------------------------------
// Real time

TEST(Trajectory, EvaluationAllocatesNothing) {
  const std::vector<Case> cases = all_cases();
  const Trajectory csv = Trajectory::from_csv_text(good_csv(), "good.csv", kRom);
  double sink = 0.0;
  {
    test::AllocationScope scope;
    for (const Case& c : cases)
      for (double t = -1.0; t < c.tr.duration_s() + 1.0; t += 0.0137) sink += c.tr.evaluate(t).q.sum();
    Reference r;
    for (double t = 0.0; t < 1.0; t += 0.001) {
      csv.evaluate(t, &r);
      sink += r.qdd.sum();
    }
    EXPECT_EQ(scope.count(), 0u);
  }
  EXPECT_TRUE(std::isfinite(sink));
}

TEST(Trajectory, CopiesShareSampledDataAndAgree) {
  const Trajectory a = Trajectory::from_csv_text(good_csv(), "good.csv", kRom);
  const Trajectory b = a;  // NOLINT(performance-unnecessary-copy-initialization)
  for (double t : spread(0.0, 1.0, 9)) EXPECT_EQ(a.evaluate(t).q, b.evaluate(t).q);
  const Trajectory d;
  EXPECT_EQ(d.duration_s(), 0.0);
  EXPECT_EQ(d.evaluate(1.0).q, Vec2::Zero());
}

// from_csv reads only a regular file up to the CSV limit (64 MiB), of UTF-8 text: a FIFO would block, /dev/zero
// never end.
TEST(TrajectoryCsv, OnlyRegularUtf8FilesAreRead) {
  const std::string fifo = ::testing::TempDir() + "traj-fifo-" + std::to_string(::getpid()) + ".csv";
  std::remove(fifo.c_str());
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& path : {fifo, std::string("/dev/zero")}) {
    try {
      Trajectory::from_csv(path, kRom);
      ADD_FAILURE() << path << " read";
    } catch (const Error& e) {
      EXPECT_TRUE(contains(e.what(), path + ": is a ")) << e.what();
      EXPECT_TRUE(contains(e.what(), "expected a regular CSV file")) << e.what();
    }
  }
  std::remove(fifo.c_str());
  try {
    Trajectory::from_csv_text("t_s,theta_deg,phi_deg,note\n0,0,0,caf\xe9\n0.01,0,0,x\n", "l.csv", kRom);
    ADD_FAILURE() << "Latin-1 read";
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), "l.csv: byte 0xe9 at line 2, column 10 is not valid UTF-8")) << e.what();
  }
}
