// SPDX-License-Identifier: Apache-2.0
#pragma once
// A drive's electronic data sheet (EDS, CiA 306: an INI file): its object dictionary as
// the vendor describes it, read once at start-up, off the cycle. Parsed with libinih and
// checked: every object listed is described, every description has a known object type,
// data type and access type, values fit their data type and lie within the limits given,
// the mandatory objects are there. Errors name the file and the line.
//
// What commissioning needs of it: whether an object (index, sub-index) exists, its data
// type (the SDO's length), whether it may be written, whether it may be mapped into a PDO,
// and its default value (what the drive holds unless the config says otherwise).
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace pkmd::canopen {

// A CiA 301 basic data type: its code in the EDS (DataType=0x0007) and its size.
struct EdsDataType {
  std::uint16_t code = 0;
  const char* name = "";
  int bits = 0;  // 0: variable length (strings, domains)
  bool is_signed = false;
  bool is_real = false;
};
// The data type with this code; null for one the parser does not know.
const EdsDataType* eds_data_type(std::uint16_t code) noexcept;

enum class EdsAccess { ro, wo, rw, rwr, rww, constant };
const char* to_string(EdsAccess a) noexcept;
inline bool writable(EdsAccess a) noexcept {
  return a == EdsAccess::wo || a == EdsAccess::rw || a == EdsAccess::rwr || a == EdsAccess::rww;
}
inline bool readable(EdsAccess a) noexcept { return a != EdsAccess::wo; }

// A value as the EDS states it: a number (integers exact, as 64-bit), "$NODEID+n" (the
// node's ID plus n, for COB-IDs), or text.
struct EdsValue {
  enum class Kind { integer, real, node_relative, text } kind = Kind::integer;
  std::int64_t integer = 0;  // integer; node_relative: the offset n
  double real = 0;
  std::string text;
  // The value for node `node_id` as an integer; nullopt for real and text.
  std::optional<std::int64_t> for_node(int node_id) const noexcept;
};

// One entry of the dictionary: a VAR, or one sub-index of an ARRAY or RECORD.
struct EdsEntry {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::string name;
  const EdsDataType* type = nullptr;  // never null in a parsed Eds
  EdsAccess access = EdsAccess::ro;
  bool pdo_mappable = false;
  std::optional<EdsValue> default_value, low_limit, high_limit;
  int line = 0;  // of its section's header
};

struct Eds {
  std::string file;
  std::string vendor_name, product_name;
  std::uint32_t vendor_number = 0, product_number = 0, revision_number = 0;
  std::map<std::pair<std::uint16_t, std::uint8_t>, EdsEntry> entries;

  // The entry (index, sub); null when the drive has none. (Defined in the CANopen floor,
  // eds_lookup.cpp: the commissioning plan reads an Eds without linking the parser.)
  const EdsEntry* find(std::uint16_t index, std::uint8_t sub) const noexcept;
};

// A file that is not a usable EDS: which file, which line (0: the file as a whole), why.
class EdsError : public std::runtime_error {
 public:
  EdsError(std::string file, int line, const std::string& why);
  const std::string& file() const noexcept { return file_; }
  int line() const noexcept { return line_; }
  const std::string& why() const noexcept { return why_; }

 private:
  std::string file_;
  int line_;
  std::string why_;
};

// Limits against hostile files: an EDS is some 100 KiB; inih reads lines of up to 200
// bytes (a longer one would be split silently, its rest read as a line of its own).
inline constexpr std::size_t kMaxEdsBytes = 4u << 20;
inline constexpr std::size_t kMaxEdsLine = 199;
inline constexpr std::size_t kMaxEdsEntries = 20000;

// Parses and checks the EDS text; `file` names it in errors. Throws EdsError.
Eds parse_eds(std::string_view text, const std::string& file);
// Reads a regular file of at most kMaxEdsBytes and parses it. Throws EdsError.
Eds load_eds(const std::string& path);

// The device descriptions shipped in config/eds/, compiled in: the emulated drives build
// their dictionaries from them, and a drive configured without `eds:` is checked and
// commissioned against family A (the emulated drive of the embedded default; a real drive of
// another make fails its identity check at start-up, before anything is written).
enum class BuiltinEds : std::uint8_t {
  emulated_a,  // pkmd-emulated-drive.eds: current in mA through 0x2071
  emulated_b,  // pkmd-emulated-drive-b.eds: 0x6071 in per mille of 0x6075
};
// Parsed once (thread-safe static), never throws for the shipped files (a test parses them).
const Eds& builtin_eds(BuiltinEds which);
// The same as a DriveCommissioning holds it (shared, not owned: it lives for the program).
std::shared_ptr<const Eds> shared_builtin_eds(BuiltinEds which);
// A config names them "builtin:pkmd-emulated-drive.eds" / "builtin:pkmd-emulated-drive-b.eds"
// (can.drives[].eds): the file as shipped, whatever directory the config is copied to.
inline constexpr const char* kBuiltinEdsPrefix = "builtin:";

}  // namespace pkmd::canopen
