// SPDX-License-Identifier: Apache-2.0
// The shared sample formulas (twist from pose rates, strut motion) against independent
// finite differences, and the Sequence: joins, capacity, dispatch.
#include "pkmd/control/trajectory.hpp"

#include <gtest/gtest.h>

#include <random>

#include "independent.hpp"
#include "pkmd/control/point_to_point.hpp"

namespace pkmd {
namespace {

const Model& model() {
  static const Model m = make_model(default_machine());
  return m;
}

// A smooth pose-space motion lambda(t) = l0 + l1 t + l2 t^2 / 2 + l3 t^3 / 6.
struct Cubic {
  Vec6 l0, l1, l2, l3;
  Pose at(double t) const { return l0 + l1 * t + l2 * (t * t / 2) + l3 * (t * t * t / 6); }
  Vec6 rate(double t) const { return l1 + l2 * t + l3 * (t * t / 2); }
  Vec6 accel(double t) const { return l2 + l3 * t; }
};

Cubic random_motion(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Cubic c;
  c.l0 = model().machine.home_pose;
  for (int i = 0; i < 3; ++i) {
    c.l0(i) += 0.1 * u(rng);
    c.l0(3 + i) += 0.2 * u(rng);
  }
  for (int i = 0; i < 6; ++i) {
    const double s = i < 3 ? 1.0 : 2.0;  // m/s or rad/s scale
    c.l1(i) = s * u(rng);
    c.l2(i) = 10 * s * u(rng);
    c.l3(i) = 100 * s * u(rng);
  }
  return c;
}

TEST(TrajectorySample, TwistAndAccelMatchDifferencesOfTheRotation) {
  std::mt19937 rng(7);
  // Inner step for omega, outer step for alpha: truncation ~ step^2 |omega'''| / 6 and
  // round-off ~ eps / (inner * outer) both stay near 1e-6 rad/s^2.
  const double h = 1e-6, H = 1e-4;
  for (int n = 0; n < 50; ++n) {
    const Cubic c = random_motion(rng);
    const double t = 0.01;
    TrajectorySample s;
    set_from_pose_rates(model(), c.at(t), c.rate(t), c.accel(t), s);
    const auto pose = [&](double x) { return c.at(x); };
    // omega from R' R^T, alpha from central differences of that omega.
    const Vec3 w = test::angular_velocity_ref(pose, t, h);
    const Vec3 al = (test::angular_velocity_ref(pose, t + H, h) - test::angular_velocity_ref(pose, t - H, h)) / (2 * H);
    EXPECT_LT((s.twist.tail<3>() - w).norm(), 1e-7) << n;
    EXPECT_LT((s.accel.tail<3>() - al).norm(), 1e-4) << n;
    EXPECT_LT((s.twist.head<3>() - c.rate(t).head<3>()).norm(), 1e-15);
    EXPECT_LT((s.accel.head<3>() - c.accel(t).head<3>()).norm(), 1e-15);
  }
}

// The strut formulas (q_dot = u . r', q_ddot = u . r'' + |P r'|^2 / q) against central
// differences of strut lengths computed from geometry alone.
TEST(TrajectorySample, StrutMotionMatchesDifferencesOfIndependentLengths) {
  std::mt19937 rng(11);
  const double h = 1e-4;
  for (int n = 0; n < 50; ++n) {
    const Cubic c = random_motion(rng);
    const double t = 0.02;
    TrajectorySample s;
    set_from_pose_rates(model(), c.at(t), c.rate(t), c.accel(t), s);
    const StrutVec qm = test::strut_lengths_ref(model(), c.at(t - h));
    const StrutVec q0 = test::strut_lengths_ref(model(), c.at(t));
    const StrutVec qp = test::strut_lengths_ref(model(), c.at(t + h));
    EXPECT_LT((s.q - q0).cwiseAbs().maxCoeff(), 1e-14) << n;
    EXPECT_LT((s.q_dot - (qp - qm) / (2 * h)).cwiseAbs().maxCoeff(), 1e-6) << n;
    EXPECT_LT((s.q_ddot - (qp - 2 * q0 + qm) / (h * h)).cwiseAbs().maxCoeff(), 1e-4) << n;
  }
}

TEST(TrajectorySample, AtRestHasZeroRates) {
  TrajectorySample s;
  s.q_dot.setConstant(5.0);
  set_at_rest(model(), model().machine.home_pose, s);
  EXPECT_EQ(s.twist, Twist::Zero());
  EXPECT_EQ(s.accel, Vec6::Zero());
  EXPECT_EQ(s.q_dot, StrutVec::Zero());
  EXPECT_EQ(s.q_ddot, StrutVec::Zero());
  EXPECT_LT((s.q - test::strut_lengths_ref(model(), model().machine.home_pose)).norm(), 1e-14);
}

// --- Sequence -----------------------------------------------------------------------------

std::unique_ptr<const Trajectory> ptp(const Pose& a, const Pose& b) {
  auto p = PointToPoint::create(model(), a, b);
  EXPECT_TRUE(p) << p.error();
  return std::make_unique<PointToPoint>(std::move(*p));
}

Pose offset(double dx, double dz = 0.0, double dg = 0.0) {
  Pose p = model().machine.home_pose;
  p(0) += dx;
  p(2) += dz;
  p(5) += dg;
  return p;
}

TEST(Sequence, PlaysSegmentsInOrderAndHoldsTheEnd) {
  Sequence seq;
  ASSERT_TRUE(seq.append(ptp(offset(0), offset(0.1))));
  ASSERT_TRUE(seq.append(ptp(offset(0.1), offset(0.1, 0.05, 0.1))));
  ASSERT_TRUE(seq.append(ptp(offset(0.1, 0.05, 0.1), offset(0))));
  ASSERT_EQ(seq.size(), 3);
  const double d0 = seq.segment(0).duration(), d1 = seq.segment(1).duration();
  EXPECT_DOUBLE_EQ(seq.duration(), d0 + d1 + seq.segment(2).duration());
  EXPECT_DOUBLE_EQ(seq.segment_start(1), d0);
  EXPECT_DOUBLE_EQ(seq.segment_start(2), d0 + d1);
  TrajectorySample a, b;
  seq.sample(0.5 * d0, a);
  seq.segment(0).sample(0.5 * d0, b);
  EXPECT_EQ(a.pose, b.pose);
  seq.sample(d0 + 0.3 * d1, a);
  seq.segment(1).sample(0.3 * d1, b);  // (d0 + x) - d0 is x only to round-off
  EXPECT_LT((a.pose - b.pose).norm(), 1e-12);
  seq.sample(seq.duration() + 5.0, a);
  EXPECT_LT((a.pose - offset(0)).norm(), 1e-15);
  EXPECT_EQ(a.twist, Twist::Zero());
  seq.sample(-1.0, a);
  EXPECT_LT((a.pose - offset(0)).norm(), 1e-15);
}

TEST(Sequence, StrutMotionIsContinuousAcrossJoins) {
  Sequence seq;
  ASSERT_TRUE(seq.append(ptp(offset(0), offset(0.1))));
  ASSERT_TRUE(seq.append(ptp(offset(0.1), offset(-0.05, 0.05, 0.1))));
  const double tj = seq.segment_start(1);
  for (double d : {1e-6, 1e-7}) {
    TrajectorySample l, r;
    seq.sample(tj - d, l);
    seq.sample(tj + d, r);
    // Both sides are at rest at the join; the jerk is bounded, so q_ddot moves O(d).
    EXPECT_LT((l.q - r.q).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((l.q_dot - r.q_dot).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((l.q_ddot - r.q_ddot).cwiseAbs().maxCoeff(), 1e3 * d);
  }
}

TEST(Sequence, RefusesDiscontinuousFullAndNullSegments) {
  Sequence seq;
  ASSERT_TRUE(seq.append(ptp(offset(0), offset(0.1))));
  const Status gap = seq.append(ptp(offset(0.2), offset(0)));
  ASSERT_FALSE(gap);
  EXPECT_NE(gap.error().find("segment 1 starts at pose"), std::string::npos) << gap.error();
  EXPECT_EQ(seq.size(), 1);  // unchanged
  EXPECT_FALSE(seq.append(nullptr));
  Sequence full;
  for (int i = 0; i < Sequence::kMaxSegments; ++i)
    ASSERT_TRUE(full.append(ptp(offset(i % 2 ? 0.05 : 0.0), offset(i % 2 ? 0.0 : 0.05))));
  const Status st = full.append(ptp(offset(0.0), offset(0.05)));
  ASSERT_FALSE(st);
  EXPECT_NE(st.error().find("full"), std::string::npos) << st.error();
}

TEST(Sequence, EmptyLeavesTheSampleAlone) {
  Sequence seq;
  EXPECT_EQ(seq.duration(), 0.0);
  TrajectorySample s;
  s.q.setConstant(0.9);
  seq.sample(0.1, s);
  EXPECT_EQ(s.q, StrutVec::Constant(0.9));
}

TEST(Expected, ValueOrError) {
  Expected<int> a(3);
  ASSERT_TRUE(a);
  EXPECT_EQ(*a, 3);
  EXPECT_TRUE(a.error().empty());
  auto b = Expected<int>::failure("no");
  EXPECT_FALSE(b);
  EXPECT_EQ(b.error(), "no");
  EXPECT_FALSE(Expected<int>::failure("").error().empty());  // a failure always says why
  EXPECT_TRUE(Status::success());
  EXPECT_FALSE(Status::failure(""));
}

}  // namespace
}  // namespace pkmd
