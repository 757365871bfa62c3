// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/eds.hpp"

#include <ini.h>

#include <array>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <system_error>

#include "pkmd/model/regular_file.hpp"

namespace pkmd::canopen {

namespace {

// CiA 301 table 44, the basic types a drive's dictionary uses.
constexpr std::array<EdsDataType, 22> kDataTypes{{
    {0x0001, "BOOLEAN", 1, false, false},        {0x0002, "INTEGER8", 8, true, false},
    {0x0003, "INTEGER16", 16, true, false},      {0x0004, "INTEGER32", 32, true, false},
    {0x0005, "UNSIGNED8", 8, false, false},      {0x0006, "UNSIGNED16", 16, false, false},
    {0x0007, "UNSIGNED32", 32, false, false},    {0x0008, "REAL32", 32, true, true},
    {0x0009, "VISIBLE_STRING", 0, false, false}, {0x000A, "OCTET_STRING", 0, false, false},
    {0x000B, "UNICODE_STRING", 0, false, false}, {0x000F, "DOMAIN", 0, false, false},
    {0x0010, "INTEGER24", 24, true, false},      {0x0011, "REAL64", 64, true, true},
    {0x0012, "INTEGER40", 40, true, false},      {0x0013, "INTEGER48", 48, true, false},
    {0x0014, "INTEGER56", 56, true, false},      {0x0015, "INTEGER64", 64, true, false},
    {0x0016, "UNSIGNED24", 24, false, false},    {0x0018, "UNSIGNED40", 40, false, false},
    {0x0019, "UNSIGNED48", 48, false, false},    {0x001B, "UNSIGNED64", 64, false, false},
}};

std::string lower(std::string_view s) {
  std::string r(s);
  for (char& c : r) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return r;
}

struct Key {
  std::string value;
  int line = 0;
};
struct Section {
  std::string name;  // as written
  int line = 0;
  std::map<std::string, Key> keys;  // by lower-case key
};

// inih's input: the text line by line, counted, so that the handler knows the line it is
// called for, and a line longer than inih's buffer is an error instead of two lines.
struct Reader {
  std::string_view text;
  std::size_t pos = 0;
  int line = 0;
  int too_long = 0;  // the first line over kMaxEdsLine
  bool nul = false;  // a NUL byte: inih would end the line there
  int header = 0;    // the line of the last [section] header read
};

char* read_line(char* str, int num, void* stream) {
  auto& r = *static_cast<Reader*>(stream);
  if (r.pos >= r.text.size()) return nullptr;
  const std::size_t end = r.text.find('\n', r.pos);
  const std::size_t stop = end == std::string_view::npos ? r.text.size() : end + 1;
  std::size_t n = stop - r.pos;
  ++r.line;
  const std::size_t room = static_cast<std::size_t>(num) - 1;
  if (n > room || n > kMaxEdsLine + 1) {
    if (r.too_long == 0) r.too_long = r.line;
    n = std::min(room, n);
  }
  std::memcpy(str, r.text.data() + r.pos, n);
  str[n] = '\0';
  if (std::memchr(str, '\0', n) != nullptr) r.nul = true;
  // inih calls no handler for a header: remember its line for the section's first key.
  std::size_t lead = 0;
  while (lead < n && (str[lead] == ' ' || str[lead] == '\t')) ++lead;
  if (lead < n && str[lead] == '[') r.header = r.line;
  r.pos = stop;  // the rest of an over-long line is not read as a line of its own
  return str;
}

struct Collector {
  Reader* reader = nullptr;
  std::map<std::string, Section> sections;  // by lower-case name
  std::string error;
  int error_line = 0;
  std::size_t keys = 0;
};

int on_key(void* user, const char* section, const char* name, const char* value) {
  auto& c = *static_cast<Collector*>(user);
  const int line = c.reader->line;
  if (!c.error.empty()) return 1;
  const auto fail = [&](std::string why) {
    c.error = std::move(why);
    c.error_line = line;
    return 1;
  };
  if (++c.keys > 8 * kMaxEdsEntries) return fail("more than " + std::to_string(8 * kMaxEdsEntries) + " keys");
  const std::string s = lower(section);
  if (s.empty()) return fail(std::string("key '") + name + "' before the first [section]");
  auto [it, fresh] = c.sections.try_emplace(s);
  if (fresh) {
    it->second.name = section;
    it->second.line = c.reader->header;
  }
  const std::string k = lower(name);
  if (!it->second.keys.try_emplace(k, Key{value, line}).second)
    return fail(std::string("key '") + name + "' given twice in [" + section + "] (first at line " +
                std::to_string(it->second.keys[k].line) + ")");
  return 1;
}

// "1018" or "1018sub2" (hex, case-insensitive): index and sub-index; false otherwise.
bool object_section(std::string_view s, std::uint16_t& index, int& sub) {
  const auto hex = [](std::string_view h, unsigned long limit, unsigned long& out) {
    if (h.empty() || h.size() > 4) return false;
    out = 0;
    for (char ch : h) {
      const int d = std::isdigit(static_cast<unsigned char>(ch)) ? ch - '0'
                    : (ch >= 'a' && ch <= 'f')                   ? ch - 'a' + 10
                                                                 : -1;
      if (d < 0) return false;
      out = out * 16 + static_cast<unsigned long>(d);
    }
    return out <= limit;
  };
  const std::size_t at = s.find("sub");
  unsigned long i = 0, j = 0;
  if (!hex(s.substr(0, at), 0xFFFF, i)) return false;
  index = static_cast<std::uint16_t>(i);
  sub = -1;
  if (at == std::string_view::npos) return true;
  if (!hex(s.substr(at + 3), 0xFF, j)) return false;
  sub = static_cast<int>(j);
  return true;
}

// An integer as CiA 306 writes them: decimal, 0x hex, or octal with a leading 0; signed.
bool parse_integer(std::string_view t, std::int64_t& out) {
  while (!t.empty() && (t.front() == ' ' || t.front() == '\t')) t.remove_prefix(1);
  while (!t.empty() && (t.back() == ' ' || t.back() == '\t' || t.back() == '\r')) t.remove_suffix(1);
  bool neg = false;
  if (!t.empty() && (t.front() == '-' || t.front() == '+')) {
    neg = t.front() == '-';
    t.remove_prefix(1);
  }
  if (t.empty()) return false;
  int base = 10;
  if (t.size() > 2 && t[0] == '0' && (t[1] == 'x' || t[1] == 'X')) {
    base = 16;
    t.remove_prefix(2);
  } else if (t.size() > 1 && t[0] == '0') {
    base = 8;
    t.remove_prefix(1);
  }
  std::uint64_t v = 0;
  for (char ch : t) {
    const int d = std::isdigit(static_cast<unsigned char>(ch)) ? ch - '0'
                  : (ch >= 'a' && ch <= 'f')                   ? ch - 'a' + 10
                  : (ch >= 'A' && ch <= 'F')                   ? ch - 'A' + 10
                                                               : 99;
    if (d >= base) return false;
    if (v >
        (std::numeric_limits<std::uint64_t>::max() - static_cast<std::uint64_t>(d)) / static_cast<std::uint64_t>(base))
      return false;
    v = v * static_cast<std::uint64_t>(base) + static_cast<std::uint64_t>(d);
  }
  const std::uint64_t most = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
  if (v > most + (neg ? 1u : 0u)) return false;
  out = neg ? (v == most + 1 ? std::numeric_limits<std::int64_t>::min() : -static_cast<std::int64_t>(v))
            : static_cast<std::int64_t>(v);
  return true;
}

// The value text for data type `t`; empty string `why` when it is one, else why not.
EdsValue parse_value(const std::string& raw, const EdsDataType& t, std::string& why) {
  EdsValue v;
  if (t.bits == 0) {  // strings and domains: as written
    v.kind = EdsValue::Kind::text;
    v.text = raw;
    return v;
  }
  if (t.is_real) {
    v.kind = EdsValue::Kind::real;
    errno = 0;
    char* end = nullptr;
    v.real = std::strtod(raw.c_str(), &end);
    while (end != nullptr && (*end == ' ' || *end == '\t' || *end == '\r')) ++end;
    if (raw.empty() || end == nullptr || *end != '\0' || errno == ERANGE || !std::isfinite(v.real))
      why = "'" + raw + "' is not a finite " + t.name;
    return v;
  }
  std::string u = lower(raw);
  const std::size_t at = u.find("$nodeid");
  if (at != std::string::npos) {  // "$NODEID+0x180" or "0x180+$NODEID"
    v.kind = EdsValue::Kind::node_relative;
    std::string rest = u.substr(0, at) + u.substr(at + 7);
    std::string_view r = rest;
    while (!r.empty() && (r.front() == ' ' || r.front() == '+')) r.remove_prefix(1);
    while (!r.empty() && (r.back() == ' ' || r.back() == '+' || r.back() == '\r')) r.remove_suffix(1);
    if (r.empty()) return v;  // $NODEID alone
    if (!parse_integer(r, v.integer) || v.integer < 0 || v.integer > 0xFFFFFFFFLL)
      why = "'" + raw + "' is not $NODEID plus an offset";
    return v;
  }
  if (!parse_integer(raw, v.integer)) {
    why = "'" + raw + "' is not an integer (decimal, 0x hex or 0 octal)";
    return v;
  }
  if (t.code == 0x0001) {
    if (v.integer != 0 && v.integer != 1) why = "'" + raw + "' is not a BOOLEAN (0 or 1)";
    return v;
  }
  const int bits = t.bits;
  const std::int64_t lo =
      t.is_signed ? (bits == 64 ? std::numeric_limits<std::int64_t>::min() : -(std::int64_t{1} << (bits - 1))) : 0;
  const std::int64_t hi = t.is_signed || bits == 64 ? (bits == 64 ? std::numeric_limits<std::int64_t>::max()
                                                                  : (std::int64_t{1} << (bits - 1)) - 1)
                                                    : (std::int64_t{1} << bits) - 1;
  if (v.integer < lo || v.integer > hi)
    why = "'" + raw + "' is out of range for " + t.name + " [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  return v;
}

std::optional<double> numeric(const EdsValue& v) {
  switch (v.kind) {
    case EdsValue::Kind::integer: return static_cast<double>(v.integer);
    case EdsValue::Kind::real: return v.real;
    case EdsValue::Kind::node_relative:
    case EdsValue::Kind::text: return std::nullopt;
  }
  return std::nullopt;
}

class Interpreter {
 public:
  Interpreter(const std::string& file, std::map<std::string, Section>& sections) : file_(file), sections_(sections) {}

  Eds run() {
    Eds eds;
    eds.file = file_;
    device_info(eds);
    int listed = 0;
    for (const char* list : {"mandatoryobjects", "optionalobjects", "manufacturerobjects"}) {
      const auto it = sections_.find(list);
      if (it == sections_.end()) {
        if (std::strcmp(list, "mandatoryobjects") == 0) fail(0, "no [MandatoryObjects] section");
        continue;
      }
      listed += object_list(it->second, eds);
    }
    for (std::uint16_t mandatory : {std::uint16_t{0x1000}, std::uint16_t{0x1001}, std::uint16_t{0x1018}}) {
      if (eds.find(mandatory, 0) == nullptr) {
        char b[96];
        std::snprintf(b, sizeof b, "object 0x%04X is mandatory (CiA 301) and not in [MandatoryObjects]", mandatory);
        fail(sections_.at("mandatoryobjects").line, b);
      }
    }
    (void)listed;
    return eds;
  }

 private:
  [[noreturn]] void fail(int line, const std::string& why) { throw EdsError(file_, line, why); }

  const Key* key(const Section& s, const char* k) const {
    const auto it = s.keys.find(k);
    return it == s.keys.end() ? nullptr : &it->second;
  }
  std::int64_t integer(const Section& s, const char* k, std::int64_t lo, std::int64_t hi) {
    const Key* v = key(s, k);
    if (v == nullptr) fail(s.line, "[" + s.name + "] has no " + k + "=");
    std::int64_t n = 0;
    if (!parse_integer(v->value, n) || n < lo || n > hi)
      fail(v->line, "[" + s.name + "] " + k + "=" + v->value + ": expected an integer in [" + std::to_string(lo) +
                        ", " + std::to_string(hi) + "]");
    return n;
  }

  void device_info(Eds& eds) {
    const auto it = sections_.find("deviceinfo");
    if (it == sections_.end()) return;
    const Section& s = it->second;
    if (const Key* k = key(s, "vendorname")) eds.vendor_name = k->value;
    if (const Key* k = key(s, "productname")) eds.product_name = k->value;
    const auto u32 = [&](const char* k, std::uint32_t& out) {
      if (key(s, k) != nullptr) out = static_cast<std::uint32_t>(integer(s, k, 0, 0xFFFFFFFFLL));
    };
    u32("vendornumber", eds.vendor_number);
    u32("productnumber", eds.product_number);
    u32("revisionnumber", eds.revision_number);
  }

  int object_list(const Section& list, Eds& eds) {
    const Key* count = key(list, "supportedobjects");
    if (count == nullptr) fail(list.line, "[" + list.name + "] has no SupportedObjects=");
    const auto n = static_cast<int>(integer(list, "supportedobjects", 0, static_cast<std::int64_t>(kMaxEdsEntries)));
    for (int i = 1; i <= n; ++i) {
      const std::string k = std::to_string(i);
      const Key* entry = key(list, k.c_str());
      if (entry == nullptr)
        fail(count->line, "[" + list.name + "] SupportedObjects=" + std::to_string(n) + " but no entry " + k + "=");
      const auto index = static_cast<std::uint16_t>(integer(list, k.c_str(), 0x0001, 0xFFFF));
      object(index, *entry, eds);
    }
    if (list.keys.size() != static_cast<std::size_t>(n) + 1)
      fail(count->line, "[" + list.name + "] lists " + std::to_string(list.keys.size() - 1) +
                            " entries, SupportedObjects=" + std::to_string(n));
    return n;
  }

  void object(std::uint16_t index, const Key& listed, Eds& eds) {
    char name[8];
    std::snprintf(name, sizeof name, "%04x", index);
    const auto it = sections_.find(name);
    char shown[8];
    std::snprintf(shown, sizeof shown, "%04X", index);
    if (it == sections_.end())
      fail(listed.line, std::string("object 0x") + shown + " is listed but has no [" + shown + "]");
    const Section& s = it->second;
    if (eds.find(index, 0) != nullptr || has_index(eds, index))
      fail(listed.line, std::string("object 0x") + shown + " listed twice");
    const std::int64_t type = key(s, "objecttype") != nullptr ? integer(s, "objecttype", 0, 0xFF) : 0x7;
    switch (type) {
      case 0x2:  // DOMAIN
      case 0x5:  // DEFTYPE
      case 0x6:  // DEFSTRUCT
      case 0x7:  // VAR
        entry(s, index, 0, eds);
        return;
      case 0x8:    // ARRAY
      case 0x9: {  // RECORD
        const auto subs = static_cast<int>(integer(s, "subnumber", 1, 255));
        int found = 0;
        for (auto& [k, sub_section] : sections_) {
          std::uint16_t i = 0;
          int sub = -1;
          if (!object_section(k, i, sub) || i != index || sub < 0) continue;
          entry(sub_section, index, static_cast<std::uint8_t>(sub), eds);
          ++found;
        }
        if (found != subs)
          fail(key(s, "subnumber")->line, std::string("[") + s.name + "] SubNumber=" + std::to_string(subs) + " but " +
                                              std::to_string(found) + " [" + shown + "subN] sections");
        if (eds.find(index, 0) == nullptr)
          fail(s.line, std::string("[") + shown + "sub0] (the number of entries) missing");
        return;
      }
      default:
        fail(key(s, "objecttype")->line, "[" + s.name + "] ObjectType=" + key(s, "objecttype")->value +
                                             ": expected 0x7 (VAR), 0x8 (ARRAY) or 0x9 (RECORD)");
    }
  }

  static bool has_index(const Eds& eds, std::uint16_t index) {
    const auto it = eds.entries.lower_bound({index, 0});
    return it != eds.entries.end() && it->first.first == index;
  }

  void entry(const Section& s, std::uint16_t index, std::uint8_t sub, Eds& eds) {
    if (eds.entries.size() >= kMaxEdsEntries) fail(s.line, "more than " + std::to_string(kMaxEdsEntries) + " entries");
    EdsEntry e;
    e.index = index;
    e.sub = sub;
    e.line = s.line;
    if (const Key* k = key(s, "parametername")) e.name = k->value;
    const Key* dt = key(s, "datatype");
    if (dt == nullptr) fail(s.line, "[" + s.name + "] has no DataType=");
    e.type = eds_data_type(static_cast<std::uint16_t>(integer(s, "datatype", 0, 0xFFFF)));
    if (e.type == nullptr) fail(dt->line, "[" + s.name + "] DataType=" + dt->value + ": not a CiA 301 basic data type");
    const Key* at = key(s, "accesstype");
    if (at == nullptr) fail(s.line, "[" + s.name + "] has no AccessType=");
    const std::string a = lower(at->value);
    if (a == "ro")
      e.access = EdsAccess::ro;
    else if (a == "wo")
      e.access = EdsAccess::wo;
    else if (a == "rw")
      e.access = EdsAccess::rw;
    else if (a == "rwr")
      e.access = EdsAccess::rwr;
    else if (a == "rww")
      e.access = EdsAccess::rww;
    else if (a == "const")
      e.access = EdsAccess::constant;
    else
      fail(at->line, "[" + s.name + "] AccessType=" + at->value + ": expected ro, wo, rw, rwr, rww or const");
    if (key(s, "pdomapping") != nullptr) e.pdo_mappable = integer(s, "pdomapping", 0, 1) == 1;
    if (e.pdo_mappable && e.type->bits == 0)
      fail(key(s, "pdomapping")->line, "[" + s.name + "] a " + e.type->name + " cannot be mapped into a PDO");
    const auto value = [&](const char* k, std::optional<EdsValue>& out) {
      const Key* v = key(s, k);
      if (v == nullptr || v->value.empty()) return;  // absent or empty: none given
      std::string why;
      out = parse_value(v->value, *e.type, why);
      if (!why.empty()) fail(v->line, "[" + s.name + "] " + k + ": " + why);
    };
    value("defaultvalue", e.default_value);
    value("lowlimit", e.low_limit);
    value("highlimit", e.high_limit);
    if (e.default_value) {
      const auto d = numeric(*e.default_value);
      const auto lo = e.low_limit ? numeric(*e.low_limit) : std::nullopt;
      const auto hi = e.high_limit ? numeric(*e.high_limit) : std::nullopt;
      if (d && ((lo && *d < *lo) || (hi && *d > *hi)))
        fail(key(s, "defaultvalue")->line,
             "[" + s.name + "] DefaultValue=" + key(s, "defaultvalue")->value + " lies outside LowLimit..HighLimit");
    }
    eds.entries.emplace(std::make_pair(index, sub), std::move(e));
  }

  const std::string& file_;
  std::map<std::string, Section>& sections_;
};

}  // namespace

const EdsDataType* eds_data_type(std::uint16_t code) noexcept {
  for (const EdsDataType& t : kDataTypes)
    if (t.code == code) return &t;
  return nullptr;
}

const char* to_string(EdsAccess a) noexcept {
  switch (a) {
    case EdsAccess::ro: return "ro";
    case EdsAccess::wo: return "wo";
    case EdsAccess::rw: return "rw";
    case EdsAccess::rwr: return "rwr";
    case EdsAccess::rww: return "rww";
    case EdsAccess::constant: return "const";
  }
  return "unknown";
}

namespace {
std::string where(const std::string& file, int line, const std::string& why) {
  std::string w = file;
  if (line > 0) w.append(":").append(std::to_string(line));
  return w.append(": ").append(why);
}
}  // namespace

EdsError::EdsError(std::string file, int line, const std::string& why)
    : std::runtime_error(where(file, line, why)), file_(std::move(file)), line_(line), why_(why) {}

Eds parse_eds(std::string_view text, const std::string& file) {
  if (text.size() > kMaxEdsBytes) throw EdsError(file, 0, "larger than " + std::to_string(kMaxEdsBytes) + " bytes");
  Reader reader{text};
  Collector c;
  c.reader = &reader;
  const int rc = ini_parse_stream(read_line, &reader, on_key, &c);
  if (reader.nul) throw EdsError(file, 0, "a NUL byte: not a text file");
  if (reader.too_long > 0 && (c.error.empty() || reader.too_long <= c.error_line))
    throw EdsError(file, reader.too_long, "line longer than " + std::to_string(kMaxEdsLine) + " bytes");
  if (!c.error.empty() && (rc <= 0 || c.error_line <= rc)) throw EdsError(file, c.error_line, c.error);
  if (rc > 0) throw EdsError(file, rc, "not an INI line ([section] or key=value)");
  if (rc < 0) throw EdsError(file, 0, "could not be read");
  return Interpreter(file, c.sections).run();
}

Eds load_eds(const std::string& path) {
  // Opened without blocking (a FIFO), checked to be a regular file on the descriptor, read
  // up to the limit (a file growing meanwhile is refused): the config's own reader.
  RegularFileRead r = read_regular_file(path, kMaxEdsBytes);
  switch (r.status) {
    case RegularFileRead::Status::ok: return parse_eds(r.text, path);
    case RegularFileRead::Status::cannot_open:
      throw EdsError(path, 0, "cannot open it: " + std::generic_category().message(r.err));
    case RegularFileRead::Status::not_regular:
      throw EdsError(path, 0, std::string("it is ") + file_kind(r.mode) + ", not a regular file");
    case RegularFileRead::Status::too_big:
    case RegularFileRead::Status::grew:
      throw EdsError(path, 0, "larger than " + describe_size(kMaxEdsBytes) + ", more than an EDS may have");
    case RegularFileRead::Status::read_error:
      throw EdsError(path, 0, "cannot read it: " + std::generic_category().message(r.err));
  }
  throw EdsError(path, 0, "cannot read it");
}

}  // namespace pkmd::canopen
