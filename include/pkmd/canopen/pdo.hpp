// SPDX-License-Identifier: Apache-2.0
#pragma once
// PDO layouts (CiA 301 §7.2.2): a PDO is one frame whose bytes are the concatenation of the
// mapped objects, in mapping order, little-endian. Its COB-ID and mapping come from the
// configuration (bus_config.hpp), never from code, so a real drive's mapping is a config edit.
// Dummy entries (CiA 301 §7.4.7.1: an index of the data-type area, e.g. 0x0006 UNSIGNED16)
// reserve bytes a node skips: this is how one RPDO per bus carries both drives' currents,
// drive A mapping [current A][dummy 16] and drive B [dummy 16][current B].
// Only byte-aligned entries of 8, 16 or 32 bits are supported: every object this machine maps is.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "pkmd/canopen/cob_id.hpp"

namespace pkmd::canopen {

inline constexpr std::size_t kMaxPdoEntries = 8;  // CiA 301 allows 64; a few suffice here

struct PdoEntry {
  std::uint16_t index = 0;  // object index; 0x0001..0x0007 = dummy of that data type
  std::uint8_t subindex = 0;
  std::uint8_t bits = 0;  // mapped size [bits]: 8, 16 or 32

  static constexpr PdoEntry object(std::uint16_t index, std::uint8_t sub, std::uint8_t bits) noexcept {
    return {index, sub, bits};
  }
  // A dummy of `bits` bits, written as the matching unsigned data type (0x0005/0x0006/0x0007).
  static constexpr PdoEntry dummy(std::uint8_t bits) noexcept {
    const std::uint16_t type = bits <= 8 ? 0x0005 : bits <= 16 ? 0x0006 : 0x0007;
    return {type, 0, bits};
  }
  constexpr bool is_dummy() const noexcept { return index >= 0x0001 && index <= 0x0007; }
  constexpr bool operator==(const PdoEntry&) const noexcept = default;
};

struct PdoMapping {
  std::uint32_t cob_id = 0;  // 11-bit identifier of the PDO; 0 = this PDO is not used
  std::uint8_t count = 0;    // entries in use
  std::array<PdoEntry, kMaxPdoEntries> entries{};

  constexpr bool used() const noexcept { return cob_id != 0 && count != 0; }
  // Append; false when full.
  constexpr bool add(PdoEntry e) noexcept {
    if (count >= kMaxPdoEntries) return false;
    entries[count++] = e;
    return true;
  }
  constexpr std::uint32_t total_bits() const noexcept {
    std::uint32_t b = 0;
    for (std::size_t i = 0; i < count; ++i) b += entries[i].bits;
    return b;
  }
  constexpr std::uint8_t length_bytes() const noexcept {  // payload length [bytes]
    return static_cast<std::uint8_t>((total_bits() + 7U) / 8U);
  }
  constexpr std::span<const PdoEntry> view() const noexcept { return {entries.data(), count}; }
  constexpr bool operator==(const PdoMapping&) const noexcept = default;  // unused entries are zero
};

constexpr PdoMapping make_pdo(std::uint32_t cob_id, std::initializer_list<PdoEntry> entries) noexcept {
  PdoMapping m;
  m.cob_id = cob_id;
  for (const PdoEntry& e : entries) m.add(e);
  return m;
}

enum class PdoError : std::uint8_t {
  ok,
  no_cob_id,  // cob_id 0 or not an 11-bit identifier
  empty,      // no entries
  bad_size,   // an entry is not 8, 16 or 32 bits
  too_long,   // more than 8 bytes (64 with CAN FD)
  duplicate,  // the same object mapped twice
};
const char* to_string(PdoError e) noexcept;
PdoError validate_pdo(const PdoMapping& m, bool fd) noexcept;

// Where one mapped object sits in the frame.
struct PdoSlot {
  std::uint8_t offset = 0;  // [bytes] from the start of the payload
  std::uint8_t bytes = 0;   // [bytes]; 0 = not mapped
  constexpr bool valid() const noexcept { return bytes != 0; }
};
PdoSlot find_slot(const PdoMapping& m, std::uint16_t index, std::uint8_t subindex) noexcept;

constexpr void write_slot(Frame& f, PdoSlot s, std::uint32_t raw) noexcept { put_le(f, s.offset, s.bytes, raw); }
constexpr std::uint32_t read_slot(const Frame& f, PdoSlot s) noexcept { return get_le(f, s.offset, s.bytes); }
// Sign-extended read of a signed object (INTEGER8/16/32).
constexpr std::int32_t read_slot_signed(const Frame& f, PdoSlot s) noexcept {
  const std::uint32_t raw = read_slot(f, s);
  if (s.bytes >= 4) return static_cast<std::int32_t>(raw);
  const std::uint32_t sign = 1U << (8U * s.bytes - 1U);
  return static_cast<std::int32_t>((raw ^ sign)) - static_cast<std::int32_t>(sign);
}

// Generic pack: values[i] is the raw value of the i-th non-dummy entry. Sets f.id/len when
// `set_header`; writes only mapped bytes, so several nodes' mappings can fill one shared frame.
// False if values has fewer elements than the mapping has objects.
bool pdo_pack(const PdoMapping& m, std::span<const std::uint32_t> values, Frame& f, bool set_header = true) noexcept;
// Generic unpack into values (one per non-dummy entry). kWrongId / kWrongLength as for codecs.
// The length must equal the mapping's (FD: its padded length). CiA 301 refuses a shorter PDO
// (EMCY 0x8210) but would process a longer one; here a longer one is refused too, because a
// length other than the configured one means the node's mapping is not the configured one.
DecodeResult pdo_unpack(const PdoMapping& m, const Frame& f, std::span<std::uint32_t> values) noexcept;

}  // namespace pkmd::canopen
