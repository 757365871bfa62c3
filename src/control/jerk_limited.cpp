// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/jerk_limited.hpp"

#include <cmath>

namespace pkmd {

namespace {
bool positive_finite(double x) { return std::isfinite(x) && x > 0.0; }
}  // namespace

Expected<JerkLimitedProfile> JerkLimitedProfile::create(double distance, const JerkLimits& lim) {
  using R = Expected<JerkLimitedProfile>;
  if (!std::isfinite(distance)) return R::failure("jerk-limited profile: distance is not finite");
  if (!positive_finite(lim.velocity)) return R::failure("jerk-limited profile: velocity limit must be finite and > 0");
  if (!positive_finite(lim.acceleration))
    return R::failure("jerk-limited profile: acceleration limit must be finite and > 0");
  if (!positive_finite(lim.jerk)) return R::failure("jerk-limited profile: jerk limit must be finite and > 0");

  JerkLimitedProfile p;
  p.sign_ = distance < 0.0 ? -1.0 : 1.0;
  const double h = std::abs(distance);
  p.distance_ = h;
  p.jerk_ = lim.jerk;
  if (h == 0.0) return p;  // the zero move

  const double J = lim.jerk, A = lim.acceleration, V = lim.velocity;
  double tj = 0.0, ta = 0.0, tv = 0.0;
  // Case 1: the velocity limit is reached. Reaching it needs the acceleration limit only
  // when V J >= A^2; otherwise the acceleration peaks at sqrt(V J) < A.
  if (V * J >= A * A) {
    tj = A / J;
    ta = tj + V / A;
  } else {
    tj = std::sqrt(V / J);
    ta = 2.0 * tj;
  }
  // The accelerating half covers V Ta / 2 (its velocity curve is point-symmetric about V/2).
  tv = h / V - ta;
  if (tv < 0.0) {
    // Case 2: too short for V. Try to reach A: h = A (Ta - Tj) Ta.
    tv = 0.0;
    tj = A / J;
    ta = 0.5 * (tj + std::sqrt(tj * tj + 4.0 * h / A));
    if (ta < 2.0 * tj) {
      // Case 3: not even A is reached: pure jerk phases, h = 2 J Tj^3.
      tj = std::cbrt(h / (2.0 * J));
      ta = 2.0 * tj;
    }
  }
  p.tj_ = tj;
  p.ta_ = ta;
  p.tv_ = tv;
  p.peak_a_ = J * tj;
  p.peak_v_ = p.peak_a_ * (ta - tj);
  p.duration_ = 2.0 * ta + tv;
  // Round-off may push the peaks a few ulps over a limit that was reached exactly; the
  // limits are the contract, so clamp (the position error this leaves is ~1e-16 h).
  if (p.peak_a_ > A) p.peak_a_ = A;
  if (p.peak_v_ > V) p.peak_v_ = V;
  return p;
}

ProfilePoint JerkLimitedProfile::accelerating(double tau) const noexcept {
  const double J = jerk_, A = peak_a_, V = peak_v_;
  ProfilePoint s;
  if (tau <= tj_) {  // jerk +J from rest
    s.jerk = J;
    s.acceleration = J * tau;
    s.velocity = 0.5 * J * tau * tau;
    s.position = J * tau * tau * tau / 6.0;
  } else if (tau <= ta_ - tj_) {  // constant acceleration A
    const double d = tau - tj_;
    const double v1 = 0.5 * A * tj_;  // velocity after the first jerk phase
    const double p1 = A * tj_ * tj_ / 6.0;
    s.jerk = 0.0;
    s.acceleration = A;
    s.velocity = v1 + A * d;
    s.position = p1 + v1 * d + 0.5 * A * d * d;
  } else {  // jerk -J into V, written backwards from the end of the ramp at Ta
    const double r = ta_ - tau;
    s.jerk = -J;
    s.acceleration = J * r;
    s.velocity = V - 0.5 * J * r * r;
    s.position = 0.5 * V * ta_ - V * r + J * r * r * r / 6.0;
  }
  return s;
}

ProfilePoint JerkLimitedProfile::at(double t) const noexcept {
  ProfilePoint s;
  if (!(t > 0.0)) return s;  // also NaN: hold the start
  if (t >= duration_) {
    s.position = sign_ * distance_;
    return s;
  }
  if (t <= ta_) {
    s = accelerating(t);
  } else if (t <= ta_ + tv_) {
    s.velocity = peak_v_;
    s.position = 0.5 * peak_v_ * ta_ + peak_v_ * (t - ta_);
  } else {
    // Braking mirrors accelerating: p(t) = h - p(T - t), so the end is exactly h.
    const ProfilePoint m = accelerating(duration_ - t);
    s.position = distance_ - m.position;
    s.velocity = m.velocity;
    s.acceleration = -m.acceleration;
    s.jerk = m.jerk;
  }
  s.position *= sign_;
  s.velocity *= sign_;
  s.acceleration *= sign_;
  s.jerk *= sign_;
  return s;
}

}  // namespace pkmd
