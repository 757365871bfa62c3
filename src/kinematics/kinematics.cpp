#include <cmath>

#include "pkmd/kinematics/forward_kinematics.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"

namespace pkmd {

// The double instantiations the header declares extern.
template void inverse_kinematics<double>(const Model&, const Pose&, IkData<double>&);
template Mat6 actuator_jacobian<double>(const IkData<double>&);

const char* to_string(KinStatus s) {
  switch (s) {
    case KinStatus::ok: return "ok";
    case KinStatus::stroke_below_min: return "strut shorter than its stroke limit";
    case KinStatus::stroke_above_max: return "strut longer than its stroke limit";
    case KinStatus::cardan_singular: return "strut (nearly) parallel to its first cardan axis";
    case KinStatus::jacobian_singular: return "actuator Jacobian (nearly) singular";
    case KinStatus::no_convergence: return "forward kinematics did not converge";
    case KinStatus::non_finite: return "non-finite value";
  }
  return "unknown";
}

KinStatus check_pose(const Model& model, const IkData<double>& d) {
  const Machine& m = model.machine;
  if (!d.q.allFinite()) return KinStatus::non_finite;
  for (int j = 0; j < kNumStruts; ++j) {
    if (d.q(j) < m.stroke_min) return KinStatus::stroke_below_min;
    if (d.q(j) > m.stroke_max) return KinStatus::stroke_above_max;
    if (d.u[j].cross(m.first_axes[j]).norm() < m.min_cardan_sigma) return KinStatus::cardan_singular;
  }
  return KinStatus::ok;
}

FkResult forward_kinematics(const Model& model, const StrutVec& q_meas, Pose& pose,
                            IkData<double>& ik, const FkOptions& opt) {
  // A copy: callers naturally pass ik.q of a previous IK, which the loop overwrites.
  const StrutVec q_measured = q_meas;
  FkResult res;
  if (!q_measured.allFinite() || !pose.allFinite()) {
    res.status = KinStatus::non_finite;
    return res;
  }
  Eigen::PartialPivLU<Mat6> lu(6);
  for (int it = 0;; ++it) {
    inverse_kinematics(model, pose, ik);
    const StrutVec err = ik.q - q_measured;
    res.residual = err.cwiseAbs().maxCoeff();
    if (!std::isfinite(res.residual)) {
      res.status = KinStatus::non_finite;
      return res;
    }
    if (res.residual <= opt.tolerance) {
      res.status = check_pose(model, ik);
      return res;
    }
    if (it >= opt.max_iterations) {
      res.status = KinStatus::no_convergence;
      return res;
    }
    // dq/dlambda = J_q blockdiag(I, E): the Euler angles' columns are J_q's angular part times E.
    Mat6 A = actuator_jacobian(ik);
    A.rightCols<3>() = A.rightCols<3>() * euler_rate_matrix(ik.trig);
    lu.compute(A);
    if (!(lu.rcond() >= model.machine.min_jacobian_rcond)) {
      res.status = KinStatus::jacobian_singular;
      return res;
    }
    Vec6 step = lu.solve(err);
    const double pos_step = step.head<3>().norm();
    if (pos_step > opt.max_step) step *= opt.max_step / pos_step;  // damp far starts
    pose -= step;
    res.iterations = it + 1;
  }
}

}  // namespace pkmd
