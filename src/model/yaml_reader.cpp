// SPDX-License-Identifier: Apache-2.0
#include "pkmd/model/yaml_reader.hpp"

#include "pkmd/model/regular_file.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <sstream>
#include <system_error>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <yaml-cpp/depthguard.h>
#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/parser.h>

namespace pkmd::yaml {
namespace {

// yaml-cpp marks are 0-based; a null node (an empty value) has no useful mark of its own.
int node_line(const YAML::Node& n, int fallback) {
  if (!n.IsDefined() || n.IsNull()) return fallback;
  const YAML::Mark m = n.Mark();
  return m.is_null() ? fallback : m.line + 1;
}

// yaml-cpp tags non-plain (quoted) scalars "!": "12" is then a string, not a number.
bool is_quoted(const YAML::Node& n) { return n.Tag() == "!"; }

std::string describe(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null: return "nothing";
    case YAML::NodeType::Sequence:
      return "a list of " + std::to_string(n.size()) + (n.size() == 1 ? " entry" : " entries");
    case YAML::NodeType::Map: return "a mapping";
    case YAML::NodeType::Scalar: return (is_quoted(n) ? "the quoted string \"" : "\"") + n.Scalar() + "\"";
    case YAML::NodeType::Undefined: break;
  }
  return "an undefined value";
}

std::string in_unit(std::string_view unit) { return unit.empty() ? std::string() : " in " + std::string(unit); }

std::string range_clause(Range range) { return range.unbounded() ? std::string() : ", " + range.describe(""); }

std::string with_unit(double v, std::string_view unit) {
  return unit.empty() ? format_number(v) : format_number(v) + " " + std::string(unit);
}

// YAML allows a leading '+', from_chars does not.
std::string_view strip_plus(std::string_view s) {
  if (s.size() > 1 && s.front() == '+' && s[1] != '-' && s[1] != '+') s.remove_prefix(1);
  return s;
}

// Locale-independent and whole-token: "12kg" and "1,5" are refused rather than read as 12
// and 1. from_chars would accept "inf" and "nan" spelled out; no parameter is either.
std::optional<double> to_double(const YAML::Node& n) {
  if (!n.IsScalar() || is_quoted(n)) return std::nullopt;
  const std::string_view s = strip_plus(n.Scalar());
  double v = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<long long> to_integer(const YAML::Node& n) {
  if (!n.IsScalar() || is_quoted(n)) return std::nullopt;
  std::string_view s = strip_plus(n.Scalar());
  int base = 10;
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    s.remove_prefix(2);
    base = 16;
  }
  long long v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v, base);
  if (ec != std::errc() || end != s.data() + s.size() || s.empty()) return std::nullopt;
  return v;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// Levenshtein distance, case-insensitive: enough to tell "viscus" from "viscous".
std::size_t edit_distance(std::string_view a_in, std::string_view b_in) {
  const std::string a = lower(a_in);
  const std::string b = lower(b_in);
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0u : 1u)});
      diag = up;
    }
  }
  return row[b.size()];
}

// Close enough to be a typo of each other: one edit for short names, two for longer ones.
bool near_miss(std::string_view a, std::string_view b) {
  const std::size_t allowed = std::min(a.size(), b.size()) <= 4 ? 1 : 2;
  return edit_distance(a, b) <= allowed;
}

std::string join(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

}  // namespace

std::optional<double> number_value(const YAML::Node& n) {
  if (const std::optional<long long> i = to_integer(n)) return static_cast<double>(*i);
  return to_double(n);
}

std::optional<bool> boolean_value(const YAML::Node& n) {
  if (!n.IsScalar() || is_quoted(n)) return std::nullopt;
  // YAML 1.2's booleans only: 'yes'/'on' are strings there, and a reader of the file
  // should not have to know which YAML version the loader speaks.
  const std::string s = lower(n.Scalar());
  if (s == "true") return true;
  if (s == "false") return false;
  return std::nullopt;
}

// --- Range ------------------------------------------------------------------------------

bool Range::contains(double v) const {
  const bool above = lo_open ? v > lo : v >= lo;
  const bool below = hi_open ? v < hi : v <= hi;
  return above && below;
}

bool Range::unbounded() const { return std::isinf(lo) && std::isinf(hi); }

std::string Range::describe(std::string_view unit) const {
  const std::string u = unit.empty() ? std::string() : " " + std::string(unit);
  const bool has_lo = !std::isinf(lo);
  const bool has_hi = !std::isinf(hi);
  if (has_lo && has_hi) {
    return std::string("in ") + (lo_open ? "(" : "[") + format_number(lo) + ", " + format_number(hi) +
           (hi_open ? ")" : "]") + u;
  }
  if (has_lo) return (lo_open ? "> " : ">= ") + format_number(lo) + u;
  if (has_hi) return (hi_open ? "< " : "<= ") + format_number(hi) + u;
  return {};
}

std::string format_number(double v) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 6);
  return std::string(buf, res.ptr);
}

// --- files and documents ----------------------------------------------------------------

std::string read_text_file(const std::string& path, std::size_t max_bytes) {
  const auto refuse = [&](const std::string& why) { return ConfigError(path, 0, "", why); };
  RegularFileRead r = read_regular_file(path, max_bytes);
  const auto too_big = [&](const std::string& size) {
    return refuse("the configuration is " + size + ", more than a configuration file may have (limit " +
                  describe_size(max_bytes) + ")");
  };
  switch (r.status) {
    case RegularFileRead::Status::ok: return std::move(r.text);
    case RegularFileRead::Status::cannot_open:
      throw refuse("cannot open the configuration: " + std::generic_category().message(r.err));
    case RegularFileRead::Status::not_regular:
      throw refuse(std::string("cannot read the configuration: it is ") + file_kind(r.mode) + ", not a regular file");
    case RegularFileRead::Status::too_big: throw too_big(describe_size(r.size));
    case RegularFileRead::Status::grew:
      throw too_big("more than " + describe_size(max_bytes) + " (it grew while being read)");
    case RegularFileRead::Status::read_error:
      throw refuse("cannot read the configuration: " + std::generic_category().message(r.err));
  }
  throw refuse("cannot read the configuration");
}

namespace {
ConfigError too_deep(const std::string& file, int line) {
  return ConfigError(file, line, "",
                     "lists and mappings nested too deeply: more than " + std::to_string(kMaxNestingDepth) +
                         " levels (the configuration needs six)");
}

// Counts the documents of a YAML stream without building them (yaml-cpp's public event
// interface), remembering where the second one starts, and refuses nesting deeper than
// kMaxNestingDepth where it happens (yaml-cpp's own guard, at 500, says only "bad file").
class DocumentCounter final : public YAML::EventHandler {
 public:
  explicit DocumentCounter(const std::string& file) : file_(file) {}
  int documents = 0;
  int second_line = 0;  // 1-based
  void OnDocumentStart(const YAML::Mark& mark) override {
    if (++documents == 2) second_line = mark.is_null() ? 0 : mark.line + 1;
  }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark& mark, YAML::anchor_t) override { count(mark); }
  void OnAlias(const YAML::Mark& mark, YAML::anchor_t) override { count(mark); }
  void OnScalar(const YAML::Mark& mark, const std::string&, YAML::anchor_t, const std::string&) override {
    count(mark);
  }
  void OnSequenceStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {
    count(mark);
    deeper(mark);
  }
  void OnSequenceEnd() override { --depth_; }
  void OnMapStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {
    count(mark);
    deeper(mark);
  }
  void OnMapEnd() override { --depth_; }

 private:
  void deeper(const YAML::Mark& mark) {
    if (++depth_ > kMaxNestingDepth) throw too_deep(file_, mark.is_null() ? 0 : mark.line + 1);
  }
  void count(const YAML::Mark& mark) {
    if (++nodes_ > kMaxNodes)
      throw ConfigError(file_, mark.is_null() ? 0 : mark.line + 1, "",
                        "more than " + std::to_string(kMaxNodes) +
                            " keys and values (a configuration has about 600): refused before it is interpreted");
  }
  const std::string& file_;
  int depth_ = 0;
  int nodes_ = 0;
};
}  // namespace

YAML::Node parse_text(const std::string& text, const std::string& file) {
  // The configuration is one document. Not YAML::LoadAll: on some malformed input (found by
  // fuzz_config, e.g. "!)t,rne") yaml-cpp 0.7's parser reports empty documents without end,
  // and LoadAll collects them until memory runs out. At most two documents are looked at.
  try {
    std::istringstream in(text);
    YAML::Parser parser(in);
    DocumentCounter counter(file);
    while (counter.documents < 2 && parser.HandleNextDocument(counter)) {}
    if (counter.documents > 1) {
      // yaml-cpp's Load would silently drop the second document and everything in it.
      throw ConfigError(file, counter.second_line, "",
                        "a second YAML document starts here ('---'): the configuration is one document");
    }
    if (counter.documents == 0) return YAML::Node(YAML::NodeType::Null);
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw to_config_error(e, file);
  }
}

ConfigError to_config_error(const YAML::Exception& e, const std::string& file) {
  const int line = e.mark.is_null() ? 0 : e.mark.line + 1;
  if (dynamic_cast<const YAML::DeepRecursion*>(&e) != nullptr) return too_deep(file, line);
  // Only the parser throws in practice, so its wording fits.
  return ConfigError(file, e.mark.is_null() ? 0 : e.mark.line + 1, "", "YAML syntax error: " + e.msg);
}

// --- MapReader --------------------------------------------------------------------------

MapReader::MapReader(const YAML::Node& node, std::string file, std::string path, int line)
    : file_(std::move(file)), path_(std::move(path)), line_(line) {
  if (!node.IsDefined() || node.IsNull()) return;
  if (!node.IsMap()) {
    fail_at(node_line(node, line_), path_, "expected a mapping (indented 'key: value' lines); got " + describe(node));
  }
  for (auto it = node.begin(); it != node.end(); ++it) {
    const YAML::Node key = it->first;
    const int kl = node_line(key, line_);
    if (!key.IsScalar()) fail_at(kl, path_, "expected a key name; got " + describe(key));
    std::string name = key.Scalar();
    for (const Entry& e : entries_) {
      if (e.name == name) {
        // yaml-cpp keeps both; which one a lookup finds is an accident of the library.
        fail_at(kl, key_path(name), "given twice (first on line " + std::to_string(e.key_line) + "): keep one of them");
      }
    }
    entries_.push_back(Entry{std::move(name), kl, it->second, false});
  }
}

MapReader MapReader::document(const YAML::Node& root, std::string file) {
  // Line 0 ("unknown"): a missing top-level section has no line, and the first key's
  // would point at an unrelated section.
  return MapReader(root, std::move(file), "", 0);
}

std::string MapReader::key_path(std::string_view key) const {
  return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
}

const MapReader::Entry* MapReader::peek(std::string_view key) const {
  for (const Entry& e : entries_) {
    if (e.name == key) return &e;
  }
  return nullptr;
}

MapReader::Entry* MapReader::lookup(std::string_view key) {
  if (std::find(known_.begin(), known_.end(), key) == known_.end()) known_.emplace_back(key);
  for (Entry& e : entries_) {
    if (e.name == key) {
      e.read = true;
      return &e;
    }
  }
  return nullptr;
}

bool MapReader::has(std::string_view key) const { return peek(key) != nullptr; }

int MapReader::line_of(std::string_view key) const {
  const Entry* e = peek(key);
  return e ? e->key_line : line_;
}

int MapReader::element_line(std::string_view key, std::size_t index) const {
  const Entry* e = peek(key);
  if (!e || !e->value.IsSequence() || index >= e->value.size()) return line_of(key);
  return node_line(e->value[index], e->key_line);
}

MapReader::Entry& MapReader::require(std::string_view key, const std::string& expected) {
  if (Entry* e = lookup(key)) {
    if (e->value.IsNull()) fail_at(e->key_line, key_path(key), "has no value; expected " + expected);
    return *e;
  }
  fail_missing(key, expected);
}

void MapReader::fail_missing(std::string_view key, const std::string& expected) const {
  std::string message = "missing; expected " + expected;
  for (const Entry& e : entries_) {
    const bool unclaimed = !e.read && std::find(known_.begin(), known_.end(), e.name) == known_.end();
    if (unclaimed && near_miss(e.name, key)) {
      message += " (is '" + e.name + "' on line " + std::to_string(e.key_line) + " a misspelling?)";
      break;
    }
  }
  fail_at(line_, key_path(key), message);
}

void MapReader::fail_at(int line, const std::string& path, const std::string& message) const {
  throw ConfigError(file_, line, path, message);
}

void MapReader::fail(std::string_view key, const std::string& message) const {
  fail_at(line_of(key), key_path(key), message);
}

void MapReader::fail_element(std::string_view key, std::size_t index, const std::string& message) const {
  fail_at(element_line(key, index), key_path(key) + "[" + std::to_string(index) + "]", message);
}

double MapReader::number(std::string_view key, std::string_view unit, Range range) {
  const std::string expected = "a number" + in_unit(unit) + range_clause(range);
  const Entry& e = require(key, expected);
  const std::optional<double> v = to_double(e.value);
  if (!v) fail_at(e.key_line, key_path(key), "expected " + expected + "; got " + describe(e.value));
  if (!range.contains(*v)) {
    fail_at(e.key_line, key_path(key), "must be " + range.describe(unit) + "; got " + with_unit(*v, unit));
  }
  return *v;
}

double MapReader::number_or(std::string_view key, double fallback, std::string_view unit, Range range) {
  if (has(key)) return number(key, unit, range);
  lookup(key);  // still a key of this section for finish() and its messages
  return fallback;
}

long long MapReader::integer(std::string_view key, std::string_view unit, Range range) {
  const std::string expected = "an integer" + in_unit(unit) + range_clause(range);
  const Entry& e = require(key, expected);
  const std::optional<long long> v = to_integer(e.value);
  if (!v) fail_at(e.key_line, key_path(key), "expected " + expected + "; got " + describe(e.value));
  const double d = static_cast<double>(*v);
  if (!range.contains(d)) {
    fail_at(e.key_line, key_path(key), "must be " + range.describe(unit) + "; got " + with_unit(d, unit));
  }
  return *v;
}

long long MapReader::integer_or(std::string_view key, long long fallback, std::string_view unit, Range range) {
  if (has(key)) return integer(key, unit, range);
  lookup(key);
  return fallback;
}

bool MapReader::boolean(std::string_view key) {
  const std::string expected = "true or false";
  const Entry& e = require(key, expected);
  if (const std::optional<bool> b = boolean_value(e.value)) return *b;
  fail_at(e.key_line, key_path(key), "expected " + expected + "; got " + describe(e.value));
}

bool MapReader::boolean_or(std::string_view key, bool fallback) {
  if (has(key)) return boolean(key);
  lookup(key);
  return fallback;
}

std::string MapReader::string(std::string_view key) {
  const std::string expected = "a text value";
  const Entry& e = require(key, expected);
  if (!e.value.IsScalar()) fail_at(e.key_line, key_path(key), "expected " + expected + "; got " + describe(e.value));
  return e.value.Scalar();
}

std::string MapReader::string_or(std::string_view key, std::string fallback) {
  if (has(key)) return string(key);
  lookup(key);
  return fallback;
}

std::size_t MapReader::choose(std::string_view key, const std::vector<std::string_view>& names) {
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "" : ", ") + std::string(n);
  const std::string expected = "one of: " + list;
  const Entry& e = require(key, expected);
  if (e.value.IsScalar()) {
    const std::string& s = e.value.Scalar();
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (names[i] == s) return i;
    }
  }
  fail_at(e.key_line, key_path(key), "expected " + expected + "; got " + describe(e.value));
}

void MapReader::read_numbers(std::string_view key, std::size_t n, std::string_view unit, Range range, double* out) {
  const std::string expected = "a list of " + std::to_string(n) + " numbers" + in_unit(unit) + range_clause(range);
  const Entry& e = require(key, expected);
  const std::string path = key_path(key);
  if (!e.value.IsSequence() || e.value.size() != n) {
    fail_at(e.key_line, path, "expected " + expected + "; got " + describe(e.value));
  }
  for (std::size_t i = 0; i < n; ++i) {
    const YAML::Node item = e.value[i];
    const int line = node_line(item, e.key_line);
    const std::string item_path = path + "[" + std::to_string(i) + "]";
    const std::optional<double> v = to_double(item);
    if (!v) fail_at(line, item_path, "expected a number" + in_unit(unit) + "; got " + describe(item));
    if (!range.contains(*v)) {
      fail_at(line, item_path, "must be " + range.describe(unit) + "; got " + with_unit(*v, unit));
    }
    out[i] = *v;
  }
}

void MapReader::read_vec3_list(std::string_view key, std::size_t n, std::string_view unit, Range range, Vec3* out) {
  const std::string expected = "a list of " + std::to_string(n) + " points [x, y, z]" + in_unit(unit);
  const Entry& e = require(key, expected);
  const std::string path = key_path(key);
  if (!e.value.IsSequence() || e.value.size() != n) {
    fail_at(e.key_line, path, "expected " + expected + "; got " + describe(e.value));
  }
  for (std::size_t i = 0; i < n; ++i) {
    const YAML::Node item = e.value[i];
    const int line = node_line(item, e.key_line);
    const std::string item_path = path + "[" + std::to_string(i) + "]";
    if (!item.IsSequence() || item.size() != 3) {
      fail_at(line, item_path, "expected a point [x, y, z]" + in_unit(unit) + "; got " + describe(item));
    }
    for (Eigen::Index k = 0; k < 3; ++k) {
      const YAML::Node c = item[static_cast<std::size_t>(k)];
      const std::string c_path = item_path + "[" + std::to_string(k) + "]";
      const std::optional<double> v = to_double(c);
      if (!v) fail_at(node_line(c, line), c_path, "expected a number" + in_unit(unit) + "; got " + describe(c));
      if (!range.contains(*v)) {
        fail_at(node_line(c, line), c_path, "must be " + range.describe(unit) + "; got " + with_unit(*v, unit));
      }
      out[i](k) = *v;
    }
  }
}

MapReader MapReader::map(std::string_view key) {
  const Entry* e = lookup(key);
  if (!e) fail_missing(key, "a section (indented 'key: value' lines)");
  return MapReader(e->value, file_, key_path(key), e->key_line);
}

std::optional<MapReader> MapReader::optional_map(std::string_view key) {
  const Entry* e = lookup(key);
  if (!e) return std::nullopt;
  return MapReader(e->value, file_, key_path(key), e->key_line);
}

std::vector<MapReader> MapReader::map_list(std::string_view key, std::size_t min_count, std::size_t max_count) {
  std::string expected = "a list of sections ('- key: value' items)";
  if (min_count > 0 || max_count != std::numeric_limits<std::size_t>::max()) {
    expected += max_count == std::numeric_limits<std::size_t>::max()
                    ? ", at least " + std::to_string(min_count)
                    : ", " + std::to_string(min_count) + " to " + std::to_string(max_count);
  }
  const Entry& e = require(key, expected);
  const std::string path = key_path(key);
  if (!e.value.IsSequence() || e.value.size() < min_count || e.value.size() > max_count) {
    fail_at(e.key_line, path, "expected " + expected + "; got " + describe(e.value));
  }
  std::vector<MapReader> items;
  items.reserve(e.value.size());
  for (std::size_t i = 0; i < e.value.size(); ++i) {
    const YAML::Node item = e.value[i];
    const int line = node_line(item, e.key_line);
    if (!item.IsMap()) {
      fail_at(line, path + "[" + std::to_string(i) + "]", "expected a section; got " + describe(item));
    }
    items.emplace_back(item, file_, path + "[" + std::to_string(i) + "]", line);
  }
  return items;
}

void MapReader::finish() const {
  for (const Entry& e : entries_) {
    if (e.read) continue;
    std::string message = "unknown key";
    for (const auto& k : known_) {
      if (near_miss(e.name, k)) {
        message += "; did you mean '" + k + "'?";
        break;
      }
    }
    const std::string where = path_.empty() ? "the top level" : "'" + path_ + "'";
    message += known_.empty() ? " (" + where + " takes no keys)" : " (" + where + " takes: " + join(known_) + ")";
    fail_at(e.key_line, key_path(e.name), message);
  }
}

}  // namespace pkmd::yaml
