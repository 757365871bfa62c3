// SPDX-License-Identifier: Apache-2.0
#include "pkmd/sim/object_dictionary.hpp"

#include <algorithm>
#include <cstring>

#include "pkmd/canopen/sdo.hpp"

namespace pkmd::sim {

namespace abort_code = canopen::sdo_abort;

std::int64_t OdEntry::as_integer() const noexcept {
  if (!is_signed || bytes >= 4 || bytes == 0) {
    return is_signed && bytes == 4 ? static_cast<std::int32_t>(value) : static_cast<std::int64_t>(value);
  }
  const std::uint32_t sign = 1U << (8U * bytes - 1U);
  return static_cast<std::int64_t>(static_cast<std::int32_t>(value ^ sign) - static_cast<std::int32_t>(sign));
}

namespace {
std::uint32_t raw_of(std::int64_t v, std::uint8_t bytes) noexcept {
  const auto u = static_cast<std::uint64_t>(v);
  return bytes >= 4 ? static_cast<std::uint32_t>(u) : static_cast<std::uint32_t>(u & ((1ULL << (8U * bytes)) - 1U));
}
}  // namespace

ObjectDictionary::ObjectDictionary(const canopen::Eds& eds, std::uint8_t node_id) {
  entries_.reserve(eds.entries.size());
  for (const auto& [key, e] : eds.entries) {
    OdEntry o;
    o.index = e.index;
    o.sub = e.sub;
    o.access = e.access;
    o.mappable = e.pdo_mappable;
    const int bits = e.type->bits;
    if (bits == 0) {  // a string: its default text, bounded
      o.bytes = 0;
      if (e.default_value && e.default_value->kind == canopen::EdsValue::Kind::text) {
        const std::string& t = e.default_value->text;
        o.text_len = static_cast<std::uint8_t>(std::min(t.size(), OdEntry::kMaxText));
        std::memcpy(o.text.data(), t.data(), o.text_len);
      }
    } else if (bits > 32 || e.type->is_real || bits % 8 != 0) {
      o.bytes = static_cast<std::uint8_t>(std::min(4, std::max(1, bits / 8)));
      o.access = canopen::EdsAccess::ro;  // kept as a read-only zero (header)
    } else {
      o.bytes = static_cast<std::uint8_t>(bits / 8);
      o.is_signed = e.type->is_signed;
      const auto resolve = [&](const std::optional<canopen::EdsValue>& v) -> std::optional<std::int64_t> {
        return v ? v->for_node(node_id) : std::nullopt;
      };
      o.low = resolve(e.low_limit);
      o.high = resolve(e.high_limit);
      o.power_on = resolve(e.default_value).value_or(0);
    }
    entries_.push_back(o);
  }
  // std::map iterates in (index, sub) order already; sorted by construction.
  reset_to_defaults();
}

void ObjectDictionary::reset_to_defaults() noexcept {
  for (OdEntry& o : entries_)
    if (o.bytes != 0) o.value = raw_of(o.power_on, o.bytes);
}

void ObjectDictionary::reset_communication_area() noexcept {
  for (OdEntry& o : entries_)
    if (o.bytes != 0 && o.index >= 0x1000 && o.index <= 0x1FFF) o.value = raw_of(o.power_on, o.bytes);
}

const OdEntry* ObjectDictionary::find(std::uint16_t index, std::uint8_t sub) const noexcept {
  const auto it = std::lower_bound(entries_.begin(), entries_.end(), std::pair{index, sub},
                                   [](const OdEntry& e, std::pair<std::uint16_t, std::uint8_t> k) {
                                     return std::pair{e.index, e.sub} < k;
                                   });
  return it != entries_.end() && it->index == index && it->sub == sub ? &*it : nullptr;
}

OdEntry* ObjectDictionary::find(std::uint16_t index, std::uint8_t sub) noexcept {
  return const_cast<OdEntry*>(static_cast<const ObjectDictionary*>(this)->find(index, sub));
}

bool ObjectDictionary::has_index(std::uint16_t index) const noexcept {
  const auto it = std::lower_bound(entries_.begin(), entries_.end(), index,
                                   [](const OdEntry& e, std::uint16_t i) { return e.index < i; });
  return it != entries_.end() && it->index == index;
}

std::uint32_t ObjectDictionary::get(std::uint16_t index, std::uint8_t sub) const noexcept {
  const OdEntry* e = find(index, sub);
  return e != nullptr ? e->value : 0;
}

std::int64_t ObjectDictionary::get_integer(std::uint16_t index, std::uint8_t sub) const noexcept {
  const OdEntry* e = find(index, sub);
  return e != nullptr ? e->as_integer() : 0;
}

bool ObjectDictionary::set(std::uint16_t index, std::uint8_t sub, std::uint32_t raw) noexcept {
  OdEntry* e = find(index, sub);
  if (e == nullptr || e->bytes == 0) return false;
  e->value = raw_of(static_cast<std::int64_t>(raw), e->bytes);
  return true;
}

std::uint32_t ObjectDictionary::read(std::uint16_t index, std::uint8_t sub, std::span<std::uint8_t> out,
                                     std::size_t& len) const noexcept {
  const OdEntry* e = find(index, sub);
  if (e == nullptr) return has_index(index) ? abort_code::kNoSubindex : abort_code::kNoObject;
  if (!canopen::readable(e->access)) return abort_code::kWriteOnly;
  if (e->bytes == 0) {
    if (out.size() < e->text_len) return abort_code::kOutOfMemory;
    std::memcpy(out.data(), e->text.data(), e->text_len);
    len = e->text_len;
    return 0;
  }
  if (out.size() < e->bytes) return abort_code::kOutOfMemory;
  for (std::size_t i = 0; i < e->bytes; ++i) out[i] = static_cast<std::uint8_t>(e->value >> (8U * i));
  len = e->bytes;
  return 0;
}

std::uint32_t ObjectDictionary::check_write(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data,
                                            std::uint32_t& raw) const noexcept {
  const OdEntry* e = find(index, sub);
  if (e == nullptr) return has_index(index) ? abort_code::kNoSubindex : abort_code::kNoObject;
  if (!canopen::writable(e->access)) return abort_code::kReadOnly;
  if (e->bytes == 0) {
    if (data.size() > OdEntry::kMaxText) return abort_code::kTypeLengthHigh;
    raw = 0;
    return 0;
  }
  if (data.size() > e->bytes) return abort_code::kTypeLengthHigh;
  if (data.size() < e->bytes) return abort_code::kTypeLengthLow;
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < e->bytes; ++i) v |= static_cast<std::uint32_t>(data[i]) << (8U * i);
  OdEntry probe = *e;
  probe.value = v;
  const std::int64_t x = probe.as_integer();
  if (e->high && x > *e->high) return abort_code::kValueTooHigh;
  if (e->low && x < *e->low) return abort_code::kValueTooLow;
  raw = v;
  return 0;
}

void ObjectDictionary::store(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data) noexcept {
  OdEntry* e = find(index, sub);
  if (e == nullptr) return;
  if (e->bytes == 0) {
    e->text_len = static_cast<std::uint8_t>(std::min(data.size(), OdEntry::kMaxText));
    std::memcpy(e->text.data(), data.data(), e->text_len);
    return;
  }
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < e->bytes && i < data.size(); ++i) v |= static_cast<std::uint32_t>(data[i]) << (8U * i);
  e->value = v;
}

}  // namespace pkmd::sim
