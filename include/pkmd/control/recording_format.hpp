#pragma once
// The recording's CSV layout, written by pkmd's recorder (`pkmctl record`) and by
// `pkm-sim --record`, read by pkm-identify: one place, so that writers and reader agree.
//
//   t_s,state,mode,qd1..qd6,q1..q6,e1..e6,i1..i6,fresh,cycle
//
// t_s: machine time [s]; state, mode: names; qd: desired strut lengths [m]; q: measured strut
// lengths [m] (the encoders'); e = qd - q [m]; i: the current commanded this cycle [A] (it acts
// from the next SYNC on: command_delay); fresh: bit j-1 set when drive j's position arrived this
// cycle; cycle: the RT cycle (consecutive unless samples are missing). Every number in the
// shortest form that reads back to the same double (std::to_chars).
#include <array>
#include <charconv>
#include <cstdint>
#include <string>
#include <string_view>

#include "pkmd/common/types.hpp"

namespace pkmd::recording {

inline constexpr int kColumns = 3 + 4 * kNumStruts + 2;  // 29

inline std::string header() {
  std::string h = "t_s,state,mode";
  for (const char* k : {"qd", "q", "e", "i"})
    for (int j = 1; j <= kNumStruts; ++j) h += std::string(",") + k + std::to_string(j);
  return h + ",fresh,cycle";
}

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
