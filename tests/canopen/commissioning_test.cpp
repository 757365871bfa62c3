// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/commissioning.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <memory>
#include <set>
#include <tuple>

#include "../support/drive_families.hpp"
#include "pkmd/canopen/eds.hpp"
#include "pkmd/canopen/objects.hpp"

namespace pkmd::canopen {
namespace {

constexpr std::uint32_t kInvalid = 0x80000000U;

// Drive j of the default layout on a family's EDS; family B in per mille of 2.5 A.
BusLayout layout_for(BuiltinEds family) {
  BusLayout l = default_bus_layout();
  l.commissioning.resize(l.drives.size());
  for (std::size_t j = 0; j < l.drives.size(); ++j) {
    l.commissioning[j].eds_data = shared_builtin_eds(family);
    if (family == BuiltinEds::emulated_b) test::make_family_b(l, j);
  }
  return l;
}

// The CiA 301 mapping procedure, replayed on the plan's writes: per PDO, what the drive's
// communication and mapping objects hold after each write, and whether the write was allowed
// when it came (mapping only while not valid; entries only while the count is 0).
struct PdoReplay {
  std::map<std::uint16_t, std::uint32_t> cob;                          // comm index -> :1
  std::map<std::uint16_t, std::map<std::uint8_t, std::uint32_t>> map;  // map index -> sub -> value
  std::vector<std::string> violations;

  static bool is_comm(std::uint16_t i) { return (i >= 0x1400 && i < 0x1404) || (i >= 0x1800 && i < 0x1804); }
  static bool is_map(std::uint16_t i) { return (i >= 0x1600 && i < 0x1604) || (i >= 0x1A00 && i < 0x1A04); }
  static std::uint16_t comm_of(std::uint16_t map_index) { return static_cast<std::uint16_t>(map_index - 0x200); }

  void apply(const CommissioningStep& s) {
    if (s.kind != StepKind::write) return;
    if (is_comm(s.index) && s.sub == 1) {
      const bool enabling = (s.value & kInvalid) == 0;
      const auto it = cob.find(s.index);
      const bool was_valid = it != cob.end() && (it->second & kInvalid) == 0;
      if (enabling && was_valid && (it->second & 0x7FF) != (s.value & 0x7FF))
        violations.push_back("COB-ID of a valid PDO changed: " + describe(s));
      if (enabling && map[static_cast<std::uint16_t>(s.index + 0x200)][0] == 0)
        violations.push_back("PDO made valid with no mapping: " + describe(s));
      cob[s.index] = s.value;
    }
    if (is_map(s.index)) {
      const auto c = cob.find(comm_of(s.index));
      if (c == cob.end() || (c->second & kInvalid) == 0)
        violations.push_back("mapping written while the PDO is (or may be) valid: " + describe(s));
      if (s.sub != 0 && map[s.index][0] != 0)
        violations.push_back("mapping entry written while the count is not 0: " + describe(s));
      map[s.index][s.sub] = s.value;
    }
  }
  PdoMapping result(std::uint16_t comm) {
    PdoMapping m;
    m.cob_id = cob[comm] & 0x7FF;
    const std::uint16_t mi = static_cast<std::uint16_t>(comm + 0x200);
    for (std::uint8_t i = 1; i <= map[mi][0]; ++i) {
      const std::uint32_t w = map[mi][i];
      m.add({static_cast<std::uint16_t>(w >> 16), static_cast<std::uint8_t>(w >> 8), static_cast<std::uint8_t>(w)});
    }
    return m;
  }
};

class CommissioningFamily : public ::testing::TestWithParam<BuiltinEds> {};

TEST_P(CommissioningFamily, FollowsTheMappingProcedureAndEndsInTheConfiguredLayout) {
  const BusLayout l = layout_for(GetParam());
  for (std::size_t j = 0; j < l.drives.size(); ++j) {
    const CommissioningPlan plan = build_commissioning_plan(l, j);
    ASSERT_EQ(plan.error, "") << "drive " << j;
    PdoReplay r;
    for (const CommissioningStep& s : plan.steps) r.apply(s);
    EXPECT_TRUE(r.violations.empty()) << "drive " << j << ": " << r.violations.front();
    const DriveConfig& d = l.drives[j];
    EXPECT_EQ(r.result(0x1800), d.tpdo) << "TPDO1 = the position TPDO";
    EXPECT_EQ(r.result(0x1801), d.status_tpdo) << "TPDO2 = the statusword TPDO";
    EXPECT_EQ(r.result(0x1400), d.rpdo) << "RPDO1 = the current RPDO";
    EXPECT_EQ(r.result(0x1401), d.control_rpdo) << "RPDO2 = the controlword RPDO";
    for (int comm : {0x1800, 0x1801, 0x1400, 0x1401}) EXPECT_EQ(r.cob[static_cast<std::uint16_t>(comm)] & kInvalid, 0U);
    // Every other PDO the EDS has is switched off.
    const Eds& eds = builtin_eds(GetParam());
    for (int c : {0x1402, 0x1403, 0x1802, 0x1803}) {
      const auto comm = static_cast<std::uint16_t>(c);
      if (eds.find(comm, 1) == nullptr) continue;
      ASSERT_TRUE(r.cob.count(comm)) << std::hex << comm;
      EXPECT_NE(r.cob[comm] & kInvalid, 0U) << std::hex << comm;
    }
  }
}

TEST_P(CommissioningFamily, OrdersIdentityFirstThenModeSupervisionHeartbeatStatusword) {
  const BusLayout l = layout_for(GetParam());
  const CommissioningPlan plan = build_commissioning_plan(l, 2);
  ASSERT_EQ(plan.error, "");
  const auto at = [&](std::uint16_t index, std::uint8_t sub, StepKind kind) {
    for (std::size_t i = 0; i < plan.steps.size(); ++i)
      if (plan.steps[i].index == index && plan.steps[i].sub == sub && plan.steps[i].kind == kind) return i;
    ADD_FAILURE() << std::hex << index << ":" << int{sub} << " not in the plan";
    return plan.steps.size();
  };
  // Nothing is written before the drive is known to be the configured one.
  EXPECT_EQ(at(object::kDeviceType, 0, StepKind::check), 0U);
  EXPECT_EQ(plan.steps[0].mask, 0xFFFFU);
  EXPECT_EQ(plan.steps[0].value, 402U);
  EXPECT_EQ(at(object::kIdentity, 1, StepKind::check), 1U);
  EXPECT_EQ(at(object::kIdentity, 2, StepKind::check), 2U);
  const std::size_t mode = at(object::kModesOfOperation, 0, StepKind::write);
  EXPECT_EQ(plan.steps[mode].value, 10U);
  EXPECT_EQ(at(object::kModesDisplay, 0, StepKind::poll), mode + 1) << "0x6061 polled right after 0x6060";
  const std::size_t consumer = at(0x1016, 1, StepKind::write);
  EXPECT_EQ(plan.steps[consumer].value, (127U << 16) | 100U) << "pkmd's node id 127, 100 ms";
  EXPECT_EQ(plan.steps[at(0x6007, 0, StepKind::write)].value, 1U) << "fault when the master is lost";
  EXPECT_EQ(plan.steps[at(0x1006, 0, StepKind::write)].value, 500U) << "the 2 kHz cycle in us";
  const std::size_t heartbeat = at(object::kHeartbeatProducer, 0, StepKind::write);
  EXPECT_TRUE(plan.steps[heartbeat].arms_heartbeat);
  EXPECT_GT(heartbeat, consumer);
  EXPECT_EQ(plan.steps.back().kind, StepKind::read_statusword);
  EXPECT_EQ(plan.steps.back().index, object::kStatusword);
  // Writes have the EDS's sizes.
  for (const CommissioningStep& s : plan.steps) {
    const EdsEntry* e = builtin_eds(GetParam()).find(s.index, s.sub);
    ASSERT_NE(e, nullptr) << describe(s);
    EXPECT_EQ(s.size * 8, e->type->bits) << describe(s);
    if (s.kind == StepKind::write) {
      EXPECT_TRUE(writable(e->access)) << describe(s);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(EachShippedFamily, CommissioningFamily,
                         ::testing::Values(BuiltinEds::emulated_a, BuiltinEds::emulated_b),
                         [](const auto& p) { return p.param == BuiltinEds::emulated_a ? "A" : "B"; });

TEST(Commissioning, FamilyBGetsItsRatedCurrentAndLimitsFromTheConfig) {
  const BusLayout l = layout_for(BuiltinEds::emulated_b);
  const CommissioningPlan plan = build_commissioning_plan(l, 0);
  std::map<std::uint16_t, std::uint32_t> written;
  for (const CommissioningStep& s : plan.steps)
    if (s.kind == StepKind::write && s.sub == 0) written[s.index] = s.value;
  EXPECT_EQ(written[object::kMotorRatedCurrent], 2500U) << "2.5 A in mA";
  EXPECT_EQ(written[0x6073], 10000U) << "25 A peak = 10000 per mille of 2.5 A";
  EXPECT_EQ(written[0x6072], 10000U);
}

// 0x60C2 = value x 10^index s with an UNSIGNED8 value: the finest exact one, at every rate.
TEST(Commissioning, TheInterpolationPeriodIsExactAtEveryRateOrLeftWithANote) {
  BusLayout l = layout_for(BuiltinEds::emulated_b);
  const auto interpolation = [&](std::int64_t period_ns) {
    l.cycle_period_ns = period_ns;
    const CommissioningPlan plan = build_commissioning_plan(l, 0);
    EXPECT_EQ(plan.error, "");
    std::map<std::uint8_t, std::uint32_t> v;
    for (const CommissioningStep& s : plan.steps)
      if (s.index == 0x60C2) v[s.sub] = s.value;
    if (v.empty()) return std::pair<double, std::size_t>{0.0, plan.notes.size()};
    return std::pair<double, std::size_t>{v[1] * std::pow(10.0, static_cast<std::int8_t>(v[2])), plan.notes.size()};
  };
  for (const std::int64_t ns : {500'000LL, 250'000LL, 125'000LL, 1'000'000LL, 4'000'000LL, 200'000'000LL}) {
    const auto [seconds, notes] = interpolation(ns);
    EXPECT_NEAR(seconds, static_cast<double>(ns) * 1e-9, 1e-15) << ns << " ns";
  }
  // 3 kHz: 333,333 ns is no UNSIGNED8 x 10^-6..-3 s: not written, and said.
  const auto [seconds, notes] = interpolation(333'333);
  EXPECT_EQ(seconds, 0.0);
  EXPECT_GE(notes, 1U);
}

// CiA 301 lets 0x1019 change only while 0x1006 is 0: the SYNC counter comes first.
TEST(Commissioning, TheSyncCounterIsWrittenBeforeTheCyclePeriod) {
  for (std::uint8_t overflow : {std::uint8_t{0}, std::uint8_t{10}}) {
    BusLayout l = layout_for(BuiltinEds::emulated_b);
    for (BusConfig& b : l.buses) b.sync_counter_overflow = overflow;
    const CommissioningPlan plan = build_commissioning_plan(l, 3);
    std::size_t counter = plan.steps.size(), cycle = plan.steps.size();
    for (std::size_t i = 0; i < plan.steps.size(); ++i) {
      if (plan.steps[i].index == 0x1019) counter = i;
      if (plan.steps[i].index == 0x1006) cycle = i;
    }
    ASSERT_LT(cycle, plan.steps.size());
    EXPECT_LT(counter, cycle) << int{overflow};
    EXPECT_EQ(plan.steps[counter].value, overflow);
  }
}

// Objects start-up derives must have their profile's type: a COB-ID of 16 bits would lose
// bit 31 (the PDO stays valid while remapped), a 0x1016 entry of 16 bits the node id.
TEST(Commissioning, ADerivedObjectOfAnotherTypeThanTheProfilesIsRefused) {
  for (const auto& [index, sub] : {std::pair<std::uint16_t, std::uint8_t>{0x1800, 1}, {0x1016, 1}, {0x1A00, 1}}) {
    Eds eds = builtin_eds(BuiltinEds::emulated_a);
    EdsEntry& e = eds.entries.at({index, sub});
    e.type = eds_data_type(0x0006);  // UNSIGNED16
    BusLayout l = layout_for(BuiltinEds::emulated_a);
    l.commissioning[0].eds_data = std::make_shared<const Eds>(eds);
    const std::string why = build_commissioning_plan(l, 0).error;
    EXPECT_NE(why.find("is a UNSIGNED16 in the EDS"), std::string::npos) << why;
    EXPECT_NE(why.find("define it as 32 bits"), std::string::npos) << why;
  }
}

// A PDO object the drive does not let pkmd write fails the plan at load, not start-up.
TEST(Commissioning, AReadOnlyPdoObjectIsRefusedAtLoad) {
  for (const auto& [index, sub] : {std::pair<std::uint16_t, std::uint8_t>{0x1800, 1}, {0x1A01, 0}, {0x1401, 2}}) {
    Eds eds = builtin_eds(BuiltinEds::emulated_a);
    eds.entries.at({index, sub}).access = EdsAccess::ro;
    BusLayout l = layout_for(BuiltinEds::emulated_a);
    l.commissioning[2].eds_data = std::make_shared<const Eds>(eds);
    const std::string why = build_commissioning_plan(l, 2).error;
    EXPECT_NE(why.find("cannot be written"), std::string::npos) << std::hex << index << ": " << why;
  }
}

// In mA the rated current is the drive's (a motor parameter): compared, never overwritten;
// limits in per mille need it.
TEST(Commissioning, AMilliampDriveWithLimitsHasItsRatedCurrentCheckedNotWritten) {
  Eds eds = builtin_eds(BuiltinEds::emulated_a);
  EdsEntry limit = eds.entries.at({0x2010, 0});
  limit.index = 0x6073;
  limit.access = EdsAccess::rw;
  limit.high_limit.reset();
  eds.entries[{0x6073, 0}] = limit;
  eds.entries.at({object::kMotorRatedCurrent, 0}).access = EdsAccess::rw;
  BusLayout l = layout_for(BuiltinEds::emulated_a);
  l.commissioning[0].eds_data = std::make_shared<const Eds>(eds);
  CommissioningPlan plan = build_commissioning_plan(l, 0);
  ASSERT_EQ(plan.error, "");
  bool checked = false;
  for (const CommissioningStep& s : plan.steps) {
    if (s.index != object::kMotorRatedCurrent) continue;
    EXPECT_EQ(s.kind, StepKind::check) << describe(s);
    EXPECT_EQ(s.value, 10000U);
    checked = true;
  }
  EXPECT_TRUE(checked);
  eds.entries.erase({object::kMotorRatedCurrent, 0});
  l.commissioning[0].eds_data = std::make_shared<const Eds>(eds);
  plan = build_commissioning_plan(l, 0);
  EXPECT_NE(plan.error.find("no 0x6075"), std::string::npos) << plan.error;
}

TEST(Commissioning, FamilyAChecksNothingOfARatedCurrentItDoesNotUse) {
  const BusLayout l = layout_for(BuiltinEds::emulated_a);
  for (const CommissioningStep& s : build_commissioning_plan(l, 0).steps)
    EXPECT_NE(s.index, object::kMotorRatedCurrent) << "mA needs no rated current: " << describe(s);
}

TEST(Commissioning, APeakCurrentAboveTheLimitObjectsRangeIsRefusedNamingIt) {
  BusLayout l = layout_for(BuiltinEds::emulated_b);
  l.drives[1].peak_current = 80.0;  // 32000 per mille of 2.5 A: above 0x6073's HighLimit 30000
  const CommissioningPlan plan = build_commissioning_plan(l, 1);
  EXPECT_NE(plan.error.find("0x6073"), std::string::npos) << plan.error;
  EXPECT_NE(plan.error.find("32000 per mille"), std::string::npos) << plan.error;
}

TEST(Commissioning, AConfigWriteOfADerivedObjectIsRefusedNamingWhereItComesFrom) {
  BusLayout l = layout_for(BuiltinEds::emulated_a);
  l.commissioning[0].writes.push_back({object::kHeartbeatProducer, 0, 50});
  const CommissioningPlan plan = build_commissioning_plan(l, 0);
  EXPECT_NE(plan.error.find("can.drives[0].commissioning[0] writes 0x1017:00"), std::string::npos) << plan.error;
  EXPECT_NE(plan.error.find("heartbeat_period_ms"), std::string::npos) << plan.error;
  l.commissioning[0].writes = {{0x1A00, 8, 0}};  // an entry the layout does not use
  EXPECT_NE(build_commissioning_plan(l, 0).error.find("PDO object"), std::string::npos);
}

TEST(Commissioning, ConfigWritesComeLastBeforeTheStatuswordAndNeverOverrideDerivedOrOwnedOnes) {
  BusLayout l = layout_for(BuiltinEds::emulated_b);
  const auto refused = [&](ObjectWrite w, const char* says) {
    l.commissioning[4].writes = {w};
    const std::string why = build_commissioning_plan(l, 4).error;
    EXPECT_NE(why.find(says), std::string::npos) << std::hex << w.index << ":" << int{w.sub} << ": " << why;
  };
  refused({0x6072, 0, 12000}, "machine.drives.current_limit");  // derived from the peak current
  refused({0x1019, 0, 0}, "sync_counter_overflow");             // derived from the bus
  refused({0x6060, 0, 10}, "CiA 402");                          // derived: the mode
  refused({object::kTargetTorque, 0, 0}, "the controller's to command");
  refused({object::kControlword, 0, 0x0F}, "the CiA 402 state machine's");
  refused({0x1016, 2, 0x7F0064}, "consumer heartbeat is derived");
  refused({0x1010, 1, 0x65766173}, "power-on ones");
  refused({0x1A05, 0, 0}, "PDO object");
  l.commissioning[4].writes = {{0x2010, 0, 1500}};  // a manufacturer's tuning object
  const CommissioningPlan plan = build_commissioning_plan(l, 4);
  ASSERT_EQ(plan.error, "");
  const CommissioningStep& w = plan.steps[plan.steps.size() - 2];
  EXPECT_EQ(w.index, 0x2010);
  EXPECT_EQ(w.value, 1500U);
  EXPECT_EQ(w.kind, StepKind::write);
  EXPECT_EQ(w.source, "can.drives[4].commissioning[0]");
  EXPECT_EQ(plan.steps.back().kind, StepKind::read_statusword);
}

TEST(Commissioning, ADriveWithoutAConsumerHeartbeatIsRefusedUnlessTheConfigSaysSo) {
  Eds eds = builtin_eds(BuiltinEds::emulated_a);
  eds.entries.erase({0x1016, 1});
  BusLayout l = layout_for(BuiltinEds::emulated_a);
  l.commissioning[0].eds_data = std::make_shared<const Eds>(eds);
  EXPECT_NE(build_commissioning_plan(l, 0).error.find("0x1016"), std::string::npos);
  l.drives[0].master_heartbeat_timeout_ms = 0;
  EXPECT_EQ(build_commissioning_plan(l, 0).error, "");
}

TEST(Commissioning, AnEdsWithoutPdoObjectsLeavesTheLayoutToTheDriveAndSaysSo) {
  Eds eds = builtin_eds(BuiltinEds::emulated_a);
  for (auto it = eds.entries.begin(); it != eds.entries.end();) {
    const std::uint16_t i = it->first.first;
    it = i >= 0x1400 && i < 0x1C00 ? eds.entries.erase(it) : std::next(it);
  }
  BusLayout l = layout_for(BuiltinEds::emulated_a);
  l.commissioning[0].eds_data = std::make_shared<const Eds>(eds);
  const CommissioningPlan plan = build_commissioning_plan(l, 0);
  EXPECT_EQ(plan.error, "");
  for (const CommissioningStep& s : plan.steps) EXPECT_FALSE(s.index >= 0x1400 && s.index < 0x1C00) << describe(s);
  ASSERT_EQ(plan.notes.size(), 4U);
  EXPECT_NE(plan.notes[0].find("must be the configured one"), std::string::npos);
}

TEST(Commissioning, DescribeNamesKindObjectValueAndSource) {
  const BusLayout l = layout_for(BuiltinEds::emulated_a);
  const CommissioningPlan plan = build_commissioning_plan(l, 0);
  EXPECT_EQ(describe(plan.steps[0]),
            "check 0x1000:00 & 0x0000FFFF == 0x00000192  device type (profile in the low word)  [CiA 402]");
  EXPECT_EQ(describe(plan.steps[3]),
            "write 0x1800:01 = 0x80000181  COB-ID (not valid while mapping)  [can.drives[0].tpdo]");
}

// Every value start-up writes, derived or configured, is judged against its EDS entry at load
// (a rated current of 100.5 A passed --check, then pkmd exited 69 at "step 35/45 write
// 0x6075:00 = 0x000F4240: SDO abort 0x06090031"): refused naming the config key the value came
// from and the EDS line.
TEST(Commissioning, EveryValueWrittenIsWithinItsEdsEntrysLimits) {
  const auto refusal = [](BusLayout l, std::size_t j) {
    const CommissioningPlan plan = build_commissioning_plan(l, j);
    return std::pair{plan.error, plan.error_key};
  };
  BusLayout l = layout_for(BuiltinEds::emulated_b);
  ASSERT_EQ(refusal(l, 1).first, "");
  for (const double amps : {100.5, 1000.0}) {
    l.drives[1].rated_current = amps;
    l.drives[1].peak_current = amps;  // keeps 0x6073/0x6072 in range: the rated current alone
    const auto [why, key] = refusal(l, 1);
    EXPECT_EQ(key, "can.drives[1].rated_current") << why;
    EXPECT_NE(why.find("0x6075:00 Motor rated current [mA] = " + std::to_string(std::lround(amps * 1000))),
              std::string::npos)
        << why;
    EXPECT_NE(why.find("above its HighLimit 100000"), std::string::npos) << why;
    EXPECT_NE(why.find("line 893"), std::string::npos) << why;  // [6075] of pkmd-emulated-drive-b.eds
  }
  l.drives[1].rated_current = l.drives[1].peak_current = 0.05;
  EXPECT_NE(refusal(l, 1).first.find("below its LowLimit 100"), std::string::npos) << refusal(l, 1).first;

  // Derived values of an EDS that limits them: the heartbeat, the cycle, a signed index.
  const auto with_limit = [](std::uint16_t index, std::uint8_t sub, std::int64_t low, std::int64_t high) {
    Eds eds = builtin_eds(BuiltinEds::emulated_b);
    EdsEntry& e = eds.entries.at({index, sub});
    e.low_limit = EdsValue{EdsValue::Kind::integer, low, 0, ""};
    e.high_limit = EdsValue{EdsValue::Kind::integer, high, 0, ""};
    BusLayout b = layout_for(BuiltinEds::emulated_b);
    b.commissioning[0].eds_data = std::make_shared<const Eds>(eds);
    return b;
  };
  BusLayout h = with_limit(object::kHeartbeatProducer, 0, 1, 1000);
  h.drives[0].heartbeat_period_ms = 2000;
  auto [why, key] = refusal(h, 0);
  EXPECT_EQ(key, "can.drives[0].heartbeat_period_ms") << why;
  EXPECT_NE(why.find("0x1017:00"), std::string::npos) << why;
  EXPECT_NE(why.find("= 2000, above its HighLimit 1000"), std::string::npos) << why;
  h.drives[0].heartbeat_period_ms = 1000;
  EXPECT_EQ(refusal(h, 0).first, "");
  std::tie(why, key) = refusal(with_limit(0x1006, 0, 0, 400), 0);  // 500 us at 2 kHz
  EXPECT_EQ(key, "controller.rate") << why;
  EXPECT_NE(why.find("= 500, above its HighLimit 400"), std::string::npos) << why;
  // INTEGER8 read as the drive reads it: 500 us is 50 x 10^-5, index -5.
  EXPECT_EQ(refusal(with_limit(0x60C2, 2, -6, 0), 0).first, "");
  std::tie(why, key) = refusal(with_limit(0x60C2, 2, -4, 0), 0);
  EXPECT_NE(why.find("= -5, below its LowLimit -4"), std::string::npos) << why;
}

// An identity that contradicts the drive's EDS (product_code 0x402 with family B's 0x403)
// passed --check, and on the loopback start-up then failed "check 0x1018:02 == 0x00000402 ...
// read 0x00000403": the emulated drive is its EDS, so that is refused at load, naming both. On
// a real bus a drive may differ from its EDS's default (one EDS for several products): a
// warning in the plan's notes, and start-up checks the drive itself.
TEST(Commissioning, AnIdentityThatContradictsTheEdsIsRefusedOnLoopbackAndAWarningOnARealBus) {
  for (const bool vendor : {false, true}) {
    SCOPED_TRACE(vendor ? "vendor_id" : "product_code");
    BusLayout l = layout_for(BuiltinEds::emulated_b);
    (vendor ? l.drives[2].identity.vendor_id : l.drives[2].identity.product_code) = 0x402;
    CommissioningPlan plan = build_commissioning_plan(l, 2);
    const std::string key = std::string("can.drives[2].identity.") + (vendor ? "vendor_id" : "product_code");
    EXPECT_EQ(plan.error_key, key) << plan.error;
    EXPECT_NE(plan.error.find(std::string("0x1018:0") + (vendor ? "1" : "2")), std::string::npos) << plan.error;
    EXPECT_NE(plan.error.find("== 0x00000402, but the EDS's DefaultValue is 0x0000"), std::string::npos) << plan.error;
    EXPECT_NE(plan.error.find(vendor ? "0x0000504B" : "0x00000403"), std::string::npos) << plan.error;
    EXPECT_NE(plan.error.find("pkmd-emulated-drive-b.eds"), std::string::npos) << plan.error;
    // Not checked: nothing to contradict.
    l.drives[2].identity.check = false;
    EXPECT_EQ(build_commissioning_plan(l, 2).error, "");
    // On a real bus: a warning.
    l.drives[2].identity.check = true;
    l.buses[l.drives[2].bus].spec = "socketcan:can1";
    plan = build_commissioning_plan(l, 2);
    EXPECT_EQ(plan.error, "");
    bool warned = false;
    for (const std::string& n : plan.notes)
      warned = warned || (n.rfind("warning: " + key + ": start-up checks 0x1018:0", 0) == 0 &&
                          n.find("start-up checks the drive itself") != std::string::npos);
    EXPECT_TRUE(warned) << ::testing::PrintToString(plan.notes);
  }
  // A read-only rated current (family A) checked against the configured one: the same rule.
  BusLayout a = layout_for(BuiltinEds::emulated_a);
  Eds eds = builtin_eds(BuiltinEds::emulated_a);
  EdsEntry limit = eds.entries.at({0x2010, 0});
  limit.index = 0x6073;
  limit.access = EdsAccess::rw;
  limit.high_limit.reset();
  eds.entries[{0x6073, 0}] = limit;
  a.commissioning[0].eds_data = std::make_shared<const Eds>(eds);
  a.drives[0].rated_current = 8.0;  // the EDS's 0x6075 says 10000 mA
  const CommissioningPlan plan = build_commissioning_plan(a, 0);
  EXPECT_EQ(plan.error_key, "can.drives[0].rated_current") << plan.error;
  EXPECT_NE(plan.error.find("== 0x00001F40, but the EDS's DefaultValue is 0x00002710"), std::string::npos)
      << plan.error;
}

}  // namespace
}  // namespace pkmd::canopen
