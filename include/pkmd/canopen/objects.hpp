// SPDX-License-Identifier: Apache-2.0
#pragma once
// The object dictionary entries this project reads or writes (CiA 301 communication area,
// CiA 402 drive profile area, one manufacturer-specific object), with their types and units.
#include <cstdint>

namespace pkmd::canopen::object {

inline constexpr std::uint16_t kDeviceType = 0x1000;           // UNSIGNED32; 402 in the low word
inline constexpr std::uint16_t kErrorRegister = 0x1001;        // UNSIGNED8, bits in emcy.hpp
inline constexpr std::uint16_t kSyncCounterOverflow = 0x1019;  // UNSIGNED8
inline constexpr std::uint16_t kHeartbeatProducer = 0x1017;    // UNSIGNED16 [ms], 0 = off
inline constexpr std::uint16_t kIdentity = 0x1018;             // record: :1 vendor id, :2 product code,
                                                               //         :3 revision, :4 serial (UNSIGNED32)
inline constexpr std::uint8_t kIdentityVendor = 1;
inline constexpr std::uint8_t kIdentityProduct = 2;
inline constexpr std::uint8_t kIdentityRevision = 3;
inline constexpr std::uint8_t kIdentitySerial = 4;

// Manufacturer-specific area (0x2000-0x5FFF): target current [mA], INTEGER16. The emulated
// drive implements it; a real drive's manual names its own object (set it in the config).
inline constexpr std::uint16_t kTargetCurrent = 0x2071;

inline constexpr std::uint16_t kControlword = 0x6040;        // UNSIGNED16
inline constexpr std::uint16_t kStatusword = 0x6041;         // UNSIGNED16
inline constexpr std::uint16_t kModesOfOperation = 0x6060;   // INTEGER8; 10 = cyclic synchronous torque
inline constexpr std::uint16_t kModesDisplay = 0x6061;       // INTEGER8
inline constexpr std::uint16_t kPositionActual = 0x6064;     // INTEGER32 [encoder counts]
inline constexpr std::uint16_t kTargetTorque = 0x6071;       // INTEGER16 [per mille of rated torque]
inline constexpr std::uint16_t kMotorRatedCurrent = 0x6075;  // UNSIGNED32 [mA]

}  // namespace pkmd::canopen::object
