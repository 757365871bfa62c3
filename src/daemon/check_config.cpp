// `pkmd --check`: what start-up does with a config, short of opening the hardware.
#include <iostream>
#include <nlohmann/json.hpp>

#include "pkmd/canopen/bus_budget.hpp"
#include "pkmd/daemon/daemon.hpp"
#include "pkmd/system/system_config.hpp"

namespace pkmd::daemon {
namespace {

using nlohmann::json;

constexpr int kExitConfig = 2, kExitBudget = 5;

// File names and config text are bytes, not necessarily UTF-8; the JSON library throws on
// invalid UTF-8 (and that aborted pkmd), so such bytes are printed as U+FFFD.
std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

json budget_json(const canopen::BudgetReport& r) {
  json buses = json::array();
  for (const auto& b : r.buses)
    buses.push_back({{"name", b.name}, {"frames_per_cycle", b.frames_per_cycle}, {"bits_per_cycle", b.bits_per_cycle},
                     {"load", b.load}, {"load_limit", b.load_limit}, {"within_limit", b.within_limit}});
  return {{"rate_hz", r.rate_hz}, {"ok", r.ok}, {"buses", buses}};
}

}  // namespace

int check_config(const std::string& path, bool as_json) {
  SystemConfig cfg;
  try {
    cfg = load_system_config(path);
  } catch (const ConfigError& e) {
    if (as_json)
      std::cout << dump({{"ok", false}, {"error", e.what()}, {"file", e.file()}, {"line", e.line()}, {"key", e.key()}})
                << "\n";
    else
      std::cerr << "pkmd: invalid config: " << e.what() << "\n";
    return kExitConfig;
  }
  const canopen::BudgetReport r = canopen::compute_budget(cfg.can, cfg.base.control.rate_hz);
  if (as_json) {
    json out = budget_json(r);
    out["file"] = path;
    std::cout << dump(out) << "\n";
  } else {
    std::cout << "config " << path << ": valid (" << cfg.can.drives.size() << " drives, " << cfg.can.buses.size()
              << " buses, " << cfg.base.control.rate_hz << " Hz, mode " << to_string(cfg.controller.mode) << ")\n"
              << canopen::format_budget(r);
    if (!r.ok) std::cout << "REFUSED: a bus is over its load limit\n";
  }
  return r.ok ? 0 : kExitBudget;
}

}  // namespace pkmd::daemon
