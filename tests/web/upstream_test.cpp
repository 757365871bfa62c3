// SPDX-License-Identifier: Apache-2.0
// pkm-web's connection to pkmd (web/upstream.hpp) against the in-process fake pkmd: the
// handshake, verbatim forwarding, commands matched to replies among stream lines, reconnection
// with backoff when pkmd goes away, refuses, hangs, floods or falls silent.
#include "pkmd/web/upstream.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "fake_pkmd.hpp"
#include "pkmd/web/fanout.hpp"
#include "temp_dir.hpp"

namespace pkmd::web {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using test::fake_sample;
using test::FakePkmd;

// What a browser received, parsed, accumulated across takes.
struct Browser {
  explicit Browser(std::shared_ptr<SseClient> client) : c(std::move(client)) {}
  std::shared_ptr<SseClient> c;
  std::vector<std::string> raw;  // the data of each event
  void pump() {
    const std::string s = c->take(0ms);
    std::size_t at = 0;
    while ((at = s.find("data: ", at)) != std::string::npos) {
      const auto end = s.find("\n\n", at);
      raw.push_back(s.substr(at + 6, end - at - 6));
      at = end + 2;
    }
  }
  std::vector<json> events() {
    pump();
    std::vector<json> out;
    for (const auto& r : raw) out.push_back(json::parse(r, nullptr, false));
    return out;
  }
  std::size_t count(const std::string& stream, const std::function<bool(const json&)>& pred = nullptr) {
    std::size_t n = 0;
    for (const json& e : events())
      if (e.value("stream", std::string()) == stream && (!pred || pred(e))) ++n;
    return n;
  }
};

class WebUpstream : public ::testing::Test {
 protected:
  UpstreamConfig config() {
    UpstreamConfig c;
    c.socket = socket_;
    c.rate_hz = 50;
    c.backoff_min = 20ms;
    c.backoff_max = 200ms;
    c.status_period = 100ms;
    return c;
  }
  bool connected(Upstream& u, std::chrono::milliseconds t = 10s) {
    return FakePkmd::wait_for([&] { return u.snapshot().connected; }, t);
  }
  pkmd::test::TempDir dir_{"pkm-web-upstream"};
  std::string socket_ = dir_.file("pkmd.sock");
  Hub hub_{8, QueueLimits{}};
};

TEST_F(WebUpstream, AsksGeometryStatusSubscribeInThatOrderAndSaysHello) {
  FakePkmd fake(socket_);
  fake.start();
  Browser b{hub_.attach()};
  Upstream up(config(), hub_);
  ASSERT_EQ(up.start(), 0);
  ASSERT_TRUE(connected(up));
  const auto reqs = fake.requests();
  ASSERT_GE(reqs.size(), 3U);
  EXPECT_EQ(reqs[0]["cmd"], "geometry");
  EXPECT_EQ(reqs[1]["cmd"], "status");
  EXPECT_EQ(reqs[2]["cmd"], "subscribe");
  EXPECT_EQ(reqs[2]["rate_hz"], 50.0);
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(reqs[i]["id"].is_number_unsigned());
  const UpstreamSnapshot s = up.snapshot();
  EXPECT_EQ(s.rate_hz, 50.0);
  EXPECT_EQ(s.decimation, 40U);
  EXPECT_EQ(s.cycle_rate_hz, 2000.0);
  EXPECT_FALSE(s.geometry.empty());
  EXPECT_FALSE(s.status.empty());
  // The browser that was there before start(): pkmd away, then hello and pkmd there.
  ASSERT_TRUE(FakePkmd::wait_for(
      [&] { return b.count("upstream", [](const json& e) { return e["connected"] == true; }) == 1; }, 5s));
  const auto ev = b.events();
  ASSERT_EQ(ev.size(), 3U);
  EXPECT_EQ(ev[0]["stream"], "upstream");
  EXPECT_EQ(ev[0]["connected"], false);
  const json& hello = ev[1];
  EXPECT_EQ(b.raw[1].rfind(R"({"stream":"hello",)", 0), 0U) << b.raw[1];
  EXPECT_EQ(hello["upstream_connected"], true);
  EXPECT_EQ(hello["rate_hz"], 50.0);
  EXPECT_EQ(hello["decimation"], 40);
  EXPECT_EQ(hello["cycle_rate_hz"], 2000.0);
  EXPECT_EQ(hello["geometry"]["base_joints"].size(), 6U);
  EXPECT_EQ(hello["geometry"]["orientation"], "R = Rz(c) Ry(b) Rx(a)");
  EXPECT_EQ(hello["status"]["state"], "disabled");
  EXPECT_EQ(hello["commands"], false);
  EXPECT_EQ(ev[2]["stream"], "upstream");
  EXPECT_EQ(ev[2]["connected"], true);
  // A browser that comes now gets the current hello first.
  Browser late{hub_.attach()};
  const auto lev = late.events();
  ASSERT_FALSE(lev.empty());
  EXPECT_EQ(lev[0]["stream"], "hello");
  EXPECT_EQ(lev[0]["upstream_connected"], true);
}

TEST_F(WebUpstream, ForwardsEveryStreamLineVerbatimAndInOrder) {
  FakePkmd fake(socket_);
  fake.start();
  Upstream up(config(), hub_);
  ASSERT_EQ(up.start(), 0);
  ASSERT_TRUE(connected(up));
  Browser b{hub_.attach()};
  std::vector<std::string> sent;
  for (int i = 0; i < 200; ++i) sent.push_back(fake_sample(40 * static_cast<std::uint64_t>(i)));
  sent.push_back(
      R"({"stream":"event","cycle":8000,"t":4,"event":"fault","code":"following_error","message":"x","stop":"immediate"})");
  sent.push_back(R"({"stream":"timing","latency_histogram":[{"lower_us":0,"upper_us":10,"count":5}]})");
  sent.push_back(R"({"stream":"lost","samples":12,"events":0,"total_samples":12,"total_events":0})");
  for (const auto& l : sent) fake.emit(l);
  ASSERT_TRUE(FakePkmd::wait_for(
      [&] {
        b.pump();
        return b.raw.size() >= 1 + sent.size();
      },
      10s))
      << b.raw.size();
  // After the preamble's hello: exactly the lines sent, byte for byte.
  std::vector<std::string> got(b.raw.begin() + 1, b.raw.end());
  got.erase(std::remove_if(got.begin(), got.end(),
                           [](const std::string& r) { return r.find("\"stream\":\"hello\"") != std::string::npos; }),
            got.end());
  ASSERT_EQ(got.size(), sent.size());
  for (std::size_t i = 0; i < sent.size(); ++i) EXPECT_EQ(got[i], sent[i]) << i;
}

TEST_F(WebUpstream, CommandsAreMatchedToTheirRepliesAmongStreamLines) {
  FakePkmd fake(socket_);
  fake.start();
  Upstream up(config(), hub_);
  ASSERT_EQ(up.start(), 0);
  ASSERT_TRUE(connected(up));
  std::atomic<bool> stop{false};
  std::thread streamer([&] {
    for (std::uint64_t i = 0; !stop; ++i) {
      fake.emit(fake_sample(i * 40));
      std::this_thread::sleep_for(1ms);
    }
  });
  std::vector<std::thread> clients;
  std::atomic<int> good{0};
  for (int t = 0; t < 4; ++t)
    clients.emplace_back([&, t] {
      for (int k = 0; k < 5; ++k) {
        const std::string cmd = t % 2 ? "stop" : "disable";
        const CommandResult r = up.command(R"({"cmd":")" + cmd + R"("})", 10s);
        const json j = json::parse(r.reply, nullptr, false);
        if (r.kind == CommandResult::Kind::reply && j.value("message", std::string()) == "fake " + cmd) ++good;
      }
    });
  for (auto& c : clients) c.join();
  stop = true;
  streamer.join();
  EXPECT_EQ(good, 20);
  const auto stops = fake.requests("stop"), disables = fake.requests("disable");
  EXPECT_EQ(stops.size(), 10U);
  EXPECT_EQ(disables.size(), 10U);
  for (const json& r : stops) {
    EXPECT_TRUE(r["id"].is_number_unsigned());
    EXPECT_EQ(r.size(), 2U) << r.dump();  // cmd and id, nothing else
  }
}

TEST_F(WebUpstream, ACommandWithoutPkmdIsUnavailableAtOnce) {
  Upstream up(config(), hub_);
  ASSERT_EQ(up.start(), 0);
  const auto t0 = std::chrono::steady_clock::now();
  const CommandResult r = up.command(R"({"cmd":"stop"})", 30s);
  EXPECT_EQ(r.kind, CommandResult::Kind::unavailable);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 10s);  // not the 30 s timeout
}

TEST_F(WebUpstream, AnUnansweredCommandTimesOutAndTooManyAreBusy) {
  FakePkmd::Options o;
  o.answer_commands = false;
  FakePkmd fake(socket_, o);
  fake.start();
  UpstreamConfig c = config();
  c.max_pending = 2;
  Upstream up(c, hub_);
  ASSERT_EQ(up.start(), 0);
  ASSERT_TRUE(connected(up));
  std::vector<std::thread> waiters;
  std::atomic<int> timeouts{0};
  for (int i = 0; i < 2; ++i)
    waiters.emplace_back([&] {
      if (up.command(R"({"cmd":"stop"})", 3s).kind == CommandResult::Kind::timeout) ++timeouts;
    });
  ASSERT_TRUE(FakePkmd::wait_for([&] { return fake.requests("stop").size() == 2; }, 10s));
  EXPECT_EQ(up.command(R"({"cmd":"stop"})", 3s).kind, CommandResult::Kind::busy);
  for (auto& w : waiters) w.join();
  EXPECT_EQ(timeouts, 2);
  EXPECT_TRUE(up.snapshot().connected);  // a slow reply is not a lost pkmd
}

TEST_F(WebUpstream, ReconnectsWhenPkmdGoesAwayAndTellsTheBrowsers) {
  FakePkmd fake(socket_);
  fake.start();
  Upstream up(config(), hub_);
  ASSERT_EQ(up.start(), 0);
  ASSERT_TRUE(connected(up));
  Browser b{hub_.attach()};
  fake.drop_clients();
  ASSERT_TRUE(FakePkmd::wait_for(
      [&] { return b.count("upstream", [](const json& e) { return e["connected"] == false; }) >= 1; }, 10s));
  ASSERT_TRUE(FakePkmd::wait_for([&] { return fake.connections_accepted() >= 2 && up.snapshot().connected; }, 10s));
  ASSERT_TRUE(FakePkmd::wait_for(
      [&] { return b.count("upstream", [](const json& e) { return e["connected"] == true; }) >= 1; }, 10s));
  EXPECT_EQ(fake.requests("subscribe").size(), 2U);
  // pkmd stopped altogether (socket removed), then back.
  fake.stop();
  ASSERT_TRUE(FakePkmd::wait_for([&] { return !up.snapshot().connected; }, 10s));
  EXPECT_EQ(up.command(R"({"cmd":"stop"})", 1s).kind, CommandResult::Kind::unavailable);
  fake.start();
  ASSERT_TRUE(connected(up));
  fake.emit(fake_sample(4000));
  ASSERT_TRUE(FakePkmd::wait_for([&] { return b.count("sample") == 1; }, 10s));
  EXPECT_EQ(up.snapshot().connections, 3U);
}

TEST_F(WebUpstream, StartsBeforePkmdAndConnectsWhenItComes) {
  Upstream up(config(), hub_);
  ASSERT_EQ(up.start(), 0);
  Browser b{hub_.attach()};
  auto ev = b.events();
  ASSERT_EQ(ev.size(), 2U);
  EXPECT_EQ(ev[0]["upstream_connected"], false);
  EXPECT_TRUE(ev[0]["geometry"].is_null());
  EXPECT_TRUE(ev[0]["rate_hz"].is_null());
  EXPECT_EQ(ev[1]["connected"], false);
  std::this_thread::sleep_for(300ms);  // a few failed attempts
  FakePkmd fake(socket_);
  fake.start();
  ASSERT_TRUE(connected(up));
}

TEST_F(WebUpstream, ARefusedSubscribeIsRetriedWithBackoffNotInATightLoop) {
  FakePkmd::Options o;
  o.refuse_subscribe = true;
  FakePkmd fake(socket_, o);
  fake.start();
  UpstreamConfig c = config();
  c.backoff_min = 100ms;
  c.backoff_max = 5s;
  Upstream up(c, hub_);
  ASSERT_EQ(up.start(), 0);
  ASSERT_TRUE(FakePkmd::wait_for([&] { return fake.connections_accepted() >= 2; }, 10s));
  std::this_thread::sleep_for(1500ms);
  // 100 + 200 + 400 + 800 ms between attempts: a handful, never hundreds.
  EXPECT_LE(fake.connections_accepted(), 6U);
  EXPECT_FALSE(up.snapshot().connected);
}

TEST_F(WebUpstream, APkmdThatNeverAnswersSubscribeIsLeftAfterTheHandshakeTimeout) {
  FakePkmd::Options o;
  o.answer_subscribe = false;
  FakePkmd fake(socket_, o);
  fake.start();
  UpstreamConfig c = config();
  c.handshake_timeout = 300ms;
  Upstream up(c, hub_);
  ASSERT_EQ(up.start(), 0);
  ASSERT_TRUE(FakePkmd::wait_for([&] { return fake.connections_accepted() >= 3; }, 20s));
  EXPECT_FALSE(up.snapshot().connected);
}

TEST_F(WebUpstream, AnOverlongLineEndsTheConnectionAndItComesBack) {
  FakePkmd fake(socket_);
  fake.start();
  UpstreamConfig c = config();
  c.max_line_bytes = 64 * 1024;
  Upstream up(c, hub_);
  ASSERT_EQ(up.start(), 0);
  ASSERT_TRUE(connected(up));
  Browser b{hub_.attach()};
  fake.emit(fake_sample(0, "enabled", nullptr, 200 * 1024));  // 200 KiB in one line
  ASSERT_TRUE(FakePkmd::wait_for([&] { return fake.connections_accepted() >= 2 && up.snapshot().connected; }, 10s));
  EXPECT_EQ(b.count("sample"), 0U);  // never forwarded
  fake.emit(fake_sample(40));
  ASSERT_TRUE(FakePkmd::wait_for([&] { return b.count("sample") == 1; }, 10s));
}

TEST_F(WebUpstream, ASilentPkmdIsLeftAfterTheSilenceLimit) {
  FakePkmd fake(socket_);
  fake.start();
  UpstreamConfig c = config();
  c.status_period = 60s;  // nothing asked, nothing streamed: silence
  c.silence_limit = 300ms;
  Upstream up(c, hub_);
  ASSERT_EQ(up.start(), 0);
  ASSERT_TRUE(FakePkmd::wait_for([&] { return fake.connections_accepted() >= 3; }, 20s));
}

TEST_F(WebUpstream, JunkLinesAreCountedAndSkipped) {
  FakePkmd fake(socket_);
  fake.start();
  Upstream up(config(), hub_);
  ASSERT_EQ(up.start(), 0);
  ASSERT_TRUE(connected(up));
  Browser b{hub_.attach()};
  for (const char* junk :
       {"not json", "[1,2]", "{\"neither\":1}", "{\"ok\":true,\"id\":\"x\"}", "{\"ok\":true,\"id\":999999}", "\r"})
    fake.emit(junk);
  fake.emit(fake_sample(80));
  ASSERT_TRUE(FakePkmd::wait_for([&] { return b.count("sample") == 1; }, 10s));
  EXPECT_GE(up.snapshot().bad_lines, 4U);
  EXPECT_TRUE(up.snapshot().connected);
}

TEST_F(WebUpstream, StatusIsRefreshed) {
  FakePkmd fake(socket_);
  fake.start();
  Upstream up(config(), hub_);
  ASSERT_EQ(up.start(), 0);
  ASSERT_TRUE(connected(up));
  fake.set_status({{"state", "enabled"}, {"mode", "pid"}, {"fault", nullptr}});
  ASSERT_TRUE(FakePkmd::wait_for([&] { return up.snapshot().status.find("\"enabled\"") != std::string::npos; }, 10s));
  // The hello a new browser gets carries it.
  ASSERT_TRUE(FakePkmd::wait_for(
      [&] {
        Browser b{hub_.attach()};
        const auto ev = b.events();
        const bool ok = !ev.empty() && ev[0]["status"]["state"] == "enabled";
        hub_.detach(b.c);
        return ok;
      },
      10s));
}

TEST_F(WebUpstream, StopEndsPromptlyWhateverTheState) {
  FakePkmd::Options o;
  o.answer_subscribe = false;
  FakePkmd fake(socket_, o);
  fake.start();
  auto up = std::make_unique<Upstream>(config(), hub_);
  ASSERT_EQ(up->start(), 0);
  ASSERT_TRUE(FakePkmd::wait_for([&] { return fake.connections_accepted() >= 1; }, 10s));
  const auto t0 = std::chrono::steady_clock::now();
  up.reset();  // mid-handshake
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 3s);
}

}  // namespace
}  // namespace pkmd::web
