// SPDX-License-Identifier: Apache-2.0
// Inverse dynamics Q(lambda, theta_dot, theta_ddot) against the brute-force oracle: virtual
// power over all 19 bodies with accelerations differenced in time from geometry alone along
// smooth trajectories (tests/oracle). Every component is compared.
//
// Tolerance: 1e-6 per component, relative to its block (force [N] or moment [N m], see
// rel_blockwise). The oracle's own error is ~1e-10 here (its self-checks: time-step
// convergence, power balance, Lagrange's equations), so 1e-6 leaves four orders of margin for
// it and for round-off in the fast code, while the smallest modelled effects still move Q by
// 20 to 5000 times the tolerance: the struts' axial inertia 2e-5, the rings' inertia 1e-3,
// the asymmetry of the strut inertia 5e-3 (ToleranceResolvesTheSmallestTerms).
#include "pkmd/dynamics/inverse_dynamics.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "oracle_compare.hpp"
#include "pkmd/dynamics/mass_matrix.hpp"

namespace pkmd {
namespace {

using oracle::PoseSampler;

constexpr double kTol = 1e-6;
constexpr int kPoints = 50;
constexpr double kTimeSpacing = 0.05;  // 50 points over 2.5 s

Vec6 fast_Q(const Model& model, const Pose& p, const Twist& tw, const Vec6& acc) {
  const IkData<double> d = test::ik_of(model, p);
  return inverse_dynamics(model, d, tw, acc);
}

Machine zero_gravity(Machine m) {
  m.gravity.setZero();
  return m;
}

// Worst blockwise error along one trajectory, fast code fed with the oracle's pose, twist
// and acceleration.
double worst_along(const Machine& machine, const oracle::Trajectory& traj) {
  const Model model = make_model(machine);
  double worst = 0;
  for (int i = 0; i < kPoints; ++i) {
    const oracle::DynamicsSample s = oracle::inverse_dynamics(machine, traj, kTimeSpacing * i);
    EXPECT_TRUE(oracle::in_workspace(machine, s.rE, s.RE));
    worst = std::max(worst, test::rel_blockwise(fast_Q(model, s.pose, s.theta_dot, s.theta_ddot), s.Q));
  }
  return worst;
}

TEST(InverseDynamics, MatchesOracleAlongSmoothTrajectories) {
  const Machine machine = default_machine();
  for (std::uint64_t seed : {301u, 302u, 303u, 304u}) {
    const double worst = worst_along(machine, oracle::smooth_trajectory(machine, seed));
    test::record("worst_rel_seed_" + std::to_string(seed), worst);
    EXPECT_LT(worst, kTol) << "seed " << seed;
  }
}

TEST(InverseDynamics, MatchesOracleForAsymmetricBodies) {
  const Machine machine = oracle::asymmetric_machine();
  for (std::uint64_t seed : {311u, 312u, 313u}) {
    const double worst = worst_along(machine, oracle::smooth_trajectory(machine, seed));
    test::record("worst_rel_seed_" + std::to_string(seed), worst);
    EXPECT_LT(worst, kTol) << "seed " << seed;
  }
}

// The platform with products of inertia (its axes not principal) and its COM off all three
// axes: the full tensor in the platform term. Also: the products move Q by far more than the
// tolerance, so the comparison sees them.
TEST(InverseDynamics, MatchesOracleWithPlatformInertiaProducts) {
  const Machine machine = oracle::inertia_products_machine();
  Machine diagonal = machine;
  diagonal.platform.products.setZero();
  for (std::uint64_t seed : {315u, 316u}) {
    const oracle::Trajectory traj = oracle::smooth_trajectory(machine, seed);
    const double worst = worst_along(machine, traj);
    test::record("worst_rel_seed_" + std::to_string(seed), worst);
    EXPECT_LT(worst, kTol) << "seed " << seed;
    double effect = 0;
    for (int i = 0; i < kPoints; ++i) {
      const double t = kTimeSpacing * i;
      const Vec6 Q = oracle::inverse_dynamics(machine, traj, t).Q;
      effect = std::max(effect, test::rel_blockwise(oracle::inverse_dynamics(diagonal, traj, t).Q, Q));
    }
    test::record("largest_rel_effect_products_seed_" + std::to_string(seed), effect);
    EXPECT_GT(effect, 100 * kTol) << "seed " << seed;
  }
}

// Gravity alone: Q(lambda, 0, 0)_i = dV/d eps along theta_dot = e_i, V the potential energy
// of all 19 bodies, by 4th-order central differences of the oracle's V (error ~1e-12).
TEST(InverseDynamics, GravityTermIsThePotentialGradient) {
  for (const auto& [name, machine_of_name] : test::test_machines()) {
    const Machine& machine = machine_of_name;  // a plain reference: lambdas below capture it (clang 14)
    const Model model = make_model(machine);
    PoseSampler rng(machine, 321);
    double worst = 0;
    for (int i = 0; i < 200; ++i) {
      const Pose p = rng.next();
      const Vec3 rE = p.head<3>();
      const Mat3 RE = oracle::rotation_from_pose(p);
      const double e = 1e-3;
      Vec6 grad;
      for (int k = 0; k < 6; ++k) {
        const Twist dir = Twist::Unit(k);
        auto V = [&](double s) {
          return oracle::potential_energy(machine, rE + dir.head<3>() * s,
                                          oracle::rotation_exp(dir.tail<3>() * s) * RE);
        };
        grad(k) = (V(-2 * e) - 8 * V(-e) + 8 * V(e) - V(2 * e)) / (12 * e);
      }
      worst = std::max(worst, test::rel_blockwise(fast_Q(model, p, Twist::Zero(), Vec6::Zero()), grad));
    }
    test::record(std::string("worst_rel_") + name, worst);
    EXPECT_LT(worst, 1e-8) << name;
  }
}

// No gravity, no acceleration: Q is the velocity term c(lambda, theta_dot) alone. It is not
// small, and it matches the oracle (bodies moved along the constant twist). The oracle's time
// step is 4 ms here: along a constant twist the truncation error stays ~1e-12 and the
// round-off (~ eps |x| / dt^2) is 16 times smaller than at the default 1 ms, which matters
// because c is small compared to the positions it is differenced from.
TEST(InverseDynamics, VelocityTermMatchesOracle) {
  for (const auto& [name, base] : test::test_machines()) {
    const Machine machine = zero_gravity(base);
    const Model model = make_model(machine);
    PoseSampler rng(machine, 331);
    double worst = 0, smallest = 1e300, largest = 0;
    for (int i = 0; i < 200; ++i) {
      const Pose p = rng.next();
      const Twist tw = rng.random_twist(1.5, 2.0);
      const oracle::DynamicsSample s = oracle::inverse_dynamics(
          machine, oracle::constant_twist_trajectory(p.head<3>(), oracle::rotation_from_pose(p), tw), 0.0, 4e-3);
      const Vec6 Q = fast_Q(model, p, tw, Vec6::Zero());
      worst = std::max(worst, test::rel_blockwise(Q, s.Q));
      smallest = std::min(smallest, s.Q.head<3>().norm());
      largest = std::max(largest, s.Q.head<3>().norm());
    }
    test::record(std::string("worst_rel_") + name, worst);
    test::record(std::string("smallest_force_N_") + name, smallest);
    test::record(std::string("largest_force_N_") + name, largest);
    EXPECT_LT(worst, kTol) << name;
    // Quadratic in the twist: up to ~ (strut masses) |v|^2 / q, tens of newtons; never zero.
    EXPECT_GT(largest, 10.0) << name;
    EXPECT_GT(smallest, 1e-3) << name;
  }
}

// At rest, no gravity: Q = M theta_ddot, against the oracle's accelerations (4 ms step as above).
TEST(InverseDynamics, InertialTermAtRestMatchesOracle) {
  for (const auto& [name, base] : test::test_machines()) {
    const Machine machine = zero_gravity(base);
    const Model model = make_model(machine);
    PoseSampler rng(machine, 341);
    double worst = 0;
    for (int i = 0; i < 200; ++i) {
      const Pose p = rng.next();
      const Vec6 acc = rng.random_twist(10.0, 20.0);
      const oracle::DynamicsSample s = oracle::inverse_dynamics(
          machine, oracle::constant_acceleration_trajectory(p.head<3>(), oracle::rotation_from_pose(p), acc), 0.0,
          4e-3);
      worst = std::max(worst, test::rel_blockwise(fast_Q(model, p, Twist::Zero(), acc), s.Q));
    }
    test::record(std::string("worst_rel_") + name, worst);
    EXPECT_LT(worst, kTol) << name;
  }
}

// The fast Q is consistent with the fast M: Q(lambda, 0, a) - Q(lambda, 0, 0) = M a.
TEST(InverseDynamics, ConsistentWithMassMatrix) {
  const Machine machine = oracle::asymmetric_machine();
  const Model model = make_model(machine);
  PoseSampler rng(machine, 351);
  for (int i = 0; i < 200; ++i) {
    const Pose p = rng.next();
    const Vec6 acc = rng.random_twist(10.0, 20.0);
    const IkData<double> d = test::ik_of(model, p);
    Mat6 M;
    mass_matrix(model, d, M);
    const Twist rest = Twist::Zero();
    const Vec6 none = Vec6::Zero();
    const Vec6 Ma = inverse_dynamics(model, d, rest, acc) - inverse_dynamics(model, d, rest, none);
    EXPECT_LT(test::rel_blockwise(Ma, M * acc), 1e-12) << i;
  }
}

// A check of the test's power, on the oracle only: each of the smallest modelled effects
// changes Q along a trajectory by well over the tolerance. The struts' axial inertia is the
// weakest: the struts hardly spin about their axes (the spin is the ring's rate times n.u,
// and the first cardan axes are nearly perpendicular to the struts), ~2e-5 of Q.
TEST(InverseDynamics, ToleranceResolvesTheSmallestTerms) {
  struct Variant {
    const char* name;
    Machine machine;
    double min_effect;  // in units of the tolerance
  };
  const Machine machine = oracle::asymmetric_machine();
  std::vector<Variant> variants;
  Machine v = machine;
  v.ring.inertia.setZero();
  variants.push_back({"ring_inertia", v, 100});
  v = machine;
  v.stator.inertia.z() = 0;
  v.slider.inertia.z() = 0;
  variants.push_back({"strut_axial_inertia", v, 10});
  v = machine;
  v.slider.inertia.x() = v.slider.inertia.y();
  v.stator.inertia.x() = v.stator.inertia.y();
  variants.push_back({"strut_inertia_asymmetry", v, 100});
  const oracle::Trajectory traj = oracle::smooth_trajectory(machine, 301);
  for (const Variant& var : variants) {
    double largest = 0;
    for (int i = 0; i < kPoints; ++i) {
      const double t = kTimeSpacing * i;
      const Vec6 Q = oracle::inverse_dynamics(machine, traj, t).Q;
      largest = std::max(largest, test::rel_blockwise(oracle::inverse_dynamics(var.machine, traj, t).Q, Q));
    }
    test::record(std::string("largest_rel_effect_") + var.name, largest);
    EXPECT_GT(largest, var.min_effect * kTol) << var.name;
  }
}

}  // namespace
}  // namespace pkmd
