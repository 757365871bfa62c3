// SPDX-License-Identifier: Apache-2.0
#pragma once
// Immutable machine parameters (Pinocchio's "Model"): geometry, bodies, drives. Filled once
// from YAML (model/config.hpp), never written in the cycle. All SI; frames as in
// docs/model.md.
#include <array>
#include <numbers>

#include "pkmd/common/types.hpp"

namespace pkmd {

struct PlatformBody {
  double mass = 12.0;              // m_E [kg]
  Vec3 com{0.0, 0.0, 0.04};        // c_E [m], platform frame, from the TCP
  Vec3 inertia{0.20, 0.20, 0.36};  // diagonal elements, platform frame, about the COM [kg m^2]
  // Off-diagonal tensor elements (Ixy, Ixz, Iyz) about the COM, platform frame [kg m^2];
  // tensor elements, Ixy = -sum m x y. Zero when the platform axes are principal.
  Vec3 products{0.0, 0.0, 0.0};
};

// The platform's full inertia tensor about its COM, platform frame [kg m^2].
inline Mat3 platform_inertia_com(const PlatformBody& p) {
  Mat3 I = p.inertia.asDiagonal();
  I(0, 1) = I(1, 0) = p.products.x();
  I(0, 2) = I(2, 0) = p.products.y();
  I(1, 2) = I(2, 1) = p.products.z();
  return I;
}

struct RingBody {
  double mass = 1.0;                  // [kg]; its COM is the base joint centre a_j
  Vec3 inertia{0.002, 0.003, 0.003};  // diagonal in (n, s, n x s) [kg m^2]; only I_n matters
};

struct StatorBody {
  double mass = 6.0;                  // [kg]
  double com_from_base_joint = 0.22;  // l_st [m], along u from a_j
  Vec3 inertia{0.10, 0.10, 0.008};    // diagonal in (s x u, s, u) about its COM [kg m^2]
};

struct SliderBody {
  double mass = 2.5;                      // [kg]
  double com_from_platform_joint = 0.35;  // l_sl [m], back along u from the platform joint
  Vec3 inertia{0.05, 0.05, 0.002};        // diagonal in (s x u, s, u) about its COM [kg m^2]
};

struct Friction {
  double coulomb = 15.0;  // [N]
  double viscous = 40.0;  // [N s/m]
};

struct DriveParams {
  double force_constant = 100.0;       // k_F [N/A]
  double current_limit = 25.0;         // peak [A]
  double encoder_resolution = 1.0e-6;  // [m/count], absolute linear scale
  Friction friction;                   // the plant's truth; the controller's estimate may differ
};

struct Machine {
  std::array<Vec3, kNumStruts> base_joints{};      // a_j [m], base frame
  std::array<Vec3, kNumStruts> platform_joints{};  // p_j [m], platform frame
  std::array<Vec3, kNumStruts> first_axes{};       // n_j, unit, base frame
  Pose home_pose = Pose::Zero();                   // [m, rad]
  double stroke_min = 0.70;                        // shortest strut length q [m]
  double stroke_max = 1.15;                        // longest strut length q [m]
  Vec3 gravity{0.0, 0.0, -9.81};                   // [m/s^2], base frame
  PlatformBody platform;
  RingBody ring;
  StatorBody stator;
  SliderBody slider;
  DriveParams drives;
  // Smallest sin of the angle between strut and first cardan axis accepted by IK
  // (sigma = |u x n|): below it the cardan joint is singular and the pose is refused.
  double min_cardan_sigma = 0.05;
  // Smallest reciprocal condition estimate of J_q accepted (1/cond). Default machine:
  // cond(J_q) 10-13 on the benchmark circle, so 1e-3 leaves a wide margin.
  double min_jacobian_rcond = 1.0e-3;
};

// Largest |beta| (the pitch, the second cardan angle) a motion may command and a home pose
// may have [rad]. At |beta| = 90 deg alpha and gamma are not defined apart, and near it
// they follow the platform's rotation 1/cos(beta) times amplified; at 80 deg (5.8 times)
// forward kinematics still returns them to 1e-9 rad. Beyond it FK still finds the platform
// (a fault or a hand may leave it there), so it can be enabled and sent home.
inline constexpr double kMaxPitch = 80.0 * std::numbers::pi / 180.0;

// The default machine (the one config/palida.yaml describes), compiled in so that
// tests and tools agree with config/palida.yaml (a test checks that they do).
Machine default_machine();

}  // namespace pkmd
