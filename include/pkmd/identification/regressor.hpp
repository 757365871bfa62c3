// SPDX-License-Identifier: Apache-2.0
#pragma once
// The regressor of the drive forces, f = Y(lambda, theta', theta'', q') p, p as laid out in
// identification/parameters.hpp. Written from the same kinematic quantities as
// dynamics/inverse_dynamics.hpp (templated on the scalar: double and the operation counter),
// each body's Newton-Euler wrench written linear in its parameters about its own fixed point
// and carried to the platform joints by the same transposed Jacobians.
//
//   Q = Y_Q(lambda, theta', theta'') p_inertial        generalised force [N; N m], base frame
//   f = J_q^-T Y_Q p_inertial + Y_friction(q') p_friction
//
// Friction columns: Coulomb sign(q'_j) smoothed linearly below coulomb_velocity (as the
// controller's estimate), viscous q'_j, offset 1.
#include <Eigen/Core>

#include "pkmd/identification/parameters.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd::ident {

template <class S>
using RegressorT = Eigen::Matrix<S, 6, Eigen::Dynamic>;
using Regressor = RegressorT<double>;

// Y_Q: 6 x layout.inertial_size(). `ik` is the IK of the pose; tw = theta' = [v_E; omega_E],
// acc = theta'' = [a_E; alpha_E] (base frame). Gravity is the model machine's. Y must have
// been sized by the caller (no allocation inside).
template <class S>
void inertial_regressor(const Model& model, const ParameterLayout& layout, const IkData<S>& ik, const TwistT<S>& tw,
                        const Vec6T<S>& acc, RegressorT<S>& Y);

// The drive-force regressor Y: 6 x layout.size(), rows = drives. Fails (false) when J_q is
// singular (rcond below the model's min_jacobian_rcond). Double only (one LU of J_q^T).
bool drive_regressor(const Model& model, const ParameterLayout& layout, const IkData<double>& ik, const Twist& tw,
                     const Vec6& acc, const StrutVec& q_dot, double coulomb_velocity, Regressor& Y);

}  // namespace pkmd::ident
