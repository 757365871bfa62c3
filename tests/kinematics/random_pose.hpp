// SPDX-License-Identifier: Apache-2.0
#pragma once
// Seeded random poses inside the default machine's workspace, for the kinematics sweeps.
#include <random>

#include "pkmd/kinematics/inverse_kinematics.hpp"

namespace pkmd::test {

inline Pose random_workspace_pose(const Model& model, std::mt19937& rng) {
  std::uniform_real_distribution<double> pos(-0.15, 0.15), dz(-0.1, 0.1), ang(-0.26, 0.26);
  IkData<double> ik;
  for (;;) {
    Pose p = model.machine.home_pose;
    p(0) += pos(rng);
    p(1) += pos(rng);
    p(2) += dz(rng);
    for (int i = 3; i < 6; ++i) p(i) += ang(rng);
    if (inverse_kinematics_checked(model, p, ik) == KinStatus::ok) return p;
  }
}

}  // namespace pkmd::test
