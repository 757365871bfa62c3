// SPDX-License-Identifier: Apache-2.0
#pragma once
// Playback of a trajectory file: CSV rows `t,x,y,z,a,b,c` (time [s], TCP position [m],
// pose angles alpha, beta, gamma [rad] as in model.md). `#` starts a comment (to the end of
// the line); blank lines are skipped; the first non-comment line may be the header
// `t,x,y,z,a,b,c`. Time is relative to the first row, which plays at t = 0.
//
// Interpolation: piecewise quintic Hermite per pose coordinate, C2 (position, velocity and
// acceleration continuous at every row). The rates at the rows are finite-difference
// estimates, exact for quadratics on an uneven time grid,
//   v_i = (h1 d0 + h0 d1) / (h0 + h1),  a_i = 2 (d1 - d0) / (h0 + h1),
//   h0 = t_i - t_{i-1}, h1 = t_{i+1} - t_i, d0, d1 the slopes of the two neighbouring chords;
// at the first and last rows v = a = 0: playback starts and ends at rest, so holding before
// and after it, and joining it to other segments, stays C2. Local: a row moves only the two
// segments around it (no global spline overshoot). Sampling is a binary search over the
// rows and a polynomial evaluation: no allocation.
//
// Validation, each refusal naming the file and line: column count, numbers (finite),
// strictly increasing time, at least two rows, every row reachable (IK stroke and cardan
// checks), and the interpolated motion within the speed and acceleration limits (sampled
// at check_period inside every segment; the message names the segment's two lines).
// Strut-space limits are check_motion's job (motion_check.hpp), as for every trajectory.
// A refusal quotes at most 40 bytes of the field or line it refuses, escaped (quoted_text.hpp),
// and names the file by at most 200 bytes of its name: its length never depends on the input's.
// Work and memory are bounded by the limits before anything is stored: fields are counted
// before a line is split, rows reserved for no more than the span and spacing allow, and a
// long line calls keep_alive every 256 KiB scanned.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "pkmd/control/motion_check.hpp"
#include "pkmd/control/trajectory.hpp"

namespace pkmd {

struct FileLimits {
  // Physical rates of the interpolated motion (not of the Euler angles). Defaults: the
  // benchmark's envelope with margin (1 m/s, 1 g path plus 6.7 m/s^2 centripetal).
  double max_linear_velocity = 1.5;        // |v_E| [m/s]
  double max_linear_acceleration = 20.0;   // |a_E| [m/s^2]
  double max_angular_velocity = 2.0;       // |omega_E| [rad/s]
  double max_angular_acceleration = 40.0;  // |alpha_E| [rad/s^2]
  double check_period = 0.25e-3;           // [s], sampling of the limit check (half a cycle)
  // [s] Largest time span from the first row: a motion's limit (MotionLimits::max_duration;
  // the daemon passes its own). Checked row by row while parsing, before any sampling, so
  // the work of the check is bounded by it and not by the file's last time stamp.
  double max_duration = MotionLimits{}.max_duration;
};

// Largest file load() reads [bytes]: 32 MiB is about 500,000 rows, over 4 min at 2 kHz.
inline constexpr std::size_t kMaxFileBytes = 32u * 1024u * 1024u;

class TrajectoryFile final : public Trajectory {
 public:
  // Parses and validates CSV text; `name` stands for the file in messages ("name:line: ...").
  static Expected<TrajectoryFile> parse(const Model& model, std::string_view text, const FileLimits& limits = {},
                                        const std::string& name = "<trajectory>", const KeepAlive& keep_alive = {});
  // Reads the file at `path`, then parse().
  static Expected<TrajectoryFile> load(const Model& model, const std::string& path, const FileLimits& limits = {},
                                       const KeepAlive& keep_alive = {});

  double duration() const override { return times_.empty() ? 0.0 : times_.back(); }
  void sample(double t, TrajectorySample& out) const noexcept override;

  std::size_t rows() const noexcept { return times_.size(); }
  double row_time(std::size_t i) const noexcept { return times_[i]; }  // [s], from the first row
  const Pose& row_pose(std::size_t i) const noexcept { return poses_[i]; }

 private:
  // One segment between rows i and i+1: lambda(tau) = sum_k c.col(k) tau^k, tau in [0, 1].
  struct Segment {
    Eigen::Matrix<double, 6, 6> c;  // column k: coefficient of tau^k [m, rad]
    double h;                       // t_{i+1} - t_i [s] (no initialiser: see parse())
  };
  TrajectoryFile() = default;
  void evaluate(std::size_t seg, double tau, Pose& p, Vec6& v, Vec6& a) const noexcept;

  Model model_;                // a copy, as for every trajectory
  std::vector<double> times_;  // [s], times_[0] = 0
  std::vector<Pose> poses_;    // the rows [m, rad]
  std::vector<Segment> segments_;
};

}  // namespace pkmd
