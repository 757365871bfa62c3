// SPDX-License-Identifier: Apache-2.0
#pragma once
// pkm-identify's subcommands, one source file each (identify_<name>.cpp); pkm_identify.cpp
// only parses the command line. Each returns the process's exit code (docs/exit-codes.md):
// 0 done, 1 refused (the input, with the reason on stderr), 2 usage, 66 an input cannot be
// read, 73 an output cannot be created, 78 an invalid config or overlay.
#include <cstdint>
#include <cstdio>
#include <string>

#include "pkmd/exit_codes.hpp"
#include "pkmd/model/config_error.hpp"

namespace pkmd::tools {

struct CommonArgs {
  std::string config;            // the machine, the controller, the plant (main sets the default)
  std::string overlay;           // identified.yaml over config (optional)
  bool per_strut = false;        // strut bodies per strut
  bool friction_offset = false;  // a friction offset per drive
  bool json = false;             // JSON on stdout instead of the table
};

struct BaseArgs {  // `base`: the base parameters, their count and what each lumps together
  CommonArgs common;
  int states = 400;
  std::uint64_t seed = 1;
};

struct ExciteArgs {  // `excite`: an optimised periodic excitation trajectory file
  CommonArgs common;
  double duration = 60.0;  // [s]
  std::string out;         // trajectory CSV (t,x,y,z,a,b,c), as `pkmctl run --file` reads it
  std::uint64_t seed = 1;
};

struct EstimateArgs {  // `estimate`: identified.yaml from a recording of the excitation
  CommonArgs common;
  std::string record;  // CSV as `pkmctl record` / `pkm-sim --record` writes it
  std::string out;     // identified.yaml (an overlay of machine.bodies and controller.friction_estimate)
};

struct ValidateArgs {  // `validate`: force prediction error of config (and overlay) on a recording
  CommonArgs common;
  std::string record;
  std::string plot_dir;  // figures of measured against predicted force (optional)
};

// A config (with the overlay) that would not load, said on stderr: 66 when one of the files
// cannot be read, else 78.
inline int config_failure(const char* cmd, const ConfigError& e, const CommonArgs& c, const std::string& overlay) {
  const int rc = exit_code::for_config_error({e.file(), c.config, overlay});
  std::fprintf(stderr, "pkm-identify %s: %s: %s\n", cmd, exit_code::config_error_words(rc, e.file(), overlay),
               e.what());
  return rc;
}

// A recording refused: 66 when it cannot be read at all, else 1 (its content).
inline int recording_failure(const std::string& record) {
  return exit_code::readable_regular_file(record) ? exit_code::failed : exit_code::no_input;
}

int run_base(const BaseArgs& a);
int run_excite(const ExciteArgs& a);
int run_estimate(const EstimateArgs& a);
int run_validate(const ValidateArgs& a);

}  // namespace pkmd::tools
