// SPDX-License-Identifier: Apache-2.0
#include "pkmd/drivers/loopback.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>
#include <vector>

namespace pkmd::drivers {
namespace {

using drivers::make_frame;

std::vector<std::uint32_t> drain(Transport& t) {
  std::vector<std::uint32_t> ids;
  Frame f;
  while (t.receive(f) == IoResult::ok) ids.push_back(f.err() ? 0xEEEEEEEE : f.id);
  return ids;
}

TEST(Loopback, FanOutInOrderNeverToTheSender) {
  LoopbackBus bus("b");
  auto a = bus.open(), b = bus.open(), c = bus.open();
  ASSERT_TRUE(a && b && c);
  EXPECT_EQ(bus.open_endpoints(), 3U);
  ASSERT_EQ(a->send(make_frame(0x101, {})), IoResult::ok);
  ASSERT_EQ(b->send(make_frame(0x102, {})), IoResult::ok);
  ASSERT_EQ(a->send(make_frame(0x103, {})), IoResult::ok);
  ASSERT_EQ(c->send(make_frame(0x104, {})), IoResult::ok);
  // Each receiver sees every other sender's frames, merged in send order.
  EXPECT_EQ(drain(*a), (std::vector<std::uint32_t>{0x102, 0x104}));
  EXPECT_EQ(drain(*b), (std::vector<std::uint32_t>{0x101, 0x103, 0x104}));
  EXPECT_EQ(drain(*c), (std::vector<std::uint32_t>{0x101, 0x102, 0x103}));
  EXPECT_EQ(a->counters().tx_frames, 2U);
  EXPECT_EQ(b->counters().rx_frames, 3U);
}

TEST(Loopback, PayloadAndTimestampArrive) {
  LoopbackBus bus;
  auto a = bus.open(), b = bus.open();
  ASSERT_EQ(a->send(make_frame(0x181, {1, 2, 3, 4})), IoResult::ok);
  Frame f;
  ASSERT_EQ(b->receive(f), IoResult::ok);
  EXPECT_EQ(f.len, 4);
  EXPECT_EQ(f.data[3], 4);
  EXPECT_GT(f.timestamp_ns, 0);
  EXPECT_EQ(b->receive(f), IoResult::would_block);
}

TEST(Loopback, FiltersLikeSocketCan) {
  LoopbackBus bus;
  auto tx = bus.open(), rx = bus.open();
  const CanFilter filters[] = {{0x180, 0x780}, {0x701, 0x7FF}};  // every TPDO1, one heartbeat
  ASSERT_EQ(rx->set_filters(filters), IoResult::ok);
  for (std::uint32_t id : {0x181U, 0x1FFU, 0x201U, 0x701U, 0x702U, 0x080U}) tx->send(make_frame(id, {}));
  EXPECT_EQ(drain(*rx), (std::vector<std::uint32_t>{0x181, 0x1FF, 0x701}));
  ASSERT_EQ(rx->set_filters({}), IoResult::ok);  // empty: all
  tx->send(make_frame(0x080, {}));
  EXPECT_EQ(drain(*rx), (std::vector<std::uint32_t>{0x080}));
  std::vector<CanFilter> too_many(kMaxFilters + 1);
  EXPECT_EQ(rx->set_filters(too_many), IoResult::invalid_frame);
}

TEST(Loopback, OverflowIsCountedAsADropAtTheReceiver) {
  LoopbackOptions o;
  o.queue_capacity = 8;
  LoopbackBus bus("small", o);
  auto tx = bus.open(), rx = bus.open(), other = bus.open();
  for (int i = 0; i < 20; ++i) ASSERT_EQ(tx->send(make_frame(0x100 + static_cast<std::uint32_t>(i), {})), IoResult::ok);
  EXPECT_EQ(rx->counters().rx_dropped, 12U);
  const auto got = drain(*rx);
  ASSERT_EQ(got.size(), 8U);  // the oldest eight: the queue keeps what it had
  EXPECT_EQ(got.front(), 0x100U);
  EXPECT_EQ(got.back(), 0x107U);
  EXPECT_EQ(other->counters().rx_dropped, 12U);  // every receiver has its own queue
  EXPECT_EQ(tx->counters().tx_frames, 20U);
}

// A capacity that is not a power of two is rounded up (the ring masks its indices): 5 holds 8.
TEST(Loopback, QueueCapacityIsRoundedUpToAPowerOfTwo) {
  LoopbackOptions o;
  o.queue_capacity = 5;
  LoopbackBus bus("odd", o);
  auto tx = bus.open(), rx = bus.open();
  for (int i = 0; i < 10; ++i) ASSERT_EQ(tx->send(make_frame(0x100 + static_cast<std::uint32_t>(i), {})), IoResult::ok);
  EXPECT_EQ(rx->counters().rx_dropped, 2U);
  EXPECT_EQ(drain(*rx).size(), 8U);
}

TEST(Loopback, InvalidFramesAreRefused) {
  LoopbackBus bus;
  auto a = bus.open(), b = bus.open();
  Frame fd = make_frame(0x181, {});
  fd.flags = drivers::frame_flags::kFd;
  fd.len = 12;
  EXPECT_EQ(a->send(fd), IoResult::invalid_frame);  // a classical bus
  Frame long_frame = make_frame(0x181, {});
  long_frame.len = 9;
  EXPECT_EQ(a->send(long_frame), IoResult::invalid_frame);
  Frame err = make_bus_off_frame();
  EXPECT_EQ(a->send(err), IoResult::invalid_frame);  // only the bus itself reports errors
  EXPECT_EQ(a->counters().tx_errors, 3U);
  EXPECT_TRUE(drain(*b).empty());
  LoopbackOptions o;
  o.fd = true;
  LoopbackBus fdbus("fd", o);
  auto x = fdbus.open(), y = fdbus.open();
  EXPECT_EQ(x->send(fd), IoResult::ok);
  EXPECT_EQ(drain(*y), (std::vector<std::uint32_t>{0x181}));
}

TEST(Loopback, BusOffInjection) {
  LoopbackBus bus;
  auto a = bus.open(), b = bus.open();
  bus.set_bus_off(true);
  EXPECT_EQ(a->send(make_frame(0x181, {})), IoResult::bus_off);
  Frame f;
  ASSERT_EQ(b->receive(f), IoResult::ok);
  EXPECT_TRUE(f.err());
  EXPECT_EQ(b->bus_status().state, ControllerState::bus_off);
  EXPECT_EQ(b->counters().error_frames, 1U);
  bus.set_bus_off(false);
  ASSERT_EQ(b->receive(f), IoResult::ok);
  EXPECT_EQ(b->bus_status().state, ControllerState::error_active);
  EXPECT_EQ(b->bus_status().restarts, 1U);
  ASSERT_EQ(a->receive(f), IoResult::ok);  // a saw both too
  ASSERT_EQ(a->receive(f), IoResult::ok);
  EXPECT_EQ(a->bus_status().bus_off, 1U);
  EXPECT_EQ(a->send(make_frame(0x181, {})), IoResult::ok);
  bus.inject_error_frame(make_controller_state_frame(ControllerState::error_passive, 130, 0));
  ASSERT_EQ(b->receive(f), IoResult::ok);  // the data frame first: order is kept
  EXPECT_FALSE(f.err());
  ASSERT_EQ(b->receive(f), IoResult::ok);
  EXPECT_EQ(b->bus_status().state, ControllerState::error_passive);
}

TEST(Loopback, EndpointsComeAndGo) {
  LoopbackOptions o;
  o.max_endpoints = 2;
  LoopbackBus bus("two", o);
  auto a = bus.open();
  auto b = bus.open();
  EXPECT_EQ(bus.open(), nullptr);
  a->send(make_frame(0x111, {}));
  b.reset();
  EXPECT_EQ(bus.open_endpoints(), 1U);
  auto c = bus.open();  // reuses b's port but not its queue
  ASSERT_NE(c, nullptr);
  EXPECT_TRUE(drain(*c).empty());
  a->send(make_frame(0x112, {}));
  EXPECT_EQ(drain(*c), (std::vector<std::uint32_t>{0x112}));
}

TEST(Loopback, SeveralBusesAreIndependent) {
  LoopbackRegistry reg;
  auto a0 = reg.bus("can0").open(), b0 = reg.bus("can0").open();
  auto a1 = reg.bus("can1").open(), b1 = reg.bus("can1").open();
  a0->send(make_frame(0x181, {}));
  a1->send(make_frame(0x183, {}));
  EXPECT_EQ(drain(*b0), (std::vector<std::uint32_t>{0x181}));
  EXPECT_EQ(drain(*b1), (std::vector<std::uint32_t>{0x183}));
  EXPECT_EQ(reg.find("can2"), nullptr);
  EXPECT_EQ(reg.find("can1")->name(), "can1");
}

// The daemon's RT thread on one end, a plant thread with two drives on the other: every
// ring has one producer and one consumer, so nothing is lost or reordered per sender.
// Flow control (a command per received position, at most 512 positions ahead) keeps the
// queues from overflowing whatever the scheduling; a deadline keeps a bug from hanging CI.
TEST(Loopback, RtThreadAndPlantThread) {
  LoopbackOptions o;
  o.queue_capacity = 1024;
  LoopbackBus bus("threads", o);
  auto master = bus.open(), drive_a = bus.open(), drive_b = bus.open();
  constexpr std::uint32_t kN = 20000;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  auto late = [&] { return std::chrono::steady_clock::now() > deadline; };
  std::thread plant([&] {
    std::uint32_t sent = 0, got = 0;
    Frame f;
    while ((sent < kN || got < 2 * kN) && !late()) {
      if (sent < kN && sent < got / 2 + 512) {
        Frame a = make_frame(0x181, {});
        a.len = 4;
        drivers::put_le(a, 0, 4, sent);
        Frame b = a;
        b.id = 0x182;
        drive_a->send(a);
        drive_b->send(b);
        ++sent;
      }
      while (drive_a->receive(f) == IoResult::ok) got += f.id == 0x201 ? 1 : 0;
      while (drive_b->receive(f) == IoResult::ok) got += f.id == 0x201 ? 1 : 0;
    }
  });
  std::uint32_t next_a = 0, next_b = 0;
  bool in_order = true;
  Frame f;
  while ((next_a < kN || next_b < kN) && !late()) {
    while (master->receive(f) == IoResult::ok) {
      const std::uint32_t v = drivers::get_le(f, 0, 4);
      if (f.id == 0x181) {
        in_order = in_order && v == next_a++;
        master->send(make_frame(0x201, {1, 2, 3, 4}));
      } else {
        in_order = in_order && v == next_b++;
      }
    }
  }
  plant.join();
  EXPECT_FALSE(late());
  EXPECT_TRUE(in_order);
  EXPECT_EQ(next_a, kN);
  EXPECT_EQ(next_b, kN);
  EXPECT_EQ(master->counters().rx_dropped, 0U);
  EXPECT_EQ(drive_a->counters().rx_dropped + drive_b->counters().rx_dropped, 0U);
}

}  // namespace
}  // namespace pkmd::drivers
