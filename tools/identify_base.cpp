// SPDX-License-Identifier: Apache-2.0
// pkm-identify base: how many combinations of the dynamic parameters the drive forces
// determine, what each lumps together, and which parameters cannot be identified and why
// (identification/base_parameters.hpp). The machine's geometry decides it; the bodies only
// scale the columns, so the config's nominal bodies serve (the overlay is not needed).
#include <algorithm>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "identify_commands.hpp"
#include "pkmd/identification/base_parameters.hpp"
#include "pkmd/model/config_error.hpp"
#include "pkmd/model/model.hpp"
#include "pkmd/system/system_config.hpp"
#include "tool_support.hpp"

namespace pkmd::tools {

int run_base(const BaseArgs& a) {
  if (a.states < 50) {
    std::fprintf(stderr, "pkm-identify base: --states %d: at least 50 states are needed\n", a.states);
    return 2;
  }
  SystemConfig cfg;
  try {
    cfg = load_system_config(a.common.config);
  } catch (const ConfigError& e) {
    return config_failure("base", e, a.common, "");
  }
  const Model model = make_model(cfg.base.machine);
  const ident::ParameterLayout layout(ident::ParameterOptions{a.common.per_strut, a.common.friction_offset});
  const ident::BaseParameters base = ident::find_base_parameters(model, layout, a.states, a.seed);

  // What cannot be identified on its own: the zero columns, then the lumped ones, in p's order.
  std::vector<int> unidentifiable = base.zero_columns;
  unidentifiable.insert(unidentifiable.end(), base.lumped_columns.begin(), base.lumped_columns.end());

  if (a.common.json) {
    nlohmann::json j;
    j["count"] = base.rank;
    j["parameters"] = layout.size();
    j["states"] = a.states;
    j["seed"] = a.seed;
    j["tolerance"] = base.tolerance;
    j["base"] = nlohmann::json::array();
    for (int k = 0; k < base.rank; ++k) {
      const int i = base.independent[static_cast<std::size_t>(k)];
      j["base"].push_back({{"name", base.names[static_cast<std::size_t>(k)]},
                           {"parameter", layout.info(i).name},
                           {"unit", layout.info(i).unit}});
    }
    j["unidentifiable"] = nlohmann::json::array();
    for (int i : unidentifiable)
      j["unidentifiable"].push_back(
          {{"name", layout.info(i).name},
           {"zero", std::find(base.zero_columns.begin(), base.zero_columns.end(), i) != base.zero_columns.end()},
           {"reason", ident::unidentifiable_reason(base, layout, i)}});
    std::printf("%s\n", json_line(j).c_str());
    return 0;
  }

  std::printf("%s: %d parameters (%s strut bodies%s), %d random states, seed %llu\n", a.common.config.c_str(),
              layout.size(), a.common.per_strut ? "per-strut" : "shared",
              a.common.friction_offset ? ", friction offsets" : "", a.states, static_cast<unsigned long long>(a.seed));
  std::printf("base parameters: %d\n", base.rank);
  std::printf("  %3s  %-8s  %s\n", "#", "unit", "combination (the first parameter carries the others)");
  for (int k = 0; k < base.rank; ++k) {
    const int i = base.independent[static_cast<std::size_t>(k)];
    std::printf("  %3d  %-8s  %s\n", k + 1, layout.info(i).unit.c_str(),
                base.names[static_cast<std::size_t>(k)].c_str());
  }
  std::printf("not identifiable on their own: %zu\n", unidentifiable.size());
  std::size_t width = 0;
  for (int i : unidentifiable) width = std::max(width, layout.info(i).name.size());
  for (int i : unidentifiable)
    std::printf("  %-*s  %s\n", static_cast<int>(width), layout.info(i).name.c_str(),
                ident::unidentifiable_reason(base, layout, i).c_str());
  return 0;
}

}  // namespace pkmd::tools
