// SPDX-License-Identifier: Apache-2.0
#pragma once
// The strut chain's own inverse kinematics (model.md, "Strut kinematics"): the cardan
// frames and the rates of the two cardan angles. The ring turns about n (fixed in the
// base); the stator/slider turn relative to the ring about s = (u x n)/sigma.
#include <cmath>

#include "pkmd/common/types.hpp"

namespace pkmd {

template <class S>
struct StrutFrame {
  Vec3T<S> s;  // second cardan axis, unit, base frame
  Vec3T<S> x;  // s x u: first axis of the strut body frame (s x u, s, u), base frame
  S c;         // n . u
  S sigma;     // |u x n| = sqrt(1 - c^2): zero at the cardan singularity
};

// n: first cardan axis (unit), u: strut axis (unit), both base frame.
template <class S>
StrutFrame<S> strut_frame(const Vec3T<S>& n, const Vec3T<S>& u) {
  using std::sqrt;
  StrutFrame<S> f;
  f.c = n.dot(u);
  const Vec3T<S> t = u.cross(n);
  f.sigma = sqrt(t.squaredNorm());
  f.s = t / f.sigma;
  f.x = f.s.cross(u);
  return f;
}

template <class S>
struct StrutRates {
  S q_dot;               // strut extension rate [m/s]
  Vec3T<S> u_dot;        // [1/s], base frame
  S phi1_dot;            // ring rate about n [rad/s]
  S phi2_dot;            // strut rate about s, relative to the ring [rad/s]
  Vec3T<S> omega_ring;   // phi1' n [rad/s], base frame
  Vec3T<S> omega_strut;  // phi1' n + phi2' s [rad/s], base frame (stator and slider)
};

// r_dot: velocity of the platform joint, r_j' = v_E + omega_E x b_j [m/s]; q: strut length [m].
template <class S>
StrutRates<S> strut_rates(const Vec3T<S>& n, const Vec3T<S>& u, S q, const StrutFrame<S>& f, const Vec3T<S>& r_dot) {
  StrutRates<S> w;
  w.q_dot = u.dot(r_dot);
  w.u_dot = (r_dot - w.q_dot * u) / q;
  w.phi1_dot = -f.s.dot(w.u_dot) / f.sigma;
  w.phi2_dot = f.x.dot(w.u_dot);
  w.omega_ring = w.phi1_dot * n;
  w.omega_strut = w.omega_ring + w.phi2_dot * f.s;
  return w;
}

}  // namespace pkmd
