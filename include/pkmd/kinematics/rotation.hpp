// SPDX-License-Identifier: Apache-2.0
#pragma once
// Orientation conventions of model.md: R_E = Rz(gamma) Ry(beta) Rx(alpha), and the map
// E from Euler-angle rates to the angular velocity in the base frame, omega = E [a', b', g'].
#include <cmath>

#include "pkmd/common/types.hpp"

namespace pkmd {

// Sines and cosines of the three pose angles: computed once per pose, shared by R_E and E.
template <class S>
struct AngleTrig {
  S ca, sa, cb, sb, cg, sg;
};

template <class S>
AngleTrig<S> angle_trig(const PoseT<S>& pose) {
  using std::cos;
  using std::sin;
  return {cos(pose(3)), sin(pose(3)), cos(pose(4)), sin(pose(4)), cos(pose(5)), sin(pose(5))};
}

// R_E written out (14 multiplications, 4 additions) rather than as three 3x3 products.
template <class S>
Mat3T<S> rotation_matrix(const AngleTrig<S>& t) {
  const S cgsb = t.cg * t.sb;
  const S sgsb = t.sg * t.sb;
  Mat3T<S> R;
  R(0, 0) = t.cg * t.cb;
  R(0, 1) = cgsb * t.sa - t.sg * t.ca;
  R(0, 2) = cgsb * t.ca + t.sg * t.sa;
  R(1, 0) = t.sg * t.cb;
  R(1, 1) = sgsb * t.sa + t.cg * t.ca;
  R(1, 2) = sgsb * t.ca - t.cg * t.sa;
  R(2, 0) = -t.sb;
  R(2, 1) = t.cb * t.sa;
  R(2, 2) = t.cb * t.ca;
  return R;
}

template <class S>
Mat3T<S> rotation_matrix(const PoseT<S>& pose) {
  return rotation_matrix(angle_trig(pose));
}

// omega_E = E(alpha, beta, gamma) [alpha', beta', gamma'] (base frame).
template <class S>
Mat3T<S> euler_rate_matrix(const AngleTrig<S>& t) {
  Mat3T<S> E;
  E << t.cb * t.cg, -t.sg, S(0), t.cb * t.sg, t.cg, S(0), -t.sb, S(0), S(1);
  return E;
}

// The cardan angles [alpha, beta, gamma] of R (R = Rz(gamma) Ry(beta) Rx(alpha)) nearest
// to `near` (a warm start): of the two sets every R has, (a, b, g) with |b| <= pi/2 and
// (a + pi, pi - b, g + pi), the one closer to `near`, each angle within pi of near's.
// At |beta| = pi/2 only alpha - gamma (or alpha + gamma) is defined: gamma stays near's.
// So a pose followed from cycle to cycle stays continuous, through 90 deg too. RT-safe.
inline Vec3 cardan_angles(const Mat3& R, const Vec3& near) {
  constexpr double pi = 3.14159265358979323846;
  const auto wrap_near = [&](double x, double ref) { return ref + std::remainder(x - ref, 2.0 * pi); };
  const double cb = std::hypot(R(0, 0), R(1, 0));
  const double b = std::atan2(-R(2, 0), cb);  // [-pi/2, pi/2]
  // gamma from the first column (relative precision eps / cos(beta)); with cos(beta) at
  // round-off it is not defined, and near's is kept. alpha then from Rz(-gamma) R =
  // Ry(beta) Rx(alpha), whose entries (1,1) = cos(alpha), (1,2) = -sin(alpha) are whole:
  // an error in gamma is compensated, so R is reproduced to round-off at any beta.
  const double g = cb > 1e-12 ? std::atan2(R(1, 0), R(0, 0)) : near(2);
  const double cg = std::cos(g), sg = std::sin(g);
  const double a = std::atan2(-(cg * R(1, 2) - sg * R(0, 2)), cg * R(1, 1) - sg * R(0, 1));
  Vec3 first(a, b, g), second(a + pi, (b >= 0.0 ? pi : -pi) - b, g + pi);
  for (int i = 0; i < 3; ++i) {
    first(i) = wrap_near(first(i), near(i));
    second(i) = wrap_near(second(i), near(i));
  }
  return (first - near).cwiseAbs().sum() <= (second - near).cwiseAbs().sum() ? first : second;
}

// The skew matrix [v]x with [v]x w = v x w.
template <class S>
Mat3T<S> skew(const Vec3T<S>& v) {
  Mat3T<S> m;
  m << S(0), -v(2), v(1), v(2), S(0), -v(0), -v(1), v(0), S(0);
  return m;
}

// Converts a pose rate [r_E', alpha', beta', gamma'] to the twist [v_E; omega_E].
template <class S>
TwistT<S> pose_rate_to_twist(const AngleTrig<S>& t, const Vec6T<S>& pose_rate) {
  TwistT<S> tw;
  tw.template head<3>() = pose_rate.template head<3>();
  tw.template tail<3>() = euler_rate_matrix(t) * pose_rate.template tail<3>();
  return tw;
}

}  // namespace pkmd
