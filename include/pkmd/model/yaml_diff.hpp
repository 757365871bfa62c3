// SPDX-License-Identifier: Apache-2.0
#pragma once
// Which keys differ between two configuration documents: what a reload must name when it
// applies only part of a file (the daemon reloads gains; a changed stroke limit or bus
// needs a restart, and saying "reloaded" without naming it would mislead). Off the RT path.
#include <yaml-cpp/yaml.h>

#include <string>
#include <vector>

namespace pkmd::yaml {

// Dotted key paths (as in ConfigError: "controller.limits.following_error",
// "machine.geometry.base_joints") whose value differs between `before` and `after`, or that
// one of them lacks, in `after`'s key order, then keys only `before` has. A sequence that
// differs anywhere is named as a whole. Scalars are compared as the reader reads them
// (yaml_reader.hpp's number_value, boolean_value): by value where both are numbers (2000 and
// 2000.0, 0x181 and 385 are equal) or both booleans, as text otherwise.
std::vector<std::string> changed_keys(const YAML::Node& before, const YAML::Node& after);

}  // namespace pkmd::yaml
