// SPDX-License-Identifier: Apache-2.0
#include "pkmd/identification/identified_yaml.hpp"

#include <algorithm>
#include <fcntl.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <map>

#include "pkmd/common/escaped.hpp"
#include "pkmd/model/regular_file.hpp"

namespace pkmd::ident {

namespace {

std::string shortest(double v) {
  char b[32];
  const auto r = std::to_chars(b, b + sizeof b, v);
  std::string s(b, r.ptr);
  // YAML reads "1e-05" as a float, but a bare "3" as an int: fine for the config's number().
  return s;
}

std::string g4(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

// A YAML double-quoted scalar: ", \ and control bytes escaped (bytes above ASCII too: a file
// name need not be UTF-8).
std::string quoted(const std::string& s) {
  std::string o = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      o += '\\';
      o += ch;
    } else if (c < 0x20 || c >= 0x7f) {
      char b[8];
      std::snprintf(b, sizeof b, "\\x%02X", static_cast<unsigned>(c));
      o += b;
    } else {
      o += ch;
    }
  }
  return o + "\"";
}

std::string now_utc() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return b;
}

}  // namespace

IdentifiedOverlay make_overlay(const Estimate& e, const std::string& recording, const std::string& config,
                               const std::string& date) {
  IdentifiedOverlay o;
  o.recording = recording;
  o.config = config;
  o.date = date.empty() ? now_utc() : date;
  o.condition_number = e.condition_number;
  o.samples = e.samples;
  o.equations = e.equations;
  o.cutoff_hz = e.cutoff_hz;
  o.friction_offset = e.layout.options().friction_offset;
  const Eigen::VectorXd scale = parameter_scale(e.layout, e.p_config);
  const Eigen::VectorXd g = physical_values(e.layout, e.p), g0 = physical_values(e.layout, e.p_config);
  const Eigen::MatrixXd G = physical_jacobian(e.layout, e.p, scale);
  const Eigen::VectorXd var = (G * e.p_covariance * G.transpose()).diagonal();
  const auto names = physical_names(e.layout);
  const std::string rec = escaped(recording);
  for (std::size_t i = 0; i < names.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    OverlayEntry en;
    en.name = names[i].name;
    en.unit = names[i].unit;
    en.value = g(r);
    en.config = g0(r);
    en.std = std::sqrt(std::max(var(r), 0.0));
    // What the value rests on: the parameters of p it depends on, free or held.
    double top = 0;
    for (int k = 0; k < e.layout.size(); ++k) top = std::max(top, std::abs(G(r, k)) * scale(k));
    std::vector<int> free, held;
    for (int k = 0; k < e.layout.size(); ++k)
      if (std::abs(G(r, k)) * scale(k) > 1e-9 * top) (e.held[static_cast<std::size_t>(k)] ? held : free).push_back(k);
    auto held_list = [&](std::size_t at_most) {
      std::string s;
      for (std::size_t k = 0; k < held.size() && k < at_most; ++k) s += (k ? ", " : "") + e.layout.info(held[k]).name;
      if (held.size() > at_most) s += ", ...";
      return s;
    };
    // A value the consistency constraint holds at its bound has no spread left (its std comes
    // out ~1e-25): saying "identified, std 1e-25" would claim a precision the data never gave.
    const bool at_bound = !free.empty() && en.std <= 1e-9 * std::max({std::abs(en.value), std::abs(en.config), 1e-12});
    if (at_bound) {
      en.identified = true;
      en.at_bound = true;
      en.comment = "at its physical-consistency bound: the data (" + rec +
                   ") asks for a value this body cannot have; no standard deviation";
    } else if (!free.empty()) {
      en.identified = true;
      en.comment = "identified from " + rec + ", std " + g4(en.std) + " " + en.unit;
      if (!held.empty())
        en.comment += ", given " + held_list(3) +
                      (held.size() == 1 ? " held at the config's value" : " held at the config's values");
    } else {
      en.std = 0;
      std::string why;
      for (std::size_t k = 0; k < held.size() && k < 2; ++k) {
        const int c = held[k];
        std::string in;
        for (int b = 0; b < e.base.rank && in.empty(); ++b)
          if (std::abs(e.base.K(b, c)) > 1e-9) in = e.base.names[static_cast<std::size_t>(b)];
        why += (k ? "; " : "") + e.layout.info(c).name + (in.empty() ? " moves no drive force" : " only seen in " + in);
      }
      if (held.empty()) why = "a constant of the model";
      const bool moved = std::abs(en.value - en.config) > 1e-9 + 1e-6 * std::abs(en.config);
      en.comment = std::string(moved ? "held near the config's value (moved by " + g4(en.value - en.config) + " " +
                                           en.unit + " to stay physically consistent)"
                                     : "held at the config's value") +
                   ": not identifiable (" + why + ")";
    }
    o.entries.push_back(en);
  }
  return o;
}

std::string overlay_yaml(const IdentifiedOverlay& o) {
  std::map<std::string, const OverlayEntry*> by;
  for (const OverlayEntry& e : o.entries) by[e.name] = &e;
  std::string y;
  y += "# pkm-identify estimate: the machine's bodies and friction identified from a recording, as an\n";
  y += "# overlay of the config (pkmd --config " + escaped(o.config) + " --overlay <this file>). SI units,\n";
  y += "# the config's frames. Each value says whether the recording determined it (with its std) or it\n";
  y += "# is the config's value, held because the drive forces cannot tell it apart.\n";
  y += "identified:\n";
  y += "  from_recording: " + quoted(o.recording) + "\n";
  y += "  config: " + quoted(o.config) + "\n";
  y += "  condition_number: " + shortest(o.condition_number) + "  # of the column-scaled weighted base regressor\n";
  y += "  samples: " + std::to_string(o.samples) + "  # kept instants (" + std::to_string(o.equations) +
       " drive equations)\n";
  y += "  filter_cutoff_hz: " + shortest(o.cutoff_hz) + "  # zero-phase 4th-order Butterworth on q and f [Hz]\n";
  y += "  date: " + quoted(o.date) + "\n";
  auto scalar = [&](const std::string& indent, const std::string& key, const std::string& name) {
    const OverlayEntry& e = *by.at(name);
    y += indent + key + ": " + shortest(e.value) + "  # " + e.comment + "\n";
  };
  auto list = [&](const std::string& indent, const std::string& key, const std::string& name, int n) {
    y += indent + key + ":\n";
    for (int i = 0; i < n; ++i) {
      const OverlayEntry& e = *by.at(name + "[" + std::to_string(i) + "]");
      y += indent + "  - " + shortest(e.value) + "  # " + e.comment + "\n";
    }
  };
  y += "machine:\n  bodies:\n";
  y += "    platform:  # with everything mounted on it (the payload too)\n";
  scalar("      ", "mass", "platform.mass");
  list("      ", "com", "platform.com", 3);
  list("      ", "inertia", "platform.inertia", 3);
  list("      ", "inertia_products", "platform.inertia_products", 3);
  y += "    ring:\n";
  scalar("      ", "mass", "ring.mass");
  list("      ", "inertia", "ring.inertia", 3);
  y += "    stator:\n";
  scalar("      ", "mass", "stator.mass");
  scalar("      ", "com_from_base_joint", "stator.com_from_base_joint");
  list("      ", "inertia", "stator.inertia", 3);
  y += "    slider:\n";
  scalar("      ", "mass", "slider.mass");
  scalar("      ", "com_from_platform_joint", "slider.com_from_platform_joint");
  list("      ", "inertia", "slider.inertia", 3);
  y += "controller:\n  friction_estimate:\n";
  for (const char* k : {"coulomb", "viscous"}) {
    y += std::string("    ") + k + ":  # per drive 1..6\n";
    for (int j = 0; j < kNumStruts; ++j) {
      const OverlayEntry& e = *by.at("drive[" + std::to_string(j) + "]." + k);
      y += "      - " + shortest(e.value) + "  # " + e.comment + "\n";
    }
  }
  if (o.friction_offset) {
    y += "# Friction offsets per drive [N] (the controller has no such term; for information):\n";
    for (int j = 0; j < kNumStruts; ++j) {
      const OverlayEntry& e = *by.at("drive[" + std::to_string(j) + "].offset");
      y += "#   drive " + std::to_string(j + 1) + ": " + shortest(e.value) + "  (" + e.comment + ")\n";
    }
  }
  return y;
}

void write_new_file(const std::string& path, const std::string& text) {
  const std::string name = escaped(path);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int err = errno;
    if (err == EEXIST) throw Refusal(name + ": exists (identified.yaml is written to a new file only)");
    throw Refusal(name + ": cannot create: " + std::strerror(err));
  }
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t w = ::write(fd, text.data() + done, text.size() - done);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      const int err = errno;
      ::close(fd);
      ::unlink(path.c_str());
      throw Refusal(name + ": write failed: " + std::strerror(err));
    }
    done += static_cast<std::size_t>(w);
  }
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(path.c_str());
    throw Refusal(name + ": close failed: " + std::strerror(err));
  }
}

}  // namespace pkmd::ident
