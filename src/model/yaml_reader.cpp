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

// Code points that print nothing (or act on the text around them) but may sit in a key a
// person typed or pasted: C1 controls, the soft hyphen, zero-width spaces and joiners, bidi
// marks and overrides, line and paragraph separators, variation selectors, the byte order
// mark (U+FEFF: an editor shows none, yaml-cpp skips it only at the very start of the file).
bool invisible(char32_t cp) {
  return (cp >= 0x80 && cp <= 0x9F) || cp == 0xAD || cp == 0x34F || cp == 0x61C || cp == 0x115F || cp == 0x1160 ||
         cp == 0x180E || (cp >= 0x200B && cp <= 0x200F) || (cp >= 0x2028 && cp <= 0x202E) ||
         (cp >= 0x2060 && cp <= 0x206F) || cp == 0x3164 || (cp >= 0xFE00 && cp <= 0xFE0F) || cp == 0xFEFF ||
         cp == 0xFFA0 || (cp >= 0xFFF0 && cp <= 0xFFFB) || (cp >= 0xE0000 && cp <= 0xE0FFF);
}

// The length of the well-formed UTF-8 sequence at s[i] (no overlong forms, no surrogates,
// nothing above U+10FFFF), its code point in cp; 0 when the byte there does not start one.
std::size_t utf8_at(std::string_view s, std::size_t i, char32_t& cp) {
  const auto c = static_cast<unsigned char>(s[i]);
  std::size_t n = 0;
  char32_t min = 0;
  if (c >= 0xC2 && c <= 0xDF) {
    n = 2, cp = c & 0x1Fu, min = 0x80;
  } else if (c >= 0xE0 && c <= 0xEF) {
    n = 3, cp = c & 0x0Fu, min = 0x800;
  } else if (c >= 0xF0 && c <= 0xF4) {
    n = 4, cp = c & 0x07u, min = 0x10000;
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  for (std::size_t k = 1; k < n; ++k) {
    const auto cc = static_cast<unsigned char>(s[i + k]);
    if ((cc & 0xC0u) != 0x80u) return 0;
    cp = (cp << 6) | (cc & 0x3Fu);
  }
  if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
  return n;
}

// What an editor shows of a name: without control bytes, bytes that are not UTF-8 and
// invisible code points. Keys are compared on it for the "misspelling?" hints, so that a key
// behind a byte order mark or a zero-width space is named next to the key it was meant to be.
std::string visible_part(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x80) {
      if (c >= 0x20 && c != 0x7F) out += s[i];
      ++i;
      continue;
    }
    char32_t cp = 0;
    const std::size_t n = utf8_at(s, i, cp);
    if (n == 0) {
      ++i;  // not UTF-8: shown as \xNN in the message, no letter of the name
      continue;
    }
    if (!invisible(cp)) out.append(s.substr(i, n));
    i += n;
  }
  return out;
}

// For a hint naming a key or quoting a value that has bytes an editor does not show: "it
// has bytes that do not print, ...", "" when there are none.
std::string hidden_note(std::string_view s) {
  if (visible_part(s).size() == s.size()) return {};
  std::string note = "it has bytes that do not print, shown as \\xNN";
  if (s.find("\xEF\xBB\xBF") != std::string_view::npos)
    note += " (\\xEF\\xBB\\xBF is a UTF-8 byte order mark, which only the very start of a file may have)";
  return note;
}

// The note as a sentence after a question: " It has ... .", or "".
std::string hidden_sentence(std::string_view s) {
  std::string note = hidden_note(s);
  if (note.empty()) return note;
  note[0] = 'I';
  return " " + note + ".";
}

std::string describe(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null: return "nothing";
    case YAML::NodeType::Sequence:
      return "a list of " + std::to_string(n.size()) + (n.size() == 1 ? " entry" : " entries");
    case YAML::NodeType::Map: return "a mapping";
    case YAML::NodeType::Scalar:
      // Escaped here too (ConfigError escapes its whole text, idempotently), so that detail(),
      // which other floors quote from, is one printable line as well; long values are cut.
      return (is_quoted(n) ? "the quoted string \"" : "\"") + config_text(n.Scalar()) + "\"" +
             (hidden_note(n.Scalar()).empty() ? "" : " (" + hidden_note(n.Scalar()) + ")");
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

// Close enough to be a typo of each other, as an editor shows them (bytes that do not print
// left out): one edit for short names, two for longer ones. The distance, or nullopt.
std::optional<std::size_t> near_miss(std::string_view a_in, std::string_view b_in) {
  const std::string a = visible_part(a_in);
  const std::string b = visible_part(b_in);
  if (a.empty() || b.empty()) return std::nullopt;
  const std::size_t allowed = std::min(a.size(), b.size()) <= 4 ? 1 : 2;
  // The length difference bounds the distance from below: a long key costs nothing here.
  if ((a.size() > b.size() ? a.size() - b.size() : b.size() - a.size()) > allowed) return std::nullopt;
  const std::size_t d = edit_distance(a, b);
  if (d > allowed) return std::nullopt;
  return d;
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
  return read_text_file(path, "the configuration", max_bytes);
}

std::string read_text_file(const std::string& path, std::string_view what_in, std::size_t max_bytes) {
  const std::string what(what_in);
  const auto refuse = [&](const std::string& why) { return ConfigError(path, 0, "", why); };
  // open() would read "" as no such file and a name with a NUL as the name up to it (another
  // file): neither names the file meant.
  if (path.empty()) throw refuse("cannot open " + what + ": the file name is empty");
  if (path.find('\0') != std::string::npos) throw refuse("cannot open " + what + ": the file name contains a NUL byte");
  RegularFileRead r = read_regular_file(path, max_bytes);
  const auto too_big = [&](const std::string& size) {
    return refuse(what + " is " + size + ", more than a configuration file may have (limit " +
                  describe_size(max_bytes) + ")");
  };
  switch (r.status) {
    case RegularFileRead::Status::ok: return std::move(r.text);
    case RegularFileRead::Status::cannot_open:
      throw refuse("cannot open " + what + ": " + std::generic_category().message(r.err));
    case RegularFileRead::Status::not_regular:
      throw refuse("cannot read " + what + ": it is " + file_kind(r.mode) + ", not a regular file");
    case RegularFileRead::Status::too_big: throw too_big(describe_size(r.size));
    case RegularFileRead::Status::grew:
      throw too_big("more than " + describe_size(max_bytes) + " (it grew while being read)");
    case RegularFileRead::Status::read_error:
      throw refuse("cannot read " + what + ": " + std::generic_category().message(r.err));
  }
  throw refuse("cannot read " + what);
}

namespace {
// Where a byte of the text is, for a message: its line (1-based), and "column C, before
// '<the rest of the line, escaped, cut>'".
std::pair<int, std::string> position(const std::string& text, std::size_t pos, std::size_t after) {
  const std::size_t line_start = text.rfind('\n', pos) + 1;  // npos + 1 == 0 on the first line
  const auto line = 1 + std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(pos), '\n');
  std::string where = "column " + std::to_string(pos - line_start + 1);
  const std::size_t rest = std::min(text.size(), pos + after);
  const std::size_t end = std::min(text.find('\n', rest), text.size());
  std::string_view tail = std::string_view(text).substr(rest, end - rest);
  if (!tail.empty() && tail.back() == '\r') tail.remove_suffix(1);
  if (!tail.empty()) where += ", before '" + config_text(tail.substr(0, 40)) + (tail.size() > 40 ? "...'" : "'");
  return {static_cast<int>(line), where};
}

// Bytes of the text that change what YAML reads while the file's reader cannot see them,
// refused where they are rather than met later as a key that is "missing":
// - a NUL (YAML allows none; yaml-cpp swallows the byte after it, "20<NUL>00" became 20 NUL 0);
// - bytes that do not print (a byte order mark, an invisible character, a control byte, a
//   byte that is not UTF-8) at the start of a line and followed by a blank: before "  rate_hz:"
//   they make the line a key of its own at the top level and leave `control:` empty, and no
//   hint at a near key could find it. Right before or inside a key, they are part of it, and
//   the "misspelling?" hints name it; in a value, the value's message shows them.
void refuse_hidden_bytes(const std::string& text, const std::string& file) {
  if (const std::size_t nul = text.find('\0'); nul != std::string::npos) {
    const auto [line, where] = position(text, nul, 1);
    throw ConfigError(file, line, "", "a NUL byte at " + where + ": a configuration is text (YAML allows no NUL)");
  }
  // The length of the byte or character at i if it does not print, else 0.
  const auto hidden_at = [&text](std::size_t i) -> std::size_t {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c < 0x80) return (c < 0x20 && c != '\n' && c != '\r' && c != '\t') || c == 0x7F ? 1 : 0;
    char32_t cp = 0;
    const std::size_t len = utf8_at(text, i, cp);
    return len == 0 ? 1 : invisible(cp) ? len : 0;
  };
  const std::string_view bom = "\xEF\xBB\xBF";
  std::size_t i = text.rfind(bom, 0) == 0 ? bom.size() : 0;  // the one a file may start with
  while (i < text.size()) {
    while (i < text.size() && (text[i] == ' ' || text[i] == '\t')) ++i;
    const std::size_t start = i;
    for (std::size_t n = 0; i < text.size() && (n = hidden_at(i)) > 0;) i += n;
    const bool blank_after =
        i == text.size() || text[i] == ' ' || text[i] == '\t' || text[i] == '\r' || text[i] == '\n';
    if (i > start && blank_after) {
      const std::string_view run = std::string_view(text).substr(start, i - start);
      const auto [line, where] = position(text, start, run.size());
      std::string what = "bytes that do not print (" + config_text(run, 40);
      if (run.find(bom) != std::string_view::npos) what += ", a UTF-8 byte order mark among them";
      throw ConfigError(file, line, "",
                        what + ") at " + where +
                            ": at the start of a line they make it a key of its own (or end the section "
                            "above it), and editors do not show them; delete them (only the very start of a "
                            "file may have a byte order mark)");
    }
    const std::size_t next = text.find('\n', i);
    if (next == std::string::npos) break;
    i = next + 1;
  }
}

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
  refuse_hidden_bytes(text, file);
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
  // The nearest unclaimed key (the first of equals): "kd" behind a byte order mark is "kd".
  const Entry* best = nullptr;
  std::size_t best_distance = 0;
  for (const Entry& e : entries_) {
    const bool unclaimed = !e.read && std::find(known_.begin(), known_.end(), e.name) == known_.end();
    if (!unclaimed) continue;
    if (const std::optional<std::size_t> d = near_miss(e.name, key); d && (!best || *d < best_distance)) {
      best = &e;
      best_distance = *d;
    }
  }
  if (best) {
    message += " (is '" + config_text(best->name) + "' on line " + std::to_string(best->key_line) + " a misspelling?" +
               hidden_sentence(best->name) + ")";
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
    const std::string* best = nullptr;
    std::size_t best_distance = 0;
    for (const auto& k : known_) {
      if (const std::optional<std::size_t> d = near_miss(e.name, k); d && (!best || *d < best_distance)) {
        best = &k;
        best_distance = *d;
      }
    }
    if (best)
      message += "; did you mean '" + *best + "'?" + hidden_sentence(e.name);
    else if (const std::string note = hidden_note(e.name); !note.empty())
      message += "; " + note;
    const std::string where = path_.empty() ? "the top level" : "'" + path_ + "'";
    message += known_.empty() ? " (" + where + " takes no keys)" : " (" + where + " takes: " + join(known_) + ")";
    fail_at(e.key_line, key_path(e.name), message);
  }
}

}  // namespace pkmd::yaml
