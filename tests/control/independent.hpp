// SPDX-License-Identifier: Apache-2.0
#pragma once
// Independent references for the control tests: pose -> R and strut lengths by Eigen's
// AngleAxis (not kinematics/rotation.hpp), and finite differences of sampled trajectories.
#include <Eigen/Geometry>
#include <functional>

#include "pkmd/control/trajectory.hpp"

namespace pkmd::test {

inline Mat3 rotation_ref(const Pose& p) {
  using Eigen::AngleAxisd;
  return (AngleAxisd(p(5), Vec3::UnitZ()) * AngleAxisd(p(4), Vec3::UnitY()) * AngleAxisd(p(3), Vec3::UnitX()))
      .toRotationMatrix();
}

// Strut lengths q_j = |r_E + R p_j - a_j| from geometry alone.
inline StrutVec strut_lengths_ref(const Model& model, const Pose& p) {
  const Mat3 R = rotation_ref(p);
  StrutVec q;
  for (int j = 0; j < kNumStruts; ++j)
    q(j) = (p.head<3>() + R * model.machine.platform_joints[j] - model.machine.base_joints[j]).norm();
  return q;
}

// Angular velocity from central differences of R: [w]x = R' R^T.
inline Vec3 angular_velocity_ref(const std::function<Pose(double)>& pose, double t, double h) {
  const Mat3 Rd = (rotation_ref(pose(t + h)) - rotation_ref(pose(t - h))) / (2.0 * h);
  const Mat3 W = Rd * rotation_ref(pose(t)).transpose();
  return Vec3(0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)), 0.5 * (W(1, 0) - W(0, 1)));
}

// Pose of a trajectory at t (sample().pose).
inline Pose pose_at(const Trajectory& tr, double t) {
  TrajectorySample s;
  tr.sample(t, s);
  return s.pose;
}

}  // namespace pkmd::test
