// SPDX-License-Identifier: Apache-2.0
#pragma once
// The manipulator's mass matrix by chain decomposition (paper eq. 7):
//
//   M = M_E + sum_j J_Cj^T M_j J_Cj,   J_Cj = [I3, -[b_j]x]
//
// in the generalised velocities theta_dot = [v_E; omega_E] (base frame). With B = [b_j]x,
// J_Cj^T M_j J_Cj = [[M_j, -M_j B], [-B^T M_j, B^T M_j B]] and B^T = -B, so per strut only
// Y = M_j B (each row is a cross product with b_j) and the upper triangle of -B Y are needed:
// 45 multiplications and 45 additions per strut including its closed-form M_j, no 6x6 product.
// Only the 21 unique entries are accumulated; the lower triangle is mirrored at the end.
#include "pkmd/common/types.hpp"
#include "pkmd/dynamics/platform_mass.hpp"
#include "pkmd/dynamics/strut_mass.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd {

// The unique entries of J_C^T Mj J_C for one strut (paper eq. 7, "transformation").
template <class S>
struct ChainBlock {
  Mat3T<S> Y;   // Mj [b]x; the top-right block is -Y
  Mat3T<S> BR;  // upper triangle of [b]x^T Mj [b]x (bottom-right block)
};

template <class S>
void transform_strut_mass(const Mat3T<S>& Mj, const Vec3T<S>& b, ChainBlock<S>& out) {
  // Y = Mj [b]x: row i of Y is (row i of Mj) x b.
  Mat3T<S>& Y = out.Y;
  for (int i = 0; i < 3; ++i) {
    Y(i, 0) = Mj(i, 1) * b(2) - Mj(i, 2) * b(1);
    Y(i, 1) = Mj(i, 2) * b(0) - Mj(i, 0) * b(2);
    Y(i, 2) = Mj(i, 0) * b(1) - Mj(i, 1) * b(0);
  }
  // [b]x^T Mj [b]x = -[b]x Y: entry (i, c) is -(b x Y.col(c))_i, with
  // (b x y)_0 = b1 y2 - b2 y1, (b x y)_1 = b2 y0 - b0 y2, (b x y)_2 = b0 y1 - b1 y0.
  for (int c = 0; c < 3; ++c) {
    out.BR(0, c) = b(2) * Y(1, c) - b(1) * Y(2, c);
    if (c >= 1) out.BR(1, c) = b(0) * Y(2, c) - b(2) * Y(0, c);
    if (c >= 2) out.BR(2, c) = b(1) * Y(0, c) - b(0) * Y(1, c);
  }
}

// Adds one chain's block to the upper triangle of M (paper eq. 7, "summation": 21 additions).
template <class S>
void accumulate_chain_block(const Mat3T<S>& Mj, const ChainBlock<S>& blk, Mat6T<S>& M) {
  for (int i = 0; i < 3; ++i) {
    for (int c = i; c < 3; ++c) M(i, c) += Mj(i, c);
    for (int c = 0; c < 3; ++c) M(i, 3 + c) -= blk.Y(i, c);
    for (int c = i; c < 3; ++c) M(3 + i, 3 + c) += blk.BR(i, c);
  }
}

template <class S>
void mirror_upper(Mat6T<S>& M) {
  for (int i = 1; i < 6; ++i)
    for (int c = 0; c < i; ++c) M(i, c) = M(c, i);
}

// Per-pose scratch of the mass-matrix computation (Pinocchio's Data): preallocated, reused.
template <class S>
struct MassMatrixData {
  std::array<StrutMassTerms<S>, kNumStruts> terms;
  std::array<Mat3T<S>, kNumStruts> Mj;  // M_j, base frame [kg]
  std::array<ChainBlock<S>, kNumStruts> blocks;
};

// Stage functions, separated so that the op counter attributes costs per stage as the
// paper's Table 1 does: strut matrices (eq. 5), transformations (eq. 7), the platform,
// the summation (eq. 7).
template <class S>
void strut_mass_matrices(const Model& k, const IkData<S>& ik, MassMatrixData<S>& data) {
  for (int j = 0; j < kNumStruts; ++j) {
    const Vec3T<S> n = k.machine.first_axes[j].template cast<S>();
    data.terms[j] = strut_mass_terms(k, n, ik.u[j], ik.inv_q(j));
    strut_mass_upper(data.terms[j], ik.u[j], data.Mj[j]);
  }
}

template <class S>
void transform_strut_masses(const IkData<S>& ik, MassMatrixData<S>& data) {
  for (int j = 0; j < kNumStruts; ++j) transform_strut_mass(data.Mj[j], ik.b[j], data.blocks[j]);
}

// M must hold the platform's M_E on entry.
template <class S>
void sum_mass_matrix(const MassMatrixData<S>& data, Mat6T<S>& M) {
  for (int j = 0; j < kNumStruts; ++j) accumulate_chain_block(data.Mj[j], data.blocks[j], M);
  mirror_upper(M);
}

// M (6x6, symmetric positive definite) [kg, kg m, kg m^2] for the pose whose IK is `ik`.
template <class S>
void mass_matrix(const Model& k, const IkData<S>& ik, MassMatrixData<S>& data, Mat6T<S>& M) {
  strut_mass_matrices(k, ik, data);
  transform_strut_masses(ik, data);
  platform_mass_matrix(k, ik.R, M);
  sum_mass_matrix(data, M);
}

template <class S>
void mass_matrix(const Model& k, const IkData<S>& ik, Mat6T<S>& M) {
  MassMatrixData<S> data;
  mass_matrix(k, ik, data, M);
}

// Compiled once for double in the dynamics library (src/dynamics/dynamics.cpp): a user calls it there instead of
// instantiating and optimising it again in every translation unit. Other scalars (the op
// counter) still instantiate from this header.
extern template void mass_matrix<double>(const Model&, const IkData<double>&, MassMatrixData<double>&, Mat6&);
extern template void mass_matrix<double>(const Model&, const IkData<double>&, Mat6&);

}  // namespace pkmd
