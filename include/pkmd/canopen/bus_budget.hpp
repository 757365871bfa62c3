// SPDX-License-Identifier: Apache-2.0
#pragma once
// Worst-case bus time per control cycle, from the layout: what the configuration promises
// must fit in the period with margin, or the daemon refuses to start.
//
// Counted per bus and cycle: one SYNC, every drive's cyclic TPDO, every distinct cyclic RPDO
// (a shared RPDO counts once), and every statusword TPDO at the rate its inhibit time allows
// (in CST its bits change with the torque: 1/20 of a frame per cycle at 10 ms and 2 kHz).
// The rest of the event-driven traffic (controlword RPDOs on a state change, EMCY, the
// drives' and pkmd's heartbeats, about 5 bit times a cycle at 20 ms, SDO at start-up) is
// kept in the headroom under the load limit.
// Bit times are nominal bit times; load = bits / (bitrate / rate).
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "pkmd/canopen/bus_config.hpp"

namespace pkmd::canopen {

// Classical CAN, 11-bit identifier, n = 0..8 data bytes, worst-case bit stuffing
// (Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN) schedulability analysis:
// refuted, revisited and revised", Real-Time Systems 35, 2007, eq. for standard frames):
// 34 + 8n bits from SOF to the CRC can be stuffed, at worst one stuff bit per 4 after the
// first 5, so floor((34 + 8n - 1) / 4); plus 13 unstuffed bits (CRC delimiter, ACK slot and
// delimiter, 7 EOF, 3 intermission): 47 + 8n + floor((33 + 8n) / 4). n = 0: 55, n = 8: 135.
constexpr std::uint32_t classical_frame_bits(std::uint32_t n) noexcept { return 47U + 8U * n + (33U + 8U * n) / 4U; }

// CAN FD, 11-bit identifier, base format, worst case, split into the two bit-rate phases.
// Field sizes after ISO 11898-1:2015 as tabulated in Linux include/linux/can/length.h
// (can_frame_bits(), v6.3+):
//   dynamically stuffed, SOF..end of data: SOF 1, ID 11, RRS 1, IDE 1, FDF 1, res 1, BRS 1,
//     ESI 1, DLC 4, data 8n = 22 + 8n bits, at worst floor((22 + 8n - 1) / 4) stuff bits;
//   stuff count 4 + CRC 17 (n <= 16) or 21 (n > 16), with fixed stuff bits 6 or 7;
//   CRC delimiter 1, ACK 1, ACK delimiter 1, EOF 7, intermission 3.
// Arbitration phase (nominal rate): SOF..BRS = 17 bits with at most floor(16 / 4) = 4 stuff
// bits, and CRC delimiter..intermission = 13 bits: 34 bit times. Data phase (data rate):
// ESI, DLC, data, the other dynamic stuff bits, stuff count, CRC and fixed stuff bits.
// Putting all 4 possible stuff bits in the slow phase makes it an upper bound.
// Without bit-rate switch the sum 62 + 8n + floor((21 + 8n) / 4) equals length.h's.
struct FdFrameBits {
  std::uint32_t nominal = 0;  // bits at the nominal rate
  std::uint32_t data = 0;     // bits at the data rate
};
constexpr FdFrameBits fd_frame_bits(std::uint32_t n) noexcept {
  const std::uint32_t len = fd_padded_len(n);  // FD lengths above 8 come in steps; padding is sent
  const std::uint32_t dynamic_stuff = (21U + 8U * len) / 4U;
  const std::uint32_t crc_field = len <= 16 ? 4U + 17U + 6U : 4U + 21U + 7U;
  return {34U, 5U + 8U * len + (dynamic_stuff - 4U) + crc_field};
}
// An FD frame's time in nominal bit times; data_bitrate 0 (or = bitrate) means no switch.
constexpr double fd_frame_nominal_bits(std::uint32_t n, double bitrate, double data_bitrate) noexcept {
  const FdFrameBits b = fd_frame_bits(n);
  const double ratio = data_bitrate > 0.0 ? bitrate / data_bitrate : 1.0;
  return static_cast<double>(b.nominal) + static_cast<double>(b.data) * ratio;
}
// A frame of n data bytes on this bus, priced as the master sends it: classical up to 8
// bytes (also on an FD bus: the drives' TPDOs of that size are classical too), FD above,
// with the bit-rate switch when the bus has a data bit rate above its nominal one.
double frame_nominal_bits(const BusConfig& bus, std::uint32_t n) noexcept;
// Whether FD frames on this bus are sent with the bit-rate switch (BRS).
constexpr bool switches_bit_rate(const BusConfig& bus) noexcept {
  return bus.fd && bus.data_bitrate > 0.0 && bus.data_bitrate > bus.bitrate;
}

// One bus's budget; the field names are the JSON keys of `pkmd --check --json`.
struct BusBudget {
  std::string name;
  std::uint32_t frames_per_cycle = 0;
  double bits_per_cycle = 0.0;  // [nominal bit times per cycle], worst case
  double load = 0.0;            // [fraction of the cycle], bits / (bitrate / rate_hz)
  double load_limit = 0.70;     // [fraction] the bus's configured limit
  bool within_limit = true;
};

struct BudgetReport {
  double rate_hz = 0.0;  // [Hz] control rate the budget is for
  std::vector<BusBudget> buses;
  bool ok = true;  // every bus within its limit
};

// rate_hz: control (SYNC) rate [Hz]. The layout should be valid (validate_layout).
BudgetReport compute_budget(const BusLayout& layout, double rate_hz);

// Human-readable table, one line per bus, e.g.
//   "can0: 3 frames, 340 bit times per cycle, load 68.0 % (limit 70 %) ok".
std::string format_budget(const BudgetReport& report);

// The start-up check: empty when every bus fits; else a message that names the buses over
// their limit followed by the whole budget table.
std::string check_budget(const BusLayout& layout, double rate_hz);

}  // namespace pkmd::canopen
