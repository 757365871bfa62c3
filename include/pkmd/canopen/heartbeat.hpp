// SPDX-License-Identifier: Apache-2.0
#pragma once
// Heartbeat (CiA 301 §7.2.8.3.2): each node sends its NMT state on 0x700 + node every
// producer period (object 0x1017 [ms]); its first one after reset is the boot-up message
// (state 0). The consumer declares the node lost when no heartbeat came for the consumer
// time, which must exceed the producer period with margin for jitter (typically 2-3 x).
#include <cstdint>

#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/drivers/frame.hpp"
#include "pkmd/canopen/nmt.hpp"

namespace pkmd::canopen {

constexpr Frame encode_heartbeat(std::uint8_t node, NmtState state) noexcept {
  return make_frame(heartbeat_id(node), {static_cast<std::uint8_t>(state)});
}

// Accepts 0x701..0x77F; bit 7 (the node-guarding toggle bit, never set by heartbeat) is refused.
constexpr DecodeResult decode_heartbeat(const Frame& f, std::uint8_t& node, NmtState& state) noexcept {
  if (!f.is_standard_data()) return DecodeResult::not_data;
  if (function_of(f.id) != kHeartbeatBase || node_of(f.id) == 0) return DecodeResult::wrong_id;
  if (f.fd() || f.len != 1) return DecodeResult::wrong_length;
  if (!valid_nmt_state(f.data[0])) return DecodeResult::bad_value;
  node = node_of(f.id);
  state = static_cast<NmtState>(f.data[0]);
  return DecodeResult::ok;
}

enum class HeartbeatStatus : std::uint8_t {
  not_seen,  // no heartbeat yet: monitoring starts with the first one (CiA 301), or at
             // arm() where the master itself has just told the node to produce them
  alive,
  timed_out,  // latched until reset(): a node that fell silent once is not trusted silently again
};

class HeartbeatConsumer {
 public:
  // timeout_ns: consumer heartbeat time [ns]; 0 disables monitoring.
  explicit HeartbeatConsumer(std::int64_t timeout_ns = 0) noexcept : timeout_ns_(timeout_ns) {}

  void on_heartbeat(NmtState state, std::int64_t now_ns) noexcept {
    state_ = state;
    last_ns_ = now_ns;
    seen_ = true;
    ++count_;
    if (state == NmtState::boot_up) ++boot_ups_;
  }
  // Evaluate the timeout at now_ns; cheap, call every cycle.
  HeartbeatStatus check(std::int64_t now_ns) noexcept {
    if (!seen_) {
      // Armed and still silent one consumer time later: as lost as a node that stopped.
      if (!timed_out_ && armed_ && timeout_ns_ > 0 && now_ns - armed_ns_ > timeout_ns_) timed_out_ = true;
      return timed_out_ ? HeartbeatStatus::timed_out : HeartbeatStatus::not_seen;
    }
    if (!timed_out_ && timeout_ns_ > 0 && now_ns - last_ns_ > timeout_ns_) timed_out_ = true;
    return timed_out_ ? HeartbeatStatus::timed_out : HeartbeatStatus::alive;
  }
  // Expect a heartbeat within the consumer time from now_ns even before the first one: the
  // node was configured to produce them (0x1017), so silence is a loss, not "not started".
  void arm(std::int64_t now_ns) noexcept {
    armed_ = true;
    armed_ns_ = now_ns;
  }
  void reset() noexcept {
    seen_ = false;
    timed_out_ = false;
    armed_ = false;
  }
  void set_timeout(std::int64_t timeout_ns) noexcept { timeout_ns_ = timeout_ns; }

  bool seen() const noexcept { return seen_; }
  bool timed_out() const noexcept { return timed_out_; }
  NmtState state() const noexcept { return state_; }  // last reported
  std::uint32_t count() const noexcept { return count_; }
  std::uint32_t boot_ups() const noexcept { return boot_ups_; }  // resets the node went through
  std::int64_t last_ns() const noexcept { return last_ns_; }

 private:
  std::int64_t timeout_ns_ = 0;
  std::int64_t last_ns_ = 0;
  NmtState state_ = NmtState::boot_up;
  bool seen_ = false;
  bool timed_out_ = false;
  bool armed_ = false;
  std::int64_t armed_ns_ = 0;
  std::uint32_t count_ = 0;
  std::uint32_t boot_ups_ = 0;
};

}  // namespace pkmd::canopen
