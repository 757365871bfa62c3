// SPDX-License-Identifier: Apache-2.0
#pragma once
// The `controller:` section of the config file: mode, gains (with the design rule they came
// from, which a test re-checks), friction estimate and supervision limits.
#include <array>
#include <string_view>

#include "pkmd/control/gain_design.hpp"
#include "pkmd/control/gains.hpp"

namespace pkmd {

namespace yaml {
class MapReader;
}

struct ControllerConfig {
  ControlMode mode = ControlMode::decoupled;
  LoopDesign design;  // the rule the gains were computed by (documentation + test)
  // Per mode (indexed by ControlMode): crossover / integral corner, 0 for a PD [-].
  std::array<double, kControlModes.size()> integral_ratio{};
  ControllerGains gains;
  ControllerLimits limits;

  double integral_ratio_of(ControlMode m) const noexcept {
    const auto i = static_cast<std::size_t>(m);
    return i < integral_ratio.size() ? integral_ratio[i] : 0.0;
  }
};

// Reads `controller:` (the reader of that mapping). The current limit of the supervision is
// the drives' (machine.drives.current_limit), passed in. Throws ConfigError.
ControllerConfig parse_controller(yaml::MapReader& section, double drive_current_limit, double rate_hz);

// Whether a reload applies this dotted key of the file: the keys that make up
// ControllerGains (gains, nominal_inertia, velocity_filter_hz, integral_acceleration_limit,
// friction_estimate, command_delay, velocity_estimate) and controller.design, which only
// documents the gains. Any other
// changed key takes a restart (controller.mode: `pkmctl mode` at standstill).
bool reloadable_key(std::string_view dotted_key);

}  // namespace pkmd
