// SPDX-License-Identifier: Apache-2.0
// The benchmark motion of model.md: geometry, speed profile, rest at both ends, bounded
// jerk, all checked on the sampled poses; strut motion against differences of an
// independent IK; continuity across the approach -> circle join.
#include "pkmd/control/benchmark_circle.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "independent.hpp"

namespace pkmd {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kEps = std::numeric_limits<double>::epsilon();

const Model& model() {
  static const Model m = make_model(default_machine());
  return m;
}

BenchmarkCircle circle(const BenchmarkCircleConfig& cfg = {}) {
  auto c = BenchmarkCircle::create(model(), cfg);
  EXPECT_TRUE(c) << c.error();
  return std::move(c).value();
}

Vec3 home_position() { return model().machine.home_pose.head<3>(); }

// The plane's normal built independently: the base z axis turned 45 deg about base x.
Vec3 reference_normal() { return Eigen::AngleAxisd(kPi / 4, Vec3::UnitX()) * Vec3::UnitZ(); }

std::vector<Vec3> sampled_positions(const Trajectory& tr, double dt, double t0, double t1) {
  std::vector<Vec3> x;
  for (double t = t0; t <= t1; t += dt) x.push_back(test::pose_at(tr, t).head<3>());
  return x;
}

TEST(BenchmarkCircle, RadiusCentrePlaneAndOrientation) {
  const BenchmarkCircle c = circle();
  const Vec3 n = reference_normal();
  EXPECT_NEAR(n.dot(Vec3::UnitZ()), std::cos(kPi / 4), 1e-15);  // plane inclined 45 deg
  EXPECT_LT((c.normal() - n).norm(), 1e-15);
  EXPECT_DOUBLE_EQ(c.radius(), 0.15);
  for (double t = -0.1; t <= c.duration() + 0.1; t += 1e-3) {
    TrajectorySample s;
    c.sample(t, s);
    const Vec3 r = s.pose.head<3>() - home_position();
    ASSERT_NEAR(r.norm(), 0.15, 1e-12) << t;                                       // on the 0.3 m circle about home
    ASSERT_NEAR(r.dot(n), 0.0, 1e-12) << t;                                        // in the inclined plane
    ASSERT_EQ(s.pose.tail<3>(), model().machine.home_pose.tail<3>().eval()) << t;  // orientation constant
    ASSERT_EQ(s.twist.tail<3>(), Vec3::Zero().eval());
    ASSERT_EQ(s.accel.tail<3>(), Vec3::Zero().eval());
  }
}

TEST(BenchmarkCircle, StartsAndEndsAtRestOnTheCircle) {
  const BenchmarkCircle c = circle();
  TrajectorySample s0, s1;
  c.sample(0.0, s0);
  c.sample(c.duration(), s1);
  EXPECT_LT((s0.pose - c.start_pose()).norm(), 1e-15);
  EXPECT_LT((s0.pose.head<3>() - (home_position() + 0.15 * Vec3::UnitX())).norm(), 1e-15);
  EXPECT_LT((s1.pose - c.end_pose()).norm(), 1e-12);
  for (const auto* s : {&s0, &s1}) {
    EXPECT_LT(s->twist.norm(), 1e-15);
    EXPECT_LT(s->accel.norm(), 1e-12);
    EXPECT_LT(s->q_dot.norm(), 1e-15);
    EXPECT_LT(s->q_ddot.norm(), 1e-12);
  }
  // Rest just inside the ends too (differences of the sampled positions).
  const double dt = 1e-4;
  EXPECT_LT((test::pose_at(c, dt) - s0.pose).norm() / dt, 1e-3);
  EXPECT_LT((s1.pose - test::pose_at(c, c.duration() - dt)).norm() / dt, 1e-3);
}

TEST(BenchmarkCircle, FullSpeedForAtLeastOneTurnBySampledPositions) {
  const BenchmarkCircle c = circle();
  const double dt = 1e-4;
  const std::vector<Vec3> x = sampled_positions(c, dt, 0.0, c.duration());
  double swept_at_speed = 0.0, vmax = 0.0;
  int runs = 0;
  bool in_run = false;
  for (std::size_t k = 0; k + 1 < x.size(); ++k) {
    const double v = (x[k + 1] - x[k]).norm() / dt;  // chord speed: 2e-8 below the arc's
    vmax = std::max(vmax, v);
    const bool at_speed = v >= 1.0 - 1e-6;
    if (at_speed) {
      const Vec3 a = x[k] - home_position(), b = x[k + 1] - home_position();
      swept_at_speed += std::atan2(a.cross(b).norm(), a.dot(b));
      if (!in_run) ++runs;
    }
    in_run = at_speed;
  }
  EXPECT_LE(vmax, 1.0 + 1e-9);
  EXPECT_EQ(runs, 1);                                  // one contiguous stretch at full speed
  EXPECT_GE(swept_at_speed, 2 * kPi - 2 * dt / 0.15);  // a full turn, to one step either end
  EXPECT_NEAR(c.cruise_end() - c.cruise_begin(), 2 * kPi * 0.15 / 1.0, 1e-12);
}

TEST(BenchmarkCircle, JerkAndAccelerationBoundedBySampledPositions) {
  const BenchmarkCircleConfig cfg;
  const BenchmarkCircle c = circle(cfg);
  const double dt = 1e-3, R = 0.15, V = cfg.speed, A = cfg.acceleration, J = cfg.jerk;
  const std::vector<Vec3> x = sampled_positions(c, dt, -3 * dt, c.duration() + 3 * dt);
  // TCP: |a| <= sqrt(A^2 + (V^2/R)^2); |j| <= sqrt((J + V^3/R^2)^2 + (3 V A / R)^2).
  const double a_bound = std::hypot(A, V * V / R);
  const double j_bound = std::hypot(J + V * V * V / (R * R), 3 * V * A / R);
  // Arc length from the sampled positions: its jerk is the profile's, <= J.
  std::vector<double> s(x.size(), 0.0);
  for (std::size_t k = 1; k < x.size(); ++k) {
    const Vec3 a = x[k - 1] - home_position(), b = x[k] - home_position();
    s[k] = s[k - 1] + R * std::atan2(a.cross(b).norm(), a.dot(b));
  }
  double amax = 0, jmax = 0, sj_max = 0;
  for (std::size_t k = 0; k + 3 < x.size(); ++k) {
    amax = std::max(amax, ((x[k + 2] - 2 * x[k + 1] + x[k]) / (dt * dt)).norm());
    jmax = std::max(jmax, ((x[k + 3] - 3 * x[k + 2] + 3 * x[k + 1] - x[k]) / (dt * dt * dt)).norm());
    sj_max = std::max(sj_max, std::abs(s[k + 3] - 3 * s[k + 2] + 3 * s[k + 1] - s[k]) / (dt * dt * dt));
  }
  const double noise_j = 64 * kEps / (dt * dt * dt);
  EXPECT_LE(amax, a_bound * (1 + 1e-6));
  EXPECT_LE(jmax, j_bound * (1 + 1e-6) + noise_j);
  EXPECT_LE(sj_max, J * (1 + 1e-6) + noise_j);
  EXPECT_GT(sj_max, 0.9 * J);  // and the jerk limit is used: no slower than asked
}

TEST(BenchmarkCircle, SampleRatesMatchDifferencesOfThePose) {
  const BenchmarkCircle c = circle();
  const double h = 1e-6;
  for (double t = 0.0011; t < c.duration(); t += 0.0123) {
    TrajectorySample s;
    c.sample(t, s);
    const Vec6 v = (test::pose_at(c, t + h) - test::pose_at(c, t - h)) / (2 * h);
    EXPECT_LT((s.twist.head<3>() - v.head<3>()).norm(), 1e-7) << t;
    TrajectorySample sp, sm;
    c.sample(t + h, sp);
    c.sample(t - h, sm);
    EXPECT_LT((s.accel.head<3>() - (sp.twist.head<3>() - sm.twist.head<3>()) / (2 * h)).norm(), 1e-3) << t;
  }
}

// q_d, q_dot_d, q_ddot_d against central differences of q(pose(t)) from an independent
// IK. Away from the profile's jerk switches the second difference is exact to ~h^2.
TEST(BenchmarkCircle, StrutMotionMatchesDifferencesOfIndependentIk) {
  const BenchmarkCircle c = circle();
  const JerkLimitedProfile& p = c.path_profile();
  const double T = p.duration(), tj = p.jerk_time(), ta = p.accel_time(), tv = p.cruise_time();
  const double switches[] = {0.0, tj, ta - tj, ta, ta + tv, ta + tv + tj, T - tj, T};
  const double h = 1e-5;
  int checked = 0;
  for (double t = 0.0003; t < T; t += 0.0047) {
    bool near_switch = false;
    for (double sw : switches) near_switch = near_switch || std::abs(t - sw) < 3 * h;
    if (near_switch) continue;
    TrajectorySample s;
    c.sample(t, s);
    const StrutVec qm = test::strut_lengths_ref(model(), test::pose_at(c, t - h));
    const StrutVec q0 = test::strut_lengths_ref(model(), s.pose);
    const StrutVec qp = test::strut_lengths_ref(model(), test::pose_at(c, t + h));
    ASSERT_LT((s.q - q0).cwiseAbs().maxCoeff(), 1e-14) << t;
    ASSERT_LT((s.q_dot - (qp - qm) / (2 * h)).cwiseAbs().maxCoeff(), 1e-7) << t;
    ASSERT_LT((s.q_ddot - (qp - 2 * q0 + qm) / (h * h)).cwiseAbs().maxCoeff(), 1e-4) << t;
    ++checked;
  }
  EXPECT_GT(checked, 200);
}

TEST(BenchmarkCircle, ConfigurableSpeedTurnsAndStartAngle) {
  BenchmarkCircleConfig cfg;
  cfg.speed = 0.5;
  cfg.full_speed_turns = 2.0;
  cfg.start_angle = 1.0;
  cfg.acceleration = 5.0;
  cfg.jerk = 100.0;
  const BenchmarkCircle c = circle(cfg);
  EXPECT_NEAR(c.cruise_end() - c.cruise_begin(), 2 * 2 * kPi * 0.15 / 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(c.path_profile().peak_velocity(), 0.5);
  const Vec3 r = test::pose_at(c, 0.0).head<3>() - home_position();
  EXPECT_NEAR(std::atan2(r.dot(c.normal().cross(Vec3::UnitX())), r.dot(Vec3::UnitX())), 1.0, 1e-12);
  TrajectorySample mid;
  c.sample(0.5 * (c.cruise_begin() + c.cruise_end()), mid);
  EXPECT_NEAR(mid.twist.head<3>().norm(), 0.5, 1e-12);
  EXPECT_NEAR(mid.accel.head<3>().norm(), 0.25 / 0.15, 1e-12);  // centripetal only
}

TEST(BenchmarkCircle, RefusesBadConfiguration) {
  const auto bad = [](auto mutate) {
    BenchmarkCircleConfig cfg;
    mutate(cfg);
    return BenchmarkCircle::create(model(), cfg);
  };
  EXPECT_FALSE(bad([](auto& c) { c.diameter = 0.0; }));
  EXPECT_FALSE(bad([](auto& c) { c.speed = std::numeric_limits<double>::quiet_NaN(); }));
  EXPECT_FALSE(bad([](auto& c) { c.acceleration = -1.0; }));
  EXPECT_FALSE(bad([](auto& c) { c.jerk = 0.0; }));
  auto e = bad([](auto& c) { c.full_speed_turns = -1.0; });
  ASSERT_FALSE(e);
  EXPECT_NE(e.error().find("full_speed_turns"), std::string::npos) << e.error();
}

// Approach + circle: q_d, q_dot_d, q_ddot_d continuous across the join and everywhere.
TEST(BenchmarkMotion, ApproachJoinsTheCircleContinuously) {
  Pose current = model().machine.home_pose;
  current << 0.05, -0.08, 0.75, 0.05, -0.04, 0.1;
  auto seq = make_benchmark_motion(model(), current);
  ASSERT_TRUE(seq) << seq.error();
  ASSERT_EQ(seq->size(), 2);
  const double tj = seq->segment_start(1);
  EXPECT_GT(tj, 0.0);
  EXPECT_LT((test::pose_at(*seq, 0.0) - current).norm(), 1e-15);
  EXPECT_LT((test::pose_at(*seq, tj) - circle().start_pose()).norm(), 1e-15);
  for (double d : {1e-5, 1e-6, 1e-7}) {
    TrajectorySample l, r;
    seq->sample(tj - d, l);
    seq->sample(tj + d, r);
    // Jerk-limited on both sides: q jumps O(d^3), q_dot O(d^2), q_ddot O(d).
    EXPECT_LT((l.q - r.q).cwiseAbs().maxCoeff(), 1e3 * d * d * d + 1e-14) << d;
    EXPECT_LT((l.q_dot - r.q_dot).cwiseAbs().maxCoeff(), 1e3 * d * d + 1e-13) << d;
    EXPECT_LT((l.q_ddot - r.q_ddot).cwiseAbs().maxCoeff(), 1e3 * d + 1e-10) << d;
  }
  // Over the whole sequence the strut quantities change by no more than their rates allow.
  const double dt = 1e-4;
  TrajectorySample prev, s;
  seq->sample(0.0, prev);
  double max_dqdd = 0.0;
  for (double t = dt; t <= seq->duration() + dt; t += dt) {
    seq->sample(t, s);
    for (int j = 0; j < kNumStruts; ++j) {
      ASSERT_LT(std::abs(s.q(j) - prev.q(j) - 0.5 * dt * (s.q_dot(j) + prev.q_dot(j))), 1e-9) << t;
      ASSERT_LT(std::abs(s.q_dot(j) - prev.q_dot(j) - 0.5 * dt * (s.q_ddot(j) + prev.q_ddot(j))), 1e-6) << t;
      max_dqdd = std::max(max_dqdd, std::abs(s.q_ddot(j) - prev.q_ddot(j)));
    }
    prev = s;
  }
  EXPECT_LT(max_dqdd, 0.1);  // bounded strut jerk: < 1000 m/s^3 over 0.1 ms
}

TEST(BenchmarkMotion, AlreadyAtTheStartNeedsNoApproach) {
  auto seq = make_benchmark_motion(model(), circle().start_pose());
  ASSERT_TRUE(seq) << seq.error();
  ASSERT_EQ(seq->size(), 2);
  EXPECT_EQ(seq->segment(0).duration(), 0.0);
  EXPECT_DOUBLE_EQ(seq->duration(), circle().duration());
}

}  // namespace
}  // namespace pkmd
