// SPDX-License-Identifier: Apache-2.0
// Point-to-point moves in pose space: straight, synchronised, within the translation and
// rotation limits (by finite differences of the sampled poses), exact ends at rest.
#include "pkmd/control/point_to_point.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "independent.hpp"
#include "pkmd/kinematics/rotation.hpp"

namespace pkmd {
namespace {

const Model& model() {
  static const Model m = make_model(default_machine());
  return m;
}

Pose random_pose(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Pose p = model().machine.home_pose;
  for (int i = 0; i < 3; ++i) p(i) += 0.12 * u(rng);
  for (int i = 3; i < 6; ++i) p(i) += 0.2 * u(rng);
  return p;
}

struct Peaks {
  double v_lin = 0, a_lin = 0, j_lin = 0, v_ang = 0, a_ang = 0, j_ang = 0;
};

// Differences of the sampled poses only (not of the sample's rates).
Peaks peaks_by_differences(const PointToPoint& m, double dt) {
  const int n = static_cast<int>(std::ceil(m.duration() / dt)) + 6;
  std::vector<Pose> x(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) x[static_cast<std::size_t>(k)] = test::pose_at(m, (k - 3) * dt);
  Peaks pk;
  for (std::size_t k = 0; k + 3 < x.size(); ++k) {
    const Vec6 v = (x[k + 1] - x[k]) / dt;
    const Vec6 a = (x[k + 2] - 2 * x[k + 1] + x[k]) / (dt * dt);
    const Vec6 j = (x[k + 3] - 3 * x[k + 2] + 3 * x[k + 1] - x[k]) / (dt * dt * dt);
    pk.v_lin = std::max(pk.v_lin, v.head<3>().norm());
    pk.a_lin = std::max(pk.a_lin, a.head<3>().norm());
    pk.j_lin = std::max(pk.j_lin, j.head<3>().norm());
    pk.v_ang = std::max(pk.v_ang, v.tail<3>().norm());
    pk.a_ang = std::max(pk.a_ang, a.tail<3>().norm());
    pk.j_ang = std::max(pk.j_ang, j.tail<3>().norm());
  }
  return pk;
}

TEST(PointToPoint, RandomMovesRespectTranslationAndRotationLimits) {
  std::mt19937 rng(4242);
  const PtpLimits lim;  // defaults
  const double dt = 1e-3;
  // Round-off of the differences (poses ~1) plus a relative margin.
  const double eps = std::numeric_limits<double>::epsilon();
  const double nv = 4 * eps / dt, na = 8 * eps / (dt * dt), nj = 32 * eps / (dt * dt * dt);
  for (int i = 0; i < 25; ++i) {
    const Pose a = random_pose(rng), b = random_pose(rng);
    auto m = PointToPoint::create(model(), a, b, lim);
    ASSERT_TRUE(m) << m.error();
    const Peaks pk = peaks_by_differences(*m, dt);
    EXPECT_LE(pk.v_lin, lim.linear_velocity * (1 + 1e-9) + nv);
    EXPECT_LE(pk.a_lin, lim.linear_acceleration * (1 + 1e-9) + na);
    EXPECT_LE(pk.j_lin, lim.linear_jerk * (1 + 1e-9) + nj);
    EXPECT_LE(pk.v_ang, lim.angular_velocity * (1 + 1e-9) + nv);
    EXPECT_LE(pk.a_ang, lim.angular_acceleration * (1 + 1e-9) + na);
    EXPECT_LE(pk.j_ang, lim.angular_jerk * (1 + 1e-9) + nj);
    // Time-optimal for the governing coordinate set: some limit is (nearly) reached.
    const double use = std::max({pk.v_lin / lim.linear_velocity, pk.a_lin / lim.linear_acceleration,
                                 pk.v_ang / lim.angular_velocity, pk.a_ang / lim.angular_acceleration});
    EXPECT_GT(use, 0.95) << i;
  }
}

TEST(PointToPoint, StraightSynchronisedAndExactAtTheEnds) {
  std::mt19937 rng(99);
  for (int i = 0; i < 10; ++i) {
    const Pose a = random_pose(rng), b = random_pose(rng);
    auto m = PointToPoint::create(model(), a, b);
    ASSERT_TRUE(m);
    const Vec6 d = b - a;
    for (double t = 0.0; t <= m->duration(); t += m->duration() / 37) {
      const Vec6 x = test::pose_at(*m, t) - a;
      const double s = x.dot(d) / d.squaredNorm();  // common progress of all coordinates
      EXPECT_LT((x - s * d).cwiseAbs().maxCoeff(), 1e-13) << "off the line at t = " << t;
      EXPECT_GE(s, -1e-15);
      EXPECT_LE(s, 1 + 1e-15);
    }
    TrajectorySample s0, s1, hold;
    m->sample(0.0, s0);
    m->sample(m->duration(), s1);
    m->sample(m->duration() + 3.0, hold);
    EXPECT_EQ(s0.pose, a);
    EXPECT_EQ(s1.pose, b);  // exactly the target
    EXPECT_EQ(hold.pose, b);
    for (const auto* s : {&s0, &s1, &hold}) {
      EXPECT_EQ(s->twist, Twist::Zero());
      EXPECT_EQ(s->accel, Vec6::Zero());
      EXPECT_EQ(s->q_dot, StrutVec::Zero());
    }
    EXPECT_LT((s1.q - test::strut_lengths_ref(model(), b)).norm(), 1e-13);
  }
}

TEST(PointToPoint, SampleRatesMatchDifferences) {
  Pose a = model().machine.home_pose, b = a;
  b << 0.08, -0.05, 0.85, 0.1, -0.15, 0.2;
  auto m = PointToPoint::create(model(), a, b);
  ASSERT_TRUE(m);
  const double h = 1e-6;
  for (double t = 0.013; t < m->duration(); t += 0.0517) {
    TrajectorySample s;
    m->sample(t, s);
    const auto pose = [&](double x) { return test::pose_at(*m, x); };
    const Vec3 v = (pose(t + h).head<3>() - pose(t - h).head<3>()) / (2 * h);
    EXPECT_LT((s.twist.head<3>() - v).norm(), 1e-7);
    EXPECT_LT((s.twist.tail<3>() - test::angular_velocity_ref(pose, t, h)).norm(), 1e-7);
    const StrutVec qp = test::strut_lengths_ref(model(), pose(t + h));
    const StrutVec qm = test::strut_lengths_ref(model(), pose(t - h));
    EXPECT_LT((s.q_dot - (qp - qm) / (2 * h)).cwiseAbs().maxCoeff(), 1e-7);
  }
}

TEST(PointToPoint, ZeroMoveHoldsAndBadInputIsRefused) {
  const Pose a = model().machine.home_pose;
  auto z = PointToPoint::create(model(), a, a);
  ASSERT_TRUE(z);
  EXPECT_EQ(z->duration(), 0.0);
  EXPECT_EQ(test::pose_at(*z, 1.0), a);
  // Rotation only: governed by the angular limits.
  Pose r = a;
  r(5) += 0.3;
  auto rot = PointToPoint::create(model(), a, r);
  ASSERT_TRUE(rot);
  EXPECT_GT(rot->duration(), 0.3 / PtpLimits{}.angular_velocity);
  Pose bad = a;
  bad(2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(PointToPoint::create(model(), a, bad));
  PtpLimits lim;
  lim.angular_jerk = 0.0;
  auto e = PointToPoint::create(model(), a, r, lim);
  ASSERT_FALSE(e);
  EXPECT_NE(e.error().find("angular_jerk"), std::string::npos) << e.error();
}

// A start given in the other cardan set of its rotation (as forward kinematics reports a pose
// it followed past 90 deg of pitch and back: home became (pi, pi, pi)) moves along the same
// path as from the usual set: the same strut lengths at every sample, the same duration. As
// given, home from (pi, pi - 0.2, pi) was a half turn about every axis, refused by the stroke.
TEST(PointToPoint, AStartInTheOtherCardanSetTakesTheShortWay) {
  const double pi = std::numbers::pi;
  const Pose home = model().machine.home_pose;
  Pose usual = home;
  usual(4) = 0.2;
  Pose other = usual;  // the same rotation: (a + pi, pi - b, g + pi), a turn added to a
  other(3) += pi + 2.0 * pi;
  other(4) = pi - usual(4);
  other(5) += pi;
  ASSERT_LT((rotation_matrix(other) - rotation_matrix(usual)).norm(), 1e-12);
  auto a = PointToPoint::create(model(), usual, home);
  auto b = PointToPoint::create(model(), other, home);
  ASSERT_TRUE(a && b);
  EXPECT_NEAR(b->duration(), a->duration(), 1e-12);
  TrajectorySample sa, sb;
  for (int i = 0; i <= 20; ++i) {
    const double t = a->duration() * i / 20.0;
    a->sample(t, sa);
    b->sample(t, sb);
    EXPECT_LT((sb.q - sa.q).cwiseAbs().maxCoeff(), 1e-9) << "t = " << t;
  }
  // A start already in the set nearest the target is kept bit for bit: a hold stays a hold.
  auto hold = PointToPoint::create(model(), other, other);
  ASSERT_TRUE(hold);
  EXPECT_EQ(hold->duration(), 0.0);
  EXPECT_EQ(test::pose_at(*hold, 0.0), other);
}

}  // namespace
}  // namespace pkmd

namespace pkmd {
namespace {
// Absurd but valid inputs make a profile or a clear refusal, never a misleading one: a move
// of 1e-310 m made the path limits infinite ("velocity limit must be finite"), limits scaled
// by 1e-320 (a move's speed_scale) underflowed them to zero.
TEST(PointToPoint, TinyMovesAndTinyLimitsGiveAProfileOrSayWhy) {
  Pose to = model().machine.home_pose;
  to(0) += 1e-310;
  auto tiny = PointToPoint::create(model(), model().machine.home_pose, to);
  ASSERT_TRUE(tiny) << tiny.error();
  EXPECT_TRUE(std::isfinite(tiny->duration()));
  to(0) = 0.1;
  PtpLimits lim;
  for (double* x : {&lim.linear_velocity, &lim.linear_acceleration, &lim.linear_jerk, &lim.angular_velocity,
                    &lim.angular_acceleration, &lim.angular_jerk})
    *x *= 1e-320;
  auto slow = PointToPoint::create(model(), model().machine.home_pose, to, lim);
  if (slow) {
    EXPECT_FALSE(std::isfinite(slow->duration()) && slow->duration() < 1e6);
  } else {
    EXPECT_NE(slow.error().find("limits too small for this move"), std::string::npos) << slow.error();
  }
}
}  // namespace
}  // namespace pkmd
