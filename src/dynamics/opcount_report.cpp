// SPDX-License-Identifier: Apache-2.0
#include "pkmd/dynamics/opcount_report.hpp"

#include "pkmd/dynamics/direct_mass_matrix.hpp"
#include "pkmd/dynamics/mass_matrix.hpp"

namespace pkmd {
namespace {

// Runs f and records what it cost as a stage.
template <class F>
void stage(OpReport& rep, const char* name, F&& f) {
  const OpCounts before = op_counts();
  f();
  rep.stages.push_back({name, op_counts() - before});
  rep.total += rep.stages.back().counts;
}

}  // namespace

OpReport chain_method_opcount(const Model& model, const Pose& pose) {
  OpReport rep;
  const PoseT<Counted> p = pose.cast<Counted>();
  IkData<Counted> ik;
  MassMatrixData<Counted> data;
  Mat6T<Counted> M;
  stage(rep, "inverse kinematics", [&] { inverse_kinematics(model, p, ik); });
  stage(rep, "6x strut mass matrix (eq. 5)", [&] { strut_mass_matrices(model, ik, data); });
  stage(rep, "6x transformation (eq. 7)", [&] { transform_strut_masses(ik, data); });
  stage(rep, "platform mass matrix (eq. 5)", [&] { platform_mass_matrix(model, ik.R, M); });
  stage(rep, "summation (eq. 7)", [&] { sum_mass_matrix(data, M); });
  return rep;
}

OpReport direct_method_opcount(const Model& model, const Pose& pose) {
  OpReport rep;
  const PoseT<Counted> p = pose.cast<Counted>();
  IkData<Counted> ik;
  Mat6T<Counted> M;
  stage(rep, "inverse kinematics", [&] { inverse_kinematics(model, p, ik); });
  stage(rep, "19 bodies, eq. (1)", [&] { direct_mass_matrix(model, ik, M); });
  return rep;
}

}  // namespace pkmd
