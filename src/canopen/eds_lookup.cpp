// SPDX-License-Identifier: Apache-2.0
// The lookups of a parsed EDS (eds.hpp), in the CANopen floor: the commissioning plan reads
// an Eds without linking the parser (pkmd::canopen_eds, libinih).
#include "pkmd/canopen/eds.hpp"

namespace pkmd::canopen {

std::optional<std::int64_t> EdsValue::for_node(int node_id) const noexcept {
  switch (kind) {
    case Kind::integer: return integer;
    case Kind::node_relative: return integer + node_id;
    case Kind::real:
    case Kind::text: return std::nullopt;
  }
  return std::nullopt;
}

const EdsEntry* Eds::find(std::uint16_t index, std::uint8_t sub) const noexcept {
  const auto it = entries.find({index, sub});
  return it == entries.end() ? nullptr : &it->second;
}

}  // namespace pkmd::canopen
