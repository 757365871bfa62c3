// SPDX-License-Identifier: Apache-2.0
// The direct mass matrix (paper eq. 1 with analytic body Jacobians, the speed baseline)
// against the chain method (same quantity, different algebra: agreement to round-off) and
// against the brute-force oracle (1e-6, model.md).
#include "pkmd/dynamics/direct_mass_matrix.hpp"

#include <gtest/gtest.h>

#include <string>

#include "oracle_compare.hpp"
#include "pkmd/dynamics/mass_matrix.hpp"

namespace pkmd {
namespace {

using oracle::PoseSampler;

constexpr int kPoses = 1000;

Mat6 direct_M(const Model& model, const Pose& p) {
  const IkData<double> d = test::ik_of(model, p);
  Mat6 M;
  direct_mass_matrix(model, d, M);
  return M;
}

Mat6 chain_M(const Model& model, const Pose& p) {
  const IkData<double> d = test::ik_of(model, p);
  Mat6 M;
  mass_matrix(model, d, M);
  return M;
}

TEST(DirectMassMatrix, EqualsChainMethod) {
  for (const auto& [name, machine] : test::test_machines()) {
    const Model model = make_model(machine);
    PoseSampler rng(machine, 201);
    double worst = 0;
    for (int i = 0; i < kPoses; ++i) {
      const Pose p = rng.next();
      worst = std::max(worst, test::rel_frobenius(direct_M(model, p), chain_M(model, p)));
    }
    test::record(std::string("worst_rel_") + name, worst);
    EXPECT_LT(worst, 1e-12) << name;
  }
}

TEST(DirectMassMatrix, MatchesOracle) {
  for (const auto& [name, machine] : test::test_machines()) {
    const Model model = make_model(machine);
    PoseSampler rng(machine, 202);
    double worst = 0;
    for (int i = 0; i < kPoses; ++i) {
      const Pose p = rng.next();
      worst = std::max(worst, test::rel_frobenius(direct_M(model, p), oracle::mass_matrix(machine, p)));
    }
    test::record(std::string("worst_rel_") + name, worst);
    EXPECT_LT(worst, 1e-6) << name;
  }
}

}  // namespace
}  // namespace pkmd
