// SPDX-License-Identifier: Apache-2.0
// The 1-D jerk-limited profile: limits hold and the end is exact, checked on the sampled
// positions by finite differences, not only on the profile's own formulas.
#include "pkmd/control/jerk_limited.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace pkmd {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

struct Case {
  double distance;
  JerkLimits lim;
};

// Samples positions only and checks the differences: an n-th difference over n steps is
// the average of the n-th derivative under a non-negative unit kernel, so for an exact
// profile it can never exceed the bound; what remains is round-off, ~2^n eps |h| / dt^n.
void check_by_differences(const JerkLimitedProfile& p, const Case& c) {
  const double h = std::abs(c.distance);
  const double T = p.duration();
  // dt small enough to resolve the jerk phases (10 steps per Tj at least), large enough
  // that round-off stays below 1e-4 J.
  const double dt =
      std::max(std::min(T / 4000.0, p.jerk_time() / 10.0), std::cbrt(16.0 * kEps * h / (1e-4 * c.lim.jerk)));
  const int n = static_cast<int>(std::ceil((T + 4 * dt) / dt));
  std::vector<double> x(static_cast<std::size_t>(n) + 4);
  for (std::size_t k = 0; k < x.size(); ++k) x[k] = p.at(static_cast<double>(k) * dt - 2 * dt).position;
  const double tol_v = c.lim.velocity * 1e-9 + 4 * kEps * h / dt;
  const double tol_a = c.lim.acceleration * 1e-9 + 8 * kEps * h / (dt * dt);
  const double tol_j = c.lim.jerk * 1e-9 + 16 * kEps * h / (dt * dt * dt);
  double vmax = 0, amax = 0, jmax = 0;
  for (std::size_t k = 0; k + 3 < x.size(); ++k) {
    const double v = (x[k + 1] - x[k]) / dt;
    const double a = (x[k + 2] - 2 * x[k + 1] + x[k]) / (dt * dt);
    const double j = (x[k + 3] - 3 * x[k + 2] + 3 * x[k + 1] - x[k]) / (dt * dt * dt);
    vmax = std::max(vmax, std::abs(v));
    amax = std::max(amax, std::abs(a));
    jmax = std::max(jmax, std::abs(j));
    // Monotonic: a rest-to-rest S-curve never reverses.
    if (c.distance > 0) {
      ASSERT_GE(x[k + 1], x[k] - 4 * kEps * h);
    } else {
      ASSERT_LE(x[k + 1], x[k] + 4 * kEps * h);
    }
  }
  EXPECT_LE(vmax, c.lim.velocity + tol_v) << "distance " << c.distance;
  EXPECT_LE(amax, c.lim.acceleration + tol_a) << "distance " << c.distance;
  EXPECT_LE(jmax, c.lim.jerk + tol_j) << "distance " << c.distance;
  // The differences see the same peaks the profile reports (the limits are used).
  EXPECT_NEAR(vmax, p.peak_velocity(), 0.01 * p.peak_velocity() + tol_v);
}

TEST(JerkLimited, RandomMovesStayWithinLimitsByFiniteDifferences) {
  std::mt19937 rng(20240611);
  std::uniform_real_distribution<double> logu(-3.0, 0.3), sign(-1.0, 1.0);
  double samples = 0.0;
  for (int i = 0; i < 60; ++i) {
    Case c;
    c.distance = std::pow(10.0, logu(rng)) * (sign(rng) < 0 ? -1.0 : 1.0);  // 1 mm .. 2 m
    c.lim.velocity = std::pow(10.0, 0.5 * logu(rng));                       // 0.03 .. 1.4
    c.lim.acceleration = 10.0 * std::pow(10.0, 0.5 * logu(rng));            // 0.3 .. 14
    c.lim.jerk = 200.0 * std::pow(10.0, 0.5 * logu(rng));                   // 6 .. 280
    auto p = JerkLimitedProfile::create(c.distance, c.lim);
    ASSERT_TRUE(p) << p.error();
    EXPECT_LE(p->peak_velocity(), c.lim.velocity);
    EXPECT_LE(p->peak_acceleration(), c.lim.acceleration);
    check_by_differences(*p, c);
    samples += p->duration();
  }
  RecordProperty("profile_seconds_sampled", std::to_string(samples));
}

TEST(JerkLimited, ReachesTheExactEndAndHoldsIt) {
  for (double d : {0.3, -0.3, 1e-4, 7.123456789, 2.0 * 3.14159265358979 * 0.15 + 0.15}) {
    auto p = JerkLimitedProfile::create(d, {1.0, 10.0, 200.0});
    ASSERT_TRUE(p) << p.error();
    const ProfilePoint e = p->at(p->duration());
    EXPECT_EQ(e.position, d);  // exactly, not approximately
    EXPECT_EQ(e.velocity, 0.0);
    EXPECT_EQ(e.acceleration, 0.0);
    const ProfilePoint after = p->at(p->duration() + 10.0);
    EXPECT_EQ(after.position, d);
    EXPECT_EQ(after.velocity, 0.0);
    // Just before the end it is already at rest to round-off (C2 into the hold).
    const ProfilePoint before = p->at(p->duration() - 1e-9);
    EXPECT_NEAR(before.position, d, 1e-12);
    EXPECT_NEAR(before.velocity, 0.0, 1e-9);
    EXPECT_NEAR(before.acceleration, 0.0, 1e-6);
    const ProfilePoint start = p->at(0.0);
    EXPECT_EQ(start.position, 0.0);
    EXPECT_EQ(p->at(-1.0).position, 0.0);
    EXPECT_EQ(p->distance(), d);
  }
}

TEST(JerkLimited, FormulasAgreeWithDifferencesOfPosition) {
  auto p = JerkLimitedProfile::create(0.8, {1.0, 10.0, 200.0});
  ASSERT_TRUE(p);
  const double h = 1e-6;
  for (double t = 0.0005; t < p->duration(); t += 0.00731) {
    const ProfilePoint s = p->at(t);
    const double v = (p->at(t + h).position - p->at(t - h).position) / (2 * h);
    const double a = (p->at(t + h).velocity - p->at(t - h).velocity) / (2 * h);
    EXPECT_NEAR(s.velocity, v, 1e-7) << t;
    EXPECT_NEAR(s.acceleration, a, 1e-3) << t;  // exact except within h of a jerk switch
  }
}

TEST(JerkLimited, ThreeRegimes) {
  const JerkLimits lim{1.0, 10.0, 200.0};
  // Long: cruises at the velocity limit, accelerating for Tj = A/J, Ta = Tj + V/A.
  auto lng = JerkLimitedProfile::create(2.0, lim);
  ASSERT_TRUE(lng);
  EXPECT_DOUBLE_EQ(lng->peak_velocity(), 1.0);
  EXPECT_DOUBLE_EQ(lng->peak_acceleration(), 10.0);
  EXPECT_DOUBLE_EQ(lng->jerk_time(), 0.05);
  EXPECT_DOUBLE_EQ(lng->accel_time(), 0.15);
  EXPECT_NEAR(lng->cruise_time(), 2.0 / 1.0 - 0.15, 1e-12);
  EXPECT_NEAR(lng->accel_distance(), 0.075, 1e-15);
  // Medium: reaches A but not V.
  auto med = JerkLimitedProfile::create(0.1, lim);
  ASSERT_TRUE(med);
  EXPECT_EQ(med->cruise_time(), 0.0);
  EXPECT_DOUBLE_EQ(med->peak_acceleration(), 10.0);
  EXPECT_LT(med->peak_velocity(), 1.0);
  // Short: neither, pure jerk phases: h = 2 J Tj^3.
  auto sht = JerkLimitedProfile::create(0.001, lim);
  ASSERT_TRUE(sht);
  EXPECT_NEAR(sht->jerk_time(), std::cbrt(0.001 / 400.0), 1e-15);
  EXPECT_LT(sht->peak_acceleration(), 10.0);
  EXPECT_NEAR(sht->duration(), 4.0 * sht->jerk_time(), 1e-15);
  // Velocity-limited without reaching A (V J < A^2).
  auto soft = JerkLimitedProfile::create(5.0, {0.1, 10.0, 200.0});
  ASSERT_TRUE(soft);
  EXPECT_DOUBLE_EQ(soft->peak_velocity(), 0.1);
  EXPECT_NEAR(soft->peak_acceleration(), std::sqrt(0.1 * 200.0), 1e-12);
}

TEST(JerkLimited, ZeroMoveAndBadInput) {
  auto z = JerkLimitedProfile::create(0.0, {1.0, 1.0, 1.0});
  ASSERT_TRUE(z);
  EXPECT_EQ(z->duration(), 0.0);
  EXPECT_EQ(z->at(0.5).position, 0.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(JerkLimitedProfile::create(nan, {1, 1, 1}));
  EXPECT_FALSE(JerkLimitedProfile::create(1.0, {0, 1, 1}));
  EXPECT_FALSE(JerkLimitedProfile::create(1.0, {1, -1, 1}));
  EXPECT_FALSE(JerkLimitedProfile::create(1.0, {1, 1, nan}));
  auto e = JerkLimitedProfile::create(1.0, {1, 1, inf});
  ASSERT_FALSE(e);
  EXPECT_NE(e.error().find("jerk"), std::string::npos) << e.error();
}

}  // namespace
}  // namespace pkmd
