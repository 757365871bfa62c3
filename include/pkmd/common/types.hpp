// SPDX-License-Identifier: Apache-2.0
#pragma once
// Fixed-size Eigen types shared by every floor. Everything numeric is templated on the
// scalar S so that the same code runs on double and on the operation-counting scalar.
#include <Eigen/Core>
#include <Eigen/Geometry>  // cross products
#include <array>

namespace pkmd {

inline constexpr int kNumStruts = 6;

template <class S>
using Vec3T = Eigen::Matrix<S, 3, 1>;
template <class S>
using Vec6T = Eigen::Matrix<S, 6, 1>;
template <class S>
using Mat3T = Eigen::Matrix<S, 3, 3>;
template <class S>
using Mat6T = Eigen::Matrix<S, 6, 6>;
template <class S>
using Mat36T = Eigen::Matrix<S, 3, 6>;

using Vec3 = Vec3T<double>;
using Vec6 = Vec6T<double>;
using Mat3 = Mat3T<double>;
using Mat6 = Mat6T<double>;
using Mat36 = Mat36T<double>;

// Pose lambda = [x, y, z, alpha, beta, gamma]: TCP position in the base frame [m] and
// fixed-axis roll-pitch-yaw angles [rad], R_E = Rz(gamma) Ry(beta) Rx(alpha).
template <class S>
using PoseT = Vec6T<S>;
using Pose = PoseT<double>;

// Generalised velocity theta_dot = [v_E; omega_E] (m/s, rad/s), both in the base frame.
// Not the time derivative of the pose (see kinematics/rotation.hpp for the Euler-rate map).
template <class S>
using TwistT = Vec6T<S>;
using Twist = TwistT<double>;

template <class S>
using StrutVecT = Vec6T<S>;  // one entry per strut, j = 0..5
using StrutVec = StrutVecT<double>;

}  // namespace pkmd
