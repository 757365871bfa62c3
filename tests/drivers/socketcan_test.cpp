// SPDX-License-Identifier: Apache-2.0
#include "pkmd/drivers/socketcan.hpp"

#include <errno.h>
#include <gtest/gtest.h>
#include <linux/can.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdlib>
#include <thread>
#include <vector>

#include "pkmd/canopen/master.hpp"
#include "pkmd/sim/emulated_drive.hpp"

namespace pkmd::drivers {
namespace {

// Whether this kernel has SocketCAN raw sockets at all.
bool kernel_has_can() {
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) return false;
  ::close(fd);
  return true;
}

TEST(SocketCan, ErrnoMessagesNameCallErrnoAndText) {
  EXPECT_EQ(errno_message("socket(PF_CAN, SOCK_RAW, CAN_RAW)", EAFNOSUPPORT),
            "socket(PF_CAN, SOCK_RAW, CAN_RAW): Address family not supported by protocol (EAFNOSUPPORT)");
  EXPECT_EQ(errno_message("bind(vcan0)", ENODEV), "bind(vcan0): No such device (ENODEV)");
}

TEST(SocketCan, NoKernelCanGivesAClearError) {
  if (kernel_has_can()) GTEST_SKIP() << "this kernel has SocketCAN; the error path is not reachable here";
  const SocketCanTransport::Opened o = SocketCanTransport::open("vcan0");
  EXPECT_EQ(o.transport, nullptr);
  EXPECT_EQ(o.error.kind, SocketCanErrorKind::no_kernel_support);
  EXPECT_EQ(o.error.err, EAFNOSUPPORT);
  EXPECT_NE(o.error.message.find("socket(PF_CAN, SOCK_RAW, CAN_RAW): Address family not supported by protocol "
                                 "(EAFNOSUPPORT): kernel has no SocketCAN (CONFIG_CAN); use the loopback bus"),
            std::string::npos)
      << o.error.message;
}

TEST(SocketCan, BadInterfaceNamesAreRefusedBeforeAnySystemCall) {
  SocketCanTransport::Opened o = SocketCanTransport::open("");
  EXPECT_EQ(o.error.kind, SocketCanErrorKind::bad_name);
  o = SocketCanTransport::open("a_name_much_too_long_for_ifnamsiz");
  EXPECT_EQ(o.error.kind, SocketCanErrorKind::bad_name);
  EXPECT_NE(o.error.message.find("1 to 15 characters"), std::string::npos);
}

TEST(SocketCan, MissingInterfaceWhereTheKernelHasCan) {
  if (!kernel_has_can()) GTEST_SKIP() << "no SocketCAN in this kernel (checked by NoKernelCanGivesAClearError)";
  const SocketCanTransport::Opened o = SocketCanTransport::open("nosuchcan7");
  EXPECT_EQ(o.transport, nullptr);
  EXPECT_EQ(o.error.kind, SocketCanErrorKind::no_interface);
  EXPECT_NE(o.error.message.find("ip link add dev nosuchcan7 type vcan"), std::string::npos) << o.error.message;
}

}  // namespace
}  // namespace pkmd::drivers

// --- On a kernel with vcan (the qemu test): real sockets. Skipped here. ---------------------

namespace pkmd::drivers {
namespace {

std::string vcan_name() {
  const char* e = std::getenv("PKMD_TEST_VCAN");
  return e != nullptr && *e != '\0' ? e : "vcan0";
}

// Frames go through the kernel's softirq: poll a little instead of expecting them at once.
bool receive_within(Transport& t, Frame& f, int ms) {
  for (int i = 0; i < ms * 10; ++i) {
    if (t.receive(f) == IoResult::ok) return true;
    std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  return false;
}

TEST(SocketCanVcan, FramesTimestampsFiltersNoSelfDelivery) {
  SocketCanTransport::Opened a = SocketCanTransport::open(vcan_name());
  if (!a.transport) GTEST_SKIP() << a.error.message;
  const CanFilter only_181[] = {{0x181, 0x7FF}};
  SocketCanOptions o;
  o.filters = only_181;
  SocketCanTransport::Opened b = SocketCanTransport::open(vcan_name(), o);
  ASSERT_TRUE(b.transport) << b.error.message;
  ASSERT_EQ(a.transport->send(drivers::make_frame(0x182, {9})), IoResult::ok);  // filtered out at b
  ASSERT_EQ(a.transport->send(drivers::make_frame(0x181, {1, 2, 3, 4})), IoResult::ok);
  Frame f;
  ASSERT_TRUE(receive_within(*b.transport, f, 100));
  EXPECT_EQ(f.id, 0x181U);
  EXPECT_EQ(f.len, 4);
  EXPECT_EQ(f.data[3], 4);
  EXPECT_GT(f.timestamp_ns, 0);  // SO_TIMESTAMPNS
  EXPECT_FALSE(receive_within(*b.transport, f, 5));
  EXPECT_FALSE(receive_within(*a.transport, f, 5));  // never its own frames
  EXPECT_EQ(b.transport->counters().rx_frames, 1U);
}

TEST(SocketCanVcan, MasterBringsTwoDrivesToOperationEnabled) {
  SocketCanTransport::Opened probe = SocketCanTransport::open(vcan_name());
  if (!probe.transport) GTEST_SKIP() << probe.error.message;
  probe.transport.reset();
  canopen::BusLayout l = canopen::default_bus_layout();
  l.buses.resize(1);
  l.buses[0].spec = "socketcan:" + vcan_name();
  l.drives.resize(2);
  const auto mf = canopen::master_receive_filters(l, 0);
  SocketCanOptions mo;
  mo.filters = mf;
  SocketCanTransport::Opened m = SocketCanTransport::open(vcan_name(), mo);
  ASSERT_TRUE(m.transport) << m.error.message;
  std::vector<std::unique_ptr<SocketCanTransport>> ports;
  struct Hw final : sim::DriveHardware {
    std::int32_t pos = 0;
    double amps = 0.0;
    std::int32_t position_counts() override { return pos; }
    void apply_current(double a, bool) override { amps = a; }
  };
  std::array<Hw, 2> hw;
  std::vector<std::unique_ptr<sim::EmulatedDrive>> drives;
  for (std::size_t j = 0; j < 2; ++j) {
    SocketCanTransport::Opened p = SocketCanTransport::open(vcan_name());
    ASSERT_TRUE(p.transport) << p.error.message;
    ports.push_back(std::move(p.transport));
    sim::EmulatedDriveConfig c;
    c.can = l.drives[j];
    c.sync_timeout_periods = 0;  // wall-clock jitter under emulation must not trip the watchdog
    drives.push_back(std::make_unique<sim::EmulatedDrive>(c, hw[j], *ports.back()));
  }
  Transport* t[] = {m.transport.get()};
  canopen::Master master(l, t, canopen::MasterOptions{500'000'000, {{500'000'000}}, 20});
  std::int64_t now = 0;
  for (auto& d : drives) d->power_on(now);
  auto cycle = [&] {
    master.begin_cycle(now);
    std::this_thread::sleep_for(std::chrono::microseconds(200));
    for (auto& d : drives) d->step(now);
    std::this_thread::sleep_for(std::chrono::microseconds(200));
    master.poll(now);
    master.end_cycle(now);
    now += 500'000;
  };
  master.start(now);
  for (int k = 0; k < 2000 && master.phase() == canopen::MasterPhase::starting; ++k) cycle();
  ASSERT_EQ(master.phase(), canopen::MasterPhase::operational)
      << master.describe_startup_error(0) << master.describe_startup_error(1);
  master.set_target(canopen::Cia402Target::operation_enabled, now);
  for (int k = 0; k < 2000 && !master.all_reached(); ++k) cycle();
  ASSERT_TRUE(master.all_reached());
  hw[1].pos = 4242;
  master.set_current(1, 1.5);
  for (int k = 0; k < 20; ++k) cycle();
  EXPECT_EQ(master.position(1), 4242);
  EXPECT_NEAR(hw[1].amps, 1.5, 1e-9);
  EXPECT_FALSE(master.any_faulted());
}

}  // namespace
}  // namespace pkmd::drivers
