// SPDX-License-Identifier: Apache-2.0
#pragma once
// Typed, located reading of one YAML configuration file, shared by every section's loader
// (machine here; gains, buses, plant, daemon on the floors above). A misread parameter
// moves a 19-body machine, so reading is strict: every value has a type, a unit and a
// range; a missing, mistyped, duplicated or unknown key is a ConfigError naming the file,
// the 1-based line and the dotted key path. Off the RT path only (it allocates and throws).
//
// Convention that makes sections composable: whoever creates a MapReader calls finish()
// on it (section() does this for you); a parse function handed a reader only reads its
// keys. A floor above can therefore add keys to a section that a floor below also reads.
//
// yaml-cpp appears in this header because the loaders of other floors use it; targets
// that include it link yaml-cpp themselves (pkmd::model links it privately).
#include <yaml-cpp/yaml.h>

#include <array>
#include <cstddef>
#include <initializer_list>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "pkmd/common/types.hpp"
#include "pkmd/model/config_error.hpp"

namespace pkmd::yaml {

// The interval a value must lie in. Printed in messages as "> 0 kg" or "in [100, 10000] Hz"
// so that the person editing the file sees what is accepted without reading the code.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false;
  bool hi_open = false;

  static constexpr Range any() { return {}; }
  static constexpr Range positive() { return {0.0, std::numeric_limits<double>::infinity(), true, false}; }
  static constexpr Range non_negative() { return {0.0, std::numeric_limits<double>::infinity(), false, false}; }
  static constexpr Range closed(double lo, double hi) { return {lo, hi, false, false}; }
  static constexpr Range open(double lo, double hi) { return {lo, hi, true, true}; }
  static constexpr Range left_open(double lo, double hi) { return {lo, hi, true, false}; }  // (lo, hi]

  bool contains(double v) const;
  bool unbounded() const;
  // "> 0 kg", ">= 0 N", "<= 5 m", "in [100, 10000] Hz", "in (0, 1)"; empty when unbounded.
  std::string describe(std::string_view unit) const;
};

// Physical bounds shared by every floor's parser: wide enough for any hexapod of this kind,
// narrow enough that a typo (1e300, a unit slip of 10^6) is refused on load instead of being
// simulated, planned with, or run.
namespace bounds {
inline constexpr Range length = Range::closed(-10.0, 10.0);            // positions, centres [m]
inline constexpr Range positive_length = Range::left_open(0.0, 10.0);  // [m]
inline constexpr Range mass = Range::left_open(0.0, 1e4);              // a body [kg]
inline constexpr Range added_mass = Range::closed(0.0, 1e4);           // a payload [kg]
inline constexpr Range inertia = Range::left_open(0.0, 1e4);           // principal moment [kg m^2]
inline constexpr Range added_inertia = Range::closed(0.0, 1e4);        // [kg m^2]
inline constexpr Range current = Range::left_open(0.0, 1e3);           // [A]
inline constexpr Range force_constant = Range::left_open(0.0, 1e4);    // [N/A]
inline constexpr Range coulomb = Range::closed(0.0, 1e4);              // friction force [N]
inline constexpr Range viscous = Range::closed(0.0, 1e5);              // [N s/m]
inline constexpr Range scale = Range::closed(0.0, 100.0);              // truth / nominal [-]
}  // namespace bounds

// Six significant digits for messages: 0.7 reads "0.7", not "0.69999999999999996".
std::string format_number(double v);

// The largest configuration file read [bytes]. The real one is about 10 KB; the bound is
// what keeps /dev/zero or a runaway generator from filling the daemon's (locked) memory.
inline constexpr std::size_t kMaxConfigBytes = std::size_t{1} << 20;

// Lists and mappings nested deeper than this are refused: the configuration needs six
// levels, and every reader of the tree (yaml-cpp's, ours) recurses per level.
inline constexpr int kMaxNestingDepth = 32;
// Most keys, values and collections one configuration may have (config/palida.yaml has about
// 600): yaml-cpp looks a key up by a linear scan, so interpreting a mapping of n keys costs
// n^2 (a 1 MiB file of 200,000 keys took 50 s, and a reload of it held the supervisor as
// long). Counted while the text is scanned, before anything is built.
inline constexpr int kMaxNodes = 20000;

// The file's text; ConfigError(path, 0, "", why) if it cannot be opened or read, is not a
// regular file (a FIFO, a device, a directory: checked on the opened descriptor), or has more
// than max_bytes, also if it grows past them while being read. Never blocks on a FIFO or a
// device: the supervisor reads configurations between cycles of its own loop.
// `what` names the file in the messages ("cannot open the overlay: ..."): "the configuration"
// unless given. An empty name or one with a NUL byte is refused (open() would read another).
std::string read_text_file(const std::string& path, std::size_t max_bytes = kMaxConfigBytes);
std::string read_text_file(const std::string& path, std::string_view what, std::size_t max_bytes = kMaxConfigBytes);

// Exactly one YAML document (empty text gives a null node, read as an empty mapping).
// Syntax errors become ConfigError(file, line of the error, "", yaml-cpp's message).
YAML::Node parse_text(const std::string& text, const std::string& file);

// A scalar as MapReader reads it (for comparing files by meaning, not by spelling): a number
// is a plain decimal or 0x-hexadecimal scalar ("0x181" is 385), a boolean a plain true/false
// in any case; nullopt when the node is not that.
std::optional<double> number_value(const YAML::Node& n);
std::optional<bool> boolean_value(const YAML::Node& n);

// A yaml-cpp exception as the one error type of configuration loading, at its mark's line.
ConfigError to_config_error(const YAML::Exception& e, const std::string& file);

// A YAML mapping together with where it came from, reading its keys by name.
class MapReader {
 public:
  // node: a mapping, or null (an empty section, read as a mapping without keys);
  // anything else is a ConfigError at `line`. path: the mapping's dotted key path ("" for
  // the document root). line: 1-based line of the key that introduced the mapping.
  MapReader(const YAML::Node& node, std::string file, std::string path, int line);

  // The document root: path "", line 0 (errors about absent top-level keys have no line).
  static MapReader document(const YAML::Node& root, std::string file);

  const std::string& file() const noexcept { return file_; }
  const std::string& path() const noexcept { return path_; }
  int line() const noexcept { return line_; }

  std::string key_path(std::string_view key) const;                 // path + "." + key
  bool has(std::string_view key) const;                             // present (does not count as read)
  int line_of(std::string_view key) const;                          // the key's line, or this mapping's if absent
  int element_line(std::string_view key, std::size_t index) const;  // line of key[index]

  // --- scalars ------------------------------------------------------------------------
  // Numbers must be finite plain scalars: a quoted "12" is a string in YAML and is refused,
  // so is ".inf". unit: what the number is measured in ("kg", "N s/m"; "" if none).
  double number(std::string_view key, std::string_view unit, Range range = Range::any());
  double number_or(std::string_view key, double fallback, std::string_view unit, Range range = Range::any());
  // Decimal or 0x-prefixed hexadecimal (CAN identifiers); "2.0" is not an integer.
  long long integer(std::string_view key, std::string_view unit, Range range = Range::any());
  long long integer_or(std::string_view key, long long fallback, std::string_view unit, Range range = Range::any());
  bool boolean(std::string_view key);
  bool boolean_or(std::string_view key, bool fallback);
  std::string string(std::string_view key);
  std::string string_or(std::string_view key, std::string fallback);

  // One of a fixed set of words, e.g. choice<Mode>("mode", {{"pid", Mode::pid}, ...}).
  template <class E>
  E choice(std::string_view key, std::initializer_list<std::pair<std::string_view, E>> options) {
    std::vector<std::string_view> names;
    names.reserve(options.size());
    for (const auto& o : options) names.push_back(o.first);
    return (options.begin() + static_cast<std::ptrdiff_t>(choose(key, names)))->second;
  }

  // --- lists of numbers ---------------------------------------------------------------
  // A list of exactly N numbers, each in range, e.g. vector<6>("home_pose", ...).
  template <int N>
  Eigen::Matrix<double, N, 1> vector(std::string_view key, std::string_view unit, Range range = Range::any()) {
    Eigen::Matrix<double, N, 1> v;
    read_numbers(key, static_cast<std::size_t>(N), unit, range, v.data());
    return v;
  }
  Vec3 vec3(std::string_view key, std::string_view unit, Range range = Range::any()) {
    return vector<3>(key, unit, range);
  }
  // A list of exactly N points [x, y, z], e.g. the six joint centres.
  template <std::size_t N>
  std::array<Vec3, N> vec3_list(std::string_view key, std::string_view unit, Range range = Range::any()) {
    std::array<Vec3, N> v;
    read_vec3_list(key, N, unit, range, v.data());
    return v;
  }

  // --- nested sections ----------------------------------------------------------------
  MapReader map(std::string_view key);  // required sub-mapping
  std::optional<MapReader> optional_map(std::string_view key);
  // A list of mappings (e.g. one per CAN bus); element i has path "key[i]".
  std::vector<MapReader> map_list(std::string_view key, std::size_t min_count = 0,
                                  std::size_t max_count = std::numeric_limits<std::size_t>::max());

  // The preferred way to read a sub-section: parse(reader), then the unknown-key check.
  // Returns what parse returns.
  template <class F>
  auto section(std::string_view key, F&& parse) {
    MapReader sub = map(key);
    if constexpr (std::is_void_v<std::invoke_result_t<F&, MapReader&>>) {
      parse(sub);
      sub.finish();
    } else {
      auto result = parse(sub);
      sub.finish();
      return result;
    }
  }

  // --- errors -------------------------------------------------------------------------
  // For checks across keys (min < max, joints apart): the error names key and its line.
  [[noreturn]] void fail(std::string_view key, const std::string& message) const;
  [[noreturn]] void fail_element(std::string_view key, std::size_t index, const std::string& message) const;

  // Every key present must have been read: a misspelt optional key would otherwise be
  // silently replaced by its default (a gain of 0 instead of the one typed). Idempotent.
  void finish() const;

 private:
  struct Entry {
    std::string name;
    int key_line = 0;
    YAML::Node value;
    bool read = false;
  };

  Entry* lookup(std::string_view key);  // records key as known; marks the entry read
  const Entry* peek(std::string_view key) const;
  // The entry, or a "missing" ConfigError saying `expected` (with a hint at a near miss).
  Entry& require(std::string_view key, const std::string& expected);
  std::size_t choose(std::string_view key, const std::vector<std::string_view>& names);
  void read_numbers(std::string_view key, std::size_t n, std::string_view unit, Range range, double* out);
  void read_vec3_list(std::string_view key, std::size_t n, std::string_view unit, Range range, Vec3* out);
  [[noreturn]] void fail_at(int line, const std::string& path, const std::string& message) const;
  // "missing; expected ...", naming an unread key of this mapping that looks like a misspelling.
  [[noreturn]] void fail_missing(std::string_view key, const std::string& expected) const;

  std::string file_;
  std::string path_;
  int line_;
  std::vector<Entry> entries_;      // in file order
  std::vector<std::string> known_;  // every key asked for, present or not
};

}  // namespace pkmd::yaml
