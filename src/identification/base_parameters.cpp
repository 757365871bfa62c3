// SPDX-License-Identifier: Apache-2.0
#include "pkmd/identification/base_parameters.hpp"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>

#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/identification/regressor.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"

namespace pkmd::ident {
namespace {

// Relative threshold on |R_ii| / |R_00| of the pivoted QR of the column-scaled regressor, and
// on the residual of a unit column against the columns kept before it. Exact dependencies
// (the lumps) leave ~1e-15; the weakest genuine direction stays at ~5e-2 (default machine,
// shared and per-strut layouts; base_parameters_test), so 1e-8 has a wide margin either side.
constexpr double kRankTolerance = 1e-8;
// A column whose norm is below this times the largest column's is zero (structurally zero
// columns are exactly 0; round-off in a "moves nothing" one stays ~1e-16).
constexpr double kZeroColumnTolerance = 1e-10;
// Coefficients of K below this, relative to the largest of their row, are round-off.
constexpr double kCoefficientTolerance = 1e-9;

// Uniform in [lo, hi) from 53 random bits (std::uniform_real_distribution is implementation-defined).
double uniform(std::mt19937_64& gen, double lo, double hi) {
  const double u = static_cast<double>(gen() >> 11) * (1.0 / 9007199254740992.0);
  return lo + (hi - lo) * u;
}

std::string coefficient_text(double c) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", c);
  return buf;
}

// "stator[3].m" -> "stator.m": the reasons do not depend on the strut.
std::string generic_name(const std::string& name) {
  const auto open = name.find('[');
  if (open == std::string::npos || name.rfind("drive", 0) == 0) return name;
  const auto close = name.find(']', open);
  return name.substr(0, open) + name.substr(close + 1);
}

}  // namespace

std::vector<RegressorState> random_states(const Model& model, int count, std::uint64_t seed) {
  std::mt19937_64 gen(seed);
  std::vector<RegressorState> out;
  out.reserve(static_cast<std::size_t>(std::max(count, 0)));
  IkData<double> ik;
  ActuatorSpace as;
  const Pose home = model.machine.home_pose;
  const double half[6] = {0.10, 0.10, 0.07, 0.15, 0.15, 0.15};
  int attempts = 0;
  while (static_cast<int>(out.size()) < count) {
    if (++attempts > 1000 * (count + 10)) throw std::runtime_error("random_states: no workspace around home_pose");
    RegressorState s;
    for (int i = 0; i < 6; ++i) s.pose(i) = home(i) + uniform(gen, -half[i], half[i]);
    if (inverse_kinematics_checked(model, s.pose, ik) != KinStatus::ok) continue;
    const Mat6 Jq = actuator_jacobian(ik);
    if (as.compute(Jq, model.machine.min_jacobian_rcond) != KinStatus::ok) continue;
    for (int i = 0; i < 6; ++i) s.twist(i) = uniform(gen, -1.0, 1.0);
    for (int i = 0; i < 6; ++i) s.acc(i) = uniform(gen, -10.0, 10.0);
    s.q_dot = Jq * s.twist;
    out.push_back(s);
  }
  return out;
}

Eigen::MatrixXd stacked_regressor(const Model& model, const ParameterLayout& layout,
                                  const std::vector<RegressorState>& states, double coulomb_velocity) {
  Eigen::MatrixXd W(6 * static_cast<Eigen::Index>(states.size()), layout.size());
  Regressor Y(6, layout.size());
  IkData<double> ik;
  for (std::size_t i = 0; i < states.size(); ++i) {
    const RegressorState& s = states[i];
    inverse_kinematics(model, s.pose, ik);
    if (!drive_regressor(model, layout, ik, s.twist, s.acc, s.q_dot, coulomb_velocity, Y))
      throw std::runtime_error("stacked_regressor: J_q singular at state " + std::to_string(i));
    W.middleRows<6>(6 * static_cast<Eigen::Index>(i)) = Y;
  }
  return W;
}

BaseParameters find_base_parameters(const Model& model, const ParameterLayout& layout, int states, std::uint64_t seed) {
  const Eigen::MatrixXd W = stacked_regressor(model, layout, random_states(model, states, seed));
  const int n = layout.size();
  BaseParameters out;
  out.tolerance = kRankTolerance;

  // Scale the columns to unit norm: the parameters' units (kg, kg m^2, N s/m) differ by orders
  // of magnitude and would otherwise decide the rank.
  const Eigen::VectorXd norms = W.colwise().norm().transpose();
  const double largest = norms.maxCoeff();
  std::vector<int> nonzero;
  for (int i = 0; i < n; ++i) {
    if (norms(i) <= kZeroColumnTolerance * largest)
      out.zero_columns.push_back(i);
    else
      nonzero.push_back(i);
  }
  const auto nz = static_cast<Eigen::Index>(nonzero.size());
  Eigen::MatrixXd Ws(W.rows(), nz);
  for (Eigen::Index c = 0; c < nz; ++c) Ws.col(c) = W.col(nonzero[c]) / norms(nonzero[c]);

  // The rank: pivoted QR, |R_ii| against the largest pivot.
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(Ws);
  qr.setThreshold(kRankTolerance);
  out.rank = static_cast<int>(qr.rank());

  // The independent columns in p's order: Gram-Schmidt (twice, for orthogonality) against the
  // columns kept so far; a column whose residual is below the tolerance is a combination of
  // earlier ones. The pivoted QR's choice would be as valid but would name the combinations
  // after whichever column happened to be largest.
  Eigen::MatrixXd basis(W.rows(), nz);
  int kept = 0;
  std::vector<int> dependent;
  for (Eigen::Index c = 0; c < nz; ++c) {
    Eigen::VectorXd r = Ws.col(c);
    for (int pass = 0; pass < 2; ++pass) {
      if (kept > 0) r -= basis.leftCols(kept) * (basis.leftCols(kept).transpose() * r);
    }
    const double res = r.norm();
    if (res > kRankTolerance) {
      basis.col(kept++) = r / res;
      out.independent.push_back(nonzero[c]);
    } else {
      dependent.push_back(static_cast<int>(c));
    }
  }
  if (kept != out.rank) {
    // The two tests disagree only for a column at the threshold: take the pivoted QR's columns
    // (in p's order), whose conditioning it guarantees.
    out.independent.clear();
    dependent.clear();
    std::vector<bool> is_independent(static_cast<std::size_t>(nz), false);
    for (int k = 0; k < out.rank; ++k)
      is_independent[static_cast<std::size_t>(qr.colsPermutation().indices()(k))] = true;
    for (Eigen::Index c = 0; c < nz; ++c) {
      if (is_independent[static_cast<std::size_t>(c)])
        out.independent.push_back(nonzero[c]);
      else
        dependent.push_back(static_cast<int>(c));
    }
  }
  const int b = out.rank;

  // beta: W_D = W_B beta, solved on the scaled columns and unscaled: W_D = W_B (D_B^-1 beta_s D_D).
  Eigen::MatrixXd WB(W.rows(), b);
  std::vector<Eigen::Index> independent_scaled;
  for (int k = 0; k < b; ++k) {
    const auto it = std::find(nonzero.begin(), nonzero.end(), out.independent[static_cast<std::size_t>(k)]);
    const Eigen::Index c = it - nonzero.begin();
    WB.col(k) = Ws.col(c);
  }
  Eigen::MatrixXd WD(W.rows(), static_cast<Eigen::Index>(dependent.size()));
  for (std::size_t d = 0; d < dependent.size(); ++d) WD.col(static_cast<Eigen::Index>(d)) = Ws.col(dependent[d]);
  const Eigen::MatrixXd beta_s = Eigen::ColPivHouseholderQR<Eigen::MatrixXd>(WB).solve(WD);

  out.K = Eigen::MatrixXd::Zero(b, n);
  for (int k = 0; k < b; ++k) out.K(k, out.independent[static_cast<std::size_t>(k)]) = 1.0;
  for (std::size_t d = 0; d < dependent.size(); ++d) {
    const int col = nonzero[static_cast<std::size_t>(dependent[d])];
    out.lumped_columns.push_back(col);
    for (int k = 0; k < b; ++k) {
      const int ind = out.independent[static_cast<std::size_t>(k)];
      out.K(k, col) = beta_s(k, static_cast<Eigen::Index>(d)) * norms(col) / norms(ind);
    }
  }
  // Round-off out of K, so that a lump reads as what it is.
  for (int k = 0; k < b; ++k) {
    const double row_max = out.K.row(k).cwiseAbs().maxCoeff();
    for (int c = 0; c < n; ++c)
      if (std::abs(out.K(k, c)) < kCoefficientTolerance * row_max) out.K(k, c) = 0.0;
  }
  std::sort(out.lumped_columns.begin(), out.lumped_columns.end());

  // Names: the independent parameter first, then what lumps into it in p's order.
  for (int k = 0; k < b; ++k) {
    const int ind = out.independent[static_cast<std::size_t>(k)];
    std::string name = layout.info(ind).name;
    for (int c = 0; c < n; ++c) {
      const double coef = out.K(k, c);
      if (c == ind || coef == 0.0) continue;
      const std::string mag = coefficient_text(std::abs(coef));
      name += coef < 0 ? " - " : " + ";
      if (mag != "1") name += mag + " ";
      name += layout.info(c).name;
    }
    out.names.push_back(name);
  }
  return out;
}

Eigen::MatrixXd base_columns(const BaseParameters& base, const Eigen::MatrixXd& Y) {
  Eigen::MatrixXd YB(Y.rows(), base.rank);
  for (int k = 0; k < base.rank; ++k) YB.col(k) = Y.col(base.independent[static_cast<std::size_t>(k)]);
  return YB;
}

std::string unidentifiable_reason(const BaseParameters& base, const ParameterLayout& layout, int i) {
  const std::string name = generic_name(layout.info(i).name);
  if (std::find(base.zero_columns.begin(), base.zero_columns.end(), i) != base.zero_columns.end()) {
    if (name == "ring.m") return "moves nothing: the ring's centre of gravity is the base joint a_j, fixed in the base";
    if (name == "ring.Iss" || name == "ring.Ikk")
      return "moves nothing: the ring turns about n only, a principal axis, so only ring.Inn acts";
    if (name == "stator.m")
      return "moves nothing on its own: the stator turns about the fixed a_j, so its mass acts only through "
             "stator.ml (gravity) and its inertias about a_j";
    return "moves nothing: its column of the regressor is zero in every state";
  }
  std::string in;
  for (int k = 0; k < base.rank; ++k) {
    if (base.K(k, i) == 0.0) continue;
    if (!in.empty()) in += "; ";
    in += base.names[static_cast<std::size_t>(k)];
  }
  const bool lumped = std::find(base.lumped_columns.begin(), base.lumped_columns.end(), i) != base.lumped_columns.end();
  if (lumped) return "only in combination with others: in " + in;
  // An independent column: alone unless something lumps into it.
  for (int k = 0; k < base.rank; ++k) {
    if (base.independent[static_cast<std::size_t>(k)] != i) continue;
    if ((base.K.row(k).array() != 0.0).count() > 1) return "only in combination with others: in " + in;
  }
  return "";
}

}  // namespace pkmd::ident
