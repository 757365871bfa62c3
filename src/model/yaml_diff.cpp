// SPDX-License-Identifier: Apache-2.0
#include "pkmd/model/yaml_diff.hpp"

#include "pkmd/model/yaml_reader.hpp"

namespace pkmd::yaml {

namespace {

bool same(const YAML::Node& a, const YAML::Node& b) {
  if (a.Type() != b.Type()) return false;
  switch (a.Type()) {
    case YAML::NodeType::Scalar: {
      // By value where the reader would read a number or a boolean: 0x181 is 385.
      if (const auto x = number_value(a), y = number_value(b); x && y) return *x == *y;
      if (const auto x = boolean_value(a), y = boolean_value(b); x && y) return *x == *y;
      return a.Scalar() == b.Scalar();  // text (quoted or not, as MapReader::string reads it)
    }
    case YAML::NodeType::Sequence:
      if (a.size() != b.size()) return false;
      for (std::size_t i = 0; i < a.size(); ++i)
        if (!same(a[i], b[i])) return false;
      return true;
    case YAML::NodeType::Map:
      if (a.size() != b.size()) return false;
      for (const auto& kv : a) {
        const YAML::Node other = b[kv.first.Scalar()];
        if (!other || !same(kv.second, other)) return false;
      }
      return true;
    default: return true;  // null, undefined
  }
}

std::string join(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}

void diff(const YAML::Node& before, const YAML::Node& after, const std::string& prefix, std::vector<std::string>& out) {
  if (!before.IsMap() || !after.IsMap()) {
    if (!same(before, after)) out.push_back(prefix);
    return;
  }
  for (const auto& kv : after) {
    const std::string key = kv.first.Scalar();
    const YAML::Node old = before[key];
    if (!old) {
      out.push_back(join(prefix, key));
    } else {
      diff(old, kv.second, join(prefix, key), out);
    }
  }
  for (const auto& kv : before) {
    const std::string key = kv.first.Scalar();
    if (!after[key]) out.push_back(join(prefix, key));
  }
}

}  // namespace

std::vector<std::string> changed_keys(const YAML::Node& before, const YAML::Node& after) {
  std::vector<std::string> out;
  diff(before, after, "", out);
  return out;
}

}  // namespace pkmd::yaml
