// SPDX-License-Identifier: Apache-2.0
#pragma once
// The excitation trajectory of identification (pkm-identify excite): a periodic, band-limited
// motion about the home pose whose drive-force regressor is as well conditioned as the
// motion limits allow, written as a trajectory file for `pkmctl run --file`.
//
// The series. Per pose coordinate i (x, y, z [m], alpha, beta, gamma [rad], offsets from
// home_pose) a finite Fourier series with a common fundamental f0 and no constant term:
//   s_i(t) = sum_{k=1..H} a_ik sin(2 pi k f0 t) + b_ik cos(2 pi k f0 t)
// times a smooth envelope e(t), the quintic smoothstep S(u) = 10u^3 - 15u^4 + 6u^5 rising
// from 0 to 1 over the first period and falling back over the last:
//   lambda(t) = home + e(t) s(t),  e = S(t / T0) on [0, T0], 1 between, S((T - t) / T0) at the end
// S, S', S'' vanish at u = 0 and S = 1, S' = S'' = 0 at u = 1, so the motion leaves and reaches
// home at rest in position, velocity and acceleration (a `run --file` motion starts at the
// pose the machine holds), and between the ramps it is exactly periodic with T0 = 1 / f0.
//
// The optimisation: the condition number of the stacked base regressor (base_columns of
// drive_regressor, columns scaled to unit norm) over instants of one steady period, minimised
// over the coefficient direction by a seeded random multistart and a (1+1)-ES; each candidate
// scaled to the largest amplitude the limits allow (with margin), so every candidate is
// feasible and the search never trades the conditioning against a limit.
//
// The check: the written file is parsed by TrajectoryFile::parse and checked by check_motion
// after the approach from home, with the limits pkmd's `run --file` uses (run_file_limits), and
// the condition number is recomputed on that playback. Off the RT path throughout; every loop
// bounded by the options.
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "pkmd/control/motion_check.hpp"
#include "pkmd/control/trajectory.hpp"
#include "pkmd/control/trajectory_file.hpp"
#include "pkmd/identification/base_parameters.hpp"
#include "pkmd/identification/parameters.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd::ident {

// Coefficients of the series [m for rows 0-2, rad for rows 3-5]: column k-1 is harmonic k.
struct FourierCoefficients {
  Eigen::Matrix<double, 6, Eigen::Dynamic> sin;  // a_ik
  Eigen::Matrix<double, 6, Eigen::Dynamic> cos;  // b_ik
  int harmonics() const { return static_cast<int>(sin.cols()); }
};

// The analytic excitation lambda(t) = home + e(t) s(t), a Trajectory like any other (sample()
// RT-safe, no allocation), so check_motion and the condition number read it as they read the
// file.
class Excitation final : public Trajectory {
 public:
  double duration() const override { return duration_; }
  void sample(double t, TrajectorySample& out) const noexcept override;
  // Pose [m, rad] and its time derivatives (per s, per s^2) at t [s]; rest outside [0, T].
  void pose_rates(double t, Pose& p, Vec6& v, Vec6& a) const noexcept;

  double fundamental_hz() const { return f0_; }  // f0 [Hz]
  double period() const { return 1.0 / f0_; }    // T0 [s]
  int periods() const { return periods_; }       // T / T0, whole
  const Pose& home() const { return home_; }
  const FourierCoefficients& coefficients() const { return c_; }
  // Empty (duration 0): make_excitation builds a real one.
  Excitation() = default;

 private:
  friend Expected<Excitation> make_excitation(const Model&, double, double, const FourierCoefficients&);
  Model model_;
  Pose home_ = Pose::Zero();
  FourierCoefficients c_;
  double f0_ = 0.0, duration_ = 0.0;
  int periods_ = 0;
};

// The excitation about model.machine.home_pose lasting `duration` [s]: f0 is the nominal
// fundamental [Hz] moved to the nearest value whose periods fill the duration exactly
// (T = n T0, n = round(duration f0)). Refused, with the reason: fewer than two periods (one to
// ramp up, one to ramp down), no harmonic or more than 20, non-finite coefficients.
// Does not check limits: check_excitation does.
Expected<Excitation> make_excitation(const Model& model, double duration, double fundamental_hz,
                                     const FourierCoefficients& c);

// The limits pkmd's `run --file` applies (src/daemon/motion_plan.cpp): motion_limits_for(model)
// and FileLimits{} with the motion's max_duration.
struct RunFileLimits {
  MotionLimits motion;
  FileLimits file;
};
RunFileLimits run_file_limits(const Model& model);

// Whether the analytic excitation passes what pkmd checks of a played file: every pose
// reachable (pose_refusal), the file's TCP rate limits and check_motion with `limits`, all at
// the check's sample period. The refusal names the limit, the time and the strut.
Status check_excitation(const Model& model, const Excitation& e, const RunFileLimits& limits);

// The trajectory file of e: rows every row_period [s] (the last row at T exactly), the first
// and last rows exactly home. `comment` lines (each prefixed "# ") head the file.
std::string excitation_csv(const Excitation& e, double row_period, const std::vector<std::string>& comment = {});

// What pkmd would do with the file text: TrajectoryFile::parse with limits.file, the approach
// from home then the file as one Sequence, check_motion with limits.motion. On success the
// check's figures, the parsed file and the largest difference between its playback and e
// (sampled every compare_period [s]) [m, rad].
struct FilePlayback {
  MotionFigures figures;                       // check_motion's, approach and file
  std::shared_ptr<const TrajectoryFile> file;  // as pkmd parsed it
  double max_position_error = 0.0;             // |lambda_file - lambda_e| over x, y, z [m]
  double max_angle_error = 0.0;                // max over alpha, beta, gamma [rad]
};
Expected<FilePlayback> check_excitation_file(const Model& model, std::string_view csv, const Excitation& e,
                                             const RunFileLimits& limits, double compare_period = 1e-3);

// The condition number of the base regressor stacked over `times` [s] of `traj`, each base
// column scaled to unit norm (so parameters of different units weigh alike): the ratio of the
// largest to the smallest singular value; +inf when rank deficient or a state is singular.
// coulomb_velocity [m/s] smooths the Coulomb columns as the controller's estimate does.
double regressor_condition(const Model& model, const ParameterLayout& layout, const BaseParameters& base,
                           const Trajectory& traj, const std::vector<double>& times, double coulomb_velocity);

// The instants of the condition number: `count` evenly spaced over one steady period of e
// (phases k / count of [T0, 2 T0)); for a two-period excitation (no steady period) over the
// whole motion, endpoints excluded.
std::vector<double> condition_instants(const Excitation& e, int count);

// Margins the search keeps inside the limits, so that its coarse sampling never decides
// acceptance (the final check does, at the full rate): rates and forces at most `rate_fraction`
// and `force_fraction` of their limits, strokes `stroke` [m] further inside, conditioning
// (sigma, rcond) `conditioning_factor` times the check's floor.
struct ExcitationMargins {
  double rate_fraction = 0.8;   // strut speed, strut acceleration, TCP and angular speed/acceleration
  double force_fraction = 0.8;  // of max_strut_force (60 % of peak): 48 % of the peak current
  double stroke = 0.005;        // [m], beyond MotionLimits::stroke_margin
  double conditioning_factor = 1.5;
};

struct ExcitationOptions {
  double duration = 60.0;       // [s]
  double fundamental_hz = 0.2;  // nominal f0 [Hz] (T0 = 5 s)
  int harmonics = 5;            // highest 5 f0 = 1 Hz, 60 times below the 60 Hz loop bandwidth
  double row_period = 0.005;    // [s] between file rows
  int instants = 250;           // stacked for the condition number (one steady period)
  int search_samples = 100;     // per period, for the limits during the search
  int starts = 24;              // random directions tried first
  int restarts = 4;             // (1+1)-ES descents, from the best `restarts` of the starts
  int iterations = 2000;        // (1+1)-ES steps after them, shared by the descents
  std::uint64_t seed = 1;
  double coulomb_velocity = 2e-4;  // [m/s] the controller's friction_velocity
  int base_states = 400;           // random states of find_base_parameters
  ExcitationMargins margins;
  // [s] wall-clock bound on the search, 0: none. Off by default: the iteration counts bound
  // the search (10-15 s for 2000 steps here), and a wall-clock bound would make the file depend
  // on how busy the machine is (the result says so when one was hit).
  double time_limit = 0.0;
};

struct ExcitationResult {
  Excitation excitation;
  std::string csv;                             // the file text, checked
  BaseParameters base;                         // of the layout, for the config's machine
  double condition_number = 0.0;               // on the parsed playback
  double series_condition_number = 0.0;        // on the analytic series (the playback within 1 %, checked)
  double initial_condition_number = 0.0;       // the search's start: best of the random directions
  double first_random_condition_number = 0.0;  // the first random direction alone (no search)
  FilePlayback playback;
  RunFileLimits limits;                                    // what the file was checked with
  double max_current = 0.0;                                // largest drive force / k_F along the file [A]
  double peak_current = 0.0;                               // the drives' current limit [A]
  double max_tcp_speed = 0.0, max_tcp_acceleration = 0.0;  // along the series [m/s, m/s^2]
  int evaluations = 0;                                     // candidates scaled and scored
  double seconds = 0.0;                                    // wall clock of the search and the check
  bool time_limited = false;                               // the search stopped at time_limit
};

// The whole design: base parameters, search, file, check. Refused with the reason (too short a
// duration, no feasible amplitude at home, a written file pkmd would refuse: a bug).
Expected<ExcitationResult> design_excitation(const Model& model, const ParameterLayout& layout,
                                             const ExcitationOptions& options = {});

}  // namespace pkmd::ident
