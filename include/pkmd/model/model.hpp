// SPDX-License-Identifier: Apache-2.0
#pragma once
// The immutable model the algorithms read: the machine's parameters plus constants derived
// from them once at load time, so that the cycle does not recompute them.
#include "pkmd/model/machine.hpp"

namespace pkmd {

struct Model {
  Machine machine;

  // Strut constants of the closed-form strut mass matrix (dynamics/strut_mass.hpp).
  // Stator and slider share the strut frame (s x u, s, u); their inertias add.
  double m_slider = 0;       // m_sl [kg]
  double l_slider = 0;       // l_sl [m]
  double c_perp = 0;         // m_st l_st^2 + I_y(stator + slider) [kg m^2]
  double i_xy_diff = 0;      // I_x - I_y (stator + slider) [kg m^2]; zero when axisymmetric
  double i_axial = 0;        // I_z (stator + slider), about u [kg m^2]
  double i_ring_n = 0;       // ring inertia about the first cardan axis n [kg m^2]
  bool axisymmetric = true;  // I_x == I_y for stator + slider: the cheaper path

  // Platform constants in the platform frame, about the TCP (parallel-axis theorem):
  Vec3 platform_first_moment = Vec3::Zero();  // m_E c_E [kg m]
  Mat3 platform_inertia_tcp = Mat3::Zero();   // I_E + m_E (|c_E|^2 I - c_E c_E^T) [kg m^2]
};

// Derives the constants. Does not validate: model/config.hpp does that before.
Model make_model(const Machine& machine);

}  // namespace pkmd
