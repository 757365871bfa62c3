// SPDX-License-Identifier: Apache-2.0
// The parameter vector's layout and the conversions between a machine and p.
#include "pkmd/identification/parameters.hpp"

#include <gtest/gtest.h>

#include "identification_fixtures.hpp"

#include <set>
#include <string>

namespace pkmd::ident {
namespace {

using fixtures::perturbed_machine;
using fixtures::some_friction;

TEST(Parameters, LayoutSizesAndOrder) {
  const ParameterLayout shared;
  EXPECT_EQ(shared.inertial_size(), 24);
  EXPECT_EQ(shared.size(), 36);
  EXPECT_EQ(shared.ring(0), 10);
  EXPECT_EQ(shared.ring(5), 10);
  EXPECT_EQ(shared.stator(3), 14);
  EXPECT_EQ(shared.slider(2), 19);
  EXPECT_EQ(shared.coulomb(0), 24);
  EXPECT_EQ(shared.viscous(5), 35);
  EXPECT_EQ(shared.offset(0), -1);
  EXPECT_EQ(shared.info(5).name, "platform.Ixy");
  EXPECT_EQ(shared.info(5).unit, "kg m^2");
  EXPECT_EQ(shared.info(shared.stator(0) + 1).name, "stator.ml");
  EXPECT_EQ(shared.info(shared.slider(0) + 4).name, "slider.Izz");
  EXPECT_EQ(shared.info(shared.viscous(2)).name, "drive[2].viscous");
  EXPECT_EQ(shared.info(shared.viscous(2)).unit, "N s/m");
  EXPECT_EQ(shared.find("ring.Inn"), 11);
  EXPECT_EQ(shared.find("ring.Inx"), -1);

  const ParameterLayout per({.per_strut = true, .friction_offset = true});
  EXPECT_EQ(per.inertial_size(), 10 + 6 * 14);
  EXPECT_EQ(per.size(), 10 + 6 * 14 + 18);
  EXPECT_EQ(per.info(per.stator(3)).name, "stator[3].m");
  EXPECT_EQ(per.info(per.offset(4)).name, "drive[4].offset");
  EXPECT_EQ(per.find("slider[5].Izz"), per.slider(5) + 4);
  std::set<std::string> names;
  for (int i = 0; i < per.size(); ++i) names.insert(per.info(i).name);
  EXPECT_EQ(static_cast<int>(names.size()), per.size());  // unique
}

TEST(Parameters, PackIsAboutTheFixedPoints) {
  const ParameterLayout layout;
  const Machine m = default_machine();
  const Eigen::VectorXd p = pack(layout, m, some_friction());
  // Platform: m = 12, c = (0, 0, 0.04): mz = 0.48, Ixx = 0.2 + 12 * 0.04^2, Izz unchanged.
  EXPECT_DOUBLE_EQ(p(layout.find("platform.mz")), 0.48);
  EXPECT_DOUBLE_EQ(p(layout.find("platform.Ixx")), 0.2 + 12 * 0.0016);
  EXPECT_DOUBLE_EQ(p(layout.find("platform.Izz")), 0.36);
  EXPECT_DOUBLE_EQ(p(layout.find("platform.Ixz")), 0.0);
  // Stator: ml = 6 * 0.22, Ixx about a_j = 0.1 + 6 * 0.22^2; slider likewise about the joint.
  EXPECT_DOUBLE_EQ(p(layout.find("stator.ml")), 6 * 0.22);
  EXPECT_DOUBLE_EQ(p(layout.find("stator.Iyy")), 0.1 + 6 * 0.22 * 0.22);
  EXPECT_DOUBLE_EQ(p(layout.find("slider.Ixx")), 0.05 + 2.5 * 0.35 * 0.35);
  EXPECT_DOUBLE_EQ(p(layout.find("slider.Izz")), 0.002);
  EXPECT_DOUBLE_EQ(p(layout.find("drive[3].coulomb")), 15.5);
  // An off-diagonal COM: Ixy about the TCP = Ixy_c - m x y.
  const Machine pm = perturbed_machine();
  const Eigen::VectorXd pp = pack(layout, pm, {});
  EXPECT_NEAR(pp(layout.find("platform.Ixy")), 0.012 - 13.5 * 0.021 * -0.016, 1e-15);
}

TEST(Parameters, RoundTrip) {
  for (bool offset : {false, true}) {
    const ParameterLayout layout({.per_strut = false, .friction_offset = offset});
    const Machine m = perturbed_machine();
    const DriveFriction fr = some_friction();
    const Eigen::VectorXd p = pack(layout, m, fr);
    Machine back;
    DriveFriction fb;
    std::string why;
    ASSERT_TRUE(unpack(layout, p, default_machine(), back, fb, &why)) << why;
    EXPECT_LT((pack(layout, back, fb) - p).cwiseAbs().maxCoeff(), 1e-15);
    EXPECT_NEAR(back.platform.mass, m.platform.mass, 1e-15);
    EXPECT_LT((back.platform.com - m.platform.com).norm(), 1e-15);
    EXPECT_LT((back.platform.inertia - m.platform.inertia).norm(), 1e-15);
    EXPECT_LT((back.platform.products - m.platform.products).norm(), 1e-15);
    EXPECT_NEAR(back.stator.com_from_base_joint, 0.2, 1e-15);
    EXPECT_NEAR(back.slider.com_from_platform_joint, 0.38, 1e-15);
    EXPECT_LT((back.stator.inertia - m.stator.inertia).norm(), 1e-15);
    EXPECT_LT((back.slider.inertia - m.slider.inertia).norm(), 1e-15);
    EXPECT_LT((back.ring.inertia - m.ring.inertia).norm(), 1e-15);
    EXPECT_EQ(fb.coulomb, fr.coulomb);
    EXPECT_EQ(fb.viscous, fr.viscous);
    if (offset)
      EXPECT_EQ(fb.offset, fr.offset);
    else
      EXPECT_TRUE(fb.offset.isZero());
    // Geometry, drives and limits come from the base machine.
    EXPECT_EQ(back.base_joints[2], default_machine().base_joints[2]);
    EXPECT_EQ(back.drives.force_constant, default_machine().drives.force_constant);
  }
}

TEST(Parameters, UnpackRefusesWhatTheModelCannotHold) {
  const ParameterLayout layout;
  const Eigen::VectorXd p = pack(layout, default_machine(), {});
  Machine out;
  DriveFriction f;
  std::string why;
  Eigen::VectorXd bad = p;
  bad(layout.find("slider.m")) = 0.0;
  EXPECT_FALSE(unpack(layout, bad, default_machine(), out, f, &why));
  EXPECT_NE(why.find("slider.m"), std::string::npos) << why;
  bad = p;
  bad(layout.find("platform.m")) = -1.0;
  EXPECT_FALSE(unpack(layout, bad, default_machine(), out, f, &why));
  EXPECT_NE(why.find("platform.m"), std::string::npos) << why;
  bad = p;
  bad(layout.find("stator.Iyy")) = std::nan("");
  EXPECT_FALSE(unpack(layout, bad, default_machine(), out, f, &why));
  EXPECT_NE(why.find("stator.Iyy"), std::string::npos) << why;
  EXPECT_FALSE(unpack(layout, p.head(10), default_machine(), out, f, &why));
  const ParameterLayout per({.per_strut = true});
  EXPECT_FALSE(unpack(per, pack(per, default_machine(), {}), default_machine(), out, f, &why));
  // A mass without a first moment is fine (its centre of gravity at the fixed point).
  bad = p;
  bad(layout.find("stator.ml")) = 0.0;
  EXPECT_TRUE(unpack(layout, bad, default_machine(), out, f, &why)) << why;
  EXPECT_EQ(out.stator.com_from_base_joint, 0.0);
}

}  // namespace
}  // namespace pkmd::ident
