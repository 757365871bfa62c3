// SPDX-License-Identifier: Apache-2.0
// The RT path allocates nothing: M, M_q, inverse dynamics and FK run with a counting
// operator new/malloc (pkmd::test_support) and with Eigen's malloc guard armed.
#define EIGEN_RUNTIME_NO_MALLOC
#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/dynamics/inverse_dynamics.hpp"
#include "pkmd/dynamics/mass_matrix.hpp"
#include "pkmd/kinematics/forward_kinematics.hpp"

using namespace pkmd;

TEST(RtAllocation, ModelComputationsAllocateNothing) {
  const Model model = make_model(default_machine());
  IkData<double> ik;
  MassMatrixData<double> data;
  Mat6 M, Mq;
  ActuatorSpace as;
  Twist tw;
  tw << 0.7, -0.5, 0.5, 0.1, -0.2, 0.3;
  Vec6 acc;
  acc << 5.0, 3.0, -4.0, 1.0, 2.0, -1.0;
  inverse_kinematics(model, model.machine.home_pose, ik);
  const StrutVec q_home = ik.q;
  double sink = 0;

  test::AllocationScope scope;
  Eigen::internal::set_is_malloc_allowed(false);
  for (int i = 0; i < 2000; ++i) {
    Pose p = model.machine.home_pose;
    p(0) += 1e-5 * i;
    Pose est = p;
    forward_kinematics(model, q_home, est, ik);
    inverse_kinematics(model, p, ik);
    mass_matrix(model, ik, data, M);
    as.compute(actuator_jacobian(ik), model.machine.min_jacobian_rcond);
    Mq = as.mass_matrix(M);
    const StrutVec f = as.strut_forces(inverse_dynamics(model, ik, tw, acc));
    sink += f(0) + Mq(0, 0);
  }
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_TRUE(std::isfinite(sink));
}
