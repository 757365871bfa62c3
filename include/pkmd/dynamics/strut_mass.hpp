// SPDX-License-Identifier: Apache-2.0
#pragma once
// Mass matrix of one strut chain (paper eq. 5) in its minimal velocities r_j' (base frame):
// T_j = 1/2 r_j'^T M_j r_j'. Closed form for diagonal body inertias (model.md):
//
//   M_j = m_sl u u^T + m_perp P + kappa s s^T,          P = I - u u^T
//   m_perp = m_sl (1 - l_sl/q)^2 + (m_st l_st^2 + I_y)/q^2
//   kappa  = ((I_x - I_y) + (I_z c^2 + I_ring,n)/sigma^2) / q^2
//
// with I_x, I_y, I_z the stator + slider inertias about (s x u, s, u), c = n.u and
// sigma^2 = 1 - c^2. For axisymmetric stator and slider I_x = I_y and the first term of kappa
// vanishes: that is the cheaper path. Because s s^T = P - x x^T (x = s x u = (n - c u)/sigma),
// the same matrix is written without s, which the assembly uses:
//
//   M_j = d I + beta u u^T - gamma x' x'^T,   x' = n - c u,   d = m_perp + kappa,
//   beta = m_sl - d,   gamma = kappa / sigma^2
//
// so that no square root (for sigma) and no cross product (for s) is needed.
#include "pkmd/common/types.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd {

template <class S>
struct StrutMassTerms {
  S m_perp;    // transverse translational mass incl. rotation about s x u [kg]
  S kappa;     // extra inertia for motion along s [kg]
  S d;         // coefficient of I [kg]
  S beta;      // coefficient of u u^T [kg]
  S gamma;     // coefficient of x' x'^T [kg]
  Vec3T<S> x;  // x' = n - c u (length sigma), base frame
};

// u: strut axis (unit), inv_q = 1/q [1/m], n: first cardan axis (unit); base frame.
template <class S>
StrutMassTerms<S> strut_mass_terms(const Model& k, const Vec3T<S>& n, const Vec3T<S>& u, S inv_q) {
  StrutMassTerms<S> t;
  const S c = n.dot(u);
  t.x = n - c * u;
  const S iq2 = inv_q * inv_q;
  const S a = S(1) - S(k.l_slider) * inv_q;  // slider COM speed ratio across the strut
  t.m_perp = S(k.m_slider) * a * a + S(k.c_perp) * iq2;
  const S c2 = c * c;
  const S inv_sigma2 = S(1) / (S(1) - c2);
  S k_num = (S(k.i_ring_n) + S(k.i_axial) * c2) * inv_sigma2;
  if (!k.axisymmetric) k_num = k_num + S(k.i_xy_diff);
  t.kappa = k_num * iq2;
  t.gamma = t.kappa * inv_sigma2;
  t.d = t.m_perp + t.kappa;
  t.beta = S(k.m_slider) - t.d;
  return t;
}

// The full 3x3 M_j (symmetric), for tests and the actuator-level tools.
template <class S>
Mat3T<S> strut_mass_matrix(const StrutMassTerms<S>& t, const Vec3T<S>& u) {
  return t.d * Mat3T<S>::Identity() + t.beta * (u * u.transpose()) - t.gamma * (t.x * t.x.transpose());
}

// Upper triangle of M_j in the order (00, 01, 02, 11, 12, 22): what the assembly needs.
// 18 multiplications, 9 additions.
template <class S>
void strut_mass_upper(const StrutMassTerms<S>& t, const Vec3T<S>& u, Mat3T<S>& Mj) {
  const Vec3T<S> bu = t.beta * u;
  const Vec3T<S> gx = t.gamma * t.x;
  Mj(0, 0) = (bu(0) * u(0) - gx(0) * t.x(0)) + t.d;
  Mj(0, 1) = bu(0) * u(1) - gx(0) * t.x(1);
  Mj(0, 2) = bu(0) * u(2) - gx(0) * t.x(2);
  Mj(1, 1) = (bu(1) * u(1) - gx(1) * t.x(1)) + t.d;
  Mj(1, 2) = bu(1) * u(2) - gx(1) * t.x(2);
  Mj(2, 2) = (bu(2) * u(2) - gx(2) * t.x(2)) + t.d;
  Mj(1, 0) = Mj(0, 1);
  Mj(2, 0) = Mj(0, 2);
  Mj(2, 1) = Mj(1, 2);
}

}  // namespace pkmd
