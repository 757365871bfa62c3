// SPDX-License-Identifier: Apache-2.0
#pragma once
// What the identification tests share: a machine whose bodies differ from the default in every
// parameter the regressor has (platform products and a centre of gravity off every axis,
// asymmetric strut bodies), and a friction per drive.
#include "pkmd/identification/parameters.hpp"
#include "pkmd/model/machine.hpp"

namespace pkmd::ident::fixtures {

inline Machine perturbed_machine() {
  Machine m = default_machine();
  m.platform.mass = 13.5;
  m.platform.com = Vec3(0.021, -0.016, 0.043);
  m.platform.inertia = Vec3(0.18, 0.24, 0.36);
  m.platform.products = Vec3(0.012, -0.007, 0.009);
  m.ring.inertia = Vec3(0.0025, 0.004, 0.0015);
  m.stator.mass = 6.4;
  m.stator.com_from_base_joint = 0.2;
  m.stator.inertia = Vec3(0.12, 0.085, 0.008);
  m.slider.mass = 2.2;
  m.slider.com_from_platform_joint = 0.38;
  m.slider.inertia = Vec3(0.04, 0.065, 0.003);
  return m;
}

inline DriveFriction some_friction() {
  DriveFriction f;
  f.coulomb << 15, 14, 16, 15.5, 13, 17;
  f.viscous << 40, 38, 42, 41, 39, 43;
  f.offset << 1.5, -2, 0.5, 0, -1, 3;
  return f;
}

}  // namespace pkmd::ident::fixtures
