// SPDX-License-Identifier: Apache-2.0
#pragma once
// CANopen identifiers of the predefined connection set (CiA 301 §7.3.5): function code in
// bits 10..7, node id in bits 6..0. PDO identifiers are configurable (see pdo.hpp); these are
// only their defaults.
#include <cstdint>

#include "pkmd/drivers/frame.hpp"

namespace pkmd::canopen {

// CANopen's codecs work on the drivers' frames: the frame vocabulary, imported once here.
using drivers::DecodeResult;
using drivers::fd_padded_len;
using drivers::Frame;
using drivers::frame_clock_ns;
using drivers::get_le;
using drivers::kClassicalMaxLen;
using drivers::kExtendedIdMask;
using drivers::kFdMaxLen;
using drivers::kStandardIdMask;
using drivers::make_frame;
using drivers::put_le;
using drivers::valid_fd_len;
using drivers::valid_shape;
namespace frame_flags = drivers::frame_flags;

inline constexpr std::uint32_t kNmtId = 0x000;
inline constexpr std::uint32_t kSyncId = 0x080;
inline constexpr std::uint32_t kEmcyBase = 0x080;         // + node (0x081..0x0FF)
inline constexpr std::uint32_t kTpdo1Base = 0x180;        // + node; TPDOn at 0x180 + 0x100 (n - 1)
inline constexpr std::uint32_t kRpdo1Base = 0x200;        // + node; RPDOn at 0x200 + 0x100 (n - 1)
inline constexpr std::uint32_t kSdoResponseBase = 0x580;  // server -> client, + node
inline constexpr std::uint32_t kSdoRequestBase = 0x600;   // client -> server, + node
inline constexpr std::uint32_t kHeartbeatBase = 0x700;    // + node

inline constexpr std::uint8_t kMaxNodeId = 127;

constexpr bool valid_node_id(unsigned node) noexcept { return node >= 1 && node <= kMaxNodeId; }
constexpr std::uint32_t emcy_id(std::uint8_t node) noexcept { return kEmcyBase + node; }
constexpr std::uint32_t heartbeat_id(std::uint8_t node) noexcept { return kHeartbeatBase + node; }
constexpr std::uint32_t sdo_request_id(std::uint8_t node) noexcept { return kSdoRequestBase + node; }
constexpr std::uint32_t sdo_response_id(std::uint8_t node) noexcept { return kSdoResponseBase + node; }
// n = 1..4: default COB-ID of TPDOn / RPDOn of a node.
constexpr std::uint32_t tpdo_id(unsigned n, std::uint8_t node) noexcept {
  return kTpdo1Base + 0x100U * (n - 1U) + node;
}
constexpr std::uint32_t rpdo_id(unsigned n, std::uint8_t node) noexcept {
  return kRpdo1Base + 0x100U * (n - 1U) + node;
}
constexpr std::uint8_t node_of(std::uint32_t id) noexcept { return static_cast<std::uint8_t>(id & 0x7FU); }
constexpr std::uint32_t function_of(std::uint32_t id) noexcept { return id & 0x780U; }

}  // namespace pkmd::canopen
