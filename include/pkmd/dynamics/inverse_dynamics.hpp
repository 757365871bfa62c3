// SPDX-License-Identifier: Apache-2.0
#pragma once
// Inverse dynamics for computed force (model.md): Q(lambda, theta_dot, theta_ddot) =
// M theta_ddot + c(lambda, theta_dot) + g(lambda) in the theta_dot coordinates, by virtual
// power, grouped per chain: Q = Q_E + sum_j J_Cj^T F_j.
//
// F_j is the force the strut chain needs at its platform joint, from r_j, r_j', r_j''. The
// strut's bodies move with two cardan rates and the extension, so their accelerations follow
// from u'' and the cardan accelerations (derived in strut_chain_force below); no 6-column
// Jacobian of any body is formed.
#include "pkmd/common/types.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "pkmd/kinematics/strut_kinematics.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd {

// Force [N] at the platform joint of strut chain j, base frame: the generalised force of
// the chain in its minimal velocities r_j'. Includes gravity g [m/s^2].
template <class S>
Vec3T<S> strut_chain_force(const Model& k, int j, const Vec3T<S>& u, S q, const Vec3T<S>& r_dot, const Vec3T<S>& r_ddot,
                           const Vec3T<S>& g) {
  const Machine& m = k.machine;
  const Vec3T<S> n = m.first_axes[j].template cast<S>();
  const StrutFrame<S> f = strut_frame(n, u);
  const StrutRates<S> w = strut_rates(n, u, q, f, r_dot);
  const S inv_q = S(1) / q;

  // r = q u  =>  r'' = q'' u + 2 q' u' + q u''.
  const S q_ddot = u.dot(r_ddot) + w.u_dot.dot(r_dot);
  const Vec3T<S> u_ddot = (r_ddot - q_ddot * u - S(2) * w.q_dot * w.u_dot) * inv_q;

  // Cardan accelerations. u' = omega x u gives u'' = alpha x u + omega x u', and with
  // alpha = phi1'' n + phi2'' s + phi1' phi2' (n x s) (s turns with the ring):
  // phi1'' (n x u) + phi2'' (s x u) = h,  n x u = -sigma s,  s x u = x.
  const Vec3T<S> nxs = n.cross(f.s);
  const S p12 = w.phi1_dot * w.phi2_dot;
  const Vec3T<S> h = u_ddot - w.omega_strut.cross(w.u_dot) - p12 * nxs.cross(u);
  const S phi1_ddot = -f.s.dot(h) / f.sigma;
  const S phi2_ddot = f.x.dot(h);
  const Vec3T<S> alpha_strut = phi1_ddot * n + phi2_ddot * f.s + p12 * nxs;

  // Translational: slider COM at a + (q - l_sl) u, stator COM at a + l_st u.
  const S l_sl(m.slider.com_from_platform_joint), l_st(m.stator.com_from_base_joint);
  const Vec3T<S> a_sl = q_ddot * u + S(2) * w.q_dot * w.u_dot + (q - l_sl) * u_ddot;
  const Vec3T<S> a_st = l_st * u_ddot;
  const Vec3T<S> F_sl = S(m.slider.mass) * (a_sl - g);
  const Vec3T<S> F_st = S(m.stator.mass) * (a_st - g);
  // Transposed COM Jacobians w.r.t. r': slider u u^T + (1 - l_sl/q) P, stator (l_st/q) P.
  const S a_ratio = S(1) - l_sl * inv_q;
  const S s_ratio = l_st * inv_q;
  const S u_sl = u.dot(F_sl), u_st = u.dot(F_st);
  Vec3T<S> F = u_sl * u + a_ratio * (F_sl - u_sl * u) + s_ratio * (F_st - u_st * u);

  // Rotational: stator + slider share omega_strut and the frame (x, s, u).
  const Vec3 Is = m.stator.inertia + m.slider.inertia;
  auto inertia_times = [&](const Vec3T<S>& v) -> Vec3T<S> {
    return f.x * (S(Is.x()) * f.x.dot(v)) + f.s * (S(Is.y()) * f.s.dot(v)) + u * (S(Is.z()) * u.dot(v));
  };
  const Vec3T<S> tau_strut = inertia_times(alpha_strut) + w.omega_strut.cross(inertia_times(w.omega_strut));
  // The ring spins about n only, a principal axis: its torque is I_n phi1'' n.
  const S tau_ring_n = S(m.ring.inertia.x()) * phi1_ddot;
  // Transposed angular Jacobians w.r.t. r': ring -s n^T/(sigma q), strut (x s^T - s n^T/sigma)/q.
  const S n_tau = n.dot(tau_strut) + tau_ring_n;
  F += (f.x * f.s.dot(tau_strut) - f.s * (n_tau / f.sigma)) * inv_q;
  return F;
}

// Generalised force of the platform body [N; N m] (base frame, about the TCP).
template <class S>
Vec6T<S> platform_force(const Model& k, const Mat3T<S>& R, const TwistT<S>& tw, const Vec6T<S>& acc,
                        const Vec3T<S>& g) {
  const auto& pl = k.machine.platform;
  const Vec3T<S> w = tw.template tail<3>();
  const Vec3T<S> al = acc.template tail<3>();
  const Vec3T<S> c = R * pl.com.template cast<S>();
  const Vec3T<S> a_c = acc.template head<3>() + al.cross(c) + w.cross(w.cross(c));
  const Vec3T<S> F = S(pl.mass) * (a_c - g);
  // The full tensor, rotated to the base frame. Products of inertia are zero on most machines
  // (a structural property, fixed at load): then the diagonal's cheaper product.
  const bool principal = (pl.products.array() == 0.0).all();
  const Mat3T<S> I0 = principal ? Mat3T<S>(R * pl.inertia.template cast<S>().asDiagonal() * R.transpose())
                                : Mat3T<S>(R * platform_inertia_com(pl).template cast<S>() * R.transpose());
  Vec6T<S> Q;
  Q.template head<3>() = F;
  Q.template tail<3>() = c.cross(F) + I0 * al + w.cross(I0 * w);
  return Q;
}

// Q [N; N m] for theta_dot = [v_E; omega_E] and theta_ddot = [a_E; alpha_E] (TCP acceleration
// and angular acceleration, base frame), gravity included. `ik` is the IK of the pose.
template <class S>
Vec6T<S> inverse_dynamics(const Model& k, const IkData<S>& ik, const TwistT<S>& tw, const Vec6T<S>& acc) {
  const Vec3T<S> g = k.machine.gravity.template cast<S>();
  const Vec3T<S> v = tw.template head<3>(), w = tw.template tail<3>();
  const Vec3T<S> a = acc.template head<3>(), al = acc.template tail<3>();
  Vec6T<S> Q = platform_force(k, ik.R, tw, acc, g);
  for (int j = 0; j < kNumStruts; ++j) {
    const Vec3T<S>& b = ik.b[j];
    const Vec3T<S> wxb = w.cross(b);
    const Vec3T<S> r_dot = v + wxb;
    const Vec3T<S> r_ddot = a + al.cross(b) + w.cross(wxb);
    const Vec3T<S> F = strut_chain_force(k, j, ik.u[j], ik.q(j), r_dot, r_ddot, g);
    Q.template head<3>() += F;  // J_Cj^T F = [F; b x F]
    Q.template tail<3>() += b.cross(F);
  }
  return Q;
}

// The gravity term g(lambda) alone: Q at rest.
template <class S>
Vec6T<S> gravity_force(const Model& k, const IkData<S>& ik) {
  return inverse_dynamics(k, ik, TwistT<S>::Zero().eval(), Vec6T<S>::Zero().eval());
}

// Compiled once for double in the dynamics library (src/dynamics/dynamics.cpp): a user calls it there instead of
// instantiating and optimising it again in every translation unit. Other scalars (the op
// counter) still instantiate from this header.
extern template Vec6 inverse_dynamics<double>(const Model&, const IkData<double>&, const Twist&, const Vec6&);
extern template Vec6 gravity_force<double>(const Model&, const IkData<double>&);

}  // namespace pkmd
