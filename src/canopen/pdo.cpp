// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/pdo.hpp"

namespace pkmd::canopen {

const char* to_string(PdoError e) noexcept {
  switch (e) {
    case PdoError::ok: return "ok";
    case PdoError::no_cob_id: return "COB-ID missing or not an 11-bit identifier";
    case PdoError::empty: return "no mapped entries";
    case PdoError::bad_size: return "entry size must be 8, 16 or 32 bits";
    case PdoError::too_long: return "mapping longer than the frame (8 bytes, 64 with CAN FD)";
    case PdoError::duplicate: return "the same object is mapped twice";
  }
  return "?";
}

PdoError validate_pdo(const PdoMapping& m, bool fd) noexcept {
  if (m.cob_id == 0 || m.cob_id > kStandardIdMask) return PdoError::no_cob_id;
  if (m.count == 0) return PdoError::empty;
  for (std::size_t i = 0; i < m.count; ++i) {
    const PdoEntry& e = m.entries[i];
    if (e.bits != 8 && e.bits != 16 && e.bits != 32) return PdoError::bad_size;
    if (e.is_dummy()) continue;
    for (std::size_t k = 0; k < i; ++k) {
      if (!m.entries[k].is_dummy() && m.entries[k].index == e.index && m.entries[k].subindex == e.subindex) {
        return PdoError::duplicate;
      }
    }
  }
  if (m.length_bytes() > (fd ? kFdMaxLen : kClassicalMaxLen)) return PdoError::too_long;
  return PdoError::ok;
}

PdoSlot find_slot(const PdoMapping& m, std::uint16_t index, std::uint8_t subindex) noexcept {
  std::uint32_t offset_bits = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    const PdoEntry& e = m.entries[i];
    if (!e.is_dummy() && e.index == index && e.subindex == subindex) {
      return {static_cast<std::uint8_t>(offset_bits / 8U), static_cast<std::uint8_t>(e.bits / 8U)};
    }
    offset_bits += e.bits;
  }
  return {};
}

bool pdo_pack(const PdoMapping& m, std::span<const std::uint32_t> values, Frame& f, bool set_header) noexcept {
  if (set_header) {
    f.id = m.cob_id;
    f.flags = m.length_bytes() > kClassicalMaxLen ? frame_flags::kFd : 0;
    f.len = f.fd() ? fd_padded_len(m.length_bytes()) : m.length_bytes();
  }
  std::size_t v = 0;
  std::uint32_t offset_bits = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    const PdoEntry& e = m.entries[i];
    if (!e.is_dummy()) {
      if (v >= values.size()) return false;
      put_le(f, offset_bits / 8U, e.bits / 8U, values[v++]);
    }
    offset_bits += e.bits;
  }
  return true;
}

DecodeResult pdo_unpack(const PdoMapping& m, const Frame& f, std::span<std::uint32_t> values) noexcept {
  if (!f.is_standard_data()) return DecodeResult::not_data;
  if (f.id != m.cob_id) return DecodeResult::wrong_id;
  const std::uint8_t expected = f.fd() ? fd_padded_len(m.length_bytes()) : m.length_bytes();
  if (f.len != expected) return DecodeResult::wrong_length;
  std::size_t v = 0;
  std::uint32_t offset_bits = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    const PdoEntry& e = m.entries[i];
    if (!e.is_dummy()) {
      if (v >= values.size()) return DecodeResult::bad_value;
      values[v++] = get_le(f, offset_bits / 8U, e.bits / 8U);
    }
    offset_bits += e.bits;
  }
  return DecodeResult::ok;
}

}  // namespace pkmd::canopen
