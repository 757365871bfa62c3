// SPDX-License-Identifier: Apache-2.0
#include "pkmd/kinematics/strut_kinematics.hpp"

#include <gtest/gtest.h>

#include <random>

#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "random_pose.hpp"

using namespace pkmd;

namespace {
const Model& model() {
  static const Model k = make_model(default_machine());
  return k;
}
Vec3 unskew(const Mat3& W) { return Vec3(W(2, 1), W(0, 2), W(1, 0)); }
}  // namespace

TEST(StrutKinematics, FramesAreOrthonormal) {
  std::mt19937 rng(3);
  for (int i = 0; i < 300; ++i) {
    IkData<double> ik;
    inverse_kinematics(model(), test::random_workspace_pose(model(), rng), ik);
    for (int j = 0; j < kNumStruts; ++j) {
      const Vec3& n = model().machine.first_axes[j];
      const auto f = strut_frame(n, ik.u[j]);
      EXPECT_NEAR(f.s.norm(), 1.0, 1e-14);
      EXPECT_NEAR(f.s.dot(n), 0.0, 1e-14);
      EXPECT_NEAR(f.s.dot(ik.u[j]), 0.0, 1e-14);
      EXPECT_NEAR(f.x.dot(ik.u[j]), 0.0, 1e-14);
      EXPECT_NEAR(f.sigma * f.sigma + f.c * f.c, 1.0, 1e-14);
    }
  }
}

// The cardan rates against the angular velocities of the body frames, differenced in time:
// ring frame (n, s, n x s), strut frame (s x u, s, u), both built from geometry alone.
TEST(StrutKinematics, RatesMatchDifferencedBodyFrames) {
  std::mt19937 rng(4);
  std::normal_distribution<double> nd;
  double worst = 0;
  for (int i = 0; i < 300; ++i) {
    const Pose p = test::random_workspace_pose(model(), rng);
    Twist tw;
    for (int c = 0; c < 6; ++c) tw(c) = nd(rng);
    IkData<double> ik, ip, im;
    inverse_kinematics(model(), p, ik);
    Vec6 rate;
    rate << tw.head<3>(), euler_rate_matrix(ik.trig).inverse() * tw.tail<3>();
    const double h = 1e-6;
    inverse_kinematics(model(), Pose(p + h * rate), ip);
    inverse_kinematics(model(), Pose(p - h * rate), im);
    for (int j = 0; j < kNumStruts; ++j) {
      const Vec3& n = model().machine.first_axes[j];
      auto frames = [&](const IkData<double>& d, Mat3& ring, Mat3& strut) {
        const auto f = strut_frame(n, d.u[j]);
        ring << n, f.s, n.cross(f.s);
        strut << f.x, f.s, d.u[j];
      };
      Mat3 ring0, strut0, ringp, strutp, ringm, strutm;
      frames(ik, ring0, strut0);
      frames(ip, ringp, strutp);
      frames(im, ringm, strutm);
      const Vec3 w_ring = unskew((ringp - ringm) / (2 * h) * ring0.transpose());
      const Vec3 w_strut = unskew((strutp - strutm) / (2 * h) * strut0.transpose());
      const auto f = strut_frame(n, ik.u[j]);
      const auto w = strut_rates(n, ik.u[j], ik.q(j), f, strut_velocity(ik, j, tw));
      worst = std::max({worst, (w.omega_ring - w_ring).norm(), (w.omega_strut - w_strut).norm()});
      EXPECT_NEAR(w.q_dot, (ip.q(j) - im.q(j)) / (2 * h), 1e-7);
      EXPECT_LT((w.u_dot - (ip.u[j] - im.u[j]) / (2 * h)).norm(), 1e-7);
    }
  }
  EXPECT_LT(worst, 1e-7);
}
