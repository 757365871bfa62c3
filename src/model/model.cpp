// SPDX-License-Identifier: Apache-2.0
#include "pkmd/model/model.hpp"

namespace pkmd {

Model make_model(const Machine& machine) {
  Model k;
  k.machine = machine;
  const auto& st = machine.stator;
  const auto& sl = machine.slider;
  k.m_slider = sl.mass;
  k.l_slider = sl.com_from_platform_joint;
  const Vec3 i_strut = st.inertia + sl.inertia;  // both about axes (s x u, s, u)
  k.c_perp = st.mass * st.com_from_base_joint * st.com_from_base_joint + i_strut.y();
  k.i_xy_diff = i_strut.x() - i_strut.y();
  k.i_axial = i_strut.z();
  k.i_ring_n = machine.ring.inertia.x();
  k.axisymmetric = (k.i_xy_diff == 0.0);
  const auto& pl = machine.platform;
  k.platform_first_moment = pl.mass * pl.com;
  k.platform_inertia_tcp =
      platform_inertia_com(pl) + pl.mass * (pl.com.squaredNorm() * Mat3::Identity() - pl.com * pl.com.transpose());
  return k;
}

}  // namespace pkmd
