// SPDX-License-Identifier: Apache-2.0
#pragma once
// What the tools' mains share: JSON output that never throws on the user's text, numeric
// options checked for a finite value in a stated range, --version, the exit codes (usage
// errors 2, the last-resort catch 70; include/pkmd/exit_codes.hpp) and their --help footer.
#include <CLI/CLI.hpp>
#include <array>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <nlohmann/json.hpp>
#include <numbers>
#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "pkmd/build_info.hpp"
#include "pkmd/exit_codes.hpp"

namespace pkmd::tools {

// j as one line of JSON. File names and the cells of a file are bytes, not necessarily
// UTF-8: an invalid sequence becomes U+FFFD instead of an exception that ends the tool.
inline std::string json_line(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

// Whether s is valid UTF-8, i.e. can go into JSON unchanged.
inline bool is_utf8(const std::string& s) {
  try {
    (void)nlohmann::json(s).dump();
    return true;
  } catch (const nlohmann::json::type_error&) {
    return false;
  }
}

// v for messages (%g: 1e308, 3.14159).
inline std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

// Whether `text` is a decimal or hexadecimal literal too large for a double (1e309): a finite
// number, out of range, not "not finite" as the inf it converts to. inf and nan are not.
inline bool too_large_for_a_double(const std::string& text) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  return end == text.c_str() + text.size() && errno == ERANGE && std::isinf(v);
}

// Why v is refused as `what` (e.g. "X = 1e308"), or empty: finite and in [lo, hi]. Finite
// first: a NaN passes every comparison, and 1e308 is out of range, not "non-finite". `text`:
// the value as typed, when there is one: 1e309 reads as inf, but is out of range too.
inline std::string range_error(const std::string& what, double v, double lo, double hi, const std::string& unit,
                               const std::string& text = {}) {
  const std::string range = "[" + num(lo) + ", " + num(hi) + "]" + (unit.empty() ? "" : " " + unit);
  if (!std::isfinite(v) && too_large_for_a_double(text))
    return what + " is out of range " + range + " (too large even for a double)";
  if (!std::isfinite(v)) return what + " is not a finite number (accepted: " + range + ")";
  if (v < lo || v > hi) return what + " is out of range " + range;
  return {};
}

// A CLI11 check: a finite number in [lo, hi]; CLI11 puts the option's name in front of the
// message. `name` labels the value (X for element 0 of --pose); empty: the value alone.
// (CLI::Range lets NaN through.)
inline CLI::Validator finite_in(double lo, double hi, const std::string& unit = "", const std::string& name = "") {
  return CLI::Validator(
      [=](std::string& in) -> std::string {
        double v = 0;
        const std::string what = name.empty() ? in : name + " = " + in;
        if (!CLI::detail::lexical_cast(in, v)) {
          if (too_large_for_a_double(in)) return range_error(what, HUGE_VAL, lo, hi, unit, in);
          return what + " is not a number";
        }
        return range_error(what, v, lo, hi, unit, in);
      },
      "finite in [" + num(lo) + ", " + num(hi) + "]");
}

// A CLI11 check for an option (or argument) that names something (`what`: "file", "group"): an
// empty value names none, and was taken as "not given" (the built-in machine for --config, no
// recording for --record, the default socket for pkmd --socket): refused, a usage error naming
// the option. `max_bytes`: a longer value is refused too (0: no bound; a socket's address has
// 107 bytes).
inline CLI::Validator a_name(const std::string& what, std::size_t max_bytes = 0) {
  return CLI::Validator(
      [=](std::string& in) -> std::string {
        if (in.empty()) return "an empty value names no " + what + ": give one (or leave the option out)";
        if (max_bytes > 0 && in.size() > max_bytes)
          return "the value has " + std::to_string(in.size()) + " bytes, more than the " + std::to_string(max_bytes) +
                 " it may have";
        return {};
      },
      "");
}
// A file or a directory.
inline CLI::Validator a_path(std::size_t max_bytes = 0) { return a_name("file", max_bytes); }

// The same check on each element of a vector option (names[i] labels element i); the ranges
// belong in the option's help text (six of them in the type column would be unreadable).
template <std::size_t N>
void finite_each(CLI::Option* opt, const std::array<const char*, N>& names, const std::array<double, N>& limit,
                 const std::array<const char*, N>& unit) {
  for (std::size_t i = 0; i < N; ++i)
    opt->check(
        finite_in(-limit[i], limit[i], unit[i], names[i]).application_index(static_cast<int>(i)).description(""));
}

// A pose X Y Z A B C within what pkmd takes in a move: |X|, |Y|, |Z| <= 10 m (a pose typed in
// mm is caught), |A|, |B|, |C| <= pi (cardan angles; beyond is ambiguous).
inline constexpr std::array<const char*, 6> kPoseNames = {"X", "Y", "Z", "A", "B", "C"};
inline constexpr std::array<double, 6> kPoseLimits = {10, 10, 10, std::numbers::pi, std::numbers::pi, std::numbers::pi};
inline constexpr std::array<const char*, 6> kPoseUnits = {"m", "m", "m", "rad", "rad", "rad"};

// A CLI11 check: an unsigned decimal integer that fits in 64 bits (a seed). CLI11 reads "-1"
// into a std::uint64_t as 2^64-1; this refuses a sign, a fraction and an overflow instead.
inline CLI::Validator unsigned_64() {
  return CLI::Validator(
      [](std::string& in) -> std::string {
        std::uint64_t v = 0;
        const char* end = in.data() + in.size();
        const auto [p, ec] = std::from_chars(in.data(), end, v);
        if (in.empty() || ec != std::errc() || p != end || !std::isdigit(static_cast<unsigned char>(in[0])))
          return in + " is not an integer in [0, 18446744073709551615]";
        return {};
      },
      "UINT64");
}

// --version: one line, "<tool> 0.1.0 (git 1a2b3c4)" (the commit when built from a checkout),
// on stdout, exit 0.
inline void add_version_flag(CLI::App& app, std::string_view tool) {
  app.set_version_flag("--version", build_info::version_line(tool),
                       "print the version (and the git commit it was built from) and exit");
}

// One exit code of a tool and what it means there, for the --help footer.
struct ExitCodeRow {
  int code;
  const char* meaning;
};

// "Exit codes:" and a line per code: what every tool's --help (and so its man page) ends with.
inline std::string exit_codes_text(std::initializer_list<ExitCodeRow> rows) {
  std::string s = "Exit codes:";
  for (const ExitCodeRow& r : rows) {
    char code[16];
    std::snprintf(code, sizeof code, "\n  %-4d", r.code);
    s.append(code).append(r.meaning);
  }
  return s;
}

// The footer of --help: `text` (may be empty), then the exit codes.
inline void set_footer(CLI::App& app, const std::string& text, std::initializer_list<ExitCodeRow> rows) {
  app.footer(text.empty() ? exit_codes_text(rows) : text + "\n\n" + exit_codes_text(rows));
}

// Parses the command line: nullopt to go on, else the exit code: 0 after --help or
// --version, 2 (exit_code::usage) for a bad command line, the message naming the option on
// stderr. CLI11's own codes (105 and so on) never leak out.
inline std::optional<int> parse_command_line(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
    return std::nullopt;
  } catch (const CLI::ParseError& e) {
    // CLI11 answers --help and --version (and checks what is required) before it looks at
    // what is left over: `--bogus --version` printed the version, exit 0, and `pkmctl
    // --no-such-option` said "A subcommand is required". An unknown option or argument is a
    // usage error whatever else is given, and the mistake to name.
    const bool answers = e.get_exit_code() == 0;  // CallForHelp, CallForAllHelp, CallForVersion
    if (answers || dynamic_cast<const CLI::RequiredError*>(&e) != nullptr)
      if (std::vector<std::string> extra = app.remaining(true); !extra.empty()) {
        (void)app.exit(CLI::ExtrasError(std::move(extra)));
        return exit_code::usage;
      }
    return app.exit(e) == 0 ? exit_code::ok : exit_code::usage;
  }
}

// Runs a tool's main; an exception nothing else caught is "<tool>: error: ..." and exit 70
// (EX_SOFTWARE: an internal error), never an abort.
template <class Body>
int guarded_main(const char* tool, Body&& body) noexcept {
  try {
    return body();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", tool, e.what());
  } catch (...) {
    std::fprintf(stderr, "%s: error: unexpected exception\n", tool);
  }
  return exit_code::software;
}

}  // namespace pkmd::tools
