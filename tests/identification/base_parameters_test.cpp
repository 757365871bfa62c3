// SPDX-License-Identifier: Apache-2.0
// The base parameters of the default machine: their count by hand and numerically, the
// combinations, and that the base regressor reproduces Y p on states it was not found from.
//
// The count by hand (shared strut bodies, 36 parameters = 24 inertial + 12 friction):
//  - zero columns (4): ring.m (its COM is the fixed a_j), ring.Iss and ring.Ikk (the ring
//    turns about n only, a principal axis), stator.m (the stator turns about the fixed a_j;
//    its mass acts only through m l_st in gravity and through its inertia about a_j).
//  - the slider's mass lumps into the platform (1): its energy about the platform joint is
//    1/2 m |r'|^2 - m g . r + (terms in ml and I_P), a point mass m at each platform joint
//    p_j, i.e. 6 m in platform.m, m sum p_j in platform.m{x,y,z} and m sum(|p|^2 I - p p^T)
//    in the platform's tensor about the TCP.
//  - stator and slider turn together (omega_strut), so only their summed inertias act (3
//    lumped: slider.Ixx, Iyy, Izz into stator's). With the strut's angular velocity in
//    (x, s, u) = (sigma phi1', phi2', c phi1') (c = n . u, sigma^2 + c^2 = 1) the rotational
//    energy is 1/2 [(I_nn + I_xx) phi1'^2 + (I_zz - I_xx) c^2 phi1'^2 + I_yy phi2'^2]: three
//    functions for ring.Inn, I_xx, I_yy, I_zz, so I_zz lumps too (1): ring.Inn + I_zz,
//    I_xx - I_zz, I_yy.
//  - stator.ml (gravity only, -ml g . u) and slider.ml (-ml q |u'|^2 in T, +ml g . u in V)
//    are different functions of the motion: both identifiable.
//  - the platform's 10 are all identifiable (6-DOF motion with gravity); friction 12.
//  b = 36 - 4 - 1 - 3 - 1 = 27 (inertial 15 + friction 12).
// Friction offsets add 6 (the Coulomb columns change sign, the offsets do not): 33.
// Per strut (10 + 6 x 14 + 12 = 106): the zero columns 4 x 6; the six slider masses are six
// point masses at the platform joints, all in the platform's 10; per strut the rotational
// 7 -> 3 and both ml stay: 10 + 6 x 5 + 12 = 52.
#include "pkmd/identification/base_parameters.hpp"

#include <gtest/gtest.h>

#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cstdio>
#include <random>

#include "pkmd/identification/regressor.hpp"

namespace pkmd::ident {
namespace {

constexpr int kDefaultCount = 27;

const Model& model() {
  static const Model k = make_model(default_machine());
  return k;
}

bool contains(const std::vector<int>& v, int i) { return std::find(v.begin(), v.end(), i) != v.end(); }

TEST(BaseParameters, CountOfTheDefaultMachineIsTheHandDerivation) {
  const ParameterLayout layout;
  const BaseParameters base = find_base_parameters(model(), layout);
  for (std::size_t k = 0; k < base.names.size(); ++k) std::printf("  %2zu  %s\n", k, base.names[k].c_str());
  EXPECT_EQ(base.rank, kDefaultCount);
  ASSERT_EQ(static_cast<int>(base.independent.size()), base.rank);
  ASSERT_EQ(static_cast<int>(base.names.size()), base.rank);
  EXPECT_EQ(base.K.rows(), base.rank);
  EXPECT_EQ(base.K.cols(), layout.size());

  for (const char* z : {"ring.m", "ring.Iss", "ring.Ikk", "stator.m"})
    EXPECT_TRUE(contains(base.zero_columns, layout.find(z))) << z;
  EXPECT_EQ(base.zero_columns.size(), 4u);
  for (const char* l : {"slider.m", "slider.Ixx", "slider.Iyy", "slider.Izz", "stator.Izz"})
    EXPECT_TRUE(contains(base.lumped_columns, layout.find(l))) << l;
  EXPECT_EQ(base.lumped_columns.size(), 5u);

  auto has_name = [&](const std::string& n) {
    return std::find(base.names.begin(), base.names.end(), n) != base.names.end();
  };
  EXPECT_TRUE(has_name("platform.m + 6 slider.m"));
  EXPECT_TRUE(has_name("platform.Ixx + 0.12 slider.m"));
  EXPECT_TRUE(has_name("platform.Izz + 0.24 slider.m"));
  EXPECT_TRUE(has_name("ring.Inn + stator.Izz + slider.Izz"));
  EXPECT_TRUE(has_name("stator.Ixx - stator.Izz + slider.Ixx - slider.Izz"));
  EXPECT_TRUE(has_name("stator.Iyy + slider.Iyy"));
  EXPECT_TRUE(has_name("stator.ml"));
  EXPECT_TRUE(has_name("slider.ml"));
  EXPECT_TRUE(has_name("drive[4].viscous"));

  EXPECT_NE(unidentifiable_reason(base, layout, layout.find("ring.m")).find("moves nothing"), std::string::npos);
  EXPECT_NE(unidentifiable_reason(base, layout, layout.find("slider.m")).find("platform.m + 6 slider.m"),
            std::string::npos);
  EXPECT_EQ(unidentifiable_reason(base, layout, layout.find("stator.ml")), "");
}

TEST(BaseParameters, BaseRegressorHasFullRankAndReproducesYp) {
  const ParameterLayout layout;
  const BaseParameters base = find_base_parameters(model(), layout, 400, 7);
  const auto states = random_states(model(), 300, 99);  // fresh states
  const Eigen::MatrixXd W = stacked_regressor(model(), layout, states);
  const Eigen::MatrixXd WB = base_columns(base, W);
  // Full column rank, judged on unit columns (the units differ).
  const Eigen::MatrixXd WBs = WB * WB.colwise().norm().cwiseInverse().asDiagonal();
  const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(WBs).singularValues();
  const double cond = sv(0) / sv(sv.size() - 1);
  std::printf("cond of the column-scaled base regressor: %.3g\n", cond);
  ::testing::Test::RecordProperty("base_regressor_cond", std::to_string(cond));
  EXPECT_TRUE(std::isfinite(cond));
  EXPECT_LT(cond, 1e6);

  std::mt19937_64 gen(5);
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd p(layout.size());
    for (int i = 0; i < p.size(); ++i) p(i) = d(gen);
    // The base parameters evaluated first (GCC 12 -O3 warns falsely of a null dereference in
    // the nested product expression).
    const Eigen::VectorXd pb = base.K * p;
    const Eigen::VectorXd f = W * p, fb = WB * pb;
    EXPECT_LT((f - fb).cwiseAbs().maxCoeff(), 1e-9 * f.cwiseAbs().maxCoeff());
  }
}

TEST(BaseParameters, SameRankFromAnotherSeed) {
  const ParameterLayout layout;
  const BaseParameters a = find_base_parameters(model(), layout, 400, 1);
  const BaseParameters b = find_base_parameters(model(), layout, 250, 12345);
  EXPECT_EQ(a.rank, b.rank);
  EXPECT_EQ(a.independent, b.independent);
  EXPECT_EQ(a.names, b.names);
}

TEST(BaseParameters, PerStrutAndOffsetLayouts) {
  const BaseParameters off =
      find_base_parameters(model(), ParameterLayout({.per_strut = false, .friction_offset = true}));
  EXPECT_EQ(off.rank, kDefaultCount + kNumStruts);
  const ParameterLayout per({.per_strut = true, .friction_offset = false});
  const BaseParameters ps = find_base_parameters(model(), per);
  EXPECT_EQ(ps.rank, 10 + kNumStruts * 5 + 2 * kNumStruts);
  EXPECT_EQ(ps.zero_columns.size(), 4u * kNumStruts);
  for (int j = 0; j < kNumStruts; ++j)
    EXPECT_TRUE(contains(ps.lumped_columns, per.slider(j))) << "slider[" << j << "].m";
  const ParameterLayout both({.per_strut = true, .friction_offset = true});
  EXPECT_EQ(find_base_parameters(model(), both).rank, ps.rank + kNumStruts);
}

// The rank threshold sits in a wide gap: the weakest genuine direction of the column-scaled
// regressor far above it, the exact lumps far below (for every layout).
TEST(BaseParameters, RankThresholdSeparatesWithMargin) {
  for (const ParameterOptions o : {ParameterOptions{false, false}, ParameterOptions{true, true}}) {
    const ParameterLayout layout(o);
    const BaseParameters base = find_base_parameters(model(), layout);
    const Eigen::MatrixXd W = stacked_regressor(model(), layout, random_states(model(), 400, 1));
    std::vector<Eigen::Index> nonzero;
    for (int i = 0; i < layout.size(); ++i)
      if (!contains(base.zero_columns, i)) nonzero.push_back(i);
    Eigen::MatrixXd Ws(W.rows(), static_cast<Eigen::Index>(nonzero.size()));
    for (std::size_t c = 0; c < nonzero.size(); ++c)
      Ws.col(static_cast<Eigen::Index>(c)) = W.col(nonzero[c]).normalized();
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(Ws);
    const Eigen::VectorXd d = qr.matrixR().diagonal().cwiseAbs() / std::abs(qr.matrixR()(0, 0));
    const double weakest = d(base.rank - 1);
    const double strongest_lump = base.rank < d.size() ? d(base.rank) : 0.0;
    std::printf("per_strut %d offset %d: b = %d, weakest kept %.2e, strongest dropped %.2e (threshold %.0e)\n",
                o.per_strut, o.friction_offset, base.rank, weakest, strongest_lump, base.tolerance);
    EXPECT_GT(weakest, 1e3 * base.tolerance);
    EXPECT_LT(strongest_lump, 1e-3 * base.tolerance);
  }
}

TEST(BaseParameters, RandomStatesAreSeededAndInside) {
  const auto a = random_states(model(), 50, 3), b = random_states(model(), 50, 3);
  ASSERT_EQ(a.size(), 50u);
  IkData<double> ik;
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].pose, b[i].pose);
    EXPECT_EQ(inverse_kinematics_checked(model(), a[i].pose, ik), KinStatus::ok);
    EXPECT_LE((a[i].pose - model().machine.home_pose).cwiseAbs().maxCoeff(), 0.15);
    EXPECT_LT((a[i].q_dot - actuator_jacobian(ik) * a[i].twist).norm(), 1e-12);
  }
}

}  // namespace
}  // namespace pkmd::ident
