// SPDX-License-Identifier: Apache-2.0
#pragma once
// Operation counts of pose -> M, per stage as in the paper's Table 1, obtained by running the
// very same templated code on the counting scalar (dynamics/opcount.hpp).
#include <string>
#include <vector>

#include "pkmd/dynamics/opcount.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd {

struct OpStage {
  std::string name;
  OpCounts counts;
};

struct OpReport {
  std::vector<OpStage> stages;
  OpCounts total;
};

// Chain-decomposition method: inverse kinematics, 6x strut mass matrices, 6x
// transformations, platform mass matrix, summation.
OpReport chain_method_opcount(const Model& model, const Pose& pose);

// The direct method (eq. 1 over all 19 bodies), as one stage after the same IK.
OpReport direct_method_opcount(const Model& model, const Pose& pose);

}  // namespace pkmd
