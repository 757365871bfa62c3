// SPDX-License-Identifier: Apache-2.0
#pragma once
// The shipped drive families as test layouts: drive j of the default layout on family B
// (0x6071 in per mille of a 2.5 A rated current, its EDS compiled in), as config/palida.yaml
// configures it. For the commissioning and master tests.
#include <memory>

#include "pkmd/canopen/bus_config.hpp"
#include "pkmd/canopen/eds.hpp"
#include "pkmd/canopen/objects.hpp"

namespace pkmd::test {

// Drive j of `l` made a family B drive (its current RPDO entry re-pointed at 0x6071).
inline void make_family_b(canopen::BusLayout& l, std::size_t j) {
  namespace object = canopen::object;
  l.commissioning.resize(l.drives.size());
  l.commissioning[j].eds_data = canopen::shared_builtin_eds(canopen::BuiltinEds::emulated_b);
  canopen::DriveConfig& d = l.drives[j];
  d.current_unit = canopen::CurrentUnit::per_mille_rated;
  d.current_object = object::kTargetTorque;
  d.rated_current = 2.5;
  d.identity.product_code = 0x403;
  for (std::size_t i = 0; i < d.rpdo.count; ++i)
    if (d.rpdo.entries[i].index == object::kTargetCurrent) d.rpdo.entries[i].index = object::kTargetTorque;
}

}  // namespace pkmd::test
