// SPDX-License-Identifier: Apache-2.0
#pragma once
// pkm-identify's subcommands, one source file each (identify_<name>.cpp); pkm_identify.cpp
// only parses the command line. Each returns the process's exit code: 0 done, 1 refused (the
// input, with the reason on stderr), 2 usage.
#include <cstdint>
#include <string>

namespace pkmd::tools {

struct CommonArgs {
  std::string config = "config/palida.yaml";  // the machine, the controller, the plant
  std::string overlay;                        // identified.yaml over config (optional)
  bool per_strut = false;                     // strut bodies per strut
  bool friction_offset = false;               // a friction offset per drive
  bool json = false;                          // JSON on stdout instead of the table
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

int run_base(const BaseArgs& a);
int run_excite(const ExciteArgs& a);
int run_estimate(const EstimateArgs& a);
int run_validate(const ValidateArgs& a);

}  // namespace pkmd::tools
