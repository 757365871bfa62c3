// SPDX-License-Identifier: Apache-2.0
#include "pkmd/kinematics/inverse_kinematics.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <random>
#include <string>
#include <utility>

#include "random_pose.hpp"

using namespace pkmd;

namespace {
const Model& model() {
  static const Model k = make_model(default_machine());
  return k;
}
}  // namespace

// q_j = |r_E + R_E p_j - a_j| computed straight from the definitions.
TEST(InverseKinematics, StrutLengthsFromDefinition) {
  std::mt19937 rng(1);
  for (int i = 0; i < 500; ++i) {
    const Pose p = test::random_workspace_pose(model(), rng);
    IkData<double> ik;
    inverse_kinematics(model(), p, ik);
    const Mat3 R = rotation_matrix(p);
    for (int j = 0; j < kNumStruts; ++j) {
      const Vec3 r = p.head<3>() + R * model().machine.platform_joints[j] - model().machine.base_joints[j];
      EXPECT_NEAR(ik.q(j), r.norm(), 1e-14);
      EXPECT_NEAR(ik.u[j].norm(), 1.0, 1e-14);
      EXPECT_LT((ik.u[j] * ik.q(j) - r).norm(), 1e-14);
    }
  }
}

// J_q against central differences of q(lambda) along random twists: lambda' = [v; E^-1 omega].
TEST(InverseKinematics, ActuatorJacobianMatchesFiniteDifferences) {
  std::mt19937 rng(2);
  std::normal_distribution<double> nd;
  double worst = 0;
  for (int i = 0; i < 1000; ++i) {
    const Pose p = test::random_workspace_pose(model(), rng);
    IkData<double> ik;
    inverse_kinematics(model(), p, ik);
    Twist tw;
    for (int c = 0; c < 6; ++c) tw(c) = nd(rng);
    Vec6 rate;
    rate << tw.head<3>(), euler_rate_matrix(ik.trig).inverse() * tw.tail<3>();
    const double h = 1e-5;
    IkData<double> ip, im;
    inverse_kinematics(model(), Pose(p + h * rate), ip);
    inverse_kinematics(model(), Pose(p - h * rate), im);
    const StrutVec qdot_fd = (ip.q - im.q) / (2 * h);
    const StrutVec qdot = actuator_jacobian(ik) * tw;
    worst = std::max(worst, (qdot - qdot_fd).cwiseAbs().maxCoeff() / tw.norm());
    for (int j = 0; j < kNumStruts; ++j)  // J_Cj maps the twist to the joint's velocity
      EXPECT_NEAR(ik.u[j].dot(chain_jacobian(ik, j) * tw), qdot(j), 1e-12);
  }
  EXPECT_LT(worst, 1e-8);
}

TEST(InverseKinematics, HomePoseIsReachable) {
  IkData<double> ik;
  EXPECT_EQ(inverse_kinematics_checked(model(), model().machine.home_pose, ik), KinStatus::ok);
}

TEST(InverseKinematics, ReportsUnreachableAndSingularPoses) {
  IkData<double> ik;
  Pose low = model().machine.home_pose;
  low(2) = 0.3;  // struts far shorter than 0.70 m
  EXPECT_EQ(inverse_kinematics_checked(model(), low, ik), KinStatus::stroke_below_min);
  Pose high = model().machine.home_pose;
  high(2) = 1.5;
  EXPECT_EQ(inverse_kinematics_checked(model(), high, ik), KinStatus::stroke_above_max);
  Pose nan = model().machine.home_pose;
  nan(0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(inverse_kinematics_checked(model(), nan, ik), KinStatus::non_finite);

  // A machine whose strut 0 points along its first cardan axis at home: cardan singular.
  Machine m = default_machine();
  inverse_kinematics(model(), m.home_pose, ik);
  m.first_axes[0] = ik.u[0];
  const Model singular = make_model(m);
  EXPECT_EQ(inverse_kinematics_checked(singular, m.home_pose, ik), KinStatus::cardan_singular);
  EXPECT_STREQ(to_string(KinStatus::cardan_singular), "strut (nearly) parallel to its first cardan axis");
}

// A commanded pose's refusal names the coordinate and its value: 1e308 is finite but out
// of range (its strut lengths overflow to infinity, which read "non-finite value").
TEST(InverseKinematics, PoseRefusalNamesTheCoordinateAndItsValue) {
  const Model& m = model();
  const Pose home = m.machine.home_pose;
  EXPECT_EQ(pose_refusal(m, home), "");
  Pose p = home;
  p(0) = 1e308;
  EXPECT_NE(pose_refusal(m, p).find("x = 1e+308 m is out of range"), std::string::npos) << pose_refusal(m, p);
  // Through the plain check too (pkm-model --pose): not "non-finite value".
  IkData<double> ik;
  EXPECT_EQ(inverse_kinematics_checked(m, p, ik), KinStatus::out_of_range);
  EXPECT_STREQ(to_string(KinStatus::out_of_range), "pose out of range (finite, but far beyond every strut's reach)");
  p = home;
  p(2) = -3.0;
  EXPECT_NE(pose_refusal(m, p).find("z = -3 m is out of range"), std::string::npos) << pose_refusal(m, p);
  p = home;
  p(4) = 1e308;
  EXPECT_NE(pose_refusal(m, p).find("b = 1e+308 rad is out of range [-pi, pi]"), std::string::npos);
  p = home;
  p(3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(pose_refusal(m, p).find("a is not finite"), std::string::npos);
  p = home;
  p(2) = 1.4;  // every strut beyond 1.15 m
  const std::string why = pose_refusal(m, p);
  EXPECT_NE(why.find("strut longer than its stroke limit (strut 1: q = "), std::string::npos) << why;
  EXPECT_NE(why.find("stroke [0.7, 1.15] m)"), std::string::npos) << why;
}

// A value and its limit never read the same in a message.
TEST(InverseKinematics, FormatApartPrintsAValueAndItsLimitSoThatTheyDiffer) {
  EXPECT_EQ(format_apart(1.5000001, 1.5), (std::pair<std::string, std::string>("1.5000001", "1.5")));
  EXPECT_EQ(format_apart(2.25, 1.5), (std::pair<std::string, std::string>("2.25", "1.5")));
  EXPECT_EQ(format_apart(1.150000004, 1.15, 6).first, "1.150000004");
  EXPECT_EQ(format_apart(std::numeric_limits<double>::quiet_NaN(), 1.5).first, "non-finite (nan)");
}
