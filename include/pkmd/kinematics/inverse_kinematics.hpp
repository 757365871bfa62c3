// SPDX-License-Identifier: Apache-2.0
#pragma once
// Inverse kinematics (paper eqs. 8-10, model.md): from the pose lambda to the strut vectors
// r_j, lengths q_j, unit axes u_j and the actuator Jacobian J_q (q' = J_q theta_dot).
// J_Cj = [I3, -[b_j]x] is never stored: it is applied through b_j.
#include <cmath>
#include <string>
#include <utility>

#include "pkmd/common/types.hpp"
#include "pkmd/kinematics/rotation.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd {

// Errors as values: the cycle never throws. Ordered roughly by severity of the cause.
enum class KinStatus {
  ok = 0,
  stroke_below_min,   // some q_j < stroke_min: pose unreachable
  stroke_above_max,   // some q_j > stroke_max: pose unreachable
  cardan_singular,    // some strut (nearly) parallel to its first cardan axis
  jacobian_singular,  // J_q (nearly) singular: the platform would gain a degree of freedom
  no_convergence,     // forward kinematics did not converge in its iteration budget
  non_finite,         // NaN or infinity in the input
  out_of_range        // a finite pose so far out that its strut lengths overflow (1e308)
};

const char* to_string(KinStatus s);

// Per-pose kinematic quantities. A plain aggregate of fixed-size arrays: no heap.
template <class S>
struct IkData {
  AngleTrig<S> trig;
  Mat3T<S> R;                          // R_E, platform -> base
  std::array<Vec3T<S>, kNumStruts> b;  // b_j = R_E p_j [m], base frame
  std::array<Vec3T<S>, kNumStruts> r;  // r_j = r_E + b_j - a_j [m], base frame
  std::array<Vec3T<S>, kNumStruts> u;  // u_j = r_j / q_j, base frame
  StrutVecT<S> q;                      // strut lengths [m]
  StrutVecT<S> inv_q;                  // 1 / q_j [1/m]
};

// Geometry-only IK: b, r, q, u. Checks nothing (the op-counted path); see check_pose().
template <class S>
void inverse_kinematics(const Model& model, const PoseT<S>& pose, IkData<S>& d) {
  const Machine& m = model.machine;
  using std::sqrt;
  d.trig = angle_trig(pose);
  d.R = rotation_matrix(d.trig);
  const Vec3T<S> rE = pose.template head<3>();
  for (int j = 0; j < kNumStruts; ++j) {
    const Vec3& p = m.platform_joints[j];
    // The platform frame is the joint plane (model.md), so p_z is normally zero: skip the
    // third column then. Compared exactly: a configured non-zero z takes the full product.
    Vec3T<S> b = d.R.col(0) * S(p.x()) + d.R.col(1) * S(p.y());
    if (p.z() != 0.0) b += d.R.col(2) * S(p.z());
    d.b[j] = b;
    d.r[j] = b + (rE - m.base_joints[j].template cast<S>());
    const S q = sqrt(d.r[j].squaredNorm());
    d.q(j) = q;
    d.inv_q(j) = S(1) / q;
    d.u[j] = d.r[j] * d.inv_q(j);
  }
}

// Actuator Jacobian: row j is [u_j^T, (b_j x u_j)^T], so q' = J_q theta_dot.
template <class S>
Mat6T<S> actuator_jacobian(const IkData<S>& d) {
  Mat6T<S> Jq;
  for (int j = 0; j < kNumStruts; ++j) {
    Jq.template block<1, 3>(j, 0) = d.u[j].transpose();
    Jq.template block<1, 3>(j, 3) = d.b[j].cross(d.u[j]).transpose();
  }
  return Jq;
}

// The chain Jacobian J_Cj = [I3, -[b_j]x] (3x6), for tests and the direct baseline.
template <class S>
Mat36T<S> chain_jacobian(const IkData<S>& d, int j) {
  Mat36T<S> J;
  J.template leftCols<3>().setIdentity();
  J.template rightCols<3>() = -skew(d.b[j]);
  return J;
}

// Strut velocities r_j' = v_E + omega_E x b_j (base frame) for a twist.
template <class S>
Vec3T<S> strut_velocity(const IkData<S>& d, int j, const TwistT<S>& tw) {
  return tw.template head<3>() + tw.template tail<3>().cross(d.b[j]);
}

// Compiled once for double in the kinematics library (src/kinematics/kinematics.cpp): a user calls it there instead of
// instantiating and optimising it again in every translation unit. Other scalars (the op
// counter) still instantiate from this header.
extern template void inverse_kinematics<double>(const Model&, const Pose&, IkData<double>&);
extern template Mat6 actuator_jacobian<double>(const IkData<double>&);

// Workspace checks on an IK result, in double: stroke, cardan singularity, finite values.
// J_q's conditioning is checked where J_q is factorised (dynamics/actuator_space.hpp).
KinStatus check_pose(const Model& model, const IkData<double>& d);

// IK plus checks: the entry point for anything that commands a pose.
inline KinStatus inverse_kinematics_checked(const Model& model, const Pose& pose, IkData<double>& d) {
  if (!pose.allFinite()) return KinStatus::non_finite;
  inverse_kinematics(model, pose, d);
  if (!d.q.allFinite()) return KinStatus::out_of_range;  // the input was finite
  return check_pose(model, d);
}

// Why a commanded pose (a move's target, a file's row) is refused, or "" when it is not:
// a coordinate not finite, or finite but out of range (the TCP farther from the base origin
// than any strut reaches, whose lengths would overflow; an angle beyond [-pi, pi]), with
// its value; then inverse_kinematics_checked's reason, naming the strut (1..6) and its
// length or sigma. Off the RT path (it builds a string).
std::string pose_refusal(const Model& model, const Pose& pose);

// A value and the limit it broke for a message, both with the fewest significant digits
// (at least `digits`) at which they read differently: never "1.15 m, stroke [0.7, 1.15] m"
// for 1.1500004 m. A NaN or infinity reads "non-finite (nan)".
std::pair<std::string, std::string> format_apart(double value, double limit, int digits = 4);

}  // namespace pkmd
