// SPDX-License-Identifier: Apache-2.0
#include "pkmd/kinematics/forward_kinematics.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <numbers>
#include <random>
#include <vector>

#include "alloc_counter.hpp"
#include "random_pose.hpp"

using namespace pkmd;

namespace {
const Model& model() {
  static const Model k = make_model(default_machine());
  return k;
}
double pose_error(const Pose& a, const Pose& b) { return (a - b).cwiseAbs().maxCoeff(); }
}  // namespace

// FK(IK(lambda)) = lambda to 1e-9 (m and rad) from a warm start one 2 kHz cycle away at
// 2 m/s and 2 rad/s (1 mm, 1 mrad): at most 3 Newton updates.
TEST(ForwardKinematics, RoundTripFromWarmStart) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> d(-1e-3, 1e-3);
  int max_iter = 0;
  for (int i = 0; i < 1000; ++i) {
    const Pose truth = test::random_workspace_pose(model(), rng);
    IkData<double> ik;
    inverse_kinematics(model(), truth, ik);
    Pose est = truth;
    for (int c = 0; c < 6; ++c) est(c) += d(rng);
    const FkResult r = forward_kinematics(model(), ik.q, est, ik);
    ASSERT_EQ(r.status, KinStatus::ok) << to_string(r.status);
    EXPECT_LT(pose_error(est, truth), 1e-9);
    EXPECT_LE(r.residual, 1e-10);
    max_iter = std::max(max_iter, r.iterations);
  }
  EXPECT_LE(max_iter, 3);
}

// From the home pose (a cold start) it still converges across the sweep's workspace.
TEST(ForwardKinematics, ConvergesFromHome) {
  std::mt19937 rng(6);
  for (int i = 0; i < 200; ++i) {
    const Pose truth = test::random_workspace_pose(model(), rng);
    IkData<double> ik;
    inverse_kinematics(model(), truth, ik);
    Pose est = model().machine.home_pose;
    const FkResult r = forward_kinematics(model(), ik.q, est, ik);
    ASSERT_EQ(r.status, KinStatus::ok);
    EXPECT_LT(pose_error(est, truth), 1e-9);
  }
}

// Poses across the reachable workspace with the pitch b swept over the whole range the
// motion check allows (|b| <= kMaxPitch, 80 deg) and the rest random; skipped where IK or
// J_q refuses them (what the struts allow).
std::vector<Pose> pitch_sweep(std::mt19937& rng, double b_max) {
  std::uniform_real_distribution<double> pos(-0.1, 0.1), ang(-0.3, 0.3);
  std::vector<Pose> out;
  for (double b = -b_max; b <= b_max + 1e-12; b += b_max / 40.0) {
    for (int k = 0; k < 5; ++k) {
      Pose p = model().machine.home_pose;
      p(0) += pos(rng);
      p(1) += pos(rng);
      p(2) += pos(rng);
      p(3) += ang(rng);
      p(4) = b;
      p(5) += ang(rng);
      IkData<double> ik;
      if (inverse_kinematics_checked(model(), p, ik) != KinStatus::ok) continue;
      if (Eigen::PartialPivLU<Mat6>(actuator_jacobian(ik).transpose()).rcond() < model().machine.min_jacobian_rcond)
        continue;
      out.push_back(p);
    }
  }
  return out;
}

// The Euler-angle Newton step (J_q E) became singular with cos(b): at b = 84.5 deg FK
// failed, although J_q itself is well conditioned there. FK(IK(pose)) = pose to 1e-9 over
// the whole pitch range: from a warm start one cycle away, and following the pitch from
// home out to the bound in 1 deg steps, each FK warm-started from the last (as the
// controller follows a motion; from home directly, far poses have other assembly modes
// with the same strut lengths, as for every Stewart platform).
TEST(ForwardKinematics, RoundTripOverTheWholePitchRange) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> d(-1e-3, 1e-3);
  const std::vector<Pose> poses = pitch_sweep(rng, kMaxPitch);
  ASSERT_GT(poses.size(), 300u);
  // The pose error a strut residual allows: through J_q^-1 (6 residuals, 1-norm condition
  // estimate) and, for the angles, the cardan map's 1/cos(b). Well conditioned, 1e-9.
  const auto allowed = [](const IkData<double>& ik, const Pose& p, double residual) {
    const double rcond = Eigen::PartialPivLU<Mat6>(actuator_jacobian(ik)).rcond();
    return std::max(1e-9, 6.0 * std::max(residual, 1e-15) / (rcond * std::cos(p(4))));
  };
  double worst = 0.0;
  int max_iter = 0;
  for (const Pose& truth : poses) {
    IkData<double> ik;
    inverse_kinematics(model(), truth, ik);
    const StrutVec q = ik.q;
    const double rcond_truth = Eigen::PartialPivLU<Mat6>(actuator_jacobian(ik)).rcond();
    Pose est = truth;
    for (int c = 0; c < 6; ++c) est(c) += d(rng);
    const FkResult r = forward_kinematics(model(), q, est, ik);
    ASSERT_EQ(r.status, KinStatus::ok) << to_string(r.status) << " at b = " << truth(4);
    EXPECT_LT(pose_error(est, truth), allowed(ik, truth, r.residual)) << "b = " << truth(4);
    if (rcond_truth >= 0.01) worst = std::max(worst, pose_error(est, truth));
    max_iter = std::max(max_iter, r.iterations);
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_LE(max_iter, 3);
  RecordProperty("worst_warm_rad", std::to_string(worst));

  std::uniform_real_distribution<double> pos(-0.08, 0.08), ang(-0.2, 0.2);
  double worst_path = 0.0;
  int paths = 0;
  for (int k = 0; k < 12; ++k) {
    Pose truth = model().machine.home_pose;
    truth(0) += pos(rng);
    truth(1) += pos(rng);
    truth(2) += pos(rng);
    truth(3) += ang(rng);
    truth(5) += ang(rng);
    const double sign = k % 2 == 0 ? 1.0 : -1.0;
    Pose est = truth;
    bool reachable = true;
    for (double deg = 0.0; deg <= 80.0 + 1e-9 && reachable; deg += 1.0) {
      truth(4) = sign * deg * std::numbers::pi / 180.0;
      IkData<double> ik;
      // The struts, or J_q's conditioning as the motion check requires it, end this path.
      if (inverse_kinematics_checked(model(), truth, ik) != KinStatus::ok ||
          Eigen::PartialPivLU<Mat6>(actuator_jacobian(ik).transpose()).rcond() <
              2.0 * model().machine.min_jacobian_rcond) {
        reachable = false;
        break;
      }
      const StrutVec q = ik.q;
      const FkResult r = forward_kinematics(model(), q, est, ik);
      ASSERT_EQ(r.status, KinStatus::ok) << to_string(r.status) << " at b = " << sign * deg << " deg";
      EXPECT_LT(pose_error(est, truth), allowed(ik, truth, r.residual)) << "b = " << sign * deg << " deg";
      worst_path = std::max(worst_path, pose_error(est, truth));
    }
    paths += reachable ? 1 : 0;
  }
  EXPECT_GE(paths, 3);  // some paths reach the bound itself
  RecordProperty("worst_path_rad", std::to_string(worst_path));
}

// Beyond the motion check's bound, where a fault or a hand can leave the machine, up to and
// through b = 90 deg (where a and c alone are not defined): FK still finds the platform,
// so the machine can be enabled and sent home. The oracle is the rotation itself (Eigen's
// axis-angle composition), and the pitch reported continues from the warm start's side.
TEST(ForwardKinematics, FindsThePlatformBeyondThePitchBoundAndThroughNinetyDegrees) {
  for (const double deg : {82.0, 84.5, 86.0, 89.0, 90.0, 91.0, 95.0}) {
    const double b = deg * std::numbers::pi / 180.0;
    // The pure pitch about y at home's position: R = Ry(b), whatever the cardan angles.
    const Mat3 R = Eigen::AngleAxisd(b, Vec3::UnitY()).toRotationMatrix();
    const Pose truth = model().machine.home_pose;
    IkData<double> ik;
    // Lengths from geometry alone.
    StrutVec q;
    for (int j = 0; j < kNumStruts; ++j)
      q(j) = (truth.head<3>() + R * model().machine.platform_joints[j] - model().machine.base_joints[j]).norm();
    for (const bool from_home : {true, false}) {
      Pose est = model().machine.home_pose;
      if (!from_home) est(4) = 80.0 * std::numbers::pi / 180.0;  // the last pose inside the bound
      const FkResult r = forward_kinematics(model(), q, est, ik);
      ASSERT_EQ(r.status, KinStatus::ok) << to_string(r.status) << " at " << deg << " deg";
      EXPECT_LT((rotation_matrix(est) - R).norm(), 1e-9) << deg << " deg";
      EXPECT_LT((est.head<3>() - truth.head<3>()).norm(), 1e-9) << deg << " deg";
      EXPECT_NEAR(est(4), b, 1e-6) << deg << " deg";  // not the flipped (a + pi, pi - b, c + pi)
    }
  }
}

TEST(ForwardKinematics, FailureIsAValue) {
  IkData<double> ik;
  Pose est = model().machine.home_pose;
  StrutVec q = StrutVec::Constant(0.2);  // no pose has all struts 0.2 m long
  FkResult r = forward_kinematics(model(), q, est, ik);
  EXPECT_NE(r.status, KinStatus::ok);
  est = model().machine.home_pose;
  q(0) = std::numeric_limits<double>::quiet_NaN();
  r = forward_kinematics(model(), q, est, ik);
  EXPECT_EQ(r.status, KinStatus::non_finite);
  // Consistent lengths but outside the stroke: converges, and says the pose is unreachable.
  Pose low = model().machine.home_pose;
  low(2) = 0.45;  // q about 0.63 m < 0.70 m
  inverse_kinematics(model(), low, ik);
  est = low;
  r = forward_kinematics(model(), ik.q, est, ik);
  EXPECT_EQ(r.status, KinStatus::stroke_below_min);
}

TEST(ForwardKinematics, AllocatesNothing) {
  IkData<double> ik;
  inverse_kinematics(model(), model().machine.home_pose, ik);
  const StrutVec q = ik.q;
  Pose est = model().machine.home_pose;
  est(0) += 1e-3;
  test::AllocationScope scope;
  FkResult r;
  for (int i = 0; i < 100; ++i) {
    Pose e = est;
    r = forward_kinematics(model(), q, e, ik);
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_EQ(r.status, KinStatus::ok);
}
