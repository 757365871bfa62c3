// SPDX-License-Identifier: Apache-2.0
#pragma once
// identified.yaml: the estimate as an overlay of the config (pkmd --config palida.yaml
// --overlay identified.yaml): `identified:` (where it came from), `machine: bodies:` with
// exactly the config's keys (platform with inertia_products), `controller: friction_estimate:`
// with a Coulomb and a viscous value per drive. Every value carries a comment saying what it
// rests on:
//   # identified from <recording>, std <s> <unit>
//   # identified from <recording>, std <s> <unit>, given <p> held at the config's value
//       (the value is determined by the data once the parameters it is lumped with are fixed)
//   # held at the config's value: not identifiable (<p> moves no drive force | <p> only seen in <base>)
// The std of a physical value is the base covariance propagated through the consistent
// solution (estimation.hpp: cov(p)) and then through the value's function of p (its Jacobian
// by central differences).
#include <string>
#include <vector>

#include <Eigen/Core>

#include "pkmd/identification/estimation.hpp"

namespace pkmd::ident {

struct OverlayEntry {
  std::string name;  // physical_names(): "platform.com[1]"
  std::string unit;
  double value = 0;
  double config = 0;  // the config's value
  double std = 0;     // from the data (0 for a held value)
  bool identified = false;
  bool at_bound = false;  // identified, but held by physical consistency at its bound (no std)
  std::string comment;    // without the leading "# "
};

struct IdentifiedOverlay {
  std::string recording, config, date;  // names as given; date ISO 8601 UTC
  double condition_number = 0;
  int samples = 0, equations = 0;
  double cutoff_hz = 0;
  bool friction_offset = false;
  std::vector<OverlayEntry> entries;  // physical_names() order
};

// The overlay of an estimate. `date` empty: now.
IdentifiedOverlay make_overlay(const Estimate& e, const std::string& recording, const std::string& config,
                               const std::string& date = "");

// The YAML text (values in the shortest form that reads back to the same double).
std::string overlay_yaml(const IdentifiedOverlay& o);

// Writes text to a new file: O_CREAT | O_EXCL | O_NOFOLLOW, mode 0644; an existing file (or a
// link) is refused, never overwritten. Throws Refusal.
void write_new_file(const std::string& path, const std::string& text);

}  // namespace pkmd::ident
