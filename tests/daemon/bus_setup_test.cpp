// SPDX-License-Identifier: Apache-2.0
// The daemon's one bus-setup file: the names its messages give drives and links, the bus
// budget at start-up, and the bus it opens (CANopen on loopback buses with the in-process
// plant for the default config). Expectations from config/palida.yaml's documented default
// layout (drive j is node j+1 on bus j/2), not from the code's output.
#include "pkmd/daemon/bus_setup.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "pkmd/sim/lockstep.hpp"

using namespace pkmd;

namespace {

SystemConfig palida() { return load_system_config(PKMD_SOURCE_DIR "/config/palida.yaml"); }

}  // namespace

TEST(BusSetup, NamesEachDriveByItsNodeAndBusAndEachLinkByItsName) {
  const daemon::BusNames n = daemon::describe_buses(palida());
  EXPECT_EQ(n.drives, (std::vector<std::string>{"node 1 on can0", "node 2 on can0", "node 3 on can1", "node 4 on can1",
                                                "node 5 on can2", "node 6 on can2"}));
  EXPECT_EQ(n.links, (std::vector<std::string>{"can0", "can1", "can2"}));
}

// The log's words for the bus (docs/faults.md and the process tests read these lines).
TEST(BusSetup, SaysWhatTheLinksAndTheDrivesStartUpDo) {
  const daemon::BusNames n = daemon::describe_buses(palida());
  EXPECT_EQ(n.up, "drives up over CANopen (NMT operational)");
  EXPECT_EQ(n.startup, "CANopen start-up of the drives");
  EXPECT_EQ(n.link_state(core::LinkState::ok), "CAN controller error-active again");
  const std::string high =
      " (error counters high: frames are being lost or repeated; motion goes on, missing TPDOs are supervised)";
  EXPECT_EQ(n.link_state(core::LinkState::warning), "CAN controller error-warning" + high);
  EXPECT_EQ(n.link_state(core::LinkState::degraded), "CAN controller error-passive" + high);
  EXPECT_EQ(n.link_state(core::LinkState::down), "CAN controller bus-off" + high);
  EXPECT_EQ(n.link_state(static_cast<core::LinkState>(9)), "CAN controller error-passive" + high)
      << "a state outside the enum: as the daemon always said, error-passive";
}

// The default fills 68 % of each bus at 2 kHz (palida.yaml): at twice the rate it is 136 %,
// over the 70 % limit.
TEST(BusSetup, TheBudgetCheckRefusesABusFilledPastItsLimit) {
  SystemConfig cfg = palida();
  EXPECT_EQ(daemon::check_bus_budget(cfg), "");
  cfg.base.control.rate_hz *= 2;
  const std::string err = daemon::check_bus_budget(cfg);
  EXPECT_EQ(err.rfind("CAN bus budget exceeded:\n", 0), 0u) << err;
}

TEST(BusSetup, LoopbackBusesComeWithTheInProcessPlantInLockstep) {
  const SystemConfig cfg = palida();
  daemon::OpenedBus b = daemon::open_bus(cfg);
  ASSERT_EQ(b.error, "");
  ASSERT_TRUE(b.owner);
  ASSERT_TRUE(b.drive_bus);
  EXPECT_TRUE(b.lockstep);
  // The lockstep timeline every in-process plant runs on (pkm-plant --clock lockstep too),
  // in order within the shortest period the daemon runs (500 us).
  EXPECT_EQ(b.timeline.drives_answer_ns, sim::kLockstepDrivesAnswerNs);
  EXPECT_EQ(b.timeline.collect_ns, sim::kLockstepCollectNs);
  EXPECT_EQ(b.timeline.finish_ns, sim::kLockstepFinishNs);
  EXPECT_EQ(b.timeline.drives_apply_ns, sim::kLockstepDrivesApplyNs);
  EXPECT_LT(0, b.timeline.drives_answer_ns);
  EXPECT_LT(b.timeline.drives_answer_ns, b.timeline.collect_ns);
  EXPECT_LT(b.timeline.collect_ns, b.timeline.finish_ns);
  EXPECT_LT(b.timeline.finish_ns, b.timeline.drives_apply_ns);
  EXPECT_LT(b.timeline.drives_apply_ns, 500'000);
  EXPECT_EQ(b.info, "buses: 3 loopback buses with the in-process plant (lockstep on SYNC)");
  EXPECT_EQ(b.drive_bus->drive_count(), 6u);
  EXPECT_EQ(b.drive_bus->link_count(), 3u);
  EXPECT_EQ(b.drive_bus->phase(), core::BusPhase::idle) << "not started yet";
  EXPECT_EQ(b.owner->plant_report(), "in-process plant: 0 periods simulated, 0 plant faults");
  EXPECT_EQ(b.owner->transports().size(), 3u + 6u);
  b.owner->start(0);
  EXPECT_EQ(b.drive_bus->phase(), core::BusPhase::starting);
  EXPECT_EQ(b.owner->startup_error(0), "");
}

TEST(BusSetup, RefusesBusesThatMixLoopbackAndSocketcan) {
  SystemConfig cfg = palida();
  cfg.can.buses[1].spec = "socketcan:vcan0";
  const daemon::OpenedBus b = daemon::open_bus(cfg);
  EXPECT_EQ(b.error, "buses mix loopback and socketcan: the in-process plant needs all buses on loopback");
  EXPECT_FALSE(b.owner);
  EXPECT_FALSE(b.drive_bus);
}

TEST(BusSetup, NamesTheBusWhoseSpecIsInvalid) {
  SystemConfig cfg = palida();
  cfg.can.buses[2].spec = "carrier-pigeon:can2";
  const daemon::OpenedBus b = daemon::open_bus(cfg);
  EXPECT_EQ(b.error.rfind("bus 'can2': ", 0), 0u) << b.error;
  EXPECT_FALSE(b.drive_bus);
}
