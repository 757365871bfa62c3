// SPDX-License-Identifier: Apache-2.0
#pragma once
// The configuration file (config/palida.yaml, installed as /etc/pkmd/pkmd.yaml): read and
// validated completely before anything starts, and again on reload. Every function here
// either returns a fully validated value or throws ConfigError (file, line, dotted key):
// no partially read configuration escapes. Off the RT path only.
//
// yaml-cpp stays out of this header; the section parsers for loaders of higher floors take
// a yaml::MapReader, declared in pkmd/model/yaml_reader.hpp.
#include <string>

#include "pkmd/model/config_error.hpp"
#include "pkmd/model/machine.hpp"

namespace pkmd {

namespace yaml {
class MapReader;
}

// The file's `control:` section as far as the model floor reads it.
struct ControlConfig {
  double rate_hz = 2000.0;  // cycle rate [Hz], in [100, 10000]; period 1/rate_hz [s]
};

struct Config {
  std::string source;     // the file (or name) it was read from, for messages
  Machine machine;        // `machine:`, validated: IK at home_pose is inside every limit
  ControlConfig control;  // `control:`
  // Later sections (controller gains, buses, plant, daemon) are read by their floors'
  // parsers from the same yaml::MapReader; see read_config() below.
};

// Reads and validates the file at path.
Config load_config(const std::string& path);

// The same from text already in memory; name stands for the file in errors.
Config parse_config(const std::string& yaml_text, const std::string& name);

// --- building blocks for loaders that read further sections of the same file ------------
//
//   const YAML::Node doc = yaml::parse_text(yaml::read_text_file(path), path);
//   yaml::MapReader root = yaml::MapReader::document(doc, path);
//   Config base = read_config(root);              // machine + control
//   Gains gains = root.section("controller", parse_gains);
//   root.finish();                                // unknown top-level keys
//
// read_config reads the `machine` and `control` sections and checks both for unknown keys;
// the top level stays open for the caller's sections. A floor that adds keys inside
// `control:` (or `machine:`) composes parse_control (parse_machine) with its own parser on
// one root.map("control") reader instead, and finishes that reader itself.
Config read_config(yaml::MapReader& root);

// `machine:`: every key required, with its unit and range; cross-checked (joints apart,
// home pose reachable). Does not call machine.finish() (its creator does).
Machine parse_machine(yaml::MapReader& machine);

// `control:`'s own keys (rate_hz). Does not call control.finish().
ControlConfig parse_control(yaml::MapReader& control);

}  // namespace pkmd
