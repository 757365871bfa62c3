// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/bus_budget.hpp"

#include <gtest/gtest.h>

#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/canopen/objects.hpp"

namespace pkmd::canopen {
namespace {

// Classical frame, counted field by field: SOF 1, ID 11, RTR 1, IDE 1, r0 1, DLC 4, data 8n,
// CRC 15 are stuffable (34 + 8n bits, worst case one stuff bit per 4 after the first 5), then
// CRC delimiter 1, ACK slot 1, ACK delimiter 1, EOF 7, intermission 3 = 13.
std::uint32_t by_hand(std::uint32_t n) {
  const std::uint32_t stuffable = 1 + 11 + 1 + 1 + 1 + 4 + 8 * n + 15;
  std::uint32_t stuff = 0;
  for (std::uint32_t bit = 5; bit <= stuffable; bit += 4) ++stuff;  // after bits 5, 9, 13, ...
  return stuffable + stuff + 13;
}

TEST(BusBudget, ClassicalFramesZeroToEightBytes) {
  // 47 + 8n + floor((33 + 8n) / 4): 55, 65, 75, ..., 135 (ten bits per byte in the worst case).
  const std::uint32_t expected[9] = {55, 65, 75, 85, 95, 105, 115, 125, 135};
  for (std::uint32_t n = 0; n <= 8; ++n) {
    EXPECT_EQ(classical_frame_bits(n), expected[n]) << n;
    EXPECT_EQ(by_hand(n), expected[n]) << n;
  }
}

TEST(BusBudget, CanFdAgainstAHandCount) {
  // 8 bytes: dynamic stuffing over 22 + 64 = 86 bits: floor(85 / 4) = 21, 4 of them in the
  // arbitration phase. Nominal: 17 + 4 + 13 = 34. Data: ESI 1 + DLC 4 + 64 + 17 stuff +
  // stuff count 4 + CRC17 17 + 6 fixed stuff = 113.
  EXPECT_EQ(fd_frame_bits(8).nominal, 34U);
  EXPECT_EQ(fd_frame_bits(8).data, 113U);
  // At 1 / 5 Mbit/s: 34 + 113 / 5 = 56.6 nominal bit times.
  EXPECT_NEAR(fd_frame_nominal_bits(8, 1e6, 5e6), 56.6, 1e-9);
  // Without bit-rate switch: 147 = Linux can_frame_bits(fd, sff, stuffing, intermission, 8).
  EXPECT_NEAR(fd_frame_nominal_bits(8, 1e6, 0.0), 147.0, 1e-9);
  // 64 bytes: stuffing floor((22 + 512 - 1) / 4) = 133; data 5 + 512 + 129 + 4 + 21 + 7 = 678.
  EXPECT_EQ(fd_frame_bits(64).data, 678U);
  EXPECT_NEAR(fd_frame_nominal_bits(64, 1e6, 8e6), 34.0 + 678.0 / 8.0, 1e-9);
  // 10 bytes go out as 12: CRC17 still (<= 16 bytes); 20 bytes switch to CRC21.
  EXPECT_EQ(fd_frame_bits(10).data, fd_frame_bits(12).data);
  EXPECT_EQ(fd_frame_bits(20).data - fd_frame_bits(16).data, 8U * 4U + 8U + 4U + 1U);  // data, stuff, CRC, FSB
}

TEST(BusBudget, DefaultLayoutIs347AndAHalfBitTimesAnd69Point5Percent) {
  const BudgetReport r = compute_budget(default_bus_layout(), 2000.0);
  ASSERT_EQ(r.buses.size(), 3U);
  EXPECT_TRUE(r.ok);
  for (const BusBudget& b : r.buses) {
    EXPECT_EQ(b.frames_per_cycle, 4U);  // SYNC, two TPDOs, one shared RPDO
    // 55 + 2 x 95 + 95, and the two statusword TPDOs at one per 10 ms (inhibit time): 2 x 75 / 20
    EXPECT_DOUBLE_EQ(b.bits_per_cycle, 347.5);
    EXPECT_NEAR(b.load, 0.695, 1e-12);
    EXPECT_TRUE(b.within_limit);
  }
  EXPECT_EQ(check_budget(default_bus_layout(), 2000.0), "");
  const std::string table = format_budget(r);
  EXPECT_NE(table.find("can1: 4 frames, 347.50 bit times per cycle, load 69.5 % (limit 70 %) ok"), std::string::npos)
      << table;
}

TEST(BusBudget, SixDrivesOnOneBusAreRefused) {
  // Each drive with its own 6-byte TPDO (position + statusword) and 4-byte RPDO (current +
  // controlword): 55 + 6 (115 + 95) = 1315 bit times, and six statusword TPDOs at 1/20 of a
  // frame: 1337.5 = 267.5 % of a 1 Mbit/s bus at 2 kHz.
  BusLayout l = default_bus_layout();
  l.buses.resize(1);
  for (DriveConfig& d : l.drives) {
    d.bus = 0;
    d.tpdo = make_pdo(tpdo_id(1, d.node_id),
                      {PdoEntry::object(object::kPositionActual, 0, 32), PdoEntry::object(object::kStatusword, 0, 16)});
    d.rpdo = make_pdo(rpdo_id(1, d.node_id),
                      {PdoEntry::object(object::kTargetCurrent, 0, 16), PdoEntry::object(object::kControlword, 0, 16)});
  }
  const BudgetReport r = compute_budget(l, 2000.0);
  ASSERT_EQ(r.buses.size(), 1U);
  EXPECT_EQ(r.buses[0].frames_per_cycle, 13U);
  EXPECT_DOUBLE_EQ(r.buses[0].bits_per_cycle, 1337.5);
  EXPECT_NEAR(r.buses[0].load, 2.675, 1e-12);
  EXPECT_FALSE(r.ok);
  const std::string msg = check_budget(l, 2000.0);
  EXPECT_NE(msg.find("bus load above its limit on can0"), std::string::npos) << msg;
  EXPECT_NE(msg.find("can0: 13 frames, 1337.50 bit times per cycle, load 267.5 % (limit 70 %) OVER LIMIT"),
            std::string::npos)
      << msg;
}

// The statusword TPDO at the rate its inhibit time lets it go: without one, every cycle.
TEST(BusBudget, TheStatuswordTpdoCountsAtItsInhibitTimesRate) {
  BusLayout l = default_bus_layout();
  l.drives[0].status_inhibit_100us = 0;   // on every change: once a cycle at worst
  l.drives[1].status_inhibit_100us = 10;  // 1 ms: every second cycle
  l.drives[2].status_inhibit_100us = 2;   // 0.2 ms: shorter than the cycle, still once a cycle
  const BudgetReport r = compute_budget(l, 2000.0);
  EXPECT_DOUBLE_EQ(r.buses[0].bits_per_cycle, 340.0 + 75.0 + 37.5);
  EXPECT_DOUBLE_EQ(r.buses[1].bits_per_cycle, 340.0 + 75.0 + 3.75);
  EXPECT_FALSE(r.ok) << "a statusword TPDO without inhibit time does not fit the default bus";
}

TEST(BusBudget, SyncCounterAndFdAndRate) {
  BusLayout l = default_bus_layout();
  l.buses[0].sync_counter_overflow = 10;  // SYNC with a counter byte: 65 instead of 55
  l.buses[1].fd = true;
  l.buses[1].data_bitrate = 5e6;
  const BudgetReport r = compute_budget(l, 2000.0);
  EXPECT_DOUBLE_EQ(r.buses[0].bits_per_cycle, 357.5);
  // Frames of up to 8 bytes are sent classical on an FD bus too (the master's RPDO, the
  // drives' 4-byte TPDOs): priced as classical, not as the faster FD+BRS frame they are not.
  EXPECT_DOUBLE_EQ(r.buses[1].bits_per_cycle, 347.5);
  // A 12-byte PDO is FD, with the bit-rate switch.
  BusLayout big = l;
  for (auto& d : big.drives)
    if (d.bus == 1) d.tpdo = make_pdo(d.tpdo.cob_id, {PdoEntry::object(0x6064, 0, 32), PdoEntry::dummy(64)});
  ASSERT_EQ(big.drives[2].tpdo.length_bytes(), 12U);
  const double fd12 = fd_frame_nominal_bits(12, 1e6, 5e6);
  EXPECT_NEAR(compute_budget(big, 2000.0).buses[1].bits_per_cycle, 55.0 + 95.0 + 2.0 * fd12 + 7.5, 1e-9);
  EXPECT_LT(fd12, static_cast<double>(classical_frame_bits(8)) + 20.0);
  // At 4 kHz the default layout no longer fits (136 %).
  EXPECT_NE(check_budget(default_bus_layout(), 4000.0), "");
  EXPECT_NE(check_budget(default_bus_layout(), 0.0), "");
}

}  // namespace
}  // namespace pkmd::canopen
