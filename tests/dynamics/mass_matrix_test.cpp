// SPDX-License-Identifier: Apache-2.0
// The chain-decomposition mass matrix (paper eq. 7) against the brute-force oracle: M from
// the kinetic energy of all 19 bodies, their velocities differenced from geometry alone
// (tests/oracle). The oracle is good to ~1e-12 relative (see its self-checks); the
// tolerance 1e-6 is the one model.md sets, and the smallest physical term (the rings' rate
// inertia, ~1e-4 of ||M||) is two orders above it.
#include "pkmd/dynamics/mass_matrix.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "oracle_compare.hpp"

namespace pkmd {
namespace {

using oracle::PoseSampler;

constexpr double kTol = 1e-6;
constexpr int kPoses = 1000;

Mat6 chain_M(const Model& model, const Pose& p) {
  const IkData<double> d = test::ik_of(model, p);
  Mat6 M;
  mass_matrix(model, d, M);
  return M;
}

// Worst ||M - M_oracle|| / ||M_oracle|| over n seeded poses.
double worst_vs_oracle(const Machine& machine, std::uint64_t seed, int n, const PoseSampler::Box& box = {}) {
  const Model model = make_model(machine);
  PoseSampler rng(machine, seed, box);
  double worst = 0;
  for (int i = 0; i < n; ++i) {
    const Pose p = rng.next();
    worst = std::max(worst, test::rel_frobenius(chain_M(model, p), oracle::mass_matrix(machine, p)));
  }
  return worst;
}

void expect_below(const char* what, double worst, double tol) {
  test::record(what, worst);
  EXPECT_LT(worst, tol) << what;
}

TEST(MassMatrix, MatchesOracleOnRandomPoses) {
  expect_below("worst_rel", worst_vs_oracle(default_machine(), 101, kPoses), kTol);
}

// The workspace's edges: larger box, rejection at the strokes and at sigma = 0.1.
TEST(MassMatrix, MatchesOracleNearTheWorkspaceLimits) {
  PoseSampler::Box wide;
  wide.xy = 0.3;
  wide.dz = 0.25;
  wide.angle = 0.45;
  expect_below("worst_rel", worst_vs_oracle(default_machine(), 102, 300, wide), kTol);
}

// Non-axisymmetric stator and slider, unequal ring inertias, platform COM off-axis in x and y.
TEST(MassMatrix, MatchesOracleForAsymmetricBodies) {
  expect_below("worst_rel", worst_vs_oracle(oracle::asymmetric_machine(), 103, kPoses), kTol);
}

// The platform's full tensor: products of inertia (rotate_inertia's non-diagonal path) and
// its COM off all three axes.
TEST(MassMatrix, MatchesOracleWithPlatformInertiaProducts) {
  expect_below("worst_rel", worst_vs_oracle(oracle::inertia_products_machine(), 105, kPoses), kTol);
}

// Nothing in the derivation needs the first cardan axes horizontal or the platform joints in
// the TCP plane: tilt the axes and lower the joints.
TEST(MassMatrix, MatchesOracleForGeneralGeometry) {
  Machine g = oracle::asymmetric_machine();
  for (int j = 0; j < kNumStruts; ++j) {
    g.first_axes[j] = (g.first_axes[j] + Vec3(0, 0, (j % 2 ? 0.3 : -0.3))).normalized();
    g.platform_joints[j].z() = -0.03;
  }
  expect_below("worst_rel", worst_vs_oracle(g, 104, 300), kTol);
}

TEST(MassMatrix, SymmetricPositiveDefiniteOnRandomPoses) {
  for (const auto& [name, mach] : test::test_machines()) {
    SCOPED_TRACE(name);
    const Model mdl = make_model(mach);
    PoseSampler rng(mach, 105);
    for (int i = 0; i < kPoses; ++i) {
      const Pose p = rng.next();
      const Mat6 M = chain_M(mdl, p);
      ASSERT_LE((M - M.transpose()).norm(), 1e-14 * M.norm()) << i;
      const Eigen::LLT<Mat6> llt(M);
      ASSERT_EQ(llt.info(), Eigen::Success) << i;
      const Eigen::SelfAdjointEigenSolver<Mat6> es(M, Eigen::EigenvaluesOnly);
      ASSERT_GT(es.eigenvalues().minCoeff(), 0.0) << i;
    }
  }
}

// The tolerance resolves the smallest term: dropping the rings' inertia from the oracle's
// machine moves M by far more than 1e-6. (A check of the test's power, not of the code.)
TEST(MassMatrix, ToleranceResolvesTheRingInertia) {
  const Machine machine = default_machine();
  Machine no_ring = machine;
  no_ring.ring.inertia.setZero();
  PoseSampler rng(machine, 106);
  double smallest = 1;
  for (int i = 0; i < 50; ++i) {
    const Pose p = rng.next();
    smallest =
        std::min(smallest, test::rel_frobenius(oracle::mass_matrix(no_ring, p), oracle::mass_matrix(machine, p)));
  }
  test::record("smallest_rel_effect", smallest);
  EXPECT_GT(smallest, 100 * kTol);
}

}  // namespace
}  // namespace pkmd
