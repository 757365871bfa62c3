// SPDX-License-Identifier: Apache-2.0
#pragma once
// The object dictionary of an emulated drive, built from its EDS: one entry per object and
// sub-index the file describes, holding the value (the EDS default, $NODEID resolved, at
// power-on) and what CiA 301 needs to police an SDO access: data type and length, access
// type, PDO mappability, limits. The drive reads and writes its application objects through
// it, so what a master can see and change is exactly what the device description says.
//
// Allocation only in the constructor; lookups are a binary search over a sorted vector.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "pkmd/canopen/eds.hpp"

namespace pkmd::sim {

struct OdEntry {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint8_t bytes = 0;  // [bytes] of an integer object, 1..4; 0 = a string (text)
  bool is_signed = false;
  canopen::EdsAccess access = canopen::EdsAccess::ro;
  bool mappable = false;
  std::optional<std::int64_t> low, high;  // limits, $NODEID resolved
  std::uint32_t value = 0;                // integer objects: the raw value, zero-extended
  std::int64_t power_on = 0;              // the EDS default (0 without one)
  static constexpr std::size_t kMaxText = 64;
  std::array<std::uint8_t, kMaxText> text{};  // strings: the bytes
  std::uint8_t text_len = 0;

  std::uint8_t bits() const noexcept { return static_cast<std::uint8_t>(8U * bytes); }
  // The value sign-extended where the type is signed.
  std::int64_t as_integer() const noexcept;
};

class ObjectDictionary {
 public:
  // Objects wider than 32 bits or of a real type are kept as read-only zero (none of this
  // project's drives has one the master touches).
  ObjectDictionary(const canopen::Eds& eds, std::uint8_t node_id);

  // Every value back to its EDS default (a reset node).
  void reset_to_defaults() noexcept;
  // The communication area 0x1000-0x1FFF back to its defaults (a reset communication).
  void reset_communication_area() noexcept;

  const OdEntry* find(std::uint16_t index, std::uint8_t sub) const noexcept;
  OdEntry* find(std::uint16_t index, std::uint8_t sub) noexcept;
  bool has_index(std::uint16_t index) const noexcept;

  // Application access, no checks but existence (0 / false when absent).
  std::uint32_t get(std::uint16_t index, std::uint8_t sub = 0) const noexcept;
  std::int64_t get_integer(std::uint16_t index, std::uint8_t sub = 0) const noexcept;
  bool set(std::uint16_t index, std::uint8_t sub, std::uint32_t raw) noexcept;

  // SDO access as CiA 301 polices it; 0 or the abort code (sdo.hpp's sdo_abort).
  //  read: the object exists (0x06020000 / sub-index 0x06090011), is readable (0x06010001).
  std::uint32_t read(std::uint16_t index, std::uint8_t sub, std::span<std::uint8_t> out,
                     std::size_t& len) const noexcept;
  //  check_write: exists, writable (0x06010002), the length fits the type (0x06070012 /
  //  0x06070013), the value lies within the limits (0x06090031 / 0x06090032). On success
  //  `raw` is the value; nothing is stored yet (the drive may still veto it).
  std::uint32_t check_write(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data,
                            std::uint32_t& raw) const noexcept;
  //  store: what check_write accepted (strings: the bytes).
  void store(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data) noexcept;

  std::size_t size() const noexcept { return entries_.size(); }

 private:
  std::vector<OdEntry> entries_;  // sorted by (index, sub)
};

}  // namespace pkmd::sim
