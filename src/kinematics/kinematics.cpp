// SPDX-License-Identifier: Apache-2.0
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

#include <Eigen/Geometry>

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
    case KinStatus::out_of_range: return "pose out of range (finite, but far beyond every strut's reach)";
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

namespace {
std::string number(double v, int digits = 6) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return std::isfinite(v) ? std::string(buf) : "non-finite (" + std::string(buf) + ")";
}
}  // namespace

std::pair<std::string, std::string> format_apart(double value, double limit, int digits) {
  std::pair<std::string, std::string> s;
  for (int p = std::max(1, digits); p <= 17; ++p) {
    s = {number(value, p), number(limit, p)};
    if (s.first != s.second) break;
  }
  return s;
}

std::string pose_refusal(const Model& model, const Pose& pose) {
  static constexpr const char* kNames[6] = {"x", "y", "z", "a", "b", "c"};
  const Machine& m = model.machine;
  for (int i = 0; i < 6; ++i)
    if (!std::isfinite(pose(i))) return std::string(kNames[i]) + " is not finite (" + number(pose(i)) + ")";
  // No strut reaches farther than this from the base origin: beyond it the pose is out of
  // range, however large (1e308 would overflow the strut lengths to infinity).
  double a_max = 0.0, p_max = 0.0;
  for (int j = 0; j < kNumStruts; ++j) {
    a_max = std::max(a_max, m.base_joints[j].norm());
    p_max = std::max(p_max, m.platform_joints[j].norm());
  }
  const double reach = a_max + p_max + m.stroke_max;
  for (int i = 0; i < 3; ++i)
    if (!(std::abs(pose(i)) <= reach))
      return std::string(kNames[i]) + " = " + number(pose(i)) + " m is out of range: no pose farther than " +
             number(reach) + " m from the base origin is reachable";
  for (int i = 3; i < 6; ++i)
    if (!(std::abs(pose(i)) <= std::numbers::pi))
      return std::string(kNames[i]) + " = " + number(pose(i)) + " rad is out of range [-pi, pi]";
  IkData<double> ik;
  const KinStatus ks = inverse_kinematics_checked(model, pose, ik);
  if (ks == KinStatus::ok) return "";
  std::string why = to_string(ks);
  for (int j = 0; j < kNumStruts; ++j) {
    const double q = ik.q(j);
    const double sigma = ik.u[j].cross(m.first_axes[j]).norm();
    const std::string strut = " (strut " + std::to_string(j + 1);
    if (ks == KinStatus::stroke_below_min && q < m.stroke_min) {
      const auto [v, lo] = format_apart(q, m.stroke_min, 6);
      return why + strut + ": q = " + v + " m, stroke [" + lo + ", " + number(m.stroke_max) + "] m)";
    }
    if (ks == KinStatus::stroke_above_max && q > m.stroke_max) {
      const auto [v, hi] = format_apart(q, m.stroke_max, 6);
      return why + strut + ": q = " + v + " m, stroke [" + number(m.stroke_min) + ", " + hi + "] m)";
    }
    if (ks == KinStatus::cardan_singular && sigma < m.min_cardan_sigma) {
      const auto [v, lim] = format_apart(sigma, m.min_cardan_sigma);
      return why + strut + ": sigma = |u x n| = " + v + ", limit " + lim + ")";
    }
  }
  return why;
}

FkResult forward_kinematics(const Model& model, const StrutVec& q_meas, Pose& pose, IkData<double>& ik,
                            const FkOptions& opt) {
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
    // dq = J_q [dr; dtheta], dtheta a rotation vector in the base frame: no Euler-angle map,
    // so no singularity but J_q's own (the controller's check, ActuatorSpace).
    lu.compute(actuator_jacobian(ik));
    if (!(lu.rcond() >= model.machine.min_jacobian_rcond)) {
      res.status = KinStatus::jacobian_singular;
      return res;
    }
    Vec6 step = lu.solve(err);
    const double pos_step = step.head<3>().norm(), rot_step = step.tail<3>().norm();
    double scale = 1.0;  // damp far starts, keeping the step's direction
    if (pos_step > opt.max_step) scale = opt.max_step / pos_step;
    if (rot_step * scale > opt.max_rotation_step) scale = opt.max_rotation_step / rot_step;
    step *= scale;
    pose.head<3>() -= step.head<3>();
    const double angle = step.tail<3>().norm();
    if (angle > 0.0) {
      const Mat3 R = Eigen::AngleAxisd(-angle, step.tail<3>() / angle).toRotationMatrix() * ik.R;
      pose.tail<3>() = cardan_angles(R, pose.tail<3>());
    }
    res.iterations = it + 1;
  }
}

}  // namespace pkmd
