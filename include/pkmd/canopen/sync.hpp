// SPDX-License-Identifier: Apache-2.0
#pragma once
// SYNC (CiA 301 §7.2.5): the cycle's time mark on COB-ID 0x080. Without counter it carries
// no data (the shortest frame: 55 bit times worst case); with the optional counter (object
// 0x1019 "synchronous counter overflow value" = 2..240) one byte counting 1..overflow, which
// lets a drive notice a lost SYNC.
#include <cstdint>

#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/drivers/frame.hpp"

namespace pkmd::canopen {

inline constexpr std::uint8_t kSyncCounterMax = 240;

struct SyncMessage {
  bool has_counter = false;
  std::uint8_t counter = 0;  // 1..240 when has_counter
};

// counter 0: SYNC without counter; 1..240: with it.
constexpr Frame encode_sync(std::uint8_t counter = 0) noexcept {
  return counter == 0 ? make_frame(kSyncId, {}) : make_frame(kSyncId, {counter});
}

constexpr DecodeResult decode_sync(const Frame& f, SyncMessage& out) noexcept {
  if (!f.is_standard_data()) return DecodeResult::not_data;
  if (f.id != kSyncId) return DecodeResult::wrong_id;
  if (f.fd() || f.len > 1) return DecodeResult::wrong_length;
  if (f.len == 0) {
    out = {};
    return DecodeResult::ok;
  }
  if (f.data[0] == 0 || f.data[0] > kSyncCounterMax) return DecodeResult::bad_value;
  out.has_counter = true;
  out.counter = f.data[0];
  return DecodeResult::ok;
}

// The producer's counter: 0 when the bus runs SYNC without counter, else 1..overflow, wrapping.
class SyncCounter {
 public:
  // overflow: object 0x1019; 0 = no counter, 2..240 = counter period (other values act as 0).
  explicit constexpr SyncCounter(std::uint8_t overflow = 0) noexcept
      : overflow_(overflow >= 2 && overflow <= kSyncCounterMax ? overflow : 0) {}
  // The counter for the next SYNC (0 = none).
  constexpr std::uint8_t next() noexcept {
    if (overflow_ == 0) return 0;
    value_ = value_ >= overflow_ ? 1 : static_cast<std::uint8_t>(value_ + 1);
    return value_;
  }
  constexpr std::uint8_t overflow() const noexcept { return overflow_; }

 private:
  std::uint8_t overflow_ = 0;
  std::uint8_t value_ = 0;
};

}  // namespace pkmd::canopen
