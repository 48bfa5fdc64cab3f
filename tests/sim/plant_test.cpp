#include "softankle/sim/plant.hpp"

#include <gtest/gtest.h>

#include <cstring>

#include "softankle/core/random.hpp"
#include "softankle/model/dynamics.hpp"
#include "softankle/model/friction.hpp"
#include "softankle/model/muscle.hpp"
#include "softankle/model/kinematics.hpp"
#include "softankle/model/valve.hpp"
#include "softankle/sim/integrators.hpp"
#include "support/alloc_counter.hpp"

using namespace softankle;
using namespace softankle::sim;

namespace {
model::Subject subject1() {
  model::Subject s;
  s.id = 1;
  s.height_m = 1.75;
  s.weight_kg = 65.0;
  return s;
}

PlantConfig all_effects_with_subject() {
  PlantConfig c;
  c.robot = make_true_robot(model::RobotParams{}, model::TruthOffsets{}, 3);
  c.subject = subject1();
  c.seed = 11;
  return c;
}

ValveCommand hold_command(const Plant& p) {
  ValveCommand cmd;
  for (int i = 0; i < 3; ++i) {
    cmd.voltage_v[i] = model::valve_voltage_from_pressure(p.config().robot.valve, p.state().x.pressure_pa[i]);
  }
  return cmd;
}
}  // namespace

TEST(Plant, FreeFrictionlessUnactuatedEnergyIsConservedOver10s) {
  // A general body (full inertia tensor, off-axis centre of mass below the pivot) swinging freely, integrated
  // with RK4 at the plant's default step.
  PlantConfig c;
  c.robot.body.mass_kg = 2.0;
  c.robot.body.com = Vec3(0.01, -0.006, -0.04);
  Mat3 I;
  I << 0.014, 0.0012, -0.0008, 0.0012, 0.017, 0.0005, -0.0008, 0.0005, 0.021;
  c.robot.body.inertia_O = I;
  Plant plant(c);
  PlantContinuous x;
  x.q = Vec2(0.3, -0.2);
  x.qd = Vec2(1.5, 2.0);
  PlantInputs in;
  in.actuated = false;
  const double h = c.robot.integrator.control_period_s / c.robot.integrator.substeps;
  auto energy = [&](const PlantContinuous& s) {
    return model::kinetic_energy(plant.body(), s.q, s.qd) + model::potential_energy(plant.body(), s.q);
  };
  const double e0 = energy(x);
  const double scale = model::kinetic_energy(plant.body(), x.q, x.qd) + std::abs(model::potential_energy(plant.body(), x.q));
  StateVec<4> y;
  y << x.q, x.qd;
  auto f = [&](double t, const StateVec<4>& yy) {
    PlantContinuous s;
    s.q = yy.segment<2>(0);
    s.qd = yy.segment<2>(2);
    const PlantContinuous d = plant.derivative(s, in, t);
    StateVec<4> out;
    out << d.q, d.qd;
    return out;
  };
  double worst = 0.0, travelled = 0.0;
  const int steps = static_cast<int>(10.0 / h + 0.5);
  for (int k = 0; k < steps; ++k) {
    const StateVec<4> yn = rk4_step<4>(f, k * h, y, h);
    travelled += (yn.segment<2>(0) - y.segment<2>(0)).norm();
    y = yn;
    PlantContinuous s;
    s.q = y.segment<2>(0);
    s.qd = y.segment<2>(2);
    worst = std::max(worst, std::abs(energy(s) - e0) / scale);
  }
  EXPECT_LT(worst, 1e-6);
  EXPECT_GT(travelled, 5.0);  // it really moved
}

// The joint's friction takes energy out at every state: its power in the plant's own derivative (the difference of
// the accelerations with and without it, through the mass matrix) is q_dot^T tau_f < 0, and it is the friction law's.
TEST(Plant, TheJointsFrictionTakesEnergyOutAtEveryState) {
  PlantConfig on = all_effects_with_subject();
  PlantConfig off = on;
  off.robot.effects.joint_friction = false;
  Plant with(on), without(off);
  with.reset(Vec2(0.05, -0.05), 60.0);
  without.reset(Vec2(0.05, -0.05), 60.0);
  Rng rng(5);
  for (int n = 0; n < 200; ++n) {
    PlantContinuous x = with.state().x;
    x.q = Vec2(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3));
    // Slow as near rest (the smoothed Coulomb term's steep part) and fast.
    const double speed = n % 2 == 0 ? 0.02 : 1.5;
    x.qd = Vec2(rng.uniform(-speed, speed), rng.uniform(-speed, speed));
    PlantInputs in;
    in.target_pa = Vec3(2.5e5, 3.2e5, 2.8e5);
    const Vec2 dqdd = with.derivative(x, in, 0.0).qd - without.derivative(x, in, 0.0).qd;
    const double power = x.qd.dot(model::mass_matrix(with.body(), x.q) * dqdd);
    const double law = x.qd.dot(model::joint_friction_torque(on.robot.effects, x.qd));
    EXPECT_LT(power, 0.0) << "friction puts energy in at qd = " << x.qd.transpose();
    EXPECT_NEAR(power, law, 1e-9 + 1e-6 * std::abs(law)) << n;
  }
}

// At constant valve commands the platform comes to rest: no limit cycle. (With the joint's friction applied along the
// velocity instead of against it, rest at low pressures was unstable: a 5-7 Hz roll oscillation of about 0.1 deg.)
TEST(Plant, ConstantLowPressuresComeToRest) {
  PlantConfig c;
  c.robot = make_true_robot(model::RobotParams{}, model::TruthOffsets{}, 2);
  Plant plant(c);
  plant.reset();
  ValveCommand cmd;
  const double bar[3] = {1.1, 1.3, 1.3};
  for (int i = 0; i < 3; ++i) cmd.voltage_v[i] = model::valve_voltage_from_pressure(c.robot.valve, bar[i] * 1e5);
  const double dt = c.robot.integrator.control_period_s;
  Vec2 lo = Vec2::Constant(1e9), hi = Vec2::Constant(-1e9);
  for (int k = 0; k < static_cast<int>(9.0 / dt); ++k) {
    plant.step(cmd);
    if (k * dt < 3.0) continue;  // the approach to the rest
    lo = lo.cwiseMin(plant.state().x.q);
    hi = hi.cwiseMax(plant.state().x.q);
  }
  const Vec2 swing_deg = (hi - lo) * (180.0 / 3.14159265358979323846);
  EXPECT_LT(swing_deg.maxCoeff(), 1e-3) << "peak to peak over 3-9 s: theta " << swing_deg[0] << " deg, phi "
                                        << swing_deg[1] << " deg";
}

TEST(Plant, Rk4AgreesWithAdaptiveReference) {
  PlantConfig c = all_effects_with_subject();
  Plant plant(c);
  plant.reset(Vec2(0.05, -0.05), 60.0);
  PlantInputs in;
  in.target_pa = Vec3(2.5e5, 3.2e5, 2.8e5);
  const PlantContinuous x0 = plant.state().x;
  auto pk = [](const PlantContinuous& s) {
    StateVec<10> v;
    v << s.q, s.qd, s.pressure_pa, s.hysteresis_z;
    return v;
  };
  auto up = [](const StateVec<10>& v) {
    PlantContinuous s;
    s.q = v.segment<2>(0);
    s.qd = v.segment<2>(2);
    s.pressure_pa = v.segment<3>(4);
    s.hysteresis_z = v.segment<3>(7);
    return s;
  };
  auto f = [&](double t, const StateVec<10>& v) { return pk(plant.derivative(up(v), in, t)); };
  StateVec<10> y = pk(x0);
  const double h = 0.5e-3;
  for (int k = 0; k < 1000; ++k) y = rk4_step<10>(f, k * h, y, h);
  AdaptiveReport rep;
  AdaptiveOptions opt;
  opt.rel_tol = 1e-11;
  opt.abs_tol = 1e-13;
  const StateVec<10> ref = integrate_adaptive<10>(f, 0.0, pk(x0), 0.5, opt, &rep);
  ASSERT_TRUE(rep.ok);
  EXPECT_LT((y.segment<2>(0) - ref.segment<2>(0)).norm(), 1e-6);  // angles to a micro-radian
  EXPECT_LT((y.segment<3>(4) - ref.segment<3>(4)).norm() / 1e5, 1e-5);  // pressures to 1 Pa
  EXPECT_GT((ref.segment<2>(0) - x0.q).norm(), 1e-3);  // the test moved the platform
}

TEST(Plant, HoldsHomeWithPretension) {
  PlantConfig c;
  c.sensor_noise = false;
  c.robot.effects.valve_accuracy = false;  // the regulator's static error would tilt it slightly
  Plant plant(c);
  plant.reset(Vec2::Zero(), 60.0);
  const ValveCommand cmd = hold_command(plant);
  for (int k = 0; k < 500; ++k) plant.step(cmd);
  EXPECT_LT(plant.state().x.q.norm(), deg2rad(0.2));
  for (int i = 0; i < 3; ++i) EXPECT_GT(plant.state().wire_tension_n[i], 55.0);
}

TEST(Plant, RaisingMuscleOnePressureTiltsToeDown) {
  // Muscle 1 pulls b1 (toward the toe) down: phi (plantarflexion) grows.
  PlantConfig c;
  c.sensor_noise = false;
  Plant plant(c);
  plant.reset();
  ValveCommand cmd = hold_command(plant);
  cmd.voltage_v[0] += 0.5;
  for (int k = 0; k < 1000; ++k) plant.step(cmd);
  EXPECT_GT(plant.state().x.q[1], deg2rad(1.0));
  EXPECT_NEAR(plant.state().x.q[0], 0.0, deg2rad(0.2));  // symmetric: theta stays
}

TEST(Plant, ValvePressureFollowsWithDeadTime) {
  PlantConfig c;
  c.robot.effects.valve_accuracy = false;
  Plant plant(c);
  plant.reset();
  const double p0 = plant.state().x.pressure_pa[0];
  ValveCommand cmd = hold_command(plant);
  cmd.voltage_v[0] = model::valve_voltage_from_pressure(c.robot.valve, p0 + 0.5e5);
  const double td = model::valve_dead_time(c.robot.valve, p0);
  int moved_at = -1;
  for (int k = 0; k < 300; ++k) {
    plant.step(cmd);
    if (moved_at < 0 && plant.state().x.pressure_pa[0] > p0 + 100.0) moved_at = k + 1;
  }
  ASSERT_GT(moved_at, 0);
  EXPECT_NEAR(moved_at * 1e-3, td, 3e-3);
  EXPECT_NEAR(plant.state().x.pressure_pa[0], p0 + 0.5e5, 200.0);
}

TEST(Plant, StepAllocatesNothingWithSubjectAndEveryEffect) {
  Plant plant(all_effects_with_subject());
  plant.mutable_state().external.force_fixed = Vec3(0, 0, -10);
  const ValveCommand cmd = hold_command(plant);
  Measurements m;
  plant.step(cmd);
  test::AllocationScope scope;
  for (int k = 0; k < 100; ++k) {
    plant.step(cmd);
    plant.measure(&m);
  }
  EXPECT_EQ(scope.count(), 0u);
}

TEST(Plant, SameSeedIsBitIdenticalDifferentSeedDiffers) {
  auto run = [](std::uint64_t seed) {
    PlantConfig c = all_effects_with_subject();
    c.seed = seed;
    Plant plant(c);
    ValveCommand cmd = hold_command(plant);
    Measurements m;
    std::vector<double> out;
    for (int k = 0; k < 300; ++k) {
      cmd.voltage_v[0] = 2.0 + 0.3 * std::sin(k * 0.01);
      plant.step(cmd);
      plant.measure(&m);
      out.push_back(m.angles_rad[0]);
      out.push_back(m.actuator_m[1]);
      out.push_back(plant.state().x.q[1]);
    }
    return out;
  };
  const auto a = run(5), b = run(5), c = run(6);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size() * sizeof(double)));
  EXPECT_NE(0, std::memcmp(a.data(), c.data(), a.size() * sizeof(double)));
}

// The first RK4 stage of a period reuses the state terms update_outputs() computed at the end of the last one
// (first same as last). A state changed from outside, or a muscle that bursts, between two periods must not get the
// stale stage: a plant left to notice the change itself steps exactly as one whose outputs were recomputed.
TEST(Plant, TheReusedFirstStageIsDroppedWhenTheStateOrABurstChanges) {
  const PlantConfig c = all_effects_with_subject();
  Plant a(c), b(c);
  const ValveCommand cmd = hold_command(a);
  for (int k = 0; k < 20; ++k) {
    a.step(cmd);
    b.step(cmd);
  }
  auto perturb = [](Plant& p, int what) {
    if (what == 0) p.mutable_state().x.qd[0] += 0.3;
    if (what == 1) p.mutable_state().x.pressure_pa[2] *= 1.2;
    if (what == 2) p.mutable_state().faults.burst[1] = true;
  };
  for (int what = 0; what < 3; ++what) {
    perturb(a, what);
    perturb(b, what);
    b.update_outputs();  // b's first stage is recomputed at the changed state; a must notice the change itself
    a.step(cmd);
    b.step(cmd);
    EXPECT_LT((a.state().x.q - b.state().x.q).norm(), 1e-15) << what;
    EXPECT_LT((a.state().x.qd - b.state().x.qd).norm(), 1e-12) << what;
    EXPECT_LT((a.state().x.pressure_pa - b.state().x.pressure_pa).norm(), 1e-6) << what;
  }
  // And the reuse is exact where nothing changed: a derivative at the present state equals the stage that was kept.
  Plant fresh(c);
  for (int k = 0; k < 20; ++k) fresh.step(cmd);
  Plant copy = fresh;
  copy.update_outputs();  // recomputed from scratch at the same state
  fresh.step(cmd);
  copy.step(cmd);
  EXPECT_LT((fresh.state().x.qd - copy.state().x.qd).norm(), 1e-12);
}

TEST(Plant, TrueRobotDiffersFromNominalAsConfigured) {
  const model::RobotParams nom;
  const model::TruthOffsets o;
  const model::RobotParams tr = make_true_robot(nom, o, 1);
  EXPECT_NEAR(tr.body.mass_kg, nom.body.mass_kg * 1.15, 1e-12);
  EXPECT_NEAR(tr.body.inertia_O(1, 1), nom.body.inertia_O(1, 1) * 1.15, 1e-12);
  EXPECT_NEAR((tr.body.com - nom.body.com - o.com_offset).norm(), 0.0, 1e-15);
  for (double s : tr.muscle_force_scale) EXPECT_NEAR(s, 0.9, 0.9 * o.muscle_spread + 1e-12);
  EXPECT_NEAR(tr.valve.time_constant_scale, 1.25, 1e-12);
  const model::RobotParams nn = make_nominal_robot(tr);
  EXPECT_FALSE(nn.effects.hysteresis || nn.effects.pulley_friction || nn.effects.joint_friction ||
               nn.effects.muscle_damping || nn.effects.valve_accuracy);
}

TEST(Plant, SupplyLossAndBurstMuscleDoNotCrash) {
  Plant plant(all_effects_with_subject());
  ValveCommand cmd = hold_command(plant);
  plant.mutable_state().faults.supply_scale = 0.0;
  plant.mutable_state().faults.burst[0] = true;
  for (int k = 0; k < 2000; ++k) plant.step(cmd);
  EXPECT_TRUE(plant.state().x.q.allFinite());
  EXPECT_LT(plant.state().x.pressure_pa.maxCoeff(), 1e4);
  EXPECT_EQ(plant.state().muscle_force_n[0], 0.0);
}

TEST(Plant, NanCommandIsTreatedAsVent) {
  Plant plant(all_effects_with_subject());
  ValveCommand cmd = hold_command(plant);
  cmd.voltage_v[1] = std::numeric_limits<double>::quiet_NaN();
  for (int k = 0; k < 500; ++k) plant.step(cmd);
  EXPECT_TRUE(plant.state().x.pressure_pa.allFinite());
  EXPECT_LT(plant.state().x.pressure_pa[1], 2e4);
}

// A vented regulator's play comes down with it: the command after a vent rises from zero, so it regulates on the
// rising side of the band (half a band under the command), as a fresh regulator would, not on the falling side
// where the play stood before the vent.
TEST(Plant, ACommandAfterAVentRisesFromZero) {
  PlantConfig c = all_effects_with_subject();
  c.robot.valve.repeatability_fs = 0.0;  // the regulated pressure is the command, the bow and the play
  Plant plant(c);
  const auto& v = plant.config().robot.valve;
  const double band = v.hysteresis_fs * model::valve_full_scale(v);
  ValveCommand cmd = hold_command(plant);
  for (int k = 0; k < 100; ++k) plant.step(cmd);  // the play stands at the starting pressures
  ValveCommand vent = cmd;
  vent.vent = true;
  for (int k = 0; k < 50; ++k) plant.step(vent);
  EXPECT_EQ(plant.state().last_command_pa[0], 0.0);
  const double p1 = 1.2e5;  // below muscle 1's starting pressure
  ValveCommand again = cmd;
  again.voltage_v[0] = model::valve_voltage_from_pressure(v, p1);
  plant.step(again);
  const double pc = model::valve_pressure_from_voltage(v, again.voltage_v[0]);
  EXPECT_NEAR(plant.state().last_command_pa[0], model::valve_accuracy_error(v, pc, 0.0, +1), 1e-6);
  EXPECT_LT(plant.state().last_command_pa[0], model::valve_accuracy_error(v, pc, 0.0, 0) - 0.4 * band);
}

TEST(Plant, FusedDerivativeEqualsTheModelFunctions) {
  // The plant's derivative (trigonometry computed once) against the same physics assembled from the model
  // library's functions, at random states with a subject, an external force and every effect on.
  PlantConfig c = all_effects_with_subject();
  c.robot.body.inertia_O(0, 1) = c.robot.body.inertia_O(1, 0) = 0.0011;  // general inertia
  c.robot.body.inertia_O(1, 2) = c.robot.body.inertia_O(2, 1) = -0.0007;
  Plant plant(c);
  plant.mutable_state().external.force_fixed = Vec3(3.0, -2.0, -20.0);
  const auto& rp = plant.config().robot;
  const model::Subject& s = *plant.config().subject;
  Rng rng(99);
  for (int n = 0; n < 50; ++n) {
    PlantContinuous x;
    x.q = Vec2(rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4));
    x.qd = Vec2(rng.uniform(-2, 2), rng.uniform(-2, 2));
    x.pressure_pa = Vec3(rng.uniform(1e5, 5e5), rng.uniform(1e5, 5e5), rng.uniform(1e5, 5e5));
    x.hysteresis_z = Vec3(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    PlantInputs in;
    in.target_pa = Vec3(3e5, 2e5, 4e5);
    in.profile_torque = Vec2(0.4, -0.3);
    const PlantContinuous d = plant.derivative(x, in, 0.0);
    Vec3 l;
    Mat32 J;
    model::wire_lengths_and_jacobian(rp.geometry, x.q, &l, &J);
    const Vec3 ldot = J * x.qd;
    const Vec3 kappa = model::contraction_from_lengths(rp.geometry, rp.muscle, l);
    Vec3 T;
    for (int i = 0; i < 3; ++i) {
      const double F = model::plant_muscle_force(rp.muscle, rp.effects, x.pressure_pa[i], kappa[i],
                                                 -ldot[i] / rp.muscle.nominal_length_m, x.hysteresis_z[i]) *
                       rp.muscle_force_scale[static_cast<std::size_t>(i)];
      T[i] = model::capstan_platform_tension(rp.effects, F, ldot[i]);
    }
    const Vec3 a = s.ankle_offset;
    const Vec3 f = -s.tissue_stiffness_n_per_m * (model::rotation(x.q) * a - a) -
                   s.tissue_damping_ns_per_m * (model::point_jacobian(x.q, a) * x.qd);
    const Vec2 tau = model::wire_torque(J, T) + model::joint_friction_torque(rp.effects, x.qd) +
                     model::passive_torque(s.impedance, s.rom, x.q, x.qd) + in.profile_torque +
                     model::point_force_torque(x.q, a, f) +
                     model::point_force_torque(x.q, plant.state().external.point_moving,
                                               plant.state().external.force_fixed);
    const Vec2 qdd = model::forward_dynamics(plant.body(), x.q, x.qd, tau);
    EXPECT_LT((d.qd - qdd).norm(), 1e-9 * (1.0 + qdd.norm())) << n;
    EXPECT_EQ(d.q, x.qd);
    // With a reference pose near x.q (as the RK4 stages get it), the trigonometry comes from the angle-addition
    // series instead of the library, and the derivative is the same to rounding; a reference farther than
    // 0.05 rad is ignored.
    for (const double offset : {rng.uniform(-0.049, 0.049), 0.3}) {
      PlantInputs near = in;
      near.pose_ref_q = x.q + Vec2(offset, -0.7 * offset);
      for (int j = 0; j < 2; ++j) {
        near.pose_ref_cos[j] = std::cos(near.pose_ref_q[j]);
        near.pose_ref_sin[j] = std::sin(near.pose_ref_q[j]);
      }
      const PlantContinuous dn = plant.derivative(x, near, 0.0);
      EXPECT_LT((dn.qd - d.qd).norm(), 1e-12 * (1.0 + qdd.norm())) << n << " offset " << offset;
      EXPECT_LT((dn.pressure_pa - d.pressure_pa).norm(), 1e-9 * (1.0 + d.pressure_pa.norm())) << n;
    }
  }
}
