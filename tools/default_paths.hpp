// SPDX-License-Identifier: Apache-2.0
#pragma once
// The default files of the executables (the config of pkmd, pkm-sim and pkm-identify; the
// page of pkm-web) are found where they are installed, never relative to the working
// directory: the install prefix from the executable's own location (/proc/self/exe) and the
// configured bindir, then the file below it by the rule the install itself follows
// (cmake/install_config.cmake's pkmd_install_path), so that an install into any prefix finds
// its own files. An executable run from the build tree (cmake/build_info.cmake leaves a marker
// file, pkmd-build-tree, next to it) takes the source tree's: config/palida.yaml, web/.
#include <string>
#include <string_view>
#include <vector>

#include "pkmd/build_info.hpp"

namespace pkmd::tools {

inline constexpr const char* kBuildTreeMarker = "pkmd-build-tree";

// The install prefix of an executable at `exe` (absolute) installed into `bindir`: as many
// directories up from its own as bindir has ("bin": one); with an absolute bindir, the
// configured `prefix` (the executable's place then says nothing of the prefix).
std::string install_prefix(std::string_view exe, std::string_view bindir, std::string_view prefix);

// Where install(DESTINATION `dir`) puts things for `prefix` (pkmd_install_path): an absolute
// dir as it is, a relative one under the prefix; `sysconf` (a dir under the sysconfdir): with
// prefix / or /usr, /<dir> (/etc/pkmd, never /usr/etc/pkmd, as GNUInstallDirs has it).
std::string install_path(std::string_view prefix, std::string_view dir, bool sysconf);

// One default file: where it is installed (relative to the prefix, or absolute) and its key
// in the build tree's marker.
struct DefaultSpec {
  std::string dir;       // install directory, e.g. "etc/pkmd" (the sysconfdir's "pkmd")
  std::string name;      // the file in it ("pkmd.yaml"); empty: the directory itself
  bool sysconf = false;  // dir is under the sysconfdir (install_path's rule)
  std::string key;       // the marker's key ("config", "web")
};
DefaultSpec config_spec(const build_info::InstallLayout& layout);  // <sysconfdir>/pkmd/pkmd.yaml
DefaultSpec web_spec(const build_info::InstallLayout& layout);     // <datadir>/pkmd/web

// Where an executable at `exe` (absolute, as /proc/self/exe names it; empty when unknown)
// looks, in order: the build tree's file when `build_tree_value` (the marker's) is not
// empty; else the installed one, below the prefix its location gives (the configured prefix
// when `exe` is empty). Pure: no file is looked at.
std::vector<std::string> default_candidates(std::string_view exe, std::string_view build_tree_value,
                                            const build_info::InstallLayout& layout, const DefaultSpec& spec);

struct DefaultFile {
  std::string path;                // the default: the first candidate that exists, else the first one
  std::vector<std::string> tried;  // every candidate, in order
  bool found = false;              // `path` exists
  bool build_tree = false;         // the build tree's (the source tree's file)
};

// The value of `key` in a marker's text (lines "key=value"; '#' starts a comment line), or
// empty.
std::string marker_value(std::string_view text, std::string_view key);

// The default for an executable at `exe`: the marker next to it read (if any), the candidates
// looked at.
DefaultFile resolve_default(std::string_view exe, const build_info::InstallLayout& layout, const DefaultSpec& spec);

// This executable's path from /proc/self/exe (without the kernel's " (deleted)" of a binary
// replaced while it runs), or empty.
std::string self_exe();

// This executable's defaults.
DefaultFile default_config();
DefaultFile default_web_assets();

// For --help: the default and where it comes from, e.g. "/etc/pkmd/pkmd.yaml (installed)".
std::string describe_default(const DefaultFile& d);
// For a run that needs the default and has none: "no --config given, and the default config
// does not exist (tried /a, /b); give one with --config FILE".
std::string missing_default(const DefaultFile& d, std::string_view what, std::string_view option = "--config",
                            std::string_view metavar = "FILE");

}  // namespace pkmd::tools
