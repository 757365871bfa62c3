// SPDX-License-Identifier: Apache-2.0
#include "pkmd/control/controller_config.hpp"

#include <array>
#include <cstdio>
#include <string>
#include <utility>

#include "pkmd/model/yaml_reader.hpp"

namespace pkmd {

namespace {
// controller.mode: one of the table's names (yaml's choice takes the pairs as a list).
template <std::size_t... I>
ControlMode choose_mode(yaml::MapReader& c, std::index_sequence<I...>) {
  return c.choice<ControlMode>("mode", {{kControlModes[I].name, kControlModes[I].mode}...});
}

PidGains read_gains(yaml::MapReader& g) {
  PidGains p;
  // Far above any rate's design (kp ~ (2 pi f_c)^2: 2.5e8 for 2.5 kHz at 10 kHz), so that a
  // gain merely too high meets the stability check below with its reason.
  p.kp = g.number("kp", "1/s^2", yaml::Range::left_open(0.0, 1e12));
  p.kd = g.number("kd", "1/s", yaml::Range::closed(0.0, 1e8));
  p.ki = g.number_or("ki", 0.0, "1/s^3", yaml::Range::closed(0.0, 1e16));  // absent: a PD
  return p;
}

// design.integral_ratio.<mode>: 0 (no integral action) or a corner at least at the crossover.
double read_integral_ratio(yaml::MapReader& r, const char* mode) {
  const double v = r.number(mode, "", yaml::Range::closed(0.0, 1000.0));
  if (v > 0 && v < 1.0)
    throw ConfigError(r.file(), r.line_of(mode), r.key_path(mode),
                      "0 (no integral action) or at least 1 (the integral corner at or below the crossover)");
  return v;
}
// One number (every drive) or a list of six (drive by drive, e.g. identified per drive).
// MapReader tells a list from a scalar only by failing, so the scalar is tried first: a
// number out of range keeps its own message, a list its own (count, element); anything else
// is told that either form is accepted.
std::array<double, kNumStruts> read_per_drive(yaml::MapReader& f, std::string_view key, std::string_view unit,
                                              yaml::Range range) {
  std::array<double, kNumStruts> v{};
  if (!f.has(key)) {
    v.fill(f.number(key, unit, range));  // throws: missing
    return v;
  }
  try {
    v.fill(f.number(key, unit, range));
    return v;
  } catch (const ConfigError& e) {
    if (e.detail().rfind("expected ", 0) != 0) throw;  // a number, out of range
  }
  try {
    const Vec6 x = f.vector<kNumStruts>(key, unit, range);
    for (int j = 0; j < kNumStruts; ++j) v[static_cast<std::size_t>(j)] = x(j);
    return v;
  } catch (const ConfigError& e) {
    const std::string& d = e.detail();
    const std::size_t got = d.rfind("; got ");
    // An element's error (key[i]) or a list of the wrong length: the list's message stands.
    if (e.key() != f.key_path(key) || got == std::string::npos || d.compare(got, 15, "; got a list of") == 0) throw;
    throw ConfigError(e.file(), e.line(), e.key(),
                      "expected a number in " + std::string(unit) + " (every drive) or a list of " +
                          std::to_string(kNumStruts) + " (drive 1..6), each " + range.describe(unit) + d.substr(got));
  }
}
}  // namespace

ControllerConfig parse_controller(yaml::MapReader& c, double drive_current_limit, double rate_hz) {
  ControllerConfig cfg;
  cfg.mode = choose_mode(c, std::make_index_sequence<kControlModes.size()>{});
  cfg.design = c.section("design", [&](yaml::MapReader& d) {
    LoopDesign ld;
    ld.bandwidth_hz = d.number("bandwidth_hz", "Hz", yaml::Range::open(0.0, rate_hz / 4));
    ld.phase_margin_deg = d.number("phase_margin_deg", "deg", yaml::Range::open(0.0, 90.0));
    d.section("integral_ratio", [&](yaml::MapReader& r) {
      for (const ControlModeRow& row : kControlModes)
        cfg.integral_ratio[static_cast<std::size_t>(row.mode)] = read_integral_ratio(r, row.name);
    });
    return ld;
  });
  cfg.design.period = 1.0 / rate_hz;
  ControllerGains& g = cfg.gains;
  cfg.design.delay_periods = c.number("command_delay", "periods", yaml::Range::closed(0.0, 10.0));
  g.feedforward_lead = c.number("feedforward_lead", "periods", yaml::Range::closed(0.0, 10.0));
  g.velocity_estimate = c.choice<VelocityEstimate>(
      "velocity_estimate", {{"matched", VelocityEstimate::matched}, {"measured", VelocityEstimate::measured}});
  g.nominal_inertia = c.number("nominal_inertia", "kg", yaml::bounds::mass);
  g.velocity_filter_hz = c.number("velocity_filter_hz", "Hz", yaml::Range::closed(1.0, rate_hz / 2));
  cfg.design.velocity_filter_hz = g.velocity_filter_hz;
  // A design the loop cannot meet (the delay eats more phase than the PD can give back)
  // solves to a negative kp or kd: refused at the design, not offered as a hint below.
  for (const ControlModeRow& row : kControlModes) {
    const PidGains rule = design_gains(cfg.design, cfg.integral_ratio_of(row.mode));
    if (rule.kp > 0 && rule.kd >= 0 && rule.ki >= 0) continue;
    char why[420];
    std::snprintf(why, sizeof why,
                  "no gains give a %.1f Hz crossover (design.bandwidth_hz) with %.1f deg of phase margin "
                  "(design.phase_margin_deg) behind %.2f periods of delay (command_delay) and a %.0f Hz velocity "
                  "filter (velocity_filter_hz) at %.0f Hz: the rule solves to kp %.1f, ki %.1f, kd %.3f for mode %s; "
                  "lower the crossover or the phase margin",
                  cfg.design.bandwidth_hz, cfg.design.phase_margin_deg, cfg.design.delay_periods,
                  cfg.design.velocity_filter_hz, rate_hz, rule.kp, rule.ki, rule.kd, row.name);
    throw ConfigError(c.file(), c.line_of("design"), c.key_path("design"), why);
  }
  g.integral_acceleration_limit = c.number("integral_acceleration_limit", "m/s^2", yaml::Range::closed(0.0, 1000.0));
  c.section("gains", [&](yaml::MapReader& gs) {
    // One section per mode, named as the mode.
    for (const ControlModeRow& row : kControlModes) {
      const PidGains read = gs.section(row.name, [&](yaml::MapReader& r) { return read_gains(r); });
      if (PidGains* slot = g.of(row.mode)) *slot = read;  // never null for a row of the table
    }
    // A mistyped gain moves the machine: refuse one whose loop is unstable at the inertia it
    // is designed for (m_ctrl = m_eff; for pid and feedforward that is nominal_inertia).
    for (const ControlModeRow& row : kControlModes) {
      const char* key = row.name;
      const PidGains* gains = g.of(row.mode);
      if (gains == nullptr) continue;  // never for a row of the table
      if (const std::string why = instability(cfg.design, *gains, 1.0); !why.empty()) {
        const PidGains ok = design_gains(cfg.design, cfg.integral_ratio_of(row.mode));
        char hint[160];
        std::snprintf(hint, sizeof hint, "; the design rule (controller.design) gives kp %.1f, ki %.1f, kd %.3f", ok.kp,
                      ok.ki, ok.kd);
        throw ConfigError(gs.file(), gs.line_of(key), gs.key_path(key),
                          "these gains make the drive loop " + why + hint + " (pkm-sim --design)");
      }
    }
  });
  c.section("friction_estimate", [&](yaml::MapReader& f) {
    g.friction_coulomb = read_per_drive(f, "coulomb", "N", yaml::bounds::coulomb);
    g.friction_viscous = read_per_drive(f, "viscous", "N s/m", yaml::bounds::viscous);
    g.friction_velocity = f.number("ramp_velocity", "m/s", yaml::Range::left_open(0.0, 10.0));
  });
  c.section("limits", [&](yaml::MapReader& l) {
    ControllerLimits& lim = cfg.limits;
    lim.following_error = l.number("following_error", "m", yaml::Range::left_open(0.0, 0.1));
    lim.strut_velocity = l.number("strut_velocity", "m/s", yaml::Range::left_open(0.0, 20.0));
    lim.stroke_margin = l.number("stroke_margin", "m", yaml::Range::closed(0.0, 0.05));
    lim.encoder_jump = l.number("encoder_jump", "m", yaml::Range::left_open(0.0, 0.1));
  });
  cfg.limits.current = drive_current_limit;
  return cfg;
}

bool reloadable_key(std::string_view key) {
  for (std::string_view k :
       {"controller.gains", "controller.nominal_inertia", "controller.velocity_filter_hz",
        "controller.integral_acceleration_limit", "controller.friction_estimate", "controller.design",
        "controller.command_delay", "controller.feedforward_lead", "controller.velocity_estimate"}) {
    if (key == k || (key.size() > k.size() && key.substr(0, k.size()) == k && key[k.size()] == '.')) return true;
  }
  return false;
}

}  // namespace pkmd
