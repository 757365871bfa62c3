// SPDX-License-Identifier: Apache-2.0
// The regressor against the model it is written from, by independent routes:
//   (1) Y_Q p = inverse_dynamics(make_model(unpack(p))) and Y p = J_q^-T Q + friction;
//   (2) each column = the central difference of the inverse dynamics in its parameter
//       (Q is linear in p, so the difference is exact but for round-off);
//   (3) per-strut columns: their sum over the struts is the shared column, and each is strut
//       j's chain alone (strut_chain_force of a model perturbed in that parameter, J_C^T F).
// States: seeded, poses within +-0.1 m / +-0.15 rad of home, twists ~1 m/s and 1 rad/s,
// accelerations ~10 m/s^2 and 10 rad/s^2.
#include "pkmd/identification/regressor.hpp"

#include <gtest/gtest.h>

#include "identification_fixtures.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "oracle/brute_force.hpp"
#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/dynamics/inverse_dynamics.hpp"
#include "pkmd/dynamics/opcount.hpp"
#include "alloc_counter.hpp"

namespace pkmd::ident {
namespace {

using fixtures::perturbed_machine;
using fixtures::some_friction;

struct State {
  Pose pose;
  Twist tw;
  Vec6 acc;
};

std::vector<State> states(const Machine& m, std::uint64_t seed, int count) {
  oracle::PoseSampler::Box box;
  box.xy = 0.10;
  box.dz = 0.07;
  box.angle = 0.15;
  oracle::PoseSampler rng(m, seed, box);
  std::vector<State> out;
  for (int i = 0; i < count; ++i) {
    State s;
    s.pose = rng.next();
    s.tw = rng.random_twist(1.0, 1.0);
    s.acc << rng.uniform_vec(10.0), rng.uniform_vec(10.0);
    out.push_back(s);
  }
  return out;
}

// The default machine with the platform's COM off every axis, products of inertia, and
// non-axisymmetric strut bodies: every column of the regressor is exercised.

IkData<double> ik_of(const Model& model, const Pose& p) {
  IkData<double> ik;
  EXPECT_EQ(inverse_kinematics_checked(model, p, ik), KinStatus::ok);
  return ik;
}

Vec6 Q_of(const Machine& m, const State& s) {
  const Model model = make_model(m);
  return inverse_dynamics(model, ik_of(model, s.pose), s.tw, s.acc);
}

Machine unpacked(const ParameterLayout& layout, const Eigen::VectorXd& p, const Machine& base) {
  Machine m;
  DriveFriction f;
  std::string why;
  EXPECT_TRUE(unpack(layout, p, base, m, f, &why)) << why;
  return m;
}

Regressor inertial(const Model& model, const ParameterLayout& layout, const State& s) {
  Regressor Y(6, layout.inertial_size());
  inertial_regressor(model, layout, ik_of(model, s.pose), s.tw, s.acc, Y);
  return Y;
}

TEST(Regressor, TimesParametersIsTheInverseDynamics) {
  const ParameterLayout layout;
  for (const Machine& machine : {default_machine(), perturbed_machine()}) {
    const Model model = make_model(machine);
    const Eigen::VectorXd p = pack(layout, machine, some_friction());
    const Machine back = unpacked(layout, p, machine);
    double worst = 0;
    for (const State& s : states(machine, 11, 200)) {
      const Vec6 Q = Q_of(back, s);
      const Vec6 Yp = inertial(model, layout, s) * p.head(layout.inertial_size());
      worst = std::max(worst, (Yp - Q).cwiseAbs().maxCoeff() / Q.cwiseAbs().maxCoeff());
      // And against the machine itself (pack/unpack add nothing).
      EXPECT_LT((Q - Q_of(machine, s)).cwiseAbs().maxCoeff(), 1e-10 * Q.cwiseAbs().maxCoeff());
    }
    std::printf("Y_Q p vs inverse dynamics: worst %.2e relative\n", worst);
    EXPECT_LT(worst, 1e-9);
  }
}

TEST(Regressor, DriveRegressorIsStrutForcesPlusFriction) {
  const ParameterLayout layout({.per_strut = false, .friction_offset = true});
  const Machine machine = perturbed_machine();
  const Model model = make_model(machine);
  const DriveFriction fr = some_friction();
  const Eigen::VectorXd p = pack(layout, machine, fr);
  constexpr double v_c = 0.05;  // [m/s]
  double worst = 0;
  int i = 0;
  for (const State& s : states(machine, 12, 200)) {
    const IkData<double> ik = ik_of(model, s.pose);
    const Mat6 Jq = actuator_jacobian(ik);
    // Drive speeds on both sides of the Coulomb ramp: every other twist scaled down.
    const StrutVec q_dot = Jq * s.tw * (i++ % 2 == 0 ? 0.02 : 1.0);
    const Twist tw = Jq.partialPivLu().solve(q_dot);
    ActuatorSpace as;
    ASSERT_EQ(as.compute(Jq, machine.min_jacobian_rcond), KinStatus::ok);
    StrutVec f = as.strut_forces(inverse_dynamics(model, ik, tw, s.acc));
    for (int j = 0; j < kNumStruts; ++j)
      f(j) += fr.coulomb(j) * std::clamp(q_dot(j) / v_c, -1.0, 1.0) + fr.viscous(j) * q_dot(j) + fr.offset(j);
    Regressor Y(6, layout.size());
    ASSERT_TRUE(drive_regressor(model, layout, ik, tw, s.acc, q_dot, v_c, Y));
    ASSERT_EQ(Y.cols(), layout.size());
    worst = std::max(worst, (Y * p - f).cwiseAbs().maxCoeff() / f.cwiseAbs().maxCoeff());
  }
  std::printf("drive Y p vs J_q^-T Q + friction: worst %.2e relative\n", worst);
  EXPECT_LT(worst, 1e-9);
}

TEST(Regressor, DriveRegressorRefusesASingularJacobian) {
  const ParameterLayout layout;
  Model model = make_model(default_machine());
  model.machine.min_jacobian_rcond = 0.99;  // no real pose is that well conditioned
  const IkData<double> ik = ik_of(make_model(default_machine()), model.machine.home_pose);
  Regressor Y(6, layout.size());
  EXPECT_FALSE(drive_regressor(model, layout, ik, Twist::Zero(), Vec6::Zero(), StrutVec::Zero(), 0.01, Y));
}

// Q is linear in p: a central difference with a large step is exact but for round-off.
TEST(Regressor, EachColumnIsTheDerivativeOfTheInverseDynamics) {
  const ParameterLayout layout;
  const Machine machine = perturbed_machine();
  const Model model = make_model(machine);
  const Eigen::VectorXd p = pack(layout, machine, {});
  const std::vector<std::string> still = {"ring.m", "ring.Iss", "ring.Ikk", "stator.m"};
  for (const State& s : states(machine, 13, 20)) {
    const Regressor Y = inertial(model, layout, s);
    const double scale = Q_of(machine, s).cwiseAbs().maxCoeff();
    for (int i = 0; i < layout.inertial_size(); ++i) {
      const double h = std::abs(p(i)) > 0 ? 0.1 * std::abs(p(i)) : 0.01;
      Eigen::VectorXd pp = p, pm = p;
      pp(i) += h;
      pm(i) -= h;
      const Vec6 fd = (Q_of(unpacked(layout, pp, machine), s) - Q_of(unpacked(layout, pm, machine), s)) / (2 * h);
      const double tol = 1e-11 * scale / h + 1e-9 * Y.col(i).cwiseAbs().maxCoeff();
      EXPECT_LT((fd - Y.col(i)).cwiseAbs().maxCoeff(), tol) << layout.info(i).name;
      if (std::find(still.begin(), still.end(), layout.info(i).name) != still.end()) {
        EXPECT_TRUE(Y.col(i).isZero(0.0)) << layout.info(i).name;
        EXPECT_LT(fd.cwiseAbs().maxCoeff(), 1e-11 * scale / h) << layout.info(i).name;
      } else {
        EXPECT_GT(Y.col(i).cwiseAbs().maxCoeff(), 1e-6) << layout.info(i).name << " moves nothing here";
      }
    }
  }
}

TEST(Regressor, PerStrutColumnsAreEachChainAlone) {
  const ParameterLayout shared, per({.per_strut = true, .friction_offset = false});
  ASSERT_EQ(per.inertial_size(), kPlatformParams + kNumStruts * (kRingParams + kStatorParams + kSliderParams));
  const Machine machine = perturbed_machine();
  const Model model = make_model(machine);
  const Eigen::VectorXd p = pack(shared, machine, {});
  const Vec3 g = machine.gravity;
  for (const State& s : states(machine, 14, 20)) {
    const Regressor Ys = inertial(model, shared, s), Yp = inertial(model, per, s);
    const double scale = Q_of(machine, s).cwiseAbs().maxCoeff();
    for (int k = 0; k < kPlatformParams; ++k) EXPECT_EQ(Yp.col(k), Ys.col(k));
    const int block = kRingParams + kStatorParams + kSliderParams;
    for (int i = 0; i < block; ++i) {
      const int cs = shared.ring(0) + i;
      Vec6 sum = Vec6::Zero();
      for (int j = 0; j < kNumStruts; ++j) sum += Yp.col(per.ring(j) + i);
      EXPECT_LT((sum - Ys.col(cs)).cwiseAbs().maxCoeff(), 1e-12 * scale) << shared.info(cs).name;

      // Strut j's chain alone, differenced in the shared parameter.
      const double h = std::abs(p(cs)) > 0 ? 0.1 * std::abs(p(cs)) : 0.01;
      Eigen::VectorXd pp = p, pm = p;
      pp(cs) += h;
      pm(cs) -= h;
      const Model mp = make_model(unpacked(shared, pp, machine)), mm = make_model(unpacked(shared, pm, machine));
      const IkData<double> ik = ik_of(model, s.pose);
      for (int j = 0; j < kNumStruts; ++j) {
        const Vec3& b = ik.b[j];
        const Vec3 w = s.tw.tail<3>();
        const Vec3 r_dot = s.tw.head<3>() + w.cross(b);
        const Vec3 r_ddot = s.acc.head<3>() + s.acc.tail<3>().cross(b) + w.cross(w.cross(b));
        const Vec3 F = (strut_chain_force(mp, j, ik.u[j], ik.q(j), r_dot, r_ddot, g) -
                        strut_chain_force(mm, j, ik.u[j], ik.q(j), r_dot, r_ddot, g)) /
                       (2 * h);
        Vec6 JtF;
        JtF << F, b.cross(F);
        const Vec6 col = Yp.col(per.ring(j) + i);
        EXPECT_LT((JtF - col).cwiseAbs().maxCoeff(), 1e-11 * scale / h + 1e-9 * col.cwiseAbs().maxCoeff())
            << per.info(per.ring(j) + i).name;
      }
    }
  }
}

// Off the RT path, but called per row of long recordings: Y is the caller's, nothing is allocated.
TEST(Regressor, InertialRegressorDoesNotAllocate) {
  const ParameterLayout layout({.per_strut = true, .friction_offset = true});
  const Model model = make_model(perturbed_machine());
  const State s = states(model.machine, 16, 1).front();
  const IkData<double> ik = ik_of(model, s.pose);
  Regressor Y(6, layout.inertial_size());
  const test::AllocationScope scope;
  inertial_regressor(model, layout, ik, s.tw, s.acc, Y);
  EXPECT_EQ(scope.count(), 0u);
}

// The regressor's cost in the operation counter, beside the inverse dynamics' (IK excluded
// from both). Only that it runs and gives finite counts is asserted; the figures are printed.
TEST(Regressor, CountsItsOperations) {
  const ParameterLayout layout;
  const Model model = make_model(default_machine());
  const State s = states(model.machine, 15, 1).front();
  IkData<Counted> ik;
  inverse_kinematics(model, PoseT<Counted>(s.pose.cast<Counted>()), ik);
  const TwistT<Counted> tw = s.tw.cast<Counted>();
  const Vec6T<Counted> acc = s.acc.cast<Counted>();
  RegressorT<Counted> Y(6, layout.inertial_size());

  op_counts() = {};
  inertial_regressor(model, layout, ik, tw, acc, Y);
  const OpCounts reg = op_counts();
  op_counts() = {};
  const Vec6T<Counted> Q = inverse_dynamics(model, ik, tw, acc);
  const OpCounts id = op_counts();

  const Regressor Yd = inertial(model, layout, s);
  for (int r = 0; r < 6; ++r) {
    EXPECT_TRUE(std::isfinite(Q(r).value()));
    for (int c = 0; c < Y.cols(); ++c) EXPECT_NEAR(Y(r, c).value(), Yd(r, c), 1e-12 * (1 + std::abs(Yd(r, c))));
  }
  std::printf("inertial_regressor: add %llu mul %llu div %llu sqrt %llu (arithmetic %llu)\n",
              static_cast<unsigned long long>(reg.add), static_cast<unsigned long long>(reg.mul),
              static_cast<unsigned long long>(reg.div), static_cast<unsigned long long>(reg.sqrt),
              static_cast<unsigned long long>(reg.arithmetic()));
  std::printf("inverse_dynamics:   add %llu mul %llu div %llu sqrt %llu (arithmetic %llu)\n",
              static_cast<unsigned long long>(id.add), static_cast<unsigned long long>(id.mul),
              static_cast<unsigned long long>(id.div), static_cast<unsigned long long>(id.sqrt),
              static_cast<unsigned long long>(id.arithmetic()));
  ::testing::Test::RecordProperty("regressor_arithmetic", std::to_string(reg.arithmetic()));
  ::testing::Test::RecordProperty("inverse_dynamics_arithmetic", std::to_string(id.arithmetic()));
  EXPECT_GT(reg.arithmetic(), 0u);
  EXPECT_GT(id.arithmetic(), 0u);
}

}  // namespace
}  // namespace pkmd::ident
