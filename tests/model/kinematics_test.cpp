#include "softankle/model/kinematics.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <vector>

#include <Eigen/Dense>

#include "support/alloc_counter.hpp"

using namespace softankle;
using namespace softankle::model;

namespace {
const Geometry kG{};

Mat32 numeric_jacobian(const Geometry& g, const Vec2& q, double h = 1e-6) {
  Mat32 J;
  for (int j = 0; j < 2; ++j) {
    Vec2 dq = Vec2::Zero();
    dq[j] = h;
    J.col(j) = (wire_lengths(g, q + dq) - wire_lengths(g, q - dq)) / (2 * h);
  }
  return J;
}
}  // namespace

TEST(Kinematics, RotationIsOrthonormalAndMatchesPaperEq1) {
  const Vec2 q(deg2rad(12.0), deg2rad(-7.0));
  const Mat3 R = rotation(q);
  EXPECT_NEAR((R * R.transpose() - Mat3::Identity()).norm(), 0.0, 1e-14);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
  const Mat3 Ry = Eigen::AngleAxisd(q[1], Vec3::UnitY()).toRotationMatrix();
  const Mat3 Rx = Eigen::AngleAxisd(q[0], Vec3::UnitX()).toRotationMatrix();
  EXPECT_NEAR((R - Ry * Rx).norm(), 0.0, 1e-14);
}

TEST(Kinematics, RotationDerivativesMatchCentralDifferences) {
  const Vec2 q(0.3, -0.2);
  Mat3 dRt, dRp;
  rotation_derivatives(q, &dRt, &dRp);
  const double h = 1e-6;
  const Mat3 nt = (rotation(q + Vec2(h, 0)) - rotation(q - Vec2(h, 0))) / (2 * h);
  const Mat3 np = (rotation(q + Vec2(0, h)) - rotation(q - Vec2(0, h))) / (2 * h);
  EXPECT_LT((dRt - nt).norm(), 1e-9);
  EXPECT_LT((dRp - np).norm(), 1e-9);
}

TEST(Kinematics, AngularVelocityMapMatchesRotationRate) {
  // omega' skew = R^T dR/dt
  const Vec2 q(0.25, 0.4), qd(0.7, -1.1);
  Mat3 dRt, dRp;
  rotation_derivatives(q, &dRt, &dRp);
  const Mat3 W = rotation(q).transpose() * (dRt * qd[0] + dRp * qd[1]);
  const Vec3 w(W(2, 1), W(0, 2), W(1, 0));
  EXPECT_NEAR((W + W.transpose()).norm(), 0.0, 1e-12);
  EXPECT_LT((w - angular_velocity_map(q) * qd).norm(), 1e-12);
}

TEST(Kinematics, HomeLengthsAndDocumentedDisplacements) {
  const Vec3 l0 = home_lengths(kG);
  EXPECT_NEAR(l0[0], 0.2010, 5e-5);
  EXPECT_NEAR(l0[1], 0.2042, 5e-5);
  EXPECT_NEAR(l0[2], 0.2042, 5e-5);
  const Vec3 dphi = wire_lengths(kG, Vec2(0, deg2rad(10))) - l0;
  EXPECT_NEAR(dphi[0] * 1e3, -12.2, 0.1);
  EXPECT_NEAR(dphi[1] * 1e3, 8.6, 0.1);
  EXPECT_NEAR(dphi[2] * 1e3, 8.6, 0.1);
  const Vec3 dth = wire_lengths(kG, Vec2(deg2rad(10), 0)) - l0;
  EXPECT_NEAR(dth[0] * 1e3, 0.0, 0.1);
  EXPECT_NEAR(dth[1] * 1e3, 10.4, 0.1);
  EXPECT_NEAR(dth[2] * 1e3, -10.4, 0.1);
}

TEST(Kinematics, MirrorSymmetryOfWires2And3) {
  // Wires 2 and 3 mirror each other across the X-Z plane: l2(theta, phi) = l3(-theta, phi).
  for (double th = -0.4; th <= 0.4; th += 0.1) {
    for (double ph = -0.4; ph <= 0.4; ph += 0.1) {
      const Vec3 a = wire_lengths(kG, Vec2(th, ph));
      const Vec3 b = wire_lengths(kG, Vec2(-th, ph));
      EXPECT_NEAR(a[1], b[2], 1e-14);
      EXPECT_NEAR(a[0], b[0], 1e-14);
    }
  }
}

TEST(Kinematics, AnalyticJacobianMatchesCentralDifferences) {
  for (double th = -0.45; th <= 0.45; th += 0.05) {
    for (double ph = -0.45; ph <= 0.45; ph += 0.05) {
      const Vec2 q(th, ph);
      const Mat32 J = wire_jacobian(kG, q);
      EXPECT_LT((J - numeric_jacobian(kG, q)).cwiseAbs().maxCoeff(), 1e-9) << q.transpose();
    }
  }
}

TEST(Kinematics, JacobianOfAGeneralGeometry) {
  Geometry g;
  g.b_moving = {Vec3(0.05, 0.02, 0.01), Vec3(-0.03, 0.07, -0.005), Vec3(-0.06, -0.04, 0.0)};
  g.B_fixed = {Vec3(0.07, -0.01, 0.0), Vec3(-0.02, 0.05, 0.01), Vec3(-0.01, -0.08, 0.0)};
  g.P = Vec3(0.01, -0.005, 0.18);
  const Vec2 q(0.2, -0.3);
  EXPECT_LT((wire_jacobian(g, q) - numeric_jacobian(g, q)).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Kinematics, ActuatorPositionIsPositiveWhenMuscleContracts) {
  MuscleParams m;
  const auto s = actuator_state(kG, m, Vec2(0, deg2rad(10)));
  // phi = 10 deg shortens wire 1: muscle 1 contracts (x1 > 0, kappa1 > home), muscles 2, 3 extend.
  EXPECT_GT(s.actuator_m[0], 0.0);
  EXPECT_LT(s.actuator_m[1], 0.0);
  EXPECT_NEAR(s.contraction[0], m.home_contraction + s.actuator_m[0] / m.nominal_length_m, 1e-15);
  const auto h = actuator_state(kG, m, Vec2::Zero());
  EXPECT_NEAR(h.actuator_m.norm(), 0.0, 1e-15);
  EXPECT_NEAR((h.contraction - Vec3::Constant(m.home_contraction)).norm(), 0.0, 1e-15);
}

TEST(Kinematics, ForwardOfInverseIsIdentityOverTheWorkspace) {
  int worst_iters = 0;
  double worst_err = 0.0;
  for (double th = -25.0; th <= 25.0; th += 2.5) {
    for (double ph = -25.0; ph <= 25.0; ph += 2.5) {
      const Vec2 q(deg2rad(th), deg2rad(ph));
      const Vec3 x = actuator_from_lengths(kG, wire_lengths(kG, q));
      const FkResult r = forward_kinematics(kG, x);
      ASSERT_TRUE(r.converged) << th << " " << ph;
      worst_err = std::max(worst_err, (r.q - q).cwiseAbs().maxCoeff());
      worst_iters = std::max(worst_iters, r.iterations);
      EXPECT_LT(r.residual_m, 1e-12);
    }
  }
  EXPECT_LT(worst_err, 1e-10);
  EXPECT_LE(worst_iters, 10);
}

TEST(Kinematics, ForwardKinematicsReportsUnreachableInput) {
  const FkResult r = forward_kinematics(kG, Vec3(0.05, 0.05, 0.05));  // all three muscles 50 mm shorter
  EXPECT_FALSE(r.converged);
  EXPECT_GT(r.residual_m, 1e-4);
}

TEST(Kinematics, ForwardKinematicsAllocatesNothing) {
  const Vec3 x = actuator_from_lengths(kG, wire_lengths(kG, Vec2(0.1, -0.05)));
  test::AllocationScope scope;
  const FkResult r = forward_kinematics(kG, x);
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_TRUE(r.converged);
}

TEST(Kinematics, NullVectorIsInTheNullSpaceOfJt) {
  for (double th = -0.4; th <= 0.4; th += 0.1) {
    const Vec2 q(th, -0.2);
    const Mat32 J = wire_jacobian(kG, q);
    const Vec3 n = null_vector(J);
    EXPECT_NEAR(n.norm(), 1.0, 1e-12);
    EXPECT_LT((J.transpose() * n).norm(), 1e-14);
  }
}

TEST(Kinematics, RehabilitationRangeIsTensionFeasible) {
  // Over +-25 deg the three muscles can hold any torque with positive tensions.
  for (const auto& p : workspace_grid(kG, deg2rad(25.0), deg2rad(1.0))) {
    EXPECT_TRUE(p.feasible) << rad2deg(p.q[0]) << " " << rad2deg(p.q[1]);
    EXPECT_GT(p.margin, 0.05);
  }
}

TEST(Kinematics, WorkspaceGridSizeIsComputedIn64Bits) {
  EXPECT_EQ(workspace_grid_points(deg2rad(30.0), deg2rad(1.0)), 61u * 61u);
  EXPECT_EQ(workspace_grid_points(deg2rad(30.0), deg2rad(0.01)), 6001u * 6001u);  // 36 012 001: past the maximum
  EXPECT_EQ(workspace_grid_points(deg2rad(10.0), deg2rad(0.01)), kMaxWorkspaceGridPoints);
  EXPECT_EQ(workspace_grid_points(deg2rad(30.0), deg2rad(1e-8)), std::numeric_limits<std::uint64_t>::max());
  EXPECT_EQ(workspace_grid_points(1.0, 0.0), 0u);
  EXPECT_EQ(workspace_grid_points(std::nan(""), 0.1), 0u);
  // a grid past the maximum is refused, not wrapped around (1e-8 deg used to give "1 of 1 poses")
  EXPECT_THROW(workspace_grid(kG, deg2rad(30.0), deg2rad(1e-8)), std::invalid_argument);
  EXPECT_THROW(workspace_grid(kG, deg2rad(30.0), deg2rad(0.01)), std::invalid_argument);
}

TEST(Kinematics, WorkspaceGridReportsProgressRowByRow) {
  std::vector<double> seen;
  const auto pts = workspace_grid(kG, deg2rad(10.0), deg2rad(2.0), [&](double f) { seen.push_back(f); });
  EXPECT_EQ(pts.size(), 121u);
  ASSERT_EQ(seen.size(), 11u);
  EXPECT_DOUBLE_EQ(seen.back(), 1.0);
  EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
}

TEST(Kinematics, DegenerateGeometryIsNotFeasible) {
  // All three wires on one side of the pivot cannot balance a torque that pulls that side down.
  Geometry g;
  g.b_moving = {Vec3(0.07, 0.0, 0.0), Vec3(0.06, 0.03, 0.0), Vec3(0.06, -0.03, 0.0)};
  g.B_fixed = {Vec3(0.05, 0.0, 0.0), Vec3(0.05, 0.03, 0.0), Vec3(0.05, -0.03, 0.0)};
  EXPECT_FALSE(tension_feasible(g, Vec2::Zero()));
}

// Many poses at once: each row bit for bit what the one-pose calls give (actuator_state, wire_jacobian,
// tension_feasible), infeasible poses included; nothing allocated.
TEST(Kinematics, ManyPosesAreTheOnePoseCallsBitForBit) {
  const Geometry g;
  const MuscleParams m;
  constexpr std::size_t kN = 400;
  std::vector<double> q(2 * kN), l(3 * kN), a(3 * kN), c(3 * kN), j(6 * kN);
  std::unique_ptr<bool[]> f(new bool[kN]);
  for (std::size_t i = 0; i < kN; ++i) {  // a spiral out to 80 deg, past the tension-feasible region (~60 deg)
    const double r = deg2rad(80.0) * static_cast<double>(i) / kN, t = 0.37 * static_cast<double>(i);
    q[2 * i] = r * std::cos(t);
    q[2 * i + 1] = r * std::sin(t);
  }
  {
    test::AllocationScope scope;
    inverse_kinematics_rows(g, m, q.data(), kN, l.data(), a.data(), c.data(), j.data(), f.get());
    EXPECT_EQ(scope.count(), 0u);
  }
  std::size_t infeasible = 0;
  for (std::size_t i = 0; i < kN; ++i) {
    const Vec2 qi(q[2 * i], q[2 * i + 1]);
    const ActuatorState s = actuator_state(g, m, qi);
    const Mat32 J = wire_jacobian(g, qi);
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(l[3 * i + k], s.wire_length_m[k]) << i;
      ASSERT_EQ(a[3 * i + k], s.actuator_m[k] * 1e3) << i;
      ASSERT_EQ(c[3 * i + k], s.contraction[k] * 100) << i;
      ASSERT_EQ(j[6 * i + 2 * k], J(k, 0)) << i;
      ASSERT_EQ(j[6 * i + 2 * k + 1], J(k, 1)) << i;
    }
    ASSERT_EQ(f[i], tension_feasible(g, qi)) << i;
    infeasible += f[i] ? 0 : 1;
  }
  EXPECT_GT(infeasible, 0u);  // the spiral left the feasible region
  EXPECT_LT(infeasible, kN);
}
