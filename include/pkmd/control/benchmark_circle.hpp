// SPDX-License-Identifier: Apache-2.0
#pragma once
// The benchmark motion of model.md (paper section 4): a circle of 0.3 m diameter about the
// home position, its plane inclined 45 deg about the base x-axis, platform orientation
// constant (the home orientation). The TCP starts at standstill on the circle, speeds up
// along it with a jerk-limited S-curve in the arc length s, holds the path speed for the
// configured number of full turns, and brakes to standstill on the circle.
//
// Geometry: with c the home position, e1 = x_base, e2 = Rx(incline) y_base and
// phi = start_angle + s / R, the TCP is at c + R (cos(phi) e1 + sin(phi) e2); it runs
// counter-clockwise about the plane normal n = e1 x e2 = (0, -sin(incline), cos(incline)).
//
// The path-speed profile bounds the tangential jerk; the TCP's full jerk adds the terms
// of the turning tangent, |j_E| <= sqrt((J + v^3/R^2)^2 + (3 v a / R)^2) (at 1 m/s on
// R = 0.15 m: 44 m/s^3 while cruising).
#include <numbers>

#include "pkmd/control/jerk_limited.hpp"
#include "pkmd/control/point_to_point.hpp"
#include "pkmd/control/trajectory.hpp"

namespace pkmd {

struct BenchmarkCircleConfig {
  double diameter = 0.30;                    // [m] (paper: 0.3 m)
  double incline = 0.25 * std::numbers::pi;  // plane rotated about base x [rad] (45 deg)
  double speed = 1.0;                        // path speed held for the turns [m/s]
  // Ramp limits on the path: 1 g tangential and 200 m/s^3, the range of a linear direct
  // drive machine tool's contouring set-up (Ta = 0.15 s to full speed, jerk phases 50 ms).
  // With them the default machine's drives need at most ~300 N along the circle, gravity
  // and friction included: 12 % of the 2500 N peak, far inside the 60 % that check_motion
  // allows, so the comparison of controllers is limited by their tracking, not by current.
  double acceleration = 10.0;     // tangential [m/s^2]
  double jerk = 200.0;            // tangential [m/s^3]
  double start_angle = 0.0;       // phi at standstill, from e1 [rad]
  double full_speed_turns = 1.0;  // turns at `speed` [-], >= 0 (model.md: >= 1)
};

class BenchmarkCircle final : public Trajectory {
 public:
  // Errors: diameter, speed, acceleration, jerk not finite and > 0; turns not finite and
  // >= 0; angles not finite. Reachability: check_motion (motion_check.hpp).
  static Expected<BenchmarkCircle> create(const Model& model, const BenchmarkCircleConfig& config = {});

  double duration() const override { return profile_.duration(); }
  void sample(double t, TrajectorySample& out) const noexcept override;

  const BenchmarkCircleConfig& config() const noexcept { return config_; }
  double radius() const noexcept { return radius_; }       // [m]
  const Vec3& centre() const noexcept { return centre_; }  // [m], base frame
  Vec3 normal() const noexcept { return e1_.cross(e2_); }  // unit, base frame
  // The pose where the motion starts and ends at rest (approach to start_pose()).
  Pose start_pose() const noexcept { return pose_at(config_.start_angle); }
  Pose end_pose() const noexcept;
  // The pose at circle angle phi [rad] (orientation: home).
  Pose pose_at(double phi) const noexcept;
  // s(t): arc length [m] along the circle.
  const JerkLimitedProfile& path_profile() const noexcept { return profile_; }
  // The interval at full speed [s].
  double cruise_begin() const noexcept { return profile_.accel_time(); }
  double cruise_end() const noexcept { return profile_.accel_time() + profile_.cruise_time(); }

 private:
  BenchmarkCircle() = default;

  Model model_;  // a copy: the trajectory does not depend on the caller's lifetime
  BenchmarkCircleConfig config_;
  double radius_ = 0.0;                           // [m]
  Vec3 centre_ = Vec3::Zero();                    // [m]
  Vec3 e1_ = Vec3::UnitX(), e2_ = Vec3::UnitY();  // in-plane unit axes
  Vec3 orientation_ = Vec3::Zero();               // [alpha, beta, gamma] [rad]
  JerkLimitedProfile profile_;                    // s(t) [m]
};

// The paper's experiment as one trajectory: a point-to-point approach from `current` to
// the circle's start (skipped when already there), then the circle. q_d is C2 across the
// join (both segments are at rest there). Errors of either part, prefixed.
Expected<Sequence> make_benchmark_motion(const Model& model, const Pose& current,
                                         const BenchmarkCircleConfig& circle = {}, const PtpLimits& approach = {});

}  // namespace pkmd
