// SPDX-License-Identifier: Apache-2.0
#include "pkmd/dynamics/opcount.hpp"

#include <gtest/gtest.h>

#include "pkmd/dynamics/mass_matrix.hpp"
#include "pkmd/dynamics/opcount_report.hpp"

using namespace pkmd;

namespace {
const Model& model() {
  static const Model k = make_model(default_machine());
  return k;
}
OpCounts stage(const OpReport& r, const std::string& prefix) {
  for (const auto& s : r.stages)
    if (s.name.rfind(prefix, 0) == 0) return s.counts;
  ADD_FAILURE() << "no stage " << prefix;
  return {};
}
}  // namespace

// The counter itself, on expressions whose cost is known by hand.
TEST(OpCount, CountsElementaryOperationsExactly) {
  op_counts() = {};
  const Vec3T<Counted> a(1.0, 2.0, 3.0), b(4.0, 5.0, 6.0);
  const Counted d = a.dot(b);  // 3 mul, 2 add
  EXPECT_EQ(d.value(), 32.0);
  EXPECT_EQ(op_counts(), (OpCounts{2, 3, 0, 0, 0}));
  op_counts() = {};
  const Vec3T<Counted> c = a.cross(b);  // 6 mul, 3 add
  EXPECT_EQ(c(2).value(), -3.0);
  EXPECT_EQ(op_counts(), (OpCounts{3, 6, 0, 0, 0}));
  op_counts() = {};
  const Counted s = sqrt(a.squaredNorm()) / Counted(2.0) - sin(Counted(0.0)) * cos(Counted(0.0));
  EXPECT_NEAR(s.value(), std::sqrt(14.0) / 2, 1e-15);
  EXPECT_EQ(op_counts(), (OpCounts{3, 4, 1, 1, 2}));
  op_counts() = {};
  const Mat3T<Counted> R = Mat3T<Counted>::Identity();
  const Vec3T<Counted> Ra = R * a;  // 9 mul, 6 add: the counter sees Eigen's real work
  EXPECT_EQ(Ra(1).value(), 2.0);
  EXPECT_EQ(op_counts(), (OpCounts{6, 9, 0, 0, 0}));
}

// Counted and double runs of the same templated code give the same M, bit for bit.
TEST(OpCount, CountedRunComputesTheSameMassMatrix) {
  Pose p = model().machine.home_pose;
  p << 0.05, -0.04, 0.83, 0.1, -0.07, 0.2;
  IkData<double> ik;
  inverse_kinematics(model(), p, ik);
  Mat6 M;
  mass_matrix(model(), ik, M);
  IkData<Counted> ikc;
  inverse_kinematics(model(), PoseT<Counted>(p.cast<Counted>()), ikc);
  Mat6T<Counted> Mc;
  mass_matrix(model(), ikc, Mc);
  for (int i = 0; i < 6; ++i)
    for (int c = 0; c < 6; ++c) EXPECT_EQ(Mc(i, c).value(), M(i, c));
}

// Stage costs derived by hand from the formulas (not read off the code's output):
//  IK: R_E 14 mul + 4 add + 1 negation; per strut b = p_x R.c0 + p_y R.c1 (6 mul, 3 add),
//      r = b + (r_E - a) (6 add), q = sqrt(r.r) (3 mul, 2 add, 1 sqrt), 1/q (1 div), u (3 mul).
//  Transformation per strut: Y = M_j [b]x, 9 entries of 2 mul + 1 add; 6 entries of the
//      bottom-right block, 2 mul + 1 add each.  Summation: 21 additions per strut.
TEST(OpCount, StageCountsMatchTheHandDerivation) {
  const OpReport r = chain_method_opcount(model(), model().machine.home_pose);
  EXPECT_EQ(stage(r, "inverse kinematics"), (OpCounts{5 + 6 * 11, 14 + 6 * 12, 6, 6, 6}));
  EXPECT_EQ(stage(r, "6x transformation"), (OpCounts{6 * 15, 6 * 30, 0, 0, 0}));
  EXPECT_EQ(stage(r, "summation"), (OpCounts{6 * 21, 0, 0, 0, 0}));
  // Strut matrix: c = n.u (3 mul 2 add), x' = n - c u (3 mul 3 add), scalars (10 mul, 6 add,
  // 1 div), M_j's upper triangle (18 mul, 9 add).
  EXPECT_EQ(stage(r, "6x strut"), (OpCounts{6 * 20, 6 * 34, 6, 0, 0}));
  // Platform: m_E c = R (m_E c_E) with c_E on the z axis (3 mul), R K R^T for diagonal K
  // (9 + 18 mul, 12 add), three sign flips of [m_E c]x.
  EXPECT_EQ(stage(r, "platform"), (OpCounts{12 + 3, 3 + 27, 0, 0, 0}));
}

// The target: at most 1000 additions, multiplications and divisions for pose -> M on
// the default machine (the paper: 1460), and several times fewer than the direct method.
TEST(OpCount, ChainMethodMeetsTargetAndBeatsDirect) {
  const OpReport chain = chain_method_opcount(model(), model().machine.home_pose);
  const OpReport direct = direct_method_opcount(model(), model().machine.home_pose);
  EXPECT_LE(chain.total.arithmetic(), 1000u);
  EXPECT_GT(direct.total.arithmetic(), 4 * chain.total.arithmetic());
  // Counts do not depend on the pose: no data-dependent branches on the counted path.
  Pose p = model().machine.home_pose;
  p(0) += 0.1;
  p(5) += 0.2;
  EXPECT_EQ(chain_method_opcount(model(), p).total, chain.total);
}

// The general diagonal-inertia path costs one addition per strut more than the
// axisymmetric one; a platform with a full COM offset and non-diagonal K costs more too.
TEST(OpCount, GeneralInertiasCostTheExtraTermOnly) {
  Machine m = default_machine();
  m.stator.inertia.x() += 0.01;
  const Model general = make_model(m);
  ASSERT_FALSE(general.axisymmetric);
  const OpCounts a = stage(chain_method_opcount(model(), m.home_pose), "6x strut");
  const OpCounts g = stage(chain_method_opcount(general, m.home_pose), "6x strut");
  EXPECT_EQ(g.add, a.add + 6);
  EXPECT_EQ(g.mul, a.mul);
}
