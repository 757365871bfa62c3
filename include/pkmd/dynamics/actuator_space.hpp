// SPDX-License-Identifier: Apache-2.0
#pragma once
// Actuator space (model.md): M_q = J_q^-T M J_q^-1, the effective inertias (M_q)_jj of the
// drives (paper Fig. 5), and strut forces f = J_q^-T Q for a generalised force Q.
// One LU factorisation of J_q^T per cycle serves all three; it also yields the conditioning
// check, so a (nearly) singular pose is reported, not computed through.
#include <Eigen/LU>

#include "pkmd/common/types.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"

namespace pkmd {

// The member functions are compiled once, in the dynamics library (actuator_space.cpp): as
// inline bodies, Eigen's LU solve and rcond machinery cost every including translation unit
// about 4.5 s of compilation.
class ActuatorSpace {
 public:
  // Factorises J_q^T. Returns jacobian_singular when rcond(J_q) < min_rcond.
  KinStatus compute(const Mat6& Jq, double min_rcond);

  // Reciprocal condition estimate of J_q (1-norm), valid after compute().
  double rcond() const { return rcond_; }

  // M_q = J_q^-T M J_q^-1 [kg] (symmetrised against round-off).
  Mat6 mass_matrix(const Mat6& M) const;

  // f = J_q^-T Q: strut forces [N] that produce the generalised force Q.
  StrutVec strut_forces(const Vec6& Q) const;

  // Q = J_q^T f.
  Vec6 generalized_force(const Mat6& Jq, const StrutVec& f) const;

 private:
  Eigen::PartialPivLU<Mat6> lu_{6};
  double rcond_ = 0.0;
};

// Effective inertia of each drive: the diagonal of M_q [kg].
inline StrutVec effective_inertias(const Mat6& Mq) { return Mq.diagonal(); }

}  // namespace pkmd
