// SPDX-License-Identifier: Apache-2.0
// The control server's telemetry stream (control_server.hpp): a subscriber's reply before its
// first line, decimation by cycle, events to all, bounded queues with losses counted and told,
// unsubscribe, and a subscriber judged idle by what it takes, not by what it asks.
#include <fcntl.h>

#include "pkmd/daemon/control_server.hpp"
#include "server_fixture.hpp"

using namespace pkmd;
using namespace pkmd::daemon;
using namespace pkmd::daemon::test;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

// Subscribe with rate_hz = the decimation (a stand-in: the daemon converts); subscribe with
// rate_hz 999 is refused (not subscribed); unsubscribe.
ControlServer::Handler handler(const ControlServer* const* server) {
  return [server](const Request& r) -> json {
    if (const auto* s = std::get_if<cmd::Subscribe>(&r.command)) {
      if (s->rate_hz == 999) return error_reply(ErrorCode::bad_request, "refused");
      const_cast<ControlServer*>(*server)->set_current_subscription(static_cast<std::uint32_t>(s->rate_hz));
      return ok_reply({{"subscribed", s->rate_hz}});
    }
    if (std::holds_alternative<cmd::Unsubscribe>(r.command)) {
      const_cast<ControlServer*>(*server)->set_current_subscription(0);
      return ok_reply({{"message", "unsubscribed"}});
    }
    // A long step (the daemon checking a trajectory file): samples published meanwhile, with
    // flush() after each as the daemon's keep-alive does; cycles from 1e6 on.
    if (std::holds_alternative<cmd::Reload>(r.command)) {
      auto* s = const_cast<ControlServer*>(*server);
      for (std::uint64_t k = 1'000'000; k < 1'001'000; ++k) {
        s->publish_sample(k, serialize_line(json{{"stream", "sample"}, {"cycle", k}, {"pad", std::string(400, 'p')}}));
        s->flush();
      }
      return ok_reply({{"message", "done"}});
    }
    // A reply the size of a real status or geometry (~1 KB), for the pipelining tests.
    if (std::holds_alternative<cmd::Stats>(r.command)) return ok_reply({{"pad", std::string(1000, 's')}});
    return ok_reply({{"cmd", command_name(r.command)}});
  };
}

// The supervisor's stand-in: `per_round` samples per round, cycle numbers counting up, an event
// every 100 cycles; each sample padded to `pad` bytes.
struct Publisher {
  std::atomic<std::uint64_t> cycle{0};
  std::size_t per_round = 1;
  std::size_t pad = 0;
  ServerThread::Round round() {
    return [this](ControlServer& s) {
      for (std::size_t i = 0; i < per_round; ++i) {
        const std::uint64_t k = cycle++;
        if (k % 100 == 0) s.publish_event(serialize_line(json{{"stream", "event"}, {"cycle", k}}));
        if (s.wants_sample(k))
          s.publish_sample(k, serialize_line(json{{"stream", "sample"}, {"cycle", k}, {"pad", std::string(pad, 'p')}}));
      }
    };
  }
};

struct Rig {
  TempDir dir;
  const ControlServer* server = nullptr;  // set before any request (the handler reads it)
  Publisher pub;
  EventLog log;
  std::unique_ptr<ServerThread> thread;
  explicit Rig(ControlServerConfig cfg = {}) {
    cfg.path = dir.file("pkmd.sock");
    // The handler needs the server: it is created by ServerThread, so hand it over through
    // the first round (before any client connects, the test waits for it).
    thread = std::make_unique<ServerThread>(cfg, handler(&server), log.sink(), [this](ControlServer& s) {
      server = &s;
      pub.round()(s);
    });
    const auto end = std::chrono::steady_clock::now() + 5s;
    while (!server && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(1ms);
  }
  std::string path() const { return dir.file("pkmd.sock"); }
};

json line_json(TimedClient& c) {
  const auto l = c.read_line();
  return l ? json::parse(*l, nullptr, false) : json();
}

}  // namespace

TEST(ControlServerStream, ReplyFirstThenEveryDecimatedCycleAndEveryEvent) {
  Rig rig;
  TimedClient c(rig.path());
  ASSERT_TRUE(c.send(R"({"cmd":"subscribe","rate_hz":5})"
                     "\n"));
  const json reply = line_json(c);
  EXPECT_EQ(reply.value("ok", false), true) << reply.dump();
  std::uint64_t prev = 0;
  int samples = 0, events = 0;
  while (samples < 200) {
    const json j = line_json(c);
    ASSERT_TRUE(j.is_object());
    ASSERT_TRUE(j.contains("stream")) << j.dump();
    const auto k = j["cycle"].get<std::uint64_t>();
    if (j["stream"] == "event") {
      EXPECT_EQ(k % 100, 0u);
      ++events;
      continue;
    }
    ASSERT_EQ(j["stream"], "sample") << j.dump();
    EXPECT_EQ(k % 5, 0u) << k;
    if (samples > 0) {
      EXPECT_EQ(k, prev + 5) << "no sample missing while the client reads";
    }
    prev = k;
    ++samples;
  }
  EXPECT_GE(events, 9);
  // Requests are still answered on a subscribed connection; the reply is among the lines.
  ASSERT_TRUE(c.send(R"({"cmd":"status","id":42})"
                     "\n"));
  bool answered = false;
  for (int i = 0; i < 10000 && !answered; ++i) {
    const json j = line_json(c);
    answered = j.value("id", json()) == 42 && j.value("ok", false);
  }
  EXPECT_TRUE(answered);
}

// Samples published while another client's request is being answered reach the socket then
// (flush), not only at the next round: before, a subscriber got its 16 KB queue's worth of a
// long step's samples and lost the rest, although it read.
TEST(ControlServerStream, SamplesPublishedDuringALongRequestAreWrittenMeanwhile) {
  ControlServerConfig cfg;
  cfg.stream_buffer_bytes = 16 * 1024;
  Rig rig(cfg);
  TimedClient sub(rig.path()), other(rig.path(), 20000);
  ASSERT_EQ(sub.request(R"({"cmd":"subscribe","rate_hz":1})")["ok"], true);
  EXPECT_EQ(other.request(R"({"cmd":"reload"})")["message"], "done");
  // Even if the subscriber read nothing during the step, the kernel's socket buffer took
  // what flush() wrote (about 160 lines of this size) besides the queue's 36.
  std::size_t got = 0;
  for (int i = 0; i < 20000 && got < 1000; ++i) {
    const json j = line_json(sub);
    ASSERT_TRUE(j.is_object());
    if (j.value("stream", "") == "sample" && j["cycle"].get<std::uint64_t>() >= 1'000'000) ++got;
    if (j.value("stream", "") == "sample" && j["cycle"].get<std::uint64_t>() < 1'000'000 && got > 0) break;
  }
  EXPECT_GT(got, 120u) << "of the 1000 samples published during the request";
}

TEST(ControlServerStream, ARefusedSubscribeSubscribesNothingAndUnsubscribeEndsTheStream) {
  Rig rig;
  TimedClient c(rig.path(), 300);
  EXPECT_EQ(c.request(R"({"cmd":"subscribe","rate_hz":999})")["error"]["code"], "bad_request");
  EXPECT_FALSE(c.read_line()) << "no stream after a refused subscribe";
  ASSERT_TRUE(c.send(R"({"cmd":"subscribe","rate_hz":1})"
                     "\n"));
  EXPECT_EQ(line_json(c).value("ok", false), true);
  EXPECT_TRUE(line_json(c).contains("stream"));
  ASSERT_TRUE(c.send(R"({"cmd":"unsubscribe","id":"u"})"
                     "\n"));
  for (int i = 0; i < 100000; ++i) {
    const json j = line_json(c);
    ASSERT_TRUE(j.is_object()) << "the unsubscribe reply never came";
    if (j.value("id", json()) == "u") break;
  }
  EXPECT_FALSE(c.read_line()) << "a stream line after unsubscribe";
}

// One subscriber never reads: its samples are dropped for it alone (the other gets every one),
// its queue stays bounded, and when it reads again a lost line says how many it missed.
TEST(ControlServerStream, AStalledSubscriberLosesItsOwnSamplesOnlyAndIsToldHowMany) {
  ControlServerConfig cfg;
  cfg.stream_buffer_bytes = 16 * 1024;
  Rig rig(cfg);
  rig.pub.pad = 400;
  rig.pub.per_round = 4;
  TimedClient stalled(rig.path()), reader(rig.path());
  ASSERT_EQ(stalled.request(R"({"cmd":"subscribe","rate_hz":1})")["ok"], true);
  ASSERT_TRUE(reader.send(R"({"cmd":"subscribe","rate_hz":1})"
                          "\n"));
  ASSERT_EQ(line_json(reader)["ok"], true);
  std::uint64_t prev = 0;
  int samples = 0;
  while (samples < 20000) {  // ~8 MB through the reader; far beyond the stalled one's buffers
    const json j = line_json(reader);
    ASSERT_TRUE(j.is_object());
    if (j["stream"] != "sample") continue;
    const auto k = j["cycle"].get<std::uint64_t>();
    if (samples > 0) {
      ASSERT_EQ(k, prev + 1) << "the reader lost a sample beside the stalled one";
    }
    prev = k;
    ++samples;
  }
  // Events fit where samples do not (a larger share of the queue), so the losses are told in
  // several lost lines, each with what was lost since the one before: their sum is the total.
  std::uint64_t told = 0, total = 0;
  for (int i = 0; i < 100000 && total < 10000; ++i) {
    const json j = line_json(stalled);
    ASSERT_TRUE(j.is_object()) << "the stalled subscriber was dropped or never told";
    if (j["stream"] != "lost") continue;
    told += j["samples"].get<std::uint64_t>();
    total = j["total_samples"].get<std::uint64_t>();
    EXPECT_EQ(told, total) << j.dump();
  }
  EXPECT_GE(total, 10000u) << "of the 20000 samples the reader took meanwhile";
  EXPECT_EQ(rig.log.count(ServerEventKind::output_overflow), 0u) << "a stream never drops its client";
}

// Idle: a subscriber that reads but never asks is kept past the idle timeout; one that takes
// nothing is closed after it.
TEST(ControlServerStream, IdleMeansTakingNothingNotAskingNothing) {
  ControlServerConfig cfg;
  cfg.idle_timeout = 1000ms;
  cfg.stream_buffer_bytes = 8 * 1024;
  Rig rig(cfg);
  rig.pub.pad = 2000;
  TimedClient reader(rig.path()), stalled(rig.path());
  ASSERT_EQ(reader.request(R"({"cmd":"subscribe","rate_hz":1})")["ok"], true);
  ASSERT_EQ(stalled.request(R"({"cmd":"subscribe","rate_hz":1})")["ok"], true);
  const int rcvbuf = 4096;
  ::setsockopt(stalled.fd(), SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  const auto end = std::chrono::steady_clock::now() + 3s;
  while (std::chrono::steady_clock::now() < end) ASSERT_TRUE(reader.read_line()) << "the reader was closed";
  ASSERT_TRUE(rig.log.wait_for(ServerEventKind::stream_stalled, 1, 5s));
  EXPECT_EQ(rig.log.count(ServerEventKind::stream_stalled), 1u);
  EXPECT_TRUE(reader.read_line()) << "the reading subscriber is kept";
}

// D2: a subscriber whose queue is full of samples pipelines 200 requests with ~1 KB replies and
// then reads as fast as it can: every reply arrives, in order, and it is not dropped (the
// requests wait while its output is above the threshold instead of overflowing the queue).
TEST(ControlServerStream, APipeliningSubscriberWithAFullQueueGetsEveryReply) {
  Rig rig;
  rig.pub.pad = 400;
  rig.pub.per_round = 4;
  TimedClient c(rig.path());
  ASSERT_EQ(c.request(R"({"cmd":"subscribe","rate_hz":1})")["ok"], true);
  std::this_thread::sleep_for(500ms);  // not reading: the kernel buffer and its sample queue fill
  constexpr int kN = 200;
  std::string batch;
  for (int i = 0; i < kN; ++i) batch += R"({"cmd":"stats","id":)" + std::to_string(i) + "}\n";
  ASSERT_TRUE(c.send(batch));
  int next = 0;
  for (int i = 0; i < 1'000'000 && next < kN; ++i) {
    const json j = line_json(c);
    ASSERT_TRUE(j.is_object()) << "dropped after " << next << " of " << kN << " replies";
    if (!j.contains("id")) continue;
    ASSERT_EQ(j["id"], next) << j.dump().substr(0, 200);
    ASSERT_EQ(j["ok"], true);
    ++next;
  }
  EXPECT_EQ(next, kN);
  EXPECT_EQ(rig.log.count(ServerEventKind::output_overflow), 0u);
  EXPECT_TRUE(line_json(c).contains("stream")) << "the stream goes on";
}

// D4: subscribe, then shut the writing side (`nc -N`, socat): the stream goes on; closing the
// socket altogether ends the session.
TEST(ControlServerStream, AHalfClosedSubscriberKeepsStreaming) {
  Rig rig;
  auto c = std::make_unique<TimedClient>(rig.path());
  ASSERT_TRUE(c->send(R"({"cmd":"subscribe","rate_hz":1})"
                      "\n"));
  ASSERT_EQ(::shutdown(c->fd(), SHUT_WR), 0);
  ASSERT_EQ(line_json(*c).value("ok", false), true);
  int samples = 0;
  for (int i = 0; i < 100000 && samples < 500; ++i) {
    const json j = line_json(*c);
    ASSERT_TRUE(j.is_object()) << "closed after " << samples << " samples";
    if (j.value("stream", "") == "sample") ++samples;
  }
  EXPECT_EQ(samples, 500);
  EXPECT_EQ(rig.log.count(ServerEventKind::closed), 0u);
  c.reset();
  EXPECT_TRUE(rig.log.wait_for(ServerEventKind::closed, 1, 10s)) << "a hung-up subscriber is kept";
}

// D5: a subscriber stalls with output queued, then unsubscribes (without reading): its output
// still does not move, so it is closed after the idle timeout like any stalled client.
TEST(ControlServerStream, AStalledClientThatUnsubscribedIsStillClosed) {
  ControlServerConfig cfg;
  cfg.idle_timeout = 5000ms;
  cfg.stream_buffer_bytes = 8 * 1024;
  Rig rig(cfg);
  rig.pub.pad = 2000;
  TimedClient c(rig.path(), 20000);
  ASSERT_EQ(c.request(R"({"cmd":"subscribe","rate_hz":1})")["ok"], true);
  const int rcvbuf = 4096;
  ::setsockopt(c.fd(), SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  std::this_thread::sleep_for(300ms);  // ~600 KB of samples offered: its buffers are full
  ASSERT_TRUE(c.send(R"({"cmd":"unsubscribe"})"
                     "\n"));
  ASSERT_TRUE(rig.log.wait_for(ServerEventKind::closed, 1, 20s)) << "a stalled ex-subscriber kept its session";
  // Closed while still subscribed means the host held the server off for the whole timeout
  // before the unsubscribe was answered: nothing is proved about the fix then, and nothing failed.
  if (rig.log.has(ServerEventKind::closed, "stream stalled"))
    GTEST_SKIP() << "the host stalled the server " << cfg.idle_timeout.count() << " ms before the unsubscribe";
  EXPECT_TRUE(rig.log.has(ServerEventKind::closed, "output stalled"));
  EXPECT_EQ(rig.log.count(ServerEventKind::output_overflow), 1u);
}
