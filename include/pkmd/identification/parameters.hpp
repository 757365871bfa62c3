// SPDX-License-Identifier: Apache-2.0
#pragma once
// The dynamic parameters identification estimates, as one vector p, and their order.
//
// The drive forces are linear in them (docs/identification.md): f = Y(lambda, theta', theta'', q') p.
// Each body's inertial parameters are taken about a point fixed in that body, so that Y stays
// linear (about the centre of gravity it would not be); they are converted to the centre of
// gravity only for output (bodies_of()).
//
//   platform (10)  m, mx, my, mz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz
//                  mass [kg]; first moment m c [kg m] and inertia tensor [kg m^2] about the
//                  TCP, platform frame (tensor elements: Ixy = -sum m x y)
//   ring (4)       m, Inn, Iss, Ikk: about the base joint a_j, frame (n, s, n x s) [kg, kg m^2]
//   stator (5)     m, ml, Ixx, Iyy, Izz: ml = m l_st, the first moment along u from a_j [kg m];
//                  inertias about a_j in (s x u, s, u) [kg m^2]
//   slider (5)     m, ml, Ixx, Iyy, Izz: ml = m l_sl, the first moment back along u from the
//                  platform joint [kg m]; inertias about the platform joint in (s x u, s, u)
//   per drive j    coulomb [N], viscous [N s/m], and with friction_offset an offset [N]
//
// The strut bodies are those of the model (docs/model.md): centre of gravity on the strut
// axis, principal axes along the strut frame. Shared by the six struts by default (the model
// holds one set); per strut as an option (the regressor and the base-parameter analysis only:
// a per-strut estimate tells whether the struts differ, the model cannot run on it).
#include <string>
#include <vector>

#include <Eigen/Core>

#include "pkmd/common/types.hpp"
#include "pkmd/model/machine.hpp"

namespace pkmd::ident {

struct ParameterOptions {
  bool per_strut = false;        // strut bodies per strut instead of one set for all six
  bool friction_offset = false;  // a constant force per drive besides Coulomb and viscous
};

inline constexpr int kPlatformParams = 10, kRingParams = 4, kStatorParams = 5, kSliderParams = 5;

struct ParameterInfo {
  // "platform.mx", "stator.Ixx", "stator[3].m" (per strut), "drive[2].coulomb"; strut and
  // drive indices 0..5 as in code (the config's lists), not the 1..6 of messages.
  std::string name;
  std::string unit;  // "kg", "kg m", "kg m^2", "N", "N s/m"
};

class ParameterLayout {
 public:
  explicit ParameterLayout(ParameterOptions options = {});
  const ParameterOptions& options() const { return options_; }
  int size() const { return static_cast<int>(info_.size()); }
  int inertial_size() const { return coulomb_; }  // the inertial parameters come first
  const ParameterInfo& info(int i) const { return info_[static_cast<std::size_t>(i)]; }
  // Offsets of each block in p (strut bodies: the same offset for every strut when shared).
  int platform() const { return 0; }
  int ring(int strut) const;
  int stator(int strut) const;
  int slider(int strut) const;
  int coulomb(int drive) const { return coulomb_ + drive; }
  int viscous(int drive) const { return coulomb_ + kNumStruts + drive; }
  int offset(int drive) const { return options_.friction_offset ? coulomb_ + 2 * kNumStruts + drive : -1; }
  // Index of a parameter by name; -1 when there is none.
  int find(const std::string& name) const;

 private:
  ParameterOptions options_;
  std::vector<ParameterInfo> info_;
  int coulomb_ = 0;
};

// Friction per drive, as identification sees it (the controller's friction_estimate).
struct DriveFriction {
  StrutVec coulomb = StrutVec::Zero();  // [N]
  StrutVec viscous = StrutVec::Zero();  // [N s/m]
  StrutVec offset = StrutVec::Zero();   // [N]
};

// p of a machine's bodies and a friction (per-strut layouts: the same bodies for each strut).
Eigen::VectorXd pack(const ParameterLayout& layout, const Machine& machine, const DriveFriction& friction);

// The machine with the bodies p describes (geometry, drives and limits from `base`), and the
// friction. Shared layouts only. Fails (returns false, says why in *why) when p is not a body
// the model can hold: a mass <= 0 where the first moment needs one, a non-finite value.
// Ring mass and the ring's Iss, Ikk are kept from p as given (they move nothing).
bool unpack(const ParameterLayout& layout, const Eigen::VectorXd& p, const Machine& base, Machine& machine,
            DriveFriction& friction, std::string* why = nullptr);

}  // namespace pkmd::ident
