// SPDX-License-Identifier: Apache-2.0
#pragma once
// The 1-D jerk-limited rest-to-rest profile (the "S-curve", Biagiotti & Melchiorri,
// Trajectory Planning for Automatic Machines, sec. 3.4): the building block of every
// pose-space motion here. Jerk is piecewise constant in {+J, 0, -J}, so acceleration is
// continuous and trapezoidal, velocity is C1 and position C2; at the ends velocity and
// acceleration are zero, so profiles chain continuously.
//
// Symmetric (the same limits accelerating and braking) with up to seven phases:
//   jerk +J (Tj) | accel A (Ta - 2Tj) | jerk -J (Tj) | cruise V (Tv) | mirrored braking
// When the distance is too short to reach the velocity (or acceleration) limit, Tv (and
// Ta - 2Tj) shrink to zero and the peak values are lower than the limits; they never
// exceed them.
#include "pkmd/control/trajectory.hpp"

namespace pkmd {

// Limits in units of the coordinate u (m, rad, or the unit-free path parameter).
struct JerkLimits {
  double velocity = 0.0;      // [u/s]   > 0
  double acceleration = 0.0;  // [u/s^2] > 0
  double jerk = 0.0;          // [u/s^3] > 0
};

// Position and its derivatives at one instant.
struct ProfilePoint {
  double position = 0.0;      // [u], from the start
  double velocity = 0.0;      // [u/s]
  double acceleration = 0.0;  // [u/s^2]
  double jerk = 0.0;          // [u/s^3]
};

class JerkLimitedProfile {
 public:
  // The zero move: duration 0, position 0 always.
  JerkLimitedProfile() = default;

  // A move over `distance` [u] (negative moves backwards) from rest to rest within
  // `limits`, in the shortest time the limits allow. Errors: non-finite distance,
  // limits not finite and > 0.
  static Expected<JerkLimitedProfile> create(double distance, const JerkLimits& limits);

  // The state at time t [s]: for t <= 0 the start at rest, for t >= duration() exactly
  // `distance` at rest. RT-safe (pure arithmetic).
  ProfilePoint at(double t) const noexcept;

  double duration() const noexcept { return duration_; }          // [s]
  double distance() const noexcept { return sign_ * distance_; }  // [u]
  double peak_velocity() const noexcept { return peak_v_; }       // reached |v| [u/s]
  double peak_acceleration() const noexcept { return peak_a_; }   // reached |a| [u/s^2]
  double jerk() const noexcept { return jerk_; }                  // |j| while jerking [u/s^3]
  double jerk_time() const noexcept { return tj_; }               // Tj [s]
  double accel_time() const noexcept { return ta_; }              // Ta: rest -> peak v [s]
  double cruise_time() const noexcept { return tv_; }             // Tv at peak_velocity [s]
  // Distance covered while accelerating (as much while braking) [u], >= 0.
  double accel_distance() const noexcept { return 0.5 * peak_v_ * ta_; }

 private:
  // The accelerating half, tau in [0, Ta], for a positive move.
  ProfilePoint accelerating(double tau) const noexcept;

  double distance_ = 0.0;                  // |distance| [u]
  double sign_ = 1.0;                      // direction of the move
  double jerk_ = 0.0;                      // J [u/s^3]
  double peak_a_ = 0.0;                    // J Tj [u/s^2]
  double peak_v_ = 0.0;                    // peak_a (Ta - Tj) [u/s]
  double tj_ = 0.0, ta_ = 0.0, tv_ = 0.0;  // [s]
  double duration_ = 0.0;                  // 2 Ta + Tv [s]
};

}  // namespace pkmd
