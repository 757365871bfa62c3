// SPDX-License-Identifier: Apache-2.0
#pragma once
// The direct method the paper improves on, and the speed baseline: eq. (1) summed over all
// 19 bodies, each with its analytic 3x6 translational and rotational Jacobians w.r.t.
// theta_dot = [v_E; omega_E],
//
//   M = sum_i m_i J_Ti^T J_Ti + J_Ri^T I_i J_Ri     (I_i in the base frame).
//
// Body Jacobians: platform J_T = [I, -[c]x], J_R = [0, I]; per strut, with
// J_Cj = [I, -[b_j]x]: slider J_T = (u u^T + (1 - l_sl/q) P) J_Cj, stator (l_st/q) P J_Cj,
// ring J_R = -n s^T J_Cj / (sigma q), stator/slider J_R = (s x^T - n s^T / sigma) J_Cj / q.
#include "pkmd/common/types.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "pkmd/kinematics/rotation.hpp"
#include "pkmd/kinematics/strut_kinematics.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd {

template <class S>
void direct_mass_matrix(const Model& k, const IkData<S>& ik, Mat6T<S>& M) {
  const Machine& m = k.machine;
  M.setZero();
  auto add_translational = [&M](S mass, const Mat36T<S>& JT) { M += mass * (JT.transpose() * JT); };
  auto add_rotational = [&M](const Mat3T<S>& I_base, const Mat36T<S>& JR) { M += JR.transpose() * (I_base * JR); };
  // Platform.
  {
    const Vec3T<S> c = ik.R * m.platform.com.template cast<S>();
    Mat36T<S> JT;
    JT.template leftCols<3>().setIdentity();
    JT.template rightCols<3>() = -skew(c);
    Mat36T<S> JR;
    JR.template leftCols<3>().setZero();
    JR.template rightCols<3>().setIdentity();
    add_translational(S(m.platform.mass), JT);
    // The full tensor where the platform has products of inertia (an identified or payload-laden
    // one); the diagonal product otherwise, so the baseline's operation count stays the paper's.
    if (m.platform.products.isZero(0.0))
      add_rotational(ik.R * m.platform.inertia.template cast<S>().asDiagonal() * ik.R.transpose(), JR);
    else
      add_rotational(ik.R * platform_inertia_com(m.platform).template cast<S>() * ik.R.transpose(), JR);
  }
  for (int j = 0; j < kNumStruts; ++j) {
    const Vec3T<S>& u = ik.u[j];
    const Vec3T<S> n = m.first_axes[j].template cast<S>();
    const StrutFrame<S> f = strut_frame(n, u);
    const S inv_q = ik.inv_q(j);
    const Mat36T<S> JC = chain_jacobian(ik, j);
    const Mat3T<S> P = Mat3T<S>::Identity() - u * u.transpose();
    // Slider and stator COM Jacobians.
    const Mat3T<S> Jsl = u * u.transpose() + (S(1) - S(m.slider.com_from_platform_joint) * inv_q) * P;
    const Mat3T<S> Jst = (S(m.stator.com_from_base_joint) * inv_q) * P;
    add_translational(S(m.slider.mass), Jsl * JC);
    add_translational(S(m.stator.mass), Jst * JC);
    // Angular Jacobians.
    const Mat3T<S> Jring = -(n * f.s.transpose()) * (inv_q / f.sigma);
    const Mat3T<S> Jstrut = (f.s * f.x.transpose() - n * f.s.transpose() / f.sigma) * inv_q;
    // Body rotations: ring (n, s, n x s), strut (x, s, u).
    Mat3T<S> Rring, Rstrut;
    Rring << n, f.s, n.cross(f.s);
    Rstrut << f.x, f.s, u;
    add_rotational(Rring * m.ring.inertia.template cast<S>().asDiagonal() * Rring.transpose(), Jring * JC);
    add_rotational(Rstrut * m.stator.inertia.template cast<S>().asDiagonal() * Rstrut.transpose(), Jstrut * JC);
    add_rotational(Rstrut * m.slider.inertia.template cast<S>().asDiagonal() * Rstrut.transpose(), Jstrut * JC);
  }
}

// Compiled once for double in the dynamics library (src/dynamics/dynamics.cpp): a user calls it there instead of
// instantiating and optimising it again in every translation unit. Other scalars (the op
// counter) still instantiate from this header.
extern template void direct_mass_matrix<double>(const Model&, const IkData<double>&, Mat6&);

}  // namespace pkmd
