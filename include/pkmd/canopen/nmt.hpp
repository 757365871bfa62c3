// SPDX-License-Identifier: Apache-2.0
#pragma once
// NMT (network management, CiA 301 §7.2.8.3): the master's node control command on COB-ID
// 0x000 (2 bytes: command, node id or 0 for all) and the NMT states a node reports in its
// heartbeat.
#include <cstdint>

#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/drivers/frame.hpp"

namespace pkmd::canopen {

enum class NmtCommand : std::uint8_t {
  start = 0x01,                  // -> operational: PDOs flow
  stop = 0x02,                   // -> stopped: only NMT and heartbeat
  enter_pre_operational = 0x80,  // -> pre-operational: SDO, no PDOs
  reset_node = 0x81,
  reset_communication = 0x82,
};

enum class NmtState : std::uint8_t {
  boot_up = 0x00,  // sent once, as the first heartbeat after (re)initialisation
  stopped = 0x04,
  operational = 0x05,
  pre_operational = 0x7F,
};

constexpr bool valid_nmt_command(std::uint8_t c) noexcept {
  return c == 0x01 || c == 0x02 || c == 0x80 || c == 0x81 || c == 0x82;
}
constexpr bool valid_nmt_state(std::uint8_t s) noexcept { return s == 0x00 || s == 0x04 || s == 0x05 || s == 0x7F; }

constexpr const char* to_string(NmtState s) noexcept {
  switch (s) {
    case NmtState::boot_up: return "boot-up";
    case NmtState::stopped: return "stopped";
    case NmtState::operational: return "operational";
    case NmtState::pre_operational: return "pre-operational";
  }
  return "?";
}

struct NmtMessage {
  NmtCommand command = NmtCommand::start;
  std::uint8_t node = 0;  // 0 = every node on the bus
};

constexpr Frame encode_nmt(NmtCommand command, std::uint8_t node) noexcept {
  return make_frame(kNmtId, {static_cast<std::uint8_t>(command), node});
}

constexpr DecodeResult decode_nmt(const Frame& f, NmtMessage& out) noexcept {
  if (!f.is_standard_data()) return DecodeResult::not_data;
  if (f.id != kNmtId) return DecodeResult::wrong_id;
  if (f.len != 2 || f.fd()) return DecodeResult::wrong_length;
  if (!valid_nmt_command(f.data[0]) || f.data[1] > kMaxNodeId) return DecodeResult::bad_value;
  out.command = static_cast<NmtCommand>(f.data[0]);
  out.node = f.data[1];
  return DecodeResult::ok;
}

// Whether a command addressed to `target` (0 = all) concerns node `self`.
constexpr bool nmt_addresses(const NmtMessage& m, std::uint8_t self) noexcept { return m.node == 0 || m.node == self; }

}  // namespace pkmd::canopen
