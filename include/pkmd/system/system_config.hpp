// SPDX-License-Identifier: Apache-2.0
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

// flight_recorder: (optional; these defaults when absent) what the daemon keeps of the samples
// around a fault (docs/telemetry.md).
struct FlightRecorderConfig {
  double before_s = 2.0;         // [s] of samples before the fault, at the full cycle rate; 0: off
  double after_s = 0.3;          // [s] after it
  std::uint32_t max_files = 20;  // fault files kept in the directory (the oldest removed)
};

struct SystemConfig {
  Config base;  // machine:, control:
  // The machine the plant's errors (plant:) are relative to: the config file's own machine,
  // before any identified overlay replaces base.machine (the controller's model). Every
  // simulated plant built from this config starts from it, never from base.machine.
  Machine plant_nominal;
  ControllerConfig controller;           // controller:
  sim::PlantConfig plant;                // plant: (optional; defaults when absent)
  sim::FaultSchedule faults;             // plant.faults: (optional; none) for the emulated drives' rig
  BenchmarkCircleConfig benchmark;       // motion.benchmark: (optional)
  canopen::BusLayout can;                // can: (required; loopback buses ask for the in-process plant)
  Supervision supervision;               // supervision: (optional)
  FlightRecorderConfig flight_recorder;  // flight_recorder: (optional)
  std::string overlay;                   // the overlay file applied over the config, empty when none
};

// The closed loop in simulated time as the config runs it in `mode`: its gains, limits, plant
// (on plant_nominal), benchmark and rate (pkm-sim, pkmd --check). Run it with
// run_benchmark(cfg.base.machine, ...): the controller's model.
sim::SimOptions closed_loop_options(const SystemConfig& cfg, ControlMode mode);

// Throws ConfigError naming file, line and key; nothing is returned from a bad file.
SystemConfig load_system_config(const std::string& path);

// The config with an overlay over it: a second file (pkm-identify's identified.yaml) whose
// values replace the config's. An overlay may set machine.bodies.* and
// controller.friction_estimate.* (what identification determines) and carry an `identified:`
// section of its own (where the values came from; not read); any other key is refused, naming the
// overlay's file, line and key. The merged document is validated as a whole, and an error in a
// value the overlay set names the overlay. The physical plant of the loopback buses and pkm-sim
// is still the config file's own machine (SystemConfig::plant_nominal): identified parameters
// change what the controller believes, never the simulated machine. An empty overlay path: the
// config alone.
SystemConfig load_system_config(const std::string& path, const std::string& overlay_path);
// The same from the two files' text; `merged` (when not null) receives the merged document (the
// daemon compares it at reload).
SystemConfig read_system_config(const std::string& text, const std::string& name, const std::string& overlay_text,
                                const std::string& overlay_name, YAML::Node* merged = nullptr);
// Whether an overlay may set this dotted key (machine.bodies..., controller.friction_estimate...).
bool overlay_key(const std::string& dotted_key);
SystemConfig parse_system_config(const std::string& yaml_text, const std::string& name);
// From a document already parsed (yaml::parse_text), for a caller that keeps it too (the
// daemon compares it with the file at reload).
SystemConfig read_system_config(const YAML::Node& doc, const std::string& name);

}  // namespace pkmd
