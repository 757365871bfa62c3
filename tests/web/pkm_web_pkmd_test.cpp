// SPDX-License-Identifier: Apache-2.0
// pkm-web against a real pkmd (tests/process/pkmd_process.hpp: the loopback default, lockstep):
// the hello from pkmd's own subscribe, geometry and status; samples on the decimated cycles;
// timing lines; commands through the page's endpoint moving the real machine; a fault reaching
// the browser as pkmd reports it; pkmd restarting under a live view.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include "pkmd_process.hpp"
#include "web_process.hpp"

#ifndef PKM_WEB_ASSETS
#error "PKM_WEB_ASSETS (the source's web/ directory) must be defined by the build"
#endif
#ifndef PKM_WEB_JS_DIR
#define PKM_WEB_JS_DIR "/usr/share/javascript"
#endif

namespace pkmd::process_test {
namespace {

using web::test::EventStream;
using web::test::WebProcess;
constexpr const char* kToken = "pkmd-web-test-token-0123456789";

class PkmWebWithPkmd : public PkmdTest {
 protected:
  virtual bool commands() const { return false; }

  void SetUp() override {
    PkmdTest::SetUp();
    if (HasFatalFailure()) return;
    std::vector<std::string> args = {"--socket",     socket_,    "--listen",     "127.0.0.1:0", "--assets",
                                     PKM_WEB_ASSETS, "--js-dir", PKM_WEB_JS_DIR, "--rate",      "50"};
    if (commands()) {
      const std::string t = dir_.write("web-token", std::string(kToken) + "\n");
      ::chmod(t.c_str(), 0600);
      args.insert(args.end(), {"--allow-commands", "--token-file", t});
    }
    web_ = std::make_unique<WebProcess>(args, dir_.file("pkm-web.log"));
    web_->start();
    port_ = web_->wait_port();
    ASSERT_GT(port_, 0) << web_->log();
  }

  void TearDown() override {
    if (web_) {
      web_->terminate();
      if (web_->was_killed()) ADD_FAILURE() << "pkm-web did not end within 15 s of SIGTERM";
      if (HasFailure()) std::cerr << "---- pkm-web log ----\n" << web_->log() << "---- end ----\n";
    }
    PkmdTest::TearDown();
  }

  json command(const std::string& body) {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(15, 0);
    const auto r =
        c.Post("/api/command", {{"Authorization", std::string("Bearer ") + kToken}}, body, "application/json");
    if (!r) return nullptr;
    EXPECT_EQ(r->status, 200) << body << ": " << r->body;
    return json::parse(r->body, nullptr, false);
  }

  // The stream's events of kind `stream` (and event `event`, when given).
  static std::vector<json> of(EventStream& es, const std::string& stream, const std::string& event = "") {
    std::vector<json> out;
    for (const json& e : es.json_events())
      if (e.is_object() && e.value("stream", std::string()) == stream &&
          (event.empty() || e.value("event", std::string()) == event))
        out.push_back(e);
    return out;
  }

  std::unique_ptr<WebProcess> web_;
  int port_ = 0;
};

class PkmWebWithPkmdCommands : public PkmWebWithPkmd {
 protected:
  bool commands() const override { return true; }
};

TEST_F(PkmWebWithPkmd, HelloFromPkmdThenSamplesOnTheDecimatedCyclesAndTiming) {
  EventStream es(port_);
  // The first hello may come before pkm-web's subscription: wait for the connected one.
  ASSERT_TRUE(es.wait_for(
      [](EventStream& e) {
        return e.count("hello", [](const json& h) { return h["upstream_connected"] == true; }) >= 1;
      },
      20s))
      << es.raw() << "\n"
      << web_->log();
  json hello;
  for (const json& h : of(es, "hello"))
    if (h["upstream_connected"] == true) hello = h;
  EXPECT_DOUBLE_EQ(hello["rate_hz"].get<double>(), 50.0);
  EXPECT_EQ(hello["decimation"], 40);
  EXPECT_DOUBLE_EQ(hello["cycle_rate_hz"].get<double>(), 2000.0);
  ASSERT_TRUE(hello["geometry"].is_object()) << hello.dump();
  EXPECT_EQ(hello["geometry"]["base_joints"].size(), 6U);
  EXPECT_EQ(hello["geometry"]["platform_joints"].size(), 6U);
  EXPECT_EQ(hello["geometry"]["home_pose"].size(), 6U);
  EXPECT_EQ(hello["status"]["state"], "disabled");
  EXPECT_EQ(hello["commands"], false);
  ASSERT_TRUE(es.wait_for([](EventStream& e) { return e.count("sample") >= 60 && e.count("timing") >= 1; }, 30s))
      << es.count("sample") << " samples, " << es.count("timing") << " timing";
  std::uint64_t last = 0;
  bool first = true;
  for (const json& s : of(es, "sample")) {
    const auto c = s["cycle"].get<std::uint64_t>();
    EXPECT_EQ(c % 40, 0U) << c;
    if (!first) {
      EXPECT_GT(c, last);
    }
    last = c;
    first = false;
    EXPECT_EQ(s["error"].size(), 6U);
    EXPECT_EQ(s["current"].size(), 6U);
    EXPECT_EQ(s["inertia"].size(), 6U);
  }
  const json timing = of(es, "timing").front();
  EXPECT_TRUE(timing["latency_histogram"].is_array()) << timing.dump();
  // /api/status is pkmd's reply.
  httplib::Client c("127.0.0.1", port_);
  const auto st = c.Get("/api/status");
  ASSERT_TRUE(st);
  EXPECT_EQ(st->status, 200);
  EXPECT_EQ(json::parse(st->body)["state"], "disabled");
  // And commands are refused read-only, whatever is sent.
  const auto r = c.Post("/api/command", {{"Authorization", std::string("Bearer ") + kToken}}, R"({"cmd":"enable"})",
                        "application/json");
  EXPECT_EQ(r->status, 403);
  EXPECT_EQ(raw_status().value("state", ""), "disabled");
}

TEST_F(PkmWebWithPkmdCommands, EnableRunStopThroughTheWebMoveTheRealMachine) {
  EventStream es(port_);
  ASSERT_TRUE(es.wait_for([](EventStream& e) { return e.count("sample") >= 1; }, 20s)) << web_->log();
  json r = command(R"({"cmd":"enable"})");
  ASSERT_TRUE(r.is_object() && r.value("ok", false)) << r.dump();
  ASSERT_TRUE(es.wait_for(
      [](EventStream& e) { return e.count("sample", [](const json& s) { return s["state"] == "enabled"; }) >= 1; },
      30s))
      << log_excerpt();
  r = command(R"({"cmd":"run","trajectory":"benchmark"})");
  ASSERT_TRUE(r.is_object() && r.value("ok", false)) << r.dump();
  ASSERT_TRUE(r["motion"].is_object()) << r.dump();
  const auto id = r["motion"]["id"];
  ASSERT_TRUE(es.wait_for(
      [](EventStream& e) {
        return e.count("sample", [](const json& s) { return s["state"] == "moving" && s["motion"].is_object(); }) >= 5;
      },
      30s));
  r = command(R"({"cmd":"stop"})");
  ASSERT_TRUE(r.is_object() && r.value("ok", false)) << r.dump();
  ASSERT_TRUE(es.wait_for(
      [&](EventStream& e) {
        for (const json& ev : of(e, "event", "motion_ended"))
          if (ev["id"] == id) return true;
        return false;
      },
      30s))
      << es.raw().substr(0, 2000);
  for (const json& ev : of(es, "event", "motion_ended"))
    if (ev["id"] == id) {
      EXPECT_EQ(ev["outcome"], "stopped") << ev.dump();
    }
  EXPECT_EQ(of(es, "event", "motion_started").size(), 1U);
  // A refusal by pkmd is answered as pkmd's reply (ok false, with its code), not an HTTP error.
  r = command(R"({"cmd":"mode","mode":"pid"})");
  ASSERT_TRUE(r.is_object());
  // pkmd takes a mode change at standstill: wait for it, then the mode is in the stream.
  ASSERT_TRUE(wait_status([](const json& s) { return s.value("standstill", false); }, 30s).value("standstill", false));
  r = command(R"({"cmd":"mode","mode":"pid"})");
  ASSERT_TRUE(r.is_object() && r.value("ok", false)) << r.dump();
  ASSERT_TRUE(es.wait_for(
      [](EventStream& e) { return e.count("sample", [](const json& s) { return s["mode"] == "pid"; }) >= 1; }, 30s));
  r = command(R"({"cmd":"disable"})");
  ASSERT_TRUE(r.is_object() && r.value("ok", false)) << r.dump();
  ASSERT_TRUE(wait_status([](const json& s) { return is_state(s, "disabled"); }, 30s).value("state", "") == "disabled");
  EXPECT_NE(web_->log().find("command {\"cmd\":\"stop\"}"), std::string::npos) << "commands are logged";
}

class PkmWebWithPkmdFault : public PkmWebWithPkmd {
 protected:
  // A drive fault in the in-process plant at 12 s of machine time (after the set-up, on a loaded machine too)
  // (tests/process/fault_test.cpp).
  std::string adjust_config(std::string text) const override {
    return replace_once(std::move(text), "plant:\n",
                        "plant:\n  faults:\n    - {at: 12.0, kind: drive_fault, drive: 2, value: 0x2310}\n");
  }
};

TEST_F(PkmWebWithPkmdFault, AFaultReachesTheBrowserAsPkmdReportsItAndEnableClearsIt) {
  EventStream es(port_);
  ASSERT_TRUE(es.wait_for([](EventStream& e) { return e.count("sample") >= 1; }, 20s)) << web_->log();
  ASSERT_NO_FATAL_FAILURE(enable());
  ASSERT_TRUE(es.wait_for([](EventStream& e) { return !of(e, "event", "fault").empty(); }, 60s))
      << es.raw().substr(0, 4000) << "\n"
      << log_excerpt();
  const json f = of(es, "event", "fault").front();
  EXPECT_EQ(f["code"], "drive_fault") << f.dump();
  EXPECT_NE(f.value("message", "").find("drive 3"), std::string::npos) << f.dump();
  ASSERT_TRUE(es.wait_for(
      [](EventStream& e) {
        return e.count("sample",
                       [](const json& s) { return s["fault"] == "drive_fault" && s["state"] == "faulted"; }) >= 1;
      },
      30s));
  ASSERT_NO_FATAL_FAILURE(enable());  // the injected fault is one-shot: enable clears it
  ASSERT_TRUE(es.wait_for(
      [](EventStream& e) {
        const auto samples = of(e, "sample");
        return !samples.empty() && samples.back()["fault"].is_null() && samples.back()["state"] == "enabled";
      },
      30s));
}

TEST_F(PkmWebWithPkmd, PkmdRestartingUnderALiveViewIsToldAndTheViewResumes) {
  EventStream es(port_);
  ASSERT_TRUE(es.wait_for([](EventStream& e) { return e.count("sample") >= 1; }, 20s)) << web_->log();
  pkmd_->terminate();
  ASSERT_TRUE(es.wait_for(
      [](EventStream& e) { return e.count("upstream", [](const json& u) { return u["connected"] == false; }) >= 1; },
      30s));
  const std::size_t before = es.count("sample");
  pkmd_ = std::make_unique<PkmdProcess>(config_, socket_, dir_.file("pkmd2.log"),
                                        std::vector<std::string>{"--record-dir", dir_.path()});
  pkmd_->start();
  ASSERT_TRUE(pkmd_->wait_until_answering(15s)) << pkmd_->log();
  ASSERT_TRUE(es.wait_for(
      [](EventStream& e) { return e.count("upstream", [](const json& u) { return u["connected"] == true; }) >= 1; },
      30s))
      << web_->log();
  ASSERT_TRUE(es.wait_for([&](EventStream& e) { return e.count("sample") > before + 10; }, 30s));
  EXPECT_TRUE(web_->running());
}

}  // namespace
}  // namespace pkmd::process_test
