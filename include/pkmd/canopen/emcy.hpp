// SPDX-License-Identifier: Apache-2.0
#pragma once
// EMCY (CiA 301 §7.2.7): a node's emergency message on 0x080 + node, 8 bytes: error code
// (u16), error register (object 0x1001, u8), 5 manufacturer bytes. Code 0x0000 means "error
// reset or no error" and is sent when a fault clears. Plus the master's consumer: counts every
// EMCY and latches the last non-zero code until the application clears it, because an EMCY is
// sent once and a fault that is only logged is a fault that is lost.
#include <array>
#include <cstdint>

#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/drivers/frame.hpp"

namespace pkmd::canopen {

// Error codes used by this project (CiA 301 Table 21 and CiA 402 Annex; the high byte is the class).
namespace emcy_code {
inline constexpr std::uint16_t kNoError = 0x0000;          // error reset or no error
inline constexpr std::uint16_t kGeneric = 0x1000;          // generic error
inline constexpr std::uint16_t kCurrent = 0x2300;          // current, device output side
inline constexpr std::uint16_t kVoltage = 0x3200;          // voltage inside the device (DC link)
inline constexpr std::uint16_t kTemperature = 0x4200;      // device temperature
inline constexpr std::uint16_t kPositionSensor = 0x7300;   // sensor (encoder)
inline constexpr std::uint16_t kCommunication = 0x8100;    // communication, generic (used for SYNC loss)
inline constexpr std::uint16_t kHeartbeat = 0x8130;        // life guard / heartbeat error
inline constexpr std::uint16_t kCanOverrun = 0x8110;       // CAN overrun: a frame was lost
inline constexpr std::uint16_t kErrorPassive = 0x8120;     // the node's CAN controller is error-passive
inline constexpr std::uint16_t kBusOffRecovered = 0x8140;  // recovered from bus-off
inline constexpr std::uint16_t kPdoLength = 0x8210;        // PDO not processed due to length error
inline constexpr std::uint16_t kRpdoTimeout = 0x8250;      // RPDO timeout
}  // namespace emcy_code

// Bits of the error register (object 0x1001).
namespace error_register {
inline constexpr std::uint8_t kGeneric = 1U << 0;
inline constexpr std::uint8_t kCurrent = 1U << 1;
inline constexpr std::uint8_t kVoltage = 1U << 2;
inline constexpr std::uint8_t kTemperature = 1U << 3;
inline constexpr std::uint8_t kCommunication = 1U << 4;
inline constexpr std::uint8_t kProfile = 1U << 5;  // device profile specific
inline constexpr std::uint8_t kManufacturer = 1U << 7;
}  // namespace error_register

struct Emcy {
  std::uint16_t code = 0;                // error code (emcy_code)
  std::uint8_t error_register = 0;       // object 0x1001 at the time of the error
  std::array<std::uint8_t, 5> vendor{};  // manufacturer-specific error field
};

constexpr Frame encode_emcy(std::uint8_t node, const Emcy& e) noexcept {
  Frame f = make_frame(emcy_id(node), {});
  f.len = 8;
  put_le(f, 0, 2, e.code);
  f.data[2] = e.error_register;
  for (std::size_t i = 0; i < e.vendor.size(); ++i) f.data[3 + i] = e.vendor[i];
  return f;
}

// Accepts 0x081..0x0FF; node receives the sender's node id.
constexpr DecodeResult decode_emcy(const Frame& f, std::uint8_t& node, Emcy& out) noexcept {
  if (!f.is_standard_data()) return DecodeResult::not_data;
  if (function_of(f.id) != kEmcyBase || node_of(f.id) == 0) return DecodeResult::wrong_id;
  if (f.fd() || f.len != 8) return DecodeResult::wrong_length;
  node = node_of(f.id);
  out.code = static_cast<std::uint16_t>(get_le(f, 0, 2));
  out.error_register = f.data[2];
  for (std::size_t i = 0; i < out.vendor.size(); ++i) out.vendor[i] = f.data[3 + i];
  return DecodeResult::ok;
}

// An EMCY that reports a condition of the bus, not of the drive: the node's controller went
// error-passive, lost a frame, or came back from bus-off. The drive still works; what the
// condition costs (lost frames) is supervised where it shows (missing TPDOs, the bus state).
// Logged and counted, ridden through, never latched as a drive fault (docs/faults.md).
constexpr bool emcy_is_informational(std::uint16_t code) noexcept {
  return code == emcy_code::kCanOverrun || code == emcy_code::kErrorPassive || code == emcy_code::kBusOffRecovered;
}

// The master's view of one node's emergencies.
class EmcyConsumer {
 public:
  void on_emcy(const Emcy& e, std::int64_t now_ns) noexcept {
    ++count_;
    last_ = e;
    last_ns_ = now_ns;
    if (emcy_is_informational(e.code)) {
      ++informational_;
    } else if (e.code != emcy_code::kNoError) {
      latched_ = true;
      latched_code_ = e.code;
    }
  }
  std::uint32_t informational() const noexcept { return informational_; }  // ridden through
  // The application acknowledges (after a fault reset); the count is kept.
  void clear() noexcept {
    latched_ = false;
    latched_code_ = 0;
  }
  bool latched() const noexcept { return latched_; }
  std::uint16_t latched_code() const noexcept { return latched_code_; }  // last non-zero code
  std::uint32_t count() const noexcept { return count_; }                // every EMCY received
  const Emcy& last() const noexcept { return last_; }
  std::int64_t last_ns() const noexcept { return last_ns_; }  // [ns], caller's clock

 private:
  std::uint32_t count_ = 0;
  std::uint32_t informational_ = 0;
  bool latched_ = false;
  std::uint16_t latched_code_ = 0;
  Emcy last_{};
  std::int64_t last_ns_ = 0;
};

}  // namespace pkmd::canopen
