// SPDX-License-Identifier: Apache-2.0
// pkm-identify: the machine's dynamic parameters from its own motion (docs/identification.md).
//   pkm-identify base      the identifiable combinations of the parameters
//   pkm-identify excite    an excitation trajectory for `pkmctl run --file`
//   pkm-identify estimate  identified.yaml from a recording of it
//   pkm-identify validate  force prediction error, config against identified, on another recording
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>

#include "default_paths.hpp"
#include "identify_commands.hpp"
#include "plot.hpp"
#include "pkmd/identification/recording.hpp"
#include "tool_support.hpp"

namespace {

// The options every subcommand has; `layout`: also the parameter layout's (--per-strut,
// --friction-offset), which validate does not take (it predicts with the model's own layout:
// the flags were accepted there and ignored).
void add_common(CLI::App& sub, pkmd::tools::CommonArgs& c, bool overlay, bool layout,
                const pkmd::tools::DefaultFile& config) {
  c.config = config.path;
  sub.add_option("--config", c.config,
                 "config YAML (machine, controller, plant); default " + pkmd::tools::describe_default(config))
      ->check(pkmd::tools::a_path());
  if (overlay)
    sub.add_option("--overlay", c.overlay, "identified.yaml whose values override the config's")
        ->check(pkmd::tools::a_path());
  if (layout) {
    sub.add_flag("--per-strut", c.per_strut, "strut bodies per strut instead of one set for all six");
    sub.add_flag("--friction-offset", c.friction_offset, "a constant friction offset per drive");
  }
  sub.add_flag("--json", c.json, "JSON on stdout");
}

}  // namespace

int identify(int argc, char** argv) {
  using namespace pkmd::tools;
  namespace ec = pkmd::exit_code;
  CLI::App app{"pkm-identify: masses, centres of gravity, inertias and friction of the machine from its own motion."};
  add_version_flag(app, "pkm-identify");
  set_footer(app, "",
             {{ec::ok, "done"},
              {ec::failed, "refused: the recording, the estimate or a figure (the message says why)"},
              {ec::usage, "usage: an unknown command or option, a bad value"},
              {ec::no_input, "the config, the overlay or the recording cannot be read"},
              {ec::software, "internal error"},
              {ec::cant_create, "an output (--out, --plot) cannot be created, or would replace an input of the run"},
              {ec::config, "invalid config or overlay (file, line and key named)"}});
  app.require_subcommand(1);
  const DefaultFile default_config = pkmd::tools::default_config();
  BaseArgs base;
  ExciteArgs excite;
  EstimateArgs estimate;
  ValidateArgs validate;

  CLI::App* b = app.add_subcommand("base", "the base parameters: how many, and what each lumps together");
  add_common(*b, base.common, false, true, default_config);
  b->add_option("--states", base.states,
                "random states stacked, 50 to 3000: the stacked regressor grows with them, about 25 kB a state\n"
                "with --per-strut --friction-offset (3000: ~85 MB resident); more only cost time and memory")
      ->capture_default_str()
      ->check(CLI::Range(50, 3000));
  b->add_option("--seed", base.seed, "seed of the random states, 0 to 2^64-1")
      ->capture_default_str()
      ->check(unsigned_64());

  CLI::App* e = app.add_subcommand("excite", "an excitation trajectory (t,x,y,z,a,b,c) for `pkmctl run --file`");
  add_common(*e, excite.common, true, true, default_config);
  e->add_option("--duration", excite.duration,
                "[s], 15 to 120: `estimate` needs 10 s of motion after the filter's edges and the ramps; 11 s is\n"
                "the shortest it takes, 15 s (14.2 s of motion on palida.yaml) leaves a margin for a real run")
      ->capture_default_str()
      ->check(finite_in(15.0, 120.0, "s"));
  e->add_option("--out", excite.out, "trajectory CSV to write (a new file)")->required()->check(a_path());
  e->add_option("--seed", excite.seed, "seed of the optimisation's start, 0 to 2^64-1")
      ->capture_default_str()
      ->check(unsigned_64());

  CLI::App* s = app.add_subcommand("estimate", "identified.yaml from a recording of the excitation");
  add_common(*s, estimate.common, true, true, default_config);
  s->add_option("--record", estimate.record, "recording CSV (pkmctl record / pkm-sim --record)")
      ->required()
      ->check(a_path());
  s->add_option("--out", estimate.out, "identified.yaml to write (a new file)")->required()->check(a_path());

  CLI::App* v = app.add_subcommand("validate", "measured against predicted drive forces on a recording");
  add_common(*v, validate.common, true, false, default_config);
  v->add_option("--record", validate.record, "recording CSV of a motion not used for the estimate")
      ->required()
      ->check(a_path());
  v->add_option("--plot", validate.plot_dir,
                "directory for figures of measured against predicted force (force_driveN.png and its data,\n"
                "force_driveN.csv); earlier files of these names are replaced, never an input of the run")
      ->check(a_path());

  if (const auto rc = parse_command_line(app, argc, argv)) return *rc;
  for (CLI::App* sub : {b, e, s, v}) {
    if (sub->parsed() && sub->count("--config") == 0 && !default_config.found) {
      std::fprintf(stderr, "pkm-identify: %s\n", missing_default(default_config, "config").c_str());
      return ec::no_input;
    }
  }
  // What the run reads: no output of it replaces one of them.
  for (const CommonArgs* c : {&base.common, &excite.common, &estimate.common, &validate.common}) {
    note_input(c->config, "--config");
    note_input(c->overlay, "--overlay");
  }
  note_input(estimate.record, "--record");
  note_input(validate.record, "--record");
  try {
    if (*b) return run_base(base);
    if (*e) return run_excite(excite);
    if (*s) return run_estimate(estimate);
    if (*v) return run_validate(validate);
  } catch (const pkmd::ident::Refusal& ex) {  // a refusal no subcommand caught: still a refusal
    std::fprintf(stderr, "pkm-identify: %s\n", ex.what());
    return ec::failed;
  }
  return ec::usage;
}

int main(int argc, char** argv) {
  return pkmd::tools::guarded_main("pkm-identify", [&] { return identify(argc, argv); });
}
