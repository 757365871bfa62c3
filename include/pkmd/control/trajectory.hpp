// SPDX-License-Identifier: Apache-2.0
#pragma once
// Trajectories: the desired motion the RT controller reads once per cycle.
//
// A trajectory is built and validated off the RT thread (it may allocate there and
// returns errors as values), then sampled in the RT thread: sample() never allocates,
// locks or throws. Every sample carries the pose-space motion (lambda_d, theta_dot_d,
// theta_ddot_d) and the matching strut-space motion (q_d, q_dot_d, q_ddot_d), so the
// controller needs no differentiation of its own.
//
// This header also holds what every trajectory shares: the pose-rate -> twist
// conversion, the strut-space formulas, the result types of the factories, and the
// Sequence that chains segments.
#include <array>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "pkmd/common/types.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd {

// What the controller reads each cycle. Fixed-size: copying it never allocates.
struct TrajectorySample {
  Pose pose = Pose::Zero();            // lambda_d = [x, y, z, alpha, beta, gamma] [m, rad]
  Twist twist = Twist::Zero();         // theta_dot_d = [v_E; omega_E] [m/s, rad/s], base frame
  Vec6 accel = Vec6::Zero();           // theta_ddot_d = [a_E; alpha_E] [m/s^2, rad/s^2], base frame
  StrutVec q = StrutVec::Zero();       // strut lengths from IK [m]
  StrutVec q_dot = StrutVec::Zero();   // J_q theta_dot [m/s]
  StrutVec q_ddot = StrutVec::Zero();  // d/dt (J_q theta_dot) [m/s^2]
};

// The interface of every desired motion. Times are relative to the trajectory's own start.
class Trajectory {
 public:
  virtual ~Trajectory();
  // Length of the motion [s]; finite and >= 0.
  virtual double duration() const = 0;
  // The desired motion at time t [s]. t < 0 holds the start, t > duration() holds the
  // final pose at rest. RT-safe: no allocation, no exception, bounded time.
  virtual void sample(double t, TrajectorySample& out) const noexcept = 0;

 protected:
  Trajectory() = default;
  Trajectory(const Trajectory&) = default;
  Trajectory& operator=(const Trajectory&) = default;
  Trajectory(Trajectory&&) = default;
  Trajectory& operator=(Trajectory&&) = default;
};

// --- shared formulas (RT-safe) --------------------------------------------------------

// Fills out.q, q_dot, q_ddot from out.pose, out.twist, out.accel (model.md):
//   q_j = |r_j|,  q_dot_j = u_j . r_j',  q_ddot_j = u_j . r_j'' + |P_j r_j'|^2 / q_j
// with r_j' = v_E + omega_E x b_j, r_j'' = a_E + alpha_E x b_j + omega_E x (omega_E x b_j),
// P_j = I - u_j u_j^T. (Differentiating q = u . r twice: q'' = u . r'' + u' . r', and
// u' = P r' / q.)
void compute_strut_motion(const Model& model, TrajectorySample& out) noexcept;

// Fills the whole sample from the pose lambda and its time derivatives lambda', lambda''
// ([m, rad], per s, per s^2): v_E = r_E', omega_E = E lambda_o', a_E = r_E'',
// alpha_E = E lambda_o'' + E' lambda_o' (E of kinematics/rotation.hpp), then the struts.
void set_from_pose_rates(const Model& model, const Pose& pose, const Vec6& pose_rate, const Vec6& pose_accel,
                         TrajectorySample& out) noexcept;

// A sample at rest at `pose`: zero rates, q from IK.
void set_at_rest(const Model& model, const Pose& pose, TrajectorySample& out) noexcept;

// --- results of off-RT operations -------------------------------------------------------

// A value or the reason it could not be made: the subset of C++23 std::expected<T,
// std::string> that the factories need (the project is C++20).
template <class T>
class Expected {
 public:
  Expected(T value) : value_(std::move(value)) {}  // NOLINT: implicit, like std::expected
  static Expected failure(std::string message) {
    Expected e;
    e.error_ = message.empty() ? std::string("unspecified error") : std::move(message);
    return e;
  }

  bool has_value() const noexcept { return value_.has_value(); }
  explicit operator bool() const noexcept { return has_value(); }
  // Throws std::bad_optional_access when empty (never used in the cycle).
  T& value() & { return value_.value(); }
  const T& value() const& { return value_.value(); }
  T&& value() && { return std::move(value_).value(); }
  T& operator*() & { return *value_; }
  const T& operator*() const& { return *value_; }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }
  // The reason; empty when has_value().
  const std::string& error() const noexcept { return error_; }

 private:
  Expected() = default;
  std::optional<T> value_;
  std::string error_;
};

// Ok, or the reason an operation was refused.
class Status {
 public:
  static Status success() { return Status(); }
  static Status failure(std::string message) {
    Status s;
    s.error_ = message.empty() ? std::string("unspecified error") : std::move(message);
    return s;
  }
  bool ok() const noexcept { return error_.empty(); }
  explicit operator bool() const noexcept { return ok(); }
  const std::string& error() const noexcept { return error_; }

 private:
  std::string error_;
};

// --- chaining ---------------------------------------------------------------------------

// Segments played one after the other (e.g. approach + benchmark circle). Fixed capacity,
// so sampling is a scan over at most kMaxSegments start times: no allocation.
// append() refuses a segment that does not start where the sequence ends, in pose, twist
// and acceleration, so q_d, q_dot_d and q_ddot_d stay continuous across every join.
// Owns its segments; destroy or replace a Sequence off the RT thread.
class Sequence final : public Trajectory {
 public:
  static constexpr int kMaxSegments = 8;
  // Largest mismatch accepted at a join: pose [m, rad], twist [m/s, rad/s], accel
  // [m/s^2, rad/s^2]. Round-off level, far below one encoder count (1 um).
  static constexpr double kJoinPoseTolerance = 1e-9;
  static constexpr double kJoinTwistTolerance = 1e-9;
  static constexpr double kJoinAccelTolerance = 1e-6;

  Sequence() = default;

  // Off the RT thread. Refuses (and leaves the sequence unchanged) when full, when the
  // segment is null or has a bad duration, or when it does not join continuously.
  Status append(std::unique_ptr<const Trajectory> segment);

  int size() const noexcept { return count_; }
  // Start time of segment i within the sequence [s].
  double segment_start(int i) const noexcept { return start_[static_cast<std::size_t>(i)]; }
  const Trajectory& segment(int i) const noexcept { return *segments_[static_cast<std::size_t>(i)]; }

  double duration() const override { return total_; }
  // An empty sequence leaves `out` unchanged.
  void sample(double t, TrajectorySample& out) const noexcept override;

 private:
  std::array<std::unique_ptr<const Trajectory>, kMaxSegments> segments_{};
  std::array<double, kMaxSegments> start_{};  // [s]
  int count_ = 0;
  double total_ = 0.0;  // [s]
};

}  // namespace pkmd
