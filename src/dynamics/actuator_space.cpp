// SPDX-License-Identifier: Apache-2.0
#include "pkmd/dynamics/actuator_space.hpp"

namespace pkmd {

KinStatus ActuatorSpace::compute(const Mat6& Jq, double min_rcond) {
  lu_.compute(Jq.transpose());
  rcond_ = lu_.rcond();
  if (!(rcond_ >= min_rcond)) return KinStatus::jacobian_singular;  // also catches NaN
  return KinStatus::ok;
}

Mat6 ActuatorSpace::mass_matrix(const Mat6& M) const {
  const Mat6 X = lu_.solve(M);               // J_q^-T M
  const Mat6 Mq = lu_.solve(X.transpose());  // J_q^-T (J_q^-T M)^T = J_q^-T M J_q^-1
  return 0.5 * (Mq + Mq.transpose());
}

StrutVec ActuatorSpace::strut_forces(const Vec6& Q) const { return lu_.solve(Q); }

Vec6 ActuatorSpace::generalized_force(const Mat6& Jq, const StrutVec& f) const { return Jq.transpose() * f; }

}  // namespace pkmd
