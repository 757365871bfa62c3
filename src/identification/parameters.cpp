// SPDX-License-Identifier: Apache-2.0
#include "pkmd/identification/parameters.hpp"

#include <cmath>

namespace pkmd::ident {
namespace {

constexpr const char* kPlatformNames[kPlatformParams] = {"m",   "mx",  "my",  "mz",  "Ixx",
                                                         "Ixy", "Ixz", "Iyy", "Iyz", "Izz"};
constexpr const char* kPlatformUnits[kPlatformParams] = {"kg",     "kg m",   "kg m",   "kg m",   "kg m^2",
                                                         "kg m^2", "kg m^2", "kg m^2", "kg m^2", "kg m^2"};
constexpr const char* kRingNames[kRingParams] = {"m", "Inn", "Iss", "Ikk"};
constexpr const char* kRingUnits[kRingParams] = {"kg", "kg m^2", "kg m^2", "kg m^2"};
constexpr const char* kStrutNames[kStatorParams] = {"m", "ml", "Ixx", "Iyy", "Izz"};  // stator and slider
constexpr const char* kStrutUnits[kStatorParams] = {"kg", "kg m", "kg m^2", "kg m^2", "kg m^2"};

// Strut block of strut j (ring, stator, slider, kRingParams + kStatorParams + kSliderParams
// entries) after the platform; one block for all six when shared.
constexpr int kStrutBlock = kRingParams + kStatorParams + kSliderParams;

std::string body_prefix(const char* body, bool per_strut, int j) {
  return per_strut ? std::string(body) + "[" + std::to_string(j) + "]." : std::string(body) + ".";
}

bool finite(const Eigen::VectorXd& v) { return v.allFinite(); }

}  // namespace

ParameterLayout::ParameterLayout(ParameterOptions options) : options_(options) {
  for (int i = 0; i < kPlatformParams; ++i)
    info_.push_back({std::string("platform.") + kPlatformNames[i], kPlatformUnits[i]});
  const int blocks = options_.per_strut ? kNumStruts : 1;
  for (int j = 0; j < blocks; ++j) {
    for (int i = 0; i < kRingParams; ++i)
      info_.push_back({body_prefix("ring", options_.per_strut, j) + kRingNames[i], kRingUnits[i]});
    for (int i = 0; i < kStatorParams; ++i)
      info_.push_back({body_prefix("stator", options_.per_strut, j) + kStrutNames[i], kStrutUnits[i]});
    for (int i = 0; i < kSliderParams; ++i)
      info_.push_back({body_prefix("slider", options_.per_strut, j) + kStrutNames[i], kStrutUnits[i]});
  }
  coulomb_ = static_cast<int>(info_.size());
  for (int j = 0; j < kNumStruts; ++j) info_.push_back({"drive[" + std::to_string(j) + "].coulomb", "N"});
  for (int j = 0; j < kNumStruts; ++j) info_.push_back({"drive[" + std::to_string(j) + "].viscous", "N s/m"});
  if (options_.friction_offset)
    for (int j = 0; j < kNumStruts; ++j) info_.push_back({"drive[" + std::to_string(j) + "].offset", "N"});
}

int ParameterLayout::ring(int strut) const { return kPlatformParams + (options_.per_strut ? strut * kStrutBlock : 0); }
int ParameterLayout::stator(int strut) const { return ring(strut) + kRingParams; }
int ParameterLayout::slider(int strut) const { return stator(strut) + kStatorParams; }

int ParameterLayout::find(const std::string& name) const {
  for (int i = 0; i < size(); ++i)
    if (info_[static_cast<std::size_t>(i)].name == name) return i;
  return -1;
}

Eigen::VectorXd pack(const ParameterLayout& layout, const Machine& machine, const DriveFriction& friction) {
  Eigen::VectorXd p = Eigen::VectorXd::Zero(layout.size());
  const PlatformBody& pl = machine.platform;
  // Platform about the TCP: first moment m c, tensor by the parallel-axis theorem.
  const Mat3 I_tcp =
      platform_inertia_com(pl) + pl.mass * (pl.com.squaredNorm() * Mat3::Identity() - pl.com * pl.com.transpose());
  const int o = layout.platform();
  p(o) = pl.mass;
  p.segment<3>(o + 1) = pl.mass * pl.com;
  p(o + 4) = I_tcp(0, 0);
  p(o + 5) = I_tcp(0, 1);
  p(o + 6) = I_tcp(0, 2);
  p(o + 7) = I_tcp(1, 1);
  p(o + 8) = I_tcp(1, 2);
  p(o + 9) = I_tcp(2, 2);

  // Strut bodies: COM on the axis, so the offset adds m l^2 to the two transverse moments.
  const int blocks = layout.options().per_strut ? kNumStruts : 1;
  for (int j = 0; j < blocks; ++j) {
    const int r = layout.ring(j);
    p(r) = machine.ring.mass;
    p.segment<3>(r + 1) = machine.ring.inertia;  // its COM is a_j
    const StatorBody& st = machine.stator;
    const double l_st = st.com_from_base_joint;
    const int s = layout.stator(j);
    p(s) = st.mass;
    p(s + 1) = st.mass * l_st;
    p.segment<3>(s + 2) = st.inertia + st.mass * l_st * l_st * Vec3(1.0, 1.0, 0.0);
    const SliderBody& sl = machine.slider;
    const double l_sl = sl.com_from_platform_joint;
    const int d = layout.slider(j);
    p(d) = sl.mass;
    p(d + 1) = sl.mass * l_sl;
    p.segment<3>(d + 2) = sl.inertia + sl.mass * l_sl * l_sl * Vec3(1.0, 1.0, 0.0);
  }
  for (int j = 0; j < kNumStruts; ++j) {
    p(layout.coulomb(j)) = friction.coulomb(j);
    p(layout.viscous(j)) = friction.viscous(j);
    if (layout.offset(j) >= 0) p(layout.offset(j)) = friction.offset(j);
  }
  return p;
}

bool unpack(const ParameterLayout& layout, const Eigen::VectorXd& p, const Machine& base, Machine& machine,
            DriveFriction& friction, std::string* why) {
  auto fail = [why](const std::string& reason) {
    if (why) *why = reason;
    return false;
  };
  if (layout.options().per_strut) return fail("a per-strut parameter vector has no model (one set of strut bodies)");
  if (p.size() != layout.size())
    return fail("p has " + std::to_string(p.size()) + " entries, the layout " + std::to_string(layout.size()));
  if (!finite(p)) {
    for (int i = 0; i < p.size(); ++i)
      if (!std::isfinite(p(i))) return fail(layout.info(i).name + " is not finite");
  }
  // The centre of gravity is first moment / mass: a non-zero first moment needs a positive mass.
  auto com_of = [&](int mass_index, double first_moment, double& com) {
    const double m = p(mass_index);
    if (first_moment == 0.0 && m == 0.0) {
      com = 0.0;
      return true;
    }
    if (!(m > 0.0)) return false;
    com = first_moment / m;
    return true;
  };

  Machine out = base;
  const int o = layout.platform();
  const double m_e = p(o);
  const Vec3 h = p.segment<3>(o + 1);
  if (!h.isZero(0.0) && !(m_e > 0.0))
    return fail("platform.m = " + std::to_string(m_e) + " kg cannot carry the first moment platform.m{x,y,z}");
  const Vec3 c = (m_e > 0.0) ? Vec3(h / m_e) : Vec3::Zero();
  Mat3 I_tcp;
  I_tcp << p(o + 4), p(o + 5), p(o + 6), p(o + 5), p(o + 7), p(o + 8), p(o + 6), p(o + 8), p(o + 9);
  const Mat3 I_com = I_tcp - m_e * (c.squaredNorm() * Mat3::Identity() - c * c.transpose());
  out.platform.mass = m_e;
  out.platform.com = c;
  out.platform.inertia = I_com.diagonal();
  out.platform.products = Vec3(I_com(0, 1), I_com(0, 2), I_com(1, 2));

  const int r = layout.ring(0);
  out.ring.mass = p(r);
  out.ring.inertia = p.segment<3>(r + 1);

  const int s = layout.stator(0);
  double l_st = 0;
  if (!com_of(s, p(s + 1), l_st))
    return fail("stator.m = " + std::to_string(p(s)) + " kg cannot carry the first moment stator.ml");
  out.stator.mass = p(s);
  out.stator.com_from_base_joint = l_st;
  out.stator.inertia = p.segment<3>(s + 2) - p(s) * l_st * l_st * Vec3(1.0, 1.0, 0.0);

  const int d = layout.slider(0);
  double l_sl = 0;
  if (!com_of(d, p(d + 1), l_sl))
    return fail("slider.m = " + std::to_string(p(d)) + " kg cannot carry the first moment slider.ml");
  out.slider.mass = p(d);
  out.slider.com_from_platform_joint = l_sl;
  out.slider.inertia = p.segment<3>(d + 2) - p(d) * l_sl * l_sl * Vec3(1.0, 1.0, 0.0);

  DriveFriction f;
  for (int j = 0; j < kNumStruts; ++j) {
    f.coulomb(j) = p(layout.coulomb(j));
    f.viscous(j) = p(layout.viscous(j));
    f.offset(j) = layout.offset(j) >= 0 ? p(layout.offset(j)) : 0.0;
  }
  machine = out;
  friction = f;
  return true;
}

}  // namespace pkmd::ident
