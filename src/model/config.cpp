// SPDX-License-Identifier: Apache-2.0
#include "pkmd/model/config.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>

#include "pkmd/model/yaml_reader.hpp"

namespace pkmd {
namespace {

using yaml::format_number;
using yaml::MapReader;
using yaml::Range;

// Joint centres closer than this are a repeated or mistyped line, not a design: no strut
// pair of a real hexapod shares a joint within a millimetre.
constexpr double kMinJointDistance = 1e-3;  // [m]
// Axes are typed with 9 digits; more than this off unit length is a wrong number, which
// normalising would silently turn into a different axis.
constexpr double kAxisNormTolerance = 1e-3;  // [-]
constexpr double kMaxGravity = 100.0;        // |g| [m/s^2]; Earth 9.81
// A coarser linear scale than 1 mm/count is a unit mistake (um typed as m), not a drive.
constexpr double kMaxEncoderResolution = 1e-3;               // [m/count]
constexpr Range kRateRange = Range::closed(100.0, 10000.0);  // [Hz]
// Numbers as typed are rounded: a thin disc sits exactly on I_x + I_y = I_z.
constexpr double kInertiaSlack = 1e-9;  // relative

constexpr const char* kInertiaUnit = "kg m^2";

// Principal moments about the centre of gravity: positive, and each at most the sum of the
// other two (true of every rigid body). A violation is almost always a swapped or mistyped
// entry, and would make the mass matrix indefinite.
Vec3 read_inertia(MapReader& body) {
  const Vec3 I = body.vec3("inertia", kInertiaUnit, yaml::bounds::inertia);
  for (int k = 0; k < 3; ++k) {
    const double others = I.sum() - I(k);
    if (I(k) > others * (1.0 + kInertiaSlack)) {
      body.fail("inertia", "not a rigid body's inertia: entry " + std::to_string(k) + " = " + format_number(I(k)) +
                               " kg m^2 exceeds the sum of the other two (" + format_number(others) +
                               " kg m^2); principal moments must satisfy I_x + I_y >= I_z "
                               "and its permutations");
    }
  }
  return I;
}

// The platform's optional products of inertia (Ixy, Ixz, Iyz; tensor elements, Ixy = -sum m x y)
// about its COM; absent: the platform axes are principal. With them the diagonal read above is
// no longer the principal moments: those are the tensor's eigenvalues, which must be positive
// (the mass matrix positive definite) and satisfy the triangle inequalities as well.
Vec3 read_inertia_products(MapReader& body, const Vec3& diagonal) {
  constexpr const char* key = "inertia_products";
  if (!body.has(key)) return Vec3::Zero();
  const Vec3 P = body.vec3(key, kInertiaUnit, Range::closed(-yaml::bounds::inertia.hi, yaml::bounds::inertia.hi));
  PlatformBody pl;
  pl.inertia = diagonal;
  pl.products = P;
  const Vec3 I = Eigen::SelfAdjointEigenSolver<Mat3>(platform_inertia_com(pl), Eigen::EigenvaluesOnly).eigenvalues();
  const std::string moments =
      "principal moments " + format_number(I(0)) + ", " + format_number(I(1)) + ", " + format_number(I(2)) + " kg m^2";
  // Relative to the largest moment: products typed as rounded decimals may leave a thin
  // body's smallest moment a hair below zero or its triangle a hair open.
  const double slack = kInertiaSlack * I.cwiseAbs().maxCoeff();
  if (!(I.minCoeff() > slack))
    body.fail(key, "not a rigid body's inertia: with these products the tensor is not positive definite (" + moments +
                       "); products too large for the diagonal inertia");
  for (int k = 0; k < 3; ++k) {
    if (I(k) > I.sum() - I(k) + slack)
      body.fail(key, "not a rigid body's inertia: with these products the " + moments +
                         " break I_1 + I_2 >= I_3 (and its permutations)");
  }
  return P;
}

double read_mass(MapReader& body) { return body.number("mass", "kg", yaml::bounds::mass); }

// A centre of gravity measured along the strut must lie on the strut.
double read_strut_offset(MapReader& body, const char* key, double stroke_max) {
  const double l = body.number(key, "m", Range::non_negative());
  if (l > stroke_max) {
    body.fail(key, "must lie on the strut: in [0, " + format_number(stroke_max) +
                       "] m (strut_length_limits' max); got " + format_number(l) + " m");
  }
  return l;
}

void check_apart(const MapReader& g, const char* key, const std::array<Vec3, kNumStruts>& p) {
  for (int j = 1; j < kNumStruts; ++j) {
    for (int i = 0; i < j; ++i) {
      const double d = (p[j] - p[i]).norm();
      if (d <= kMinJointDistance) {
        g.fail_element(key, static_cast<std::size_t>(j),
                       "coincides with " + std::string(key) + "[" + std::to_string(i) + "] (" + format_number(d) +
                           " m apart); joint centres must be more than " + format_number(kMinJointDistance) +
                           " m apart");
      }
    }
  }
}

// The machine must be able to stand at home: every strut inside its stroke, no cardan
// joint singular, J_q well conditioned. Direct IK (model.md) rather than the kinematics
// floor, which sits above this one.
void check_home(const Machine& m, const MapReader& g) {
  const Pose& h = m.home_pose;
  // Forward kinematics resolves the cardan angles only to |beta| <= kMaxPitch: a home beyond
  // it could not be held, nor reached by a checked motion.
  if (!(std::abs(h(4)) <= kMaxPitch)) {
    constexpr double deg = 180.0 / std::numbers::pi;
    g.fail("home_pose", "home pose pitch beta = " + format_number(h(4) * deg) + " deg (" + format_number(h(4)) +
                            " rad) is beyond the " + format_number(kMaxPitch * deg) +
                            " deg a pose may have (at 90 deg alpha and gamma are not defined apart)");
  }
  const Mat3 R = (Eigen::AngleAxisd(h(5), Vec3::UnitZ()) * Eigen::AngleAxisd(h(4), Vec3::UnitY()) *
                  Eigen::AngleAxisd(h(3), Vec3::UnitX()))
                     .toRotationMatrix();
  const std::string prefix = "home pose not reachable: strut ";
  Mat6 Jq;
  for (int j = 0; j < kNumStruts; ++j) {
    const Vec3 b = R * m.platform_joints[j];
    const Vec3 r = h.head<3>() + b - m.base_joints[j];
    const double q = r.norm();
    if (q < m.stroke_min || q > m.stroke_max) {
      g.fail("home_pose", prefix + std::to_string(j) + " would be " + format_number(q) +
                              " m long, outside strut_length_limits [" + format_number(m.stroke_min) + ", " +
                              format_number(m.stroke_max) + "] m");
    }
    const Vec3 u = r / q;
    const double sigma = u.cross(m.first_axes[j]).norm();
    if (sigma < m.min_cardan_sigma) {
      g.fail("home_pose", prefix + std::to_string(j) + " is (nearly) parallel to its first cardan axis " +
                              "ujoint_first_axes[" + std::to_string(j) +
                              "]: sigma = |u x n| = " + format_number(sigma) +
                              ", must be >= limits.min_cardan_sigma = " + format_number(m.min_cardan_sigma));
    }
    Jq.row(j) << u.transpose(), b.cross(u).transpose();
  }
  // The same estimate the cycle uses (dynamics/actuator_space.hpp: LU of J_q^T), so a home
  // pose accepted here is never refused there.
  const double rcond = Eigen::PartialPivLU<Mat6>(Jq.transpose()).rcond();
  if (!(rcond >= m.min_jacobian_rcond)) {
    g.fail("home_pose", "home pose (nearly) singular: rcond(J_q) = " + format_number(rcond) +
                            ", must be >= limits.min_jacobian_rcond = " + format_number(m.min_jacobian_rcond));
  }
}

}  // namespace

Machine parse_machine(MapReader& r) {
  Machine m;

  MapReader g = r.map("geometry");
  m.base_joints = g.vec3_list<kNumStruts>("base_joints", "m", yaml::bounds::length);
  m.platform_joints = g.vec3_list<kNumStruts>("platform_joints", "m", yaml::bounds::length);
  const auto axes = g.vec3_list<kNumStruts>("ujoint_first_axes", "");
  for (int j = 0; j < kNumStruts; ++j) {
    const double norm = axes[j].norm();
    if (!(std::abs(norm - 1.0) <= kAxisNormTolerance)) {
      g.fail_element("ujoint_first_axes", static_cast<std::size_t>(j),
                     "must be a unit vector (|n| within " + format_number(kAxisNormTolerance) +
                         " of 1; it is normalised on load); got |n| = " + format_number(norm));
    }
    m.first_axes[j] = axes[j] / norm;
  }
  m.home_pose = g.vector<6>("home_pose", "m (x, y, z) and rad (alpha, beta, gamma)");
  const Eigen::Vector2d limits = g.vector<2>("strut_length_limits", "m", yaml::bounds::positive_length);
  if (!(limits(0) < limits(1))) {
    g.fail("strut_length_limits", "expected [min, max] with min < max; got [" + format_number(limits(0)) + ", " +
                                      format_number(limits(1)) + "] m");
  }
  m.stroke_min = limits(0);
  m.stroke_max = limits(1);
  check_apart(g, "base_joints", m.base_joints);
  check_apart(g, "platform_joints", m.platform_joints);
  g.finish();

  m.gravity = r.vec3("gravity", "m/s^2");
  if (!(m.gravity.norm() < kMaxGravity)) {
    r.fail("gravity", "|g| = " + format_number(m.gravity.norm()) + " m/s^2, must be < " + format_number(kMaxGravity) +
                          " m/s^2 (Earth: 9.81)");
  }

  r.section("bodies", [&m](MapReader& bodies) {
    bodies.section("platform", [&m](MapReader& b) {
      m.platform.mass = read_mass(b);
      m.platform.com = b.vec3("com", "m", yaml::bounds::length);
      m.platform.inertia = read_inertia(b);
      m.platform.products = read_inertia_products(b, m.platform.inertia);
    });
    bodies.section("ring", [&m](MapReader& b) {
      m.ring.mass = read_mass(b);
      m.ring.inertia = read_inertia(b);
    });
    bodies.section("stator", [&m](MapReader& b) {
      m.stator.mass = read_mass(b);
      m.stator.com_from_base_joint = read_strut_offset(b, "com_from_base_joint", m.stroke_max);
      m.stator.inertia = read_inertia(b);
    });
    bodies.section("slider", [&m](MapReader& b) {
      m.slider.mass = read_mass(b);
      m.slider.com_from_platform_joint = read_strut_offset(b, "com_from_platform_joint", m.stroke_max);
      m.slider.inertia = read_inertia(b);
    });
  });

  r.section("drives", [&m](MapReader& d) {
    m.drives.force_constant = d.number("force_constant", "N/A", yaml::bounds::force_constant);
    m.drives.current_limit = d.number("current_limit", "A", yaml::bounds::current);
    m.drives.encoder_resolution =
        d.number("encoder_resolution", "m/count", Range::left_open(0.0, kMaxEncoderResolution));
    d.section("friction", [&m](MapReader& f) {
      m.drives.friction.coulomb = f.number("coulomb", "N", yaml::bounds::coulomb);
      m.drives.friction.viscous = f.number("viscous", "N s/m", yaml::bounds::viscous);
    });
  });

  r.section("limits", [&m](MapReader& l) {
    m.min_cardan_sigma = l.number("min_cardan_sigma", "", Range::open(0.0, 1.0));
    m.min_jacobian_rcond = l.number("min_jacobian_rcond", "", Range::open(0.0, 1.0));
  });

  check_home(m, g);
  return m;
}

ControlConfig parse_control(MapReader& r) {
  ControlConfig c;
  c.rate_hz = r.number("rate_hz", "Hz", kRateRange);
  return c;
}

Config read_config(MapReader& root) {
  Config c;
  c.source = root.file();
  c.machine = root.section("machine", parse_machine);
  c.control = root.section("control", parse_control);
  return c;
}

Config parse_config(const std::string& yaml_text, const std::string& name) {
  try {
    const YAML::Node doc = yaml::parse_text(yaml_text, name);
    MapReader root = MapReader::document(doc, name);
    Config c = read_config(root);
    // The sections of the floors above (read by pkmd::load_system_config, which checks the
    // whole file) are passed over here, so that a machine-only reader (pkm-model, this
    // floor's tests) takes the project's full config file; any other top-level key is still
    // refused as unknown.
    for (const char* upper : {"controller", "plant", "motion", "can", "supervision"}) {
      if (root.has(upper)) (void)root.optional_map(upper);
    }
    root.finish();
    return c;
  } catch (const YAML::Exception& e) {
    // The reader avoids yaml-cpp's throwing accessors; this keeps the one-exception-type
    // promise should one slip through.
    throw yaml::to_config_error(e, name);
  }
}

Config load_config(const std::string& path) { return parse_config(yaml::read_text_file(path), path); }

}  // namespace pkmd
