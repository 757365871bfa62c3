// SPDX-License-Identifier: Apache-2.0
#pragma once
// Estimation of the dynamic parameters from a recording (docs/identification.md, "Estimation"):
//
//   1. preparation: measured q low-pass filtered with zero phase (filter.hpp), q' and q'' by
//      central differences of it, the pose by forward kinematics, theta' = J_q^-1 q',
//      theta'' = J_q^-1 (q'' - J_q' theta'); the drive forces f = k_F i with i the commanded
//      current command_delay periods earlier (interpolated), filtered alike; the filter's edges
//      dropped, the equations of a drive slower than min_speed dropped (stick-slip is not in
//      the friction model), decimated to ~2.5 x the cut-off (the residuals then roughly white);
//   2. the base regressor Y_B stacked, ordinary least squares, then weighted least squares with
//      one weight 1/sigma_j^2 per drive from the OLS residuals; the covariance of the base
//      parameters and the condition number; refusals when the data cannot give an estimate;
//   3. the physically consistent parameters (Ceres): every body's pseudo-inertia positive
//      definite by construction, fitted to the WLS base parameters in their own metric.
// Off the RT path: allocates, throws Refusal (recording.hpp) with the reason.
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "pkmd/control/gains.hpp"
#include "pkmd/identification/base_parameters.hpp"
#include "pkmd/identification/parameters.hpp"
#include "pkmd/identification/recording.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd::ident {

struct EstimateOptions {
  ParameterOptions parameters;
  // Data preparation.
  double cutoff_hz = 30.0;  // zero-phase low-pass of q and f [Hz]; the excitation ends at ~10 Hz
  // Kept samples per second / cut-off [-]: 54 Hz at 30 Hz. The filtered noise (power |H|^4)
  // is correlated 0.32 from one kept sample to the next at 2.5 x (the covariance would come out
  // 1.38 x too small), 0.10 at 2 x, 0.003 at 1.8 x: white enough for the covariance to hold.
  double decimation_ratio = 1.8;
  double min_speed = 5e-3;          // a drive's equation is used when |q'_j| >= this [m/s]
  double saturation_level = 0.999;  // |i_j| >= this x current_limit counts as saturated [-]
  // Refusals.
  double min_motion_time = 10.0;      // [s] of samples with some |q'_j| >= min_speed, at least
  double max_condition = 1.0e3;       // of the column-scaled weighted base regressor, at most
  double max_saturated_share = 0.05;  // of the used samples with any drive saturated, at most
  // The consistent solution: prior sqrt(eps) (p_i - p_config,i) / scale_i per parameter;
  // eps for the parameters the data determines (it only regularises), held_eps for the
  // parameters held at the config's values (those that move no force or are only seen
  // lumped with others: the data cannot tell them apart, the config's value stands).
  double prior_eps = 1e-8;
  double held_eps = 1.0;
  int max_iterations = 1000;  // Ceres' bound
  int base_states = 400;      // find_base_parameters' random states
  std::uint64_t base_seed = 1;
};

// What the estimate needs from the configuration.
struct EstimationSetup {
  Model model;                     // the config's machine (geometry, drives' k_F and current limit)
  DriveFriction friction;          // the controller's friction estimate (the prior's friction)
  double rate_hz = 2000;           // control.rate_hz [Hz]
  double command_delay = 1.5;      // controller.command_delay [periods]: sample to the middle of its current's action
  double coulomb_velocity = 2e-4;  // controller.friction_estimate.ramp_velocity [m/s]
  std::string config_name;         // for the metadata
};

// The controller's friction estimate per drive (controller.friction_estimate).
DriveFriction friction_estimate_of(const ControllerGains& gains);

// The setup of a configuration: its machine, its controller's friction estimate and Coulomb ramp,
// control.rate_hz [Hz] and command_delay [periods]; `config_name` for the metadata.
EstimationSetup estimation_setup(const Machine& machine, const ControllerGains& gains, double rate_hz,
                                 double command_delay, const std::string& config_name = "");

// One prepared sample (after filtering, at a kept instant).
struct PreparedSample {
  std::size_t row = 0;                // row of the recording
  double t = 0;                       // [s]
  Pose pose = Pose::Zero();           // FK of the filtered q [m, rad]
  Twist twist = Twist::Zero();        // theta' = [v_E; omega_E] [m/s, rad/s], base frame
  Vec6 acceleration = Vec6::Zero();   // theta'' = [a_E; alpha_E] [m/s^2, rad/s^2], base frame
  StrutVec q_dot = StrutVec::Zero();  // filtered q' [m/s]
  StrutVec force = StrutVec::Zero();  // filtered k_F i(t - delay) [N]
  // The Coulomb column of drive j, sign(q'_j) ramped below coulomb_velocity (regressor.hpp),
  // computed at the full rate and filtered as the force is: the filter smears the force's
  // step at a velocity reversal over ~50 ms, and the regressor's column must be smeared alike
  // (its other columns are smooth within the pass band, the filter leaves them as they are).
  StrutVec coulomb = StrutVec::Zero();  // [-]
  std::uint8_t use = 0;                 // bit j: drive j's equation used (fast enough, not saturated)
};

struct PreparedData {
  std::vector<PreparedSample> samples;
  RowRange rows;                   // the usable rows of the recording
  int step = 1;                    // decimation [samples]
  int edge = 0;                    // samples dropped at each end [samples]
  double motion_time = 0;          // [s] some drive faster than min_speed (full rate)
  double saturated_share = 0;      // of the full-rate samples in the range [-]
  int interpolated = 0;            // drive positions not fresh, interpolated [samples x drives]
  int equations = 0;               // drive equations used
  std::vector<std::string> notes;  // what was dropped and why
};

enum class PrepareFor { estimation, validation };
// Validation keeps every drive's equation (slow ones too, the friction model's error is part of
// what it measures) and its own step (~10 samples per cut-off period); saturated ones are
// dropped in both. Throws Refusal.
PreparedData prepare(const Recording& rec, const EstimationSetup& setup, const EstimateOptions& options,
                     PrepareFor purpose = PrepareFor::estimation);

// The physical values of p (what identified.yaml holds), index order of physical_names().
// platform: mass, com (3), inertia about the COM (Ixx Iyy Izz), products (Ixy Ixz Iyz);
// ring: mass, inertia (3); stator: mass, com_from_base_joint, inertia (3); slider likewise;
// drive j: coulomb, viscous (and offset). Strut bodies of strut 0 (shared layouts).
struct PhysicalInfo {
  std::string name;  // "platform.com[0]", "drive[2].coulomb"
  std::string unit;
};
std::vector<PhysicalInfo> physical_names(const ParameterLayout& layout);
Eigen::VectorXd physical_values(const ParameterLayout& layout, const Eigen::VectorXd& p);

// Whether p is physically consistent (every body's pseudo-inertia positive definite, COMs of
// the strut bodies within [0, stroke_max], friction >= 0); why not in *why.
bool physically_consistent(const ParameterLayout& layout, const Eigen::VectorXd& p, double stroke_max,
                           std::string* why = nullptr);

struct Estimate {
  ParameterLayout layout;
  BaseParameters base;
  int samples = 0, equations = 0;
  double motion_time = 0;              // [s]
  Eigen::VectorXd base_ols, base_wls;  // b
  Eigen::VectorXd base_std;            // std of base_wls
  Eigen::MatrixXd base_covariance;     // b x b
  Eigen::MatrixXd information_sqrt;    // R_b: R_b^T R_b = base_covariance^-1 (upper triangular)
  StrutVec sigma = StrutVec::Zero();   // per-drive OLS residual std [N]
  double weighted_variance = 0;        // of the weighted residuals [-] (about 1)
  double condition_number = 0;
  StrutVec rms_wls = StrutVec::Zero(), rms_consistent = StrutVec::Zero();  // force residual per drive [N]
  // The parameters.
  Eigen::VectorXd p_config;         // the config's (the prior and the start)
  std::vector<bool> held;           // held at the config's value (moves nothing / lumped)
  Eigen::VectorXd p_unconstrained;  // WLS: free parameters from base_wls with the held at the config's
  bool unconstrained_consistent = true;
  std::string unconstrained_why;
  Eigen::VectorXd p;               // the physically consistent solution
  Eigen::MatrixXd p_covariance;    // its covariance, propagated from base_covariance
  int iterations = 0;              // Ceres'
  std::string solver_report;       // Ceres' brief report
  std::vector<std::string> notes;  // from the preparation and the solution
  double cutoff_hz = 0;
};

// The whole estimate. Throws Refusal.
Estimate estimate(const Recording& rec, const EstimationSetup& setup, const EstimateOptions& options = {});

// The steps of estimate() on their own (tests, the benchmark).
struct WlsResult {
  Eigen::VectorXd ols, wls, std;
  Eigen::MatrixXd covariance, information_sqrt;
  StrutVec sigma = StrutVec::Zero();
  double weighted_variance = 0, condition_number = 0;
  int equations = 0;
};
// Y_B stacked: the rows of the used equations, f their forces, drive[r] the drive of row r.
void stack_base_regressor(const PreparedData& data, const EstimationSetup& setup, const ParameterLayout& layout,
                          const BaseParameters& base, Eigen::MatrixXd& Y, Eigen::VectorXd& f, std::vector<int>& drive);
WlsResult weighted_least_squares(const Eigen::MatrixXd& Y, const Eigen::VectorXd& f, const std::vector<int>& drive);

// The parameters held at the config's values: going through p's order, a parameter is free
// when its column of K adds to the rank of the free ones so far (so the platform, first in p,
// takes up what the data sees, and a strut body lumped with it is held); b are free.
std::vector<bool> held_parameters(const BaseParameters& base, const ParameterLayout& layout,
                                  const Eigen::VectorXd& scale);
// The typical size of each parameter for the prior and the rank decisions: |p_config,i|, at
// least 0.1 kg, 0.01 kg m, 1e-3 kg m^2, 1 N, 1 N s/m.
Eigen::VectorXd parameter_scale(const ParameterLayout& layout, const Eigen::VectorXd& p_config);

struct ConsistentResult {
  Eigen::VectorXd p;
  Eigen::MatrixXd covariance;  // of p, propagated from the base covariance
  int iterations = 0;
  double data_cost = 0;  // |R_b (K p - p_base)|^2 / 2 at the solution
  std::string report;
  bool converged = false;
};
ConsistentResult consistent_solution(const ParameterLayout& layout, const BaseParameters& base,
                                     const Eigen::VectorXd& base_hat, const Eigen::MatrixXd& information_sqrt,
                                     const Eigen::VectorXd& p_config, const std::vector<bool>& held,
                                     const Machine& machine, const EstimateOptions& options,
                                     const Eigen::VectorXd& start = {});  // empty: p_config

// Predicted drive forces Y(sample) p for each prepared sample [N].
std::vector<StrutVec> predict_forces(const PreparedData& data, const EstimationSetup& setup,
                                     const ParameterLayout& layout, const Eigen::VectorXd& p);

// --- synthetic recordings (tests, the benchmark): the forces of known parameters along a
// known smooth motion, without the closed loop --------------------------------------------
struct SyntheticOptions {
  double duration = 30.0;   // [s]
  double rate_hz = 2000.0;  // [Hz]
  std::uint64_t seed = 1;
  int sines = 6;                  // per pose coordinate
  double f_min = 0.2, f_max = 4;  // band of the sines [Hz]
  // Largest excursion of each pose coordinate from home [m, rad]: the sum of the sines'
  // amplitudes (each a random share of it).
  Vec6 amplitude = Vec6::Constant(0.15);
  Vec6 active = Vec6::Ones();      // 0 freezes a coordinate at home (a non-exciting motion)
  double command_delay = 1.5;      // [periods]: current i_k = f(t_k + delay T) / k_F
  double current_noise = 0.0;      // white noise on i, std as a share of the peak |i| [-]
  bool quantise = true;            // q rounded to the encoder resolution
  double coulomb_velocity = 2e-4;  // [m/s]
};
// Throws std::runtime_error when the motion leaves the workspace.
Recording synthetic_recording(const Model& truth, const ParameterLayout& layout, const Eigen::VectorXd& p_true,
                              const SyntheticOptions& options);

}  // namespace pkmd::ident

namespace pkmd::ident {

// d physical_values / d p at p (central differences, steps 1e-6 x scale) [physical x n].
Eigen::MatrixXd physical_jacobian(const ParameterLayout& layout, const Eigen::VectorXd& p,
                                  const Eigen::VectorXd& scale);

}  // namespace pkmd::ident
