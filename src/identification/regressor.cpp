// SPDX-License-Identifier: Apache-2.0
#include "pkmd/identification/regressor.hpp"

#include <algorithm>
#include <cassert>

#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/dynamics/opcount.hpp"
#include "pkmd/kinematics/strut_kinematics.hpp"

namespace pkmd::ident {

// Each body's wrench is written linear in its parameters about a point fixed in it:
//   about a fixed point A (ring, stator at a_j):  tau_A = I_A alpha + omega x I_A omega - h x g
//   about a moving point P (platform at the TCP, slider at the platform joint), P's acceleration a_P:
//     F = m (a_P - g) + alpha x h + omega x (omega x h),  tau_P = I_P alpha + omega x I_P omega + h x (a_P - g)
// with h the first moment about that point. The strut bodies' wrenches reach r_j' as in
// strut_chain_force: a force at the platform joint directly, a torque on the strut (omega_strut)
// through (x s^T - s n^T/sigma)/q, which for the ring's torque along n is -s n^T/(sigma q).
template <class S>
void inertial_regressor(const Model& model, const ParameterLayout& layout, const IkData<S>& ik, const TwistT<S>& tw,
                        const Vec6T<S>& acc, RegressorT<S>& Y) {
  assert(Y.rows() == 6 && Y.cols() == layout.inertial_size());
  Y.setZero();
  const Machine& m = model.machine;
  const Vec3T<S> g = m.gravity.template cast<S>();
  const Vec3T<S> v = tw.template head<3>(), w = tw.template tail<3>();
  const Vec3T<S> a = acc.template head<3>(), al = acc.template tail<3>();

  // ---- Platform, about the TCP (a_P = a_E), parameters in the platform frame.
  const Mat3T<S>& R = ik.R;
  const Vec3T<S> a_g = a - g;
  const int o = layout.platform();
  Y.col(o).template head<3>() = a_g;
  for (int k = 0; k < 3; ++k) {
    const Vec3T<S> rk = R.col(k);  // h = e_k in the platform frame
    Y.col(o + 1 + k).template head<3>() = al.cross(rk) + w.cross(w.cross(rk));
    Y.col(o + 1 + k).template tail<3>() = rk.cross(a_g);
  }
  // tau = R (E alpha_p + omega_p x E omega_p) for the unit tensors E of (Ixx, Ixy, Ixz, Iyy, Iyz, Izz).
  const Vec3T<S> al_p = R.transpose() * al, w_p = R.transpose() * w;
  constexpr int kTensorRow[6] = {0, 0, 0, 1, 1, 2}, kTensorCol[6] = {0, 1, 2, 1, 2, 2};
  for (int e = 0; e < 6; ++e) {
    const int r = kTensorRow[e], c = kTensorCol[e];
    Vec3T<S> Ea = Vec3T<S>::Zero(), Ew = Vec3T<S>::Zero();
    Ea(r) = al_p(c);
    Ew(r) = w_p(c);
    if (r != c) {
      Ea(c) = al_p(r);
      Ew(c) = w_p(r);
    }
    Y.col(o + 4 + e).template tail<3>() = R * (Ea + w_p.cross(Ew));
  }

  // ---- Strut chains.
  for (int j = 0; j < kNumStruts; ++j) {
    const Vec3T<S>& b = ik.b[j];
    const Vec3T<S>& u = ik.u[j];
    const S q = ik.q(j), inv_q = ik.inv_q(j);
    const Vec3T<S> wxb = w.cross(b);
    const Vec3T<S> r_dot = v + wxb;
    const Vec3T<S> r_ddot = a + al.cross(b) + w.cross(wxb);
    const Vec3T<S> n = m.first_axes[j].template cast<S>();
    const StrutFrame<S> f = strut_frame(n, u);
    const StrutRates<S> rt = strut_rates(n, u, q, f, r_dot);
    // The same accelerations as strut_chain_force (derived there).
    const S q_ddot = u.dot(r_ddot) + rt.u_dot.dot(r_dot);
    const Vec3T<S> u_ddot = (r_ddot - q_ddot * u - S(2) * rt.q_dot * rt.u_dot) * inv_q;
    const Vec3T<S> nxs = n.cross(f.s);
    const S p12 = rt.phi1_dot * rt.phi2_dot;
    const Vec3T<S> hh = u_ddot - rt.omega_strut.cross(rt.u_dot) - p12 * nxs.cross(u);
    const S inv_sigma = S(1) / f.sigma;
    const S phi1_ddot = -f.s.dot(hh) * inv_sigma;
    const S phi2_ddot = f.x.dot(hh);
    const Vec3T<S> alpha = phi1_ddot * n + phi2_ddot * f.s + p12 * nxs;
    const Vec3T<S>& omega = rt.omega_strut;

    // A torque on the strut (stator and slider turn with omega_strut) as a force at r_j.
    auto strut_torque = [&](const Vec3T<S>& tau) -> Vec3T<S> {
      return (f.x * f.s.dot(tau) - f.s * (n.dot(tau) * inv_sigma)) * inv_q;
    };
    auto add = [&](int col, const Vec3T<S>& F) {  // Q += J_Cj^T F = [F; b x F]
      Y.col(col).template head<3>() += F;
      Y.col(col).template tail<3>() += b.cross(F);
    };

    // Ring: only I_n (its COM is the fixed a_j, it turns about n, a principal axis).
    const int ring = layout.ring(j);
    add(ring + 1, f.s * (-phi1_ddot * inv_sigma * inv_q));

    // Stator about a_j: the first moment only in gravity (its dynamic part is in I_A).
    const int st = layout.stator(j), sl = layout.slider(j);
    add(st + 1, strut_torque(g.cross(u)));
    // Principal moments in (x, s, u), about a_j (stator) and the platform joint (slider):
    // the same torque e (e . alpha) + (e . omega) omega x e for both.
    const Vec3T<S>* axes[3] = {&f.x, &f.s, &u};
    for (int k = 0; k < 3; ++k) {
      const Vec3T<S>& e = *axes[k];
      const Vec3T<S> F = strut_torque(e * e.dot(alpha) + e.dot(omega) * omega.cross(e));
      add(st + 2 + k, F);
      add(sl + 2 + k, F);
    }

    // Slider about the platform joint, a_P = r_j'', first moment h = -ml u:
    // F = m (r'' - g) - ml u'' (alpha x u + omega x u' = u''), tau = ml (r'' - g) x u.
    const Vec3T<S> r_g = r_ddot - g;
    add(sl, r_g);
    add(sl + 1, strut_torque(r_g.cross(u)) - u_ddot);
  }
}

template void inertial_regressor<double>(const Model&, const ParameterLayout&, const IkData<double>&, const Twist&,
                                         const Vec6&, Regressor&);
template void inertial_regressor<Counted>(const Model&, const ParameterLayout&, const IkData<Counted>&,
                                          const TwistT<Counted>&, const Vec6T<Counted>&, RegressorT<Counted>&);

bool drive_regressor(const Model& model, const ParameterLayout& layout, const IkData<double>& ik, const Twist& tw,
                     const Vec6& acc, const StrutVec& q_dot, double coulomb_velocity, Regressor& Y) {
  ActuatorSpace as;
  if (as.compute(actuator_jacobian(ik), model.machine.min_jacobian_rcond) != KinStatus::ok) return false;
  Regressor YQ(6, layout.inertial_size());
  inertial_regressor(model, layout, ik, tw, acc, YQ);
  Y.setZero(6, layout.size());
  for (int c = 0; c < layout.inertial_size(); ++c) Y.col(c) = as.strut_forces(YQ.col(c));
  for (int j = 0; j < kNumStruts; ++j) {
    // Coulomb ramped through zero speed as the controller's friction_estimate does; a
    // non-positive ramp width is the plain sign.
    const double v = q_dot(j);
    const double ramp =
        coulomb_velocity > 0 ? std::clamp(v / coulomb_velocity, -1.0, 1.0) : static_cast<double>((v > 0) - (v < 0));
    Y(j, layout.coulomb(j)) = ramp;
    Y(j, layout.viscous(j)) = v;
    if (layout.offset(j) >= 0) Y(j, layout.offset(j)) = 1.0;
  }
  return true;
}

}  // namespace pkmd::ident
