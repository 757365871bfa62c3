// SPDX-License-Identifier: Apache-2.0
#pragma once
// The base parameters (Khalil and Dombre): the combinations of p that the drive forces
// determine. Found numerically for the configured geometry: Y stacked over many random states,
// QR with column pivoting gives the rank b and b independent columns; every other column is a
// fixed combination of those, Y_D = Y_B beta, so Y p = Y_B (p_B + beta p_D) and the base
// parameters are p_base = K p with K = [I beta] (in p's order). Columns that are zero for every
// motion (ring mass, ...) are reported as unidentifiable with the reason.
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "pkmd/common/types.hpp"
#include "pkmd/identification/parameters.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd::ident {

struct BaseParameters {
  int rank = 0;                     // b
  std::vector<int> independent;     // b columns of p kept, in the order of p_base
  Eigen::MatrixXd K;                // b x layout.size(): p_base = K p
  std::vector<std::string> names;   // "platform.m + 6 slider.m", one per base parameter
  std::vector<int> zero_columns;    // parameters that move nothing
  std::vector<int> lumped_columns;  // parameters only seen inside combinations
  double tolerance = 0;             // relative singular-value threshold used
};

// One state of the machine for the regressor: pose, theta', theta'' (base frame) and the
// drive speeds q' = J_q theta' [m/s].
struct RegressorState {
  Pose pose = Pose::Zero();           // [m, rad]
  Twist twist = Twist::Zero();        // [m/s, rad/s]
  Vec6 acc = Vec6::Zero();            // [m/s^2, rad/s^2]
  StrutVec q_dot = StrutVec::Zero();  // [m/s]
};

// Width of the Coulomb ramp the base-parameter analysis uses [m/s]: far below the states'
// drive speeds (~1 m/s), so its column is sign(q') on nearly every row.
inline constexpr double kBaseCoulombVelocity = 0.01;

// Seeded random states (std::mt19937_64 with an own mapping to doubles, so the same on
// every platform): poses within +-0.1 m (x, y), +-0.07 m (z) and +-0.15 rad of home_pose,
// inside the workspace with J_q well conditioned; twist components within +-1 m/s and
// +-1 rad/s, accelerations within +-10 m/s^2 and +-10 rad/s^2.
std::vector<RegressorState> random_states(const Model& model, int count, std::uint64_t seed);

// The drive regressors of the states stacked: (6 count) x layout.size().
Eigen::MatrixXd stacked_regressor(const Model& model, const ParameterLayout& layout,
                                  const std::vector<RegressorState>& states,
                                  double coulomb_velocity = kBaseCoulombVelocity);

// Random states within the machine's workspace (seeded): poses around home, twists,
// accelerations and drive speeds of the benchmark's size (random_states()). The independent
// columns are chosen in p's order (a column is kept when it is not a combination of those
// kept before it), so the platform's parameters absorb the struts' where they lump.
BaseParameters find_base_parameters(const Model& model, const ParameterLayout& layout, int states = 400,
                                    std::uint64_t seed = 1);

// Y_B = the independent columns of Y (6 x b).
Eigen::MatrixXd base_columns(const BaseParameters& base, const Eigen::MatrixXd& Y);

// Why parameter i of p cannot be identified on its own ("" when it can: an independent column
// no other parameter lumps into): a zero column says what keeps it still, a lumped one names
// the base parameters it is seen in.
std::string unidentifiable_reason(const BaseParameters& base, const ParameterLayout& layout, int i);

}  // namespace pkmd::ident
