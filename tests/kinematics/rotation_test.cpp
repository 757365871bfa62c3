// SPDX-License-Identifier: Apache-2.0
#include "pkmd/kinematics/rotation.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <numbers>
#include <random>

using namespace pkmd;

// R_E against Eigen's own axis-angle composition Rz(g) Ry(b) Rx(a): an independent formula.
TEST(Rotation, MatchesComposedAxisRotations) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ang(-3.0, 3.0);
  for (int i = 0; i < 200; ++i) {
    Pose p = Pose::Zero();
    p.tail<3>() << ang(rng), ang(rng), ang(rng);
    const Mat3 ref = (Eigen::AngleAxisd(p(5), Vec3::UnitZ()) * Eigen::AngleAxisd(p(4), Vec3::UnitY()) *
                      Eigen::AngleAxisd(p(3), Vec3::UnitX()))
                         .toRotationMatrix();
    EXPECT_LT((rotation_matrix(p) - ref).norm(), 1e-14);
  }
}

// omega = E * euler_rates, checked by differencing R(t): [omega]x = R' R^T.
TEST(Rotation, EulerRateMapMatchesFiniteDifferences) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> ang(-1.2, 1.2), rate(-2.0, 2.0);
  for (int i = 0; i < 200; ++i) {
    Pose p = Pose::Zero();
    p.tail<3>() << ang(rng), ang(rng), ang(rng);
    Vec3 rates(rate(rng), rate(rng), rate(rng));
    const double h = 1e-6;
    Pose pp = p, pm = p;
    pp.tail<3>() += h * rates;
    pm.tail<3>() -= h * rates;
    const Mat3 Rdot = (rotation_matrix(pp) - rotation_matrix(pm)) / (2 * h);
    const Mat3 W = Rdot * rotation_matrix(p).transpose();
    const Vec3 omega_fd(W(2, 1), W(0, 2), W(1, 0));
    const Vec3 omega = euler_rate_matrix(angle_trig(p)) * rates;
    EXPECT_LT((omega - omega_fd).norm(), 1e-8 * (1 + omega.norm()));
    EXPECT_LT((W + W.transpose()).norm(), 1e-8);  // R' R^T is skew
  }
}

TEST(Rotation, SkewIsCrossProduct) {
  const Vec3 a(0.3, -1.2, 2.0), b(-0.7, 0.1, 0.9);
  EXPECT_LT((skew(a) * b - a.cross(b)).norm(), 1e-15);
}

// R -> cardan angles -> R reproduces R (Eigen's composition as the oracle) for any angles,
// through |b| = 90 deg, and picks the set nearest the warm start: the pitch continues past
// 90 deg rather than flipping to (a + pi, 180 deg - b, c + pi).
TEST(Rotation, CardanAnglesReproduceTheRotationNearestTheWarmStart) {
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> ang(-3.0, 3.0), small(-1e-3, 1e-3);
  const auto ref = [](const Vec3& o) {
    return (Eigen::AngleAxisd(o(2), Vec3::UnitZ()) * Eigen::AngleAxisd(o(1), Vec3::UnitY()) *
            Eigen::AngleAxisd(o(0), Vec3::UnitX()))
        .toRotationMatrix();
  };
  for (int i = 0; i < 500; ++i) {
    Vec3 o(ang(rng), 0.5 * ang(rng), ang(rng));
    if (i % 5 == 0) o(1) = (i % 10 == 0 ? 1.0 : -1.0) * (std::numbers::pi / 2 + (i % 3 == 0 ? 0.0 : small(rng) * 1e-5));
    const Vec3 near = o + Vec3(small(rng), small(rng), small(rng));
    const Vec3 got = cardan_angles(ref(o), near);
    EXPECT_LT((ref(got) - ref(o)).norm(), 1e-12) << o.transpose();
    if (std::cos(o(1)) > 1e-3) {
      EXPECT_LT((got - o).cwiseAbs().maxCoeff(), 1e-9) << o.transpose();
    }
  }
  // Past 90 deg from a warm start on that side: b = 100 deg, not (pi, 80 deg, pi).
  const double b = 100.0 * std::numbers::pi / 180.0;
  const Vec3 got = cardan_angles(ref(Vec3(0.0, b, 0.0)), Vec3(0.0, 1.6, 0.0));
  EXPECT_LT((got - Vec3(0.0, b, 0.0)).cwiseAbs().maxCoeff(), 1e-12) << got.transpose();
  // From the other side the usual set.
  const Vec3 usual = cardan_angles(ref(Vec3(0.0, b, 0.0)), Vec3(3.0, 1.3, 3.0));
  EXPECT_LT((usual - Vec3(std::numbers::pi, std::numbers::pi - b, std::numbers::pi)).cwiseAbs().maxCoeff(), 1e-12)
      << usual.transpose();
}
