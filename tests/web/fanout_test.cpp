// SPDX-License-Identifier: Apache-2.0
// The fan-out to the browsers (web/fanout.hpp): bounded queues per browser, a stalled browser
// loses lines (counted, and told) without slowing the others or the publisher, the client
// limit, the preamble, shutdown.
#include "pkmd/web/fanout.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

namespace pkmd::web {
namespace {

using namespace std::chrono_literals;

std::string sample(int i) { return R"({"stream":"sample","cycle":)" + std::to_string(i) + "}"; }

// The JSON objects of the events in an SSE byte string.
std::vector<nlohmann::json> events(const std::string& sse) {
  std::vector<nlohmann::json> out;
  std::size_t at = 0;
  while ((at = sse.find("data: ", at)) != std::string::npos) {
    const auto end = sse.find("\n\n", at);
    if (end == std::string::npos) break;
    out.push_back(nlohmann::json::parse(sse.substr(at + 6, end - at - 6), nullptr, false));
    at = end + 2;
  }
  return out;
}

TEST(WebSse, AnEventIsOneDataLine) {
  EXPECT_EQ(sse_event(R"({"a":1})"), "data: {\"a\":1}\n\n");
  // A CR or LF would end the data field and split the event: flattened.
  EXPECT_EQ(sse_event("{\"a\":\r\n1}\n"), "data: {\"a\":  1} \n\n");
  EXPECT_EQ(sse_event(""), "data: \n\n");
}

TEST(WebHub, EveryClientGetsEveryLineInOrder) {
  Hub hub(8, QueueLimits{});
  auto a = hub.attach();
  auto b = hub.attach();
  ASSERT_TRUE(a && b);
  for (int i = 0; i < 100; ++i) hub.publish(sample(i), LineKind::sample);
  for (auto* c : {&a, &b}) {
    const auto ev = events((*c)->take(0ms));
    ASSERT_EQ(ev.size(), 100U);
    for (int i = 0; i < 100; ++i) EXPECT_EQ(ev[i]["cycle"], i);
    EXPECT_EQ((*c)->counters().delivered, 100U);
    EXPECT_EQ((*c)->counters().lost, 0U);
  }
}

TEST(WebHub, AStalledClientLosesLinesCountedAndIsToldWhileTheOtherLosesNothing) {
  QueueLimits lim;
  lim.bytes = 64 * 1024;
  lim.lines = 100;
  Hub hub(8, lim);
  auto stalled = hub.attach();
  auto reader = hub.attach();
  const int n = 10000;
  std::vector<int> got;
  for (int i = 0; i < n; ++i) {
    hub.publish(sample(i), LineKind::sample);  // returns whatever the stalled client does
    for (const auto& e : events(reader->take(0ms))) got.push_back(e["cycle"].get<int>());
  }
  ASSERT_EQ(got.size(), static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) ASSERT_EQ(got[i], i);
  EXPECT_EQ(reader->counters().lost, 0U);
  // The stalled one kept what fits (samples: 3/4 of the line budget) and counted the rest.
  const ClientCounters c = stalled->counters();
  EXPECT_EQ(c.lost, static_cast<std::uint64_t>(n - 75));
  EXPECT_EQ(c.lost_samples, c.lost);
  const auto ev = events(stalled->take(0ms));
  ASSERT_EQ(ev.size(), 76U);
  // The notice comes first, then what was kept (the oldest lines).
  EXPECT_EQ(ev[0]["stream"], "lost");
  EXPECT_EQ(ev[0]["by"], "pkm-web");
  EXPECT_EQ(ev[0]["lines"], n - 75);
  EXPECT_EQ(ev[0]["samples"], n - 75);
  EXPECT_EQ(ev[0]["total_lines"], n - 75);
  EXPECT_EQ(ev[1]["cycle"], 0);
  EXPECT_EQ(ev[75]["cycle"], 74);
  // Once it reads again it gets new lines, and a new notice only after a new loss.
  hub.publish(sample(n), LineKind::sample);
  const auto next = events(stalled->take(0ms));
  ASSERT_EQ(next.size(), 1U);
  EXPECT_EQ(next[0]["cycle"], n);
}

TEST(WebHub, EventsAreKeptWhenSamplesNoLongerFit) {
  QueueLimits lim;
  lim.bytes = 1 << 20;
  lim.lines = 8;  // samples up to 6, anything else up to 8
  Hub hub(8, lim);
  auto c = hub.attach();
  for (int i = 0; i < 10; ++i) hub.publish(sample(i), LineKind::sample);
  hub.publish(R"({"stream":"event","event":"fault"})", LineKind::other);
  hub.publish(R"({"stream":"event","event":"state"})", LineKind::other);
  hub.publish(R"({"stream":"event","event":"third"})", LineKind::other);
  const auto ev = events(c->take(0ms));
  ASSERT_EQ(ev.size(), 9U);  // notice + 6 samples + 2 events
  EXPECT_EQ(ev[0]["lines"], 5);
  EXPECT_EQ(ev[0]["samples"], 4);
  EXPECT_EQ(ev[7]["event"], "fault");
  EXPECT_EQ(ev[8]["event"], "state");
}

TEST(WebHub, TheByteBudgetBoundsTheQueue) {
  QueueLimits lim;
  lim.bytes = 4000;
  lim.lines = 1000000;
  Hub hub(8, lim);
  auto c = hub.attach();
  const std::string big = R"({"stream":"sample","pad":")" + std::string(1000, 'x') + "\"}";
  for (int i = 0; i < 100; ++i) hub.publish(big, LineKind::sample);
  EXPECT_EQ(c->counters().lost, 98U);  // 2 x 1036 bytes fit in 3/4 of 4000
  EXPECT_LE(c->take(0ms).size(), 4000U + 200U);
}

TEST(WebHub, AtMostMaxClientsAndAFreedSlotIsReused) {
  Hub hub(2, QueueLimits{});
  auto a = hub.attach();
  auto b = hub.attach();
  EXPECT_TRUE(a && b);
  EXPECT_EQ(hub.attach(), nullptr);
  EXPECT_EQ(hub.clients(), 2U);
  hub.detach(a);
  EXPECT_EQ(hub.clients(), 1U);
  EXPECT_NE(hub.attach(), nullptr);
}

TEST(WebHub, ANewClientGetsThePreambleFirst) {
  Hub hub(8, QueueLimits{});
  auto early = hub.attach();
  hub.set_preamble_and_publish({R"({"stream":"hello","n":1})"}, {R"({"stream":"hello","n":1})"});
  hub.publish(sample(1), LineKind::sample);
  auto late = hub.attach();
  hub.publish(sample(2), LineKind::sample);
  const auto e = events(early->take(0ms));
  ASSERT_EQ(e.size(), 3U);
  EXPECT_EQ(e[0]["stream"], "hello");
  const auto l = events(late->take(0ms));
  ASSERT_EQ(l.size(), 2U);
  EXPECT_EQ(l[0]["stream"], "hello");
  EXPECT_EQ(l[1]["cycle"], 2);
  hub.set_preamble_and_publish({R"({"stream":"hello","n":2})", R"({"stream":"upstream","connected":false})"}, {});
  auto later = hub.attach();
  const auto z = events(later->take(0ms));
  ASSERT_EQ(z.size(), 2U);
  EXPECT_EQ(z[0]["n"], 2);
  EXPECT_EQ(z[1]["connected"], false);
}

TEST(WebHub, TakeWaitsForALineAndCloseEndsTheWait) {
  Hub hub(8, QueueLimits{});
  auto c = hub.attach();
  EXPECT_TRUE(c->take(1ms).empty());  // nothing: the caller sends a keep-alive
  std::thread publisher([&] {
    std::this_thread::sleep_for(20ms);
    hub.publish(sample(7), LineKind::sample);
  });
  const auto ev = events(c->take(30s));  // returns when the line comes, not after 30 s
  publisher.join();
  ASSERT_EQ(ev.size(), 1U);
  std::atomic<bool> returned{false};
  std::thread waiter([&] {
    c->take(60s);
    returned = true;
  });
  hub.close_all();
  waiter.join();
  EXPECT_TRUE(returned);
  EXPECT_TRUE(c->closed());
  EXPECT_EQ(hub.attach(), nullptr);  // closed for good
  hub.publish(sample(8), LineKind::sample);
  EXPECT_TRUE(c->take(0ms).empty());
}

TEST(WebHub, ConcurrentPublishersReadersAndDetachesAreSafe) {
  Hub hub(8, QueueLimits{});
  std::atomic<bool> stop{false};
  std::vector<std::thread> readers;
  for (int r = 0; r < 6; ++r)
    readers.emplace_back([&] {
      while (!stop) {
        auto c = hub.attach();
        if (!c) continue;
        for (int i = 0; i < 20 && !stop; ++i) c->take(1ms);
        hub.detach(c);
      }
    });
  for (int i = 0; i < 50000; ++i) hub.publish(sample(i), i % 10 ? LineKind::sample : LineKind::other);
  stop = true;
  for (auto& t : readers) t.join();
  EXPECT_LE(hub.clients(), 8U);
}

}  // namespace
}  // namespace pkmd::web
