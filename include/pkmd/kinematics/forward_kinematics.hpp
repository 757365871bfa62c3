// SPDX-License-Identifier: Apache-2.0
#pragma once
// Forward kinematics by Newton-Raphson (model.md): solve q(lambda) = q_measured, warm-started
// from the last cycle's pose. Each step is solved with J_q itself, for the position and a
// rotation vector about the current orientation (q' = J_q [v; omega]), and the rotated
// frame is converted to the cardan angles nearest the iterate (cardan_angles()): J_q E, the
// Jacobian in the angles, is singular with cos(beta) and failed at 84.5 deg where J_q is
// well conditioned. Bounded iterations, no allocation, failure as a value.
#include <Eigen/LU>

#include "pkmd/kinematics/inverse_kinematics.hpp"

namespace pkmd {

struct FkOptions {
  int max_iterations = 8;          // bound of the loop; from a warm start 1-2 are needed
  double tolerance = 1e-10;        // max |q(lambda) - q_measured| accepted [m]
  double max_step = 0.05;          // largest accepted position update in one iteration [m]
  double max_rotation_step = 0.5;  // largest rotation in one iteration [rad] (far starts)
};

struct FkResult {
  KinStatus status = KinStatus::no_convergence;
  int iterations = 0;     // Newton updates taken
  double residual = 0.0;  // max |q(lambda) - q_measured| at the returned pose [m]
};

// On entry `pose` holds the warm start; on return the solution (or the last iterate on
// failure). `ik` holds the IK of the returned pose, so the cycle need not recompute it.
FkResult forward_kinematics(const Model& model, const StrutVec& q_measured, Pose& pose, IkData<double>& ik,
                            const FkOptions& opt = {});

}  // namespace pkmd
