#pragma once
// The whole configuration file, every floor's section: what pkmd, pkm-plant and pkm-sim
// load. Each section is parsed by its own floor's parser; this only composes them and
// rejects unknown top-level keys (a misspelt section would otherwise be silently ignored).
#include <yaml-cpp/yaml.h>

#include <string>

#include "pkmd/canopen/bus_config.hpp"
#include "pkmd/control/benchmark_circle.hpp"
#include "pkmd/control/controller_config.hpp"
#include "pkmd/core/motion_core.hpp"
#include "pkmd/model/config.hpp"
#include "pkmd/sim/plant_config.hpp"
#include "pkmd/sim/fault_schedule.hpp"
#include "pkmd/sim/closed_loop.hpp"

namespace pkmd {

// supervision: (optional; these defaults when absent) the running machine's fault thresholds.
// Looser values are for emulated timing only (the qemu test); each one says what it trades.
struct Supervision {
  core::CoreOptions core;                     // period is control.rate_hz's; the rest from YAML
  std::int64_t sdo_timeout_ns = 200'000'000;  // one SDO exchange of the drives' start-up [ns] (canopen::MasterOptions)
  // TPDOs are collected until this long after SYNC (real buses); later ones are counted late
  // and the cycle extrapolates [ns]. At most 90 % of the period.
  std::int64_t receive_deadline_ns = 300'000;
};

struct SystemConfig {
  Config base;                      // machine:, control:
  ControllerConfig controller;      // controller:
  sim::PlantConfig plant;           // plant: (optional; defaults when absent)
  sim::FaultSchedule faults;        // plant.faults: (optional; none) for the emulated drives' rig
  BenchmarkCircleConfig benchmark;  // motion.benchmark: (optional)
  canopen::BusLayout can;           // can: (required; loopback buses ask for the in-process plant)
  Supervision supervision;          // supervision: (optional)
};

// The closed loop in simulated time as the config runs it in `mode`: its gains, limits, plant,
// benchmark and rate (pkm-sim, pkmd --check).
sim::SimOptions closed_loop_options(const SystemConfig& cfg, ControlMode mode);

// Throws ConfigError naming file, line and key; nothing is returned from a bad file.
SystemConfig load_system_config(const std::string& path);
SystemConfig parse_system_config(const std::string& yaml_text, const std::string& name);
// From a document already parsed (yaml::parse_text), for a caller that keeps it too (the
// daemon compares it with the file at reload).
SystemConfig read_system_config(const YAML::Node& doc, const std::string& name);

}  // namespace pkmd
