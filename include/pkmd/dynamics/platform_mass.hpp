// SPDX-License-Identifier: Apache-2.0
#pragma once
// Mass matrix of the platform chain (paper eq. 5 for the single-body chain) in the
// generalised velocities theta_dot = [v_E; omega_E] (model.md):
//
//   M_E = [[ m_E I3 , -[m_E c]x ], [ [m_E c]x , R_E K R_E^T ]],   c = R_E c_E,
//   K = I_E + m_E (|c_E|^2 I - c_E c_E^T)   (inertia about the TCP, platform frame, constant)
//
// K is precomputed in Model, so the platform costs one rotation of a vector and one
// congruence R K R^T per cycle.
#include "pkmd/common/types.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd {

// R v for a constant v, skipping its exactly-zero components (a structural property of the
// machine, fixed at load time, e.g. platform joints in the z = 0 joint plane).
template <class S>
Vec3T<S> rotate_constant(const Mat3T<S>& R, const Vec3& v) {
  Vec3T<S> out = Vec3T<S>::Zero();
  bool first = true;
  for (int k = 0; k < 3; ++k) {
    if (v(k) == 0.0) continue;
    if (first) {
      out = R.col(k) * S(v(k));
      first = false;
    } else {
      out += R.col(k) * S(v(k));
    }
  }
  return out;
}

// Upper triangle of R K R^T for a constant symmetric K (the lower is mirrored). A diagonal K
// (the usual case: principal axes along the platform frame) costs 27 mul + 12 add instead of 45 + 30.
template <class S>
Mat3T<S> rotate_inertia(const Mat3T<S>& R, const Mat3& K) {
  Mat3T<S> out;
  const bool diagonal = K(0, 1) == 0.0 && K(0, 2) == 0.0 && K(1, 2) == 0.0;
  if (diagonal) {
    Mat3T<S> RK;  // columns of R scaled by the principal inertias
    for (int c = 0; c < 3; ++c) RK.col(c) = R.col(c) * S(K(c, c));
    for (int i = 0; i < 3; ++i)
      for (int j = i; j < 3; ++j) out(i, j) = RK.row(i).dot(R.row(j));
  } else {
    const Mat3T<S> RK = R * K.template cast<S>();
    for (int i = 0; i < 3; ++i)
      for (int j = i; j < 3; ++j) out(i, j) = RK.row(i).dot(R.row(j));
  }
  out(1, 0) = out(0, 1);
  out(2, 0) = out(0, 2);
  out(2, 1) = out(1, 2);
  return out;
}

// Writes M_E into M (all 36 entries).
template <class S>
void platform_mass_matrix(const Model& k, const Mat3T<S>& R, Mat6T<S>& M) {
  const Vec3T<S> mc = rotate_constant(R, k.platform_first_moment);
  const S mE(k.machine.platform.mass);
  M.template topLeftCorner<3, 3>().setZero();
  M.template topLeftCorner<3, 3>().diagonal().setConstant(mE);
  // [mc]x, written out (three sign flips); -[mc]x = [mc]x^T.
  Mat3T<S> sk;
  sk << S(0), -mc(2), mc(1), mc(2), S(0), -mc(0), -mc(1), mc(0), S(0);
  M.template bottomLeftCorner<3, 3>() = sk;
  M.template topRightCorner<3, 3>() = sk.transpose();
  M.template bottomRightCorner<3, 3>() = rotate_inertia(R, k.platform_inertia_tcp);
}

}  // namespace pkmd
