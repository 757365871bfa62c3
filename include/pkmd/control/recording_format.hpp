// SPDX-License-Identifier: Apache-2.0
#pragma once
// The recording's CSV layout, written by pkmd's recorder (`pkmctl record`), its flight recorder
// and `pkm-sim --record`, read by pkm-identify and pkm-report: one place, so that writers and
// readers agree (docs/recordings.md).
//
//   t_s,state,mode,qd1_m..qd6_m,q1_m..q6_m,e1_m..e6_m,i1_A..i6_A,fresh,cycle
//
// Every column names its unit after its last '_' (a plotting tool shows the name as it is):
// t_s: machine time [s]; state, mode: names; qd: desired strut lengths [m]; q: measured strut
// lengths [m] (the encoders'); e = qd - q [m]; i: the current commanded this cycle [A] (it acts
// from the next SYNC on: command_delay); fresh: bit j-1 set when drive j's position arrived this
// cycle; cycle: the RT cycle (consecutive unless samples are missing). Every number in the
// shortest form that reads back to the same double (std::to_chars).
//
// Recordings made before the units were in the names (legacy_header(): qd1..qd6, q1..q6,
// e1..e6, i1..i6) have the same columns in the same order and units; the readers accept both.
#include <array>
#include <charconv>
#include <cstdint>
#include <string>
#include <string_view>

#include "pkmd/common/types.hpp"

namespace pkmd::recording {

inline constexpr int kColumns = 3 + 4 * kNumStruts + 2;  // 29

// The per-drive column families in file order, each with its unit.
struct Family {
  const char* name;  // "qd", "q", "e", "i"
  const char* unit;  // "m" or "A"
};
inline constexpr std::array<Family, 4> kFamilies{{{"qd", "m"}, {"q", "m"}, {"e", "m"}, {"i", "A"}}};

// The column of `family` for drive `drive` (1..6): "e3_m"; legacy_column: "e3".
inline std::string legacy_column(const Family& family, int drive) {
  std::string c = family.name;
  c += std::to_string(drive);
  return c;
}
inline std::string column(const Family& family, int drive) {
  std::string c = legacy_column(family, drive);
  c += '_';
  c += family.unit;
  return c;
}

namespace detail {
inline std::string header(bool units) {
  std::string h = "t_s,state,mode";
  for (const Family& f : kFamilies)
    for (int j = 1; j <= kNumStruts; ++j) {
      h += ',';
      h += units ? column(f, j) : legacy_column(f, j);
    }
  return h + ",fresh,cycle";
}
}  // namespace detail

// The header row the writers write (without its newline).
inline std::string header() { return detail::header(true); }
// The header of recordings made before the units were in the names (read, never written).
inline std::string legacy_header() { return detail::header(false); }

inline void append(std::string& out, double x) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  out.append(buf, r.ptr);
}
inline void append(std::string& out, std::uint64_t x) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  out.append(buf, r.ptr);
}

using Six = std::array<double, kNumStruts>;

// One row without its newline.
inline void append_row(std::string& out, double t, std::string_view state, std::string_view mode, const Six& q_d,
                       const Six& q, const Six& error, const Six& current, std::uint8_t fresh, std::uint64_t cycle) {
  append(out, t);
  out += ',';
  out += state;
  out += ',';
  out += mode;
  for (const Six* v : {&q_d, &q, &error, &current})
    for (double x : *v) {
      out += ',';
      append(out, x);
    }
  out += ',';
  append(out, static_cast<std::uint64_t>(fresh));
  out += ',';
  append(out, cycle);
}

}  // namespace pkmd::recording
