// SPDX-License-Identifier: Apache-2.0
// pkm-web as a process against the fake pkmd (fake_pkmd.hpp): the listen checks and exit
// codes, the page and its assets, 404 elsewhere, the event stream (hello, pkmd's lines
// verbatim, pkmd going away and coming back), commands refused without --allow-commands or the
// token and answered with them, the view limit, a browser that never reads, the token file's
// checks, shutdown.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <nlohmann/json.hpp>
#include <algorithm>
#include <cstdio>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "fake_pkmd.hpp"
#include "temp_dir.hpp"
#include "web_process.hpp"

#ifndef PKM_WEB_ASSETS
#error "PKM_WEB_ASSETS (the source's web/ directory) must be defined by the build"
#endif
#ifndef PKM_WEB_JS_DIR
#define PKM_WEB_JS_DIR "/usr/share/javascript"
#endif

namespace pkmd::web::test {
namespace {

using nlohmann::json;
constexpr const char* kToken = "test-token-0123456789abcdef";

class PkmWeb : public ::testing::Test {
 protected:
  // Extra arguments (override in a fixture).
  virtual std::vector<std::string> extra_args() { return {}; }

  std::vector<std::string> base_args() {
    return {"--socket",     socket_,    "--listen",     "127.0.0.1:0", "--assets",
            PKM_WEB_ASSETS, "--js-dir", PKM_WEB_JS_DIR, "--rate",      "50"};
  }

  void SetUp() override {
    fake_.start();
    std::vector<std::string> args = base_args();
    for (auto& a : extra_args()) args.push_back(a);
    web_ = std::make_unique<WebProcess>(args, dir_.file("pkm-web.log"));
    web_->start();
    port_ = web_->wait_port();
    ASSERT_GT(port_, 0) << "pkm-web did not say its port\n" << web_->log();
    ASSERT_TRUE(FakePkmd::wait_for([&] { return fake_.subscribers() == 1; }, 10s)) << web_->log();
  }

  void TearDown() override {
    if (web_) {
      web_->terminate();
      if (web_->was_killed()) ADD_FAILURE() << "pkm-web did not end within 15 s of SIGTERM";
      if (HasFailure()) std::cerr << "---- pkm-web log ----\n" << web_->log() << "---- end ----\n";
    }
  }

  httplib::Client client() {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(15, 0);
    return c;
  }

  httplib::Result post_command(const std::string& body, const std::string& token = kToken,
                               httplib::Headers extra = {}) {
    httplib::Client c = client();
    if (!token.empty()) extra.emplace("Authorization", "Bearer " + token);
    return c.Post("/api/command", extra, body, "application/json");
  }

  pkmd::test::TempDir dir_{"pkm-web-process"};
  std::string socket_ = dir_.file("pkmd.sock");
  FakePkmd fake_{socket_};
  std::unique_ptr<WebProcess> web_;
  int port_ = 0;
};

TEST_F(PkmWeb, ServesThePageAndItsAssetsWithTheSecurityHeaders) {
  httplib::Client c = client();
  const auto page = c.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_EQ(page->get_header_value("Content-Type"), "text/html; charset=utf-8");
  EXPECT_EQ(page->body, slurp(std::string(PKM_WEB_ASSETS) + "/index.html"));
  EXPECT_NE(page->get_header_value("Content-Security-Policy").find("default-src 'self'"), std::string::npos);
  EXPECT_EQ(page->get_header_value("X-Content-Type-Options"), "nosniff");
  EXPECT_FALSE(page->has_header("Access-Control-Allow-Origin"));
  const std::vector<std::pair<std::string, std::string>> assets = {
      {"/assets/pkm-web.js", std::string(PKM_WEB_ASSETS) + "/pkm-web.js"},
      {"/assets/pkm-web.css", std::string(PKM_WEB_ASSETS) + "/pkm-web.css"},
      {"/assets/three.min.js", std::string(PKM_WEB_JS_DIR) + "/three/three.min.js"},
      {"/assets/dygraph.min.js", std::string(PKM_WEB_JS_DIR) + "/dygraphs/dygraph.min.js"},
      {"/assets/dygraph.min.css", std::string(PKM_WEB_JS_DIR) + "/dygraphs/dygraph.min.css"},
  };
  for (const auto& [url, file] : assets) {
    // A browser asks for compression; the bytes go out as they are (no CPU spent on it).
    const auto r = c.Get(url, {{"Accept-Encoding", "gzip, deflate, br"}});
    ASSERT_TRUE(r) << url;
    EXPECT_EQ(r->status, 200) << url;
    EXPECT_FALSE(r->has_header("Content-Encoding")) << url;
    EXPECT_EQ(r->body, slurp(file)) << url;
    EXPECT_EQ(r->get_header_value("X-Content-Type-Options"), "nosniff");
    // The entity tag makes a reload cheap.
    const auto again = c.Get(url, {{"If-None-Match", r->get_header_value("ETag")}});
    ASSERT_TRUE(again);
    EXPECT_EQ(again->status, 304) << url;
    EXPECT_TRUE(again->body.empty());
  }
  const auto head = c.Head("/assets/pkm-web.js");
  ASSERT_TRUE(head);
  EXPECT_EQ(head->status, 200);
  EXPECT_TRUE(head->body.empty());
}

TEST_F(PkmWeb, AnythingElseIs404AndTraversalNeverReachesAFile) {
  httplib::Client c = client();
  for (const char* p : {"/nothing", "/index.html", "/assets/", "/etc/passwd", "/api", "/assets/three/three.min.js"}) {
    const auto r = c.Get(p);
    ASSERT_TRUE(r) << p;
    EXPECT_EQ(r->status, 404) << p;
    EXPECT_EQ(r->get_header_value("Content-Type"), "application/json");
  }
  // Raw targets no client would send: 400 or 404, and never a file's bytes.
  for (const std::string& t :
       std::vector<std::string>{"/assets/../../../../etc/passwd", "/assets/%2e%2e/%2e%2e/etc/passwd",
                                "/assets/%252e%252e%252fetc%252fpasswd", "//etc/passwd",
                                "/assets/..%5c..%5cetc%5cpasswd", "/assets/..\\..\\etc\\passwd",
                                "/assets/pkm-web.js%00", "/%c0%ae%c0%ae/etc/passwd", std::string(4001, '/')}) {
    std::string resp;
    std::string req = "GET ";
    req += t;
    req += " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
    const int st = raw_status(port_, req, &resp);
    EXPECT_TRUE(st == 400 || st == 404 || st == 414) << t << " -> " << st;
    EXPECT_EQ(resp.find("root:"), std::string::npos) << t;
  }
  std::string resp;
  std::string with_nul = "GET /assets/pkm-web.js";
  with_nul += '\0';
  with_nul += "/../x HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
  const int nul = raw_status(port_, with_nul, &resp);
  EXPECT_TRUE(nul == 400 || nul == 404 || nul == 0) << nul;
  EXPECT_EQ(raw_status(port_, "GET http://127.0.0.1/ HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"), 400);
  EXPECT_EQ(raw_status(port_, "BREW / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"), 400);
  EXPECT_EQ(raw_status(port_, "DELETE / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"), 405);
  EXPECT_EQ(raw_status(port_, "GET / HTTP/1.1\r\nHost: evil.example\r\n\r\n"), 403);
  EXPECT_EQ(raw_status(port_, "GET / HTTP/1.1\r\nHost: localhost:9999\r\n\r\n"), 200);  // an SSH tunnel's port
  EXPECT_EQ(raw_status(port_, "GET / HTTP/1.1\r\n\r\n"), 400);
  EXPECT_EQ(raw_status(port_, "GET / HTTP/1.1\r\nHost: a\r\nHost: b\r\n\r\n"), 400);
  // Oversized heads and bodies.
  EXPECT_EQ(raw_status(port_, "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX: " + std::string(20000, 'x') + "\r\n\r\n"), 400);
  EXPECT_EQ(raw_status(port_,
                       "POST /api/command HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                       "Content-Length: 5000\r\n\r\n" +
                           std::string(5000, ' ')),
            413);
  // Still serving after all that.
  EXPECT_EQ(c.Get("/")->status, 200);
}

// VmRSS of a process [kB] (0 when unreadable).
std::size_t rss_kb(pid_t pid) {
  std::istringstream in(slurp("/proc/" + std::to_string(pid) + "/status"));
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stoul(line.substr(6));
  return 0;
}

TEST_F(PkmWeb, AClientStreamingHeadersIsCutOffAndMemoryStaysBounded) {
  // httplib limits a header line's length but not how many there are: before pkm-web bounded
  // each request, this grew the process by about 100 MB/s.
  const std::size_t before = rss_kb(web_->pid());
  UniqueFd s = tcp_connect(port_);
  ASSERT_TRUE(s);
  ASSERT_TRUE(send_all(s.get(), "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n"));
  const std::string line = "X-Pad: " + std::string(4000, 'a') + "\r\n";
  std::size_t sent = 0;
  const auto end = Clock::now() + 3s;
  while (Clock::now() < end && sent < (std::size_t{64} << 20)) {
    pollfd p{s.get(), POLLOUT, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    const ssize_t n = ::send(s.get(), line.data(), line.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n <= 0) break;  // pkm-web has closed it
    sent += static_cast<std::size_t>(n);
  }
  const std::string reply = read_some(s.get(), 10s);
  EXPECT_TRUE(reply.empty() || reply.rfind("HTTP/1.1 400", 0) == 0) << reply.substr(0, 200);
  const std::size_t after = rss_kb(web_->pid());
  EXPECT_LT(after, before + 20 * 1024) << "RSS " << before << " -> " << after << " kB after " << sent << " bytes";
  EXPECT_EQ(client().Get("/")->status, 200);
}

TEST_F(PkmWeb, AClientTricklingItsRequestIsLetGoAfterTheDeadline) {
  UniqueFd s = tcp_connect(port_);
  ASSERT_TRUE(s);
  const std::string req = "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ";
  const auto start = Clock::now();
  bool closed = false;
  // One byte every 300 ms: every read makes progress, so only the request's deadline (10 s) ends it.
  for (int i = 0; i < 200 && !closed; ++i) {
    const char c = i < static_cast<int>(req.size()) ? req[static_cast<std::size_t>(i)] : 'x';
    if (::send(s.get(), &c, 1, MSG_NOSIGNAL) != 1) closed = true;
    pollfd p{s.get(), POLLIN, 0};
    if (::poll(&p, 1, 300) > 0) closed = true;  // a 400, or the end: pkm-web gave up on it
  }
  // Without the deadline the client would hold its worker for all 200 bytes (60 s) and more.
  EXPECT_TRUE(closed) << "still connected after "
                      << std::chrono::duration_cast<std::chrono::seconds>(Clock::now() - start).count() << " s";
}

TEST_F(PkmWeb, TheStreamStartsWithHelloAndCarriesPkmdsLinesVerbatim) {
  EventStream es(port_);
  ASSERT_TRUE(es.wait_for([](EventStream& e) { return e.count("hello") >= 1; })) << es.raw();
  const auto ev = es.json_events();
  const json& hello = ev[0];
  EXPECT_EQ(es.data()[0].rfind(R"({"stream":"hello",)", 0), 0U);
  EXPECT_EQ(hello["rate_hz"], 50.0);
  EXPECT_EQ(hello["decimation"], 40);
  EXPECT_EQ(hello["cycle_rate_hz"], 2000.0);
  EXPECT_EQ(hello["geometry"]["platform_joints"].size(), 6U);
  EXPECT_EQ(hello["status"]["state"], "disabled");
  EXPECT_EQ(hello["commands"], false);
  EXPECT_EQ(hello["upstream_connected"], true);
  EXPECT_EQ(es.raw().rfind("retry: 2000\n\n", 0), 0U);
  std::vector<std::string> sent;
  for (std::uint64_t i = 0; i < 300; ++i) sent.push_back(fake_sample(i * 40));
  sent.push_back(R"({"stream":"event","cycle":12000,"t":6,"event":"state","state":"enabled"})");
  sent.push_back(R"({"stream":"lost","samples":3,"events":0,"total_samples":3,"total_events":0})");
  for (const auto& l : sent) fake_.emit(l);
  ASSERT_TRUE(es.wait_for([&](EventStream& e) { return e.data().size() >= 1 + sent.size(); })) << es.data().size();
  auto got = es.data();
  got.erase(got.begin());
  ASSERT_EQ(got.size(), sent.size());
  for (std::size_t i = 0; i < sent.size(); ++i) ASSERT_EQ(got[i], sent[i]) << i;
  // /api/status: pkmd's reply.
  const auto st = client().Get("/api/status");
  ASSERT_TRUE(st);
  EXPECT_EQ(st->status, 200);
  EXPECT_EQ(st->get_header_value("Cache-Control"), "no-store");
  const json s = json::parse(st->body);
  EXPECT_EQ(s["state"], "disabled");
  EXPECT_EQ(s["ok"], true);
}

TEST_F(PkmWeb, PkmdGoingAwayIsToldAndTheStreamResumesWhenItIsBack) {
  EventStream es(port_);
  ASSERT_TRUE(es.wait_for([](EventStream& e) { return e.count("hello") >= 1; }));
  fake_.stop();
  ASSERT_TRUE(es.wait_for([](EventStream& e) {
    return e.count("upstream", [](const json& j) { return j["connected"] == false; }) == 1;
  })) << es.raw();
  EXPECT_EQ(client().Get("/api/status")->status, 503);
  // A browser that comes meanwhile learns it at once.
  EventStream late(port_);
  ASSERT_TRUE(late.wait_for([](EventStream& e) { return e.data().size() >= 2; }));
  EXPECT_EQ(late.json_events()[0]["upstream_connected"], false);
  EXPECT_EQ(late.json_events()[1], json::parse(R"({"stream":"upstream","connected":false})"));
  fake_.start();
  ASSERT_TRUE(FakePkmd::wait_for([&] { return fake_.subscribers() == 1; }, 15s)) << web_->log();
  ASSERT_TRUE(es.wait_for(
      [](EventStream& e) { return e.count("upstream", [](const json& j) { return j["connected"] == true; }) == 1; }));
  fake_.emit(fake_sample(80000));
  ASSERT_TRUE(es.wait_for([](EventStream& e) { return e.count("sample") == 1; }));
  ASSERT_TRUE(late.wait_for([](EventStream& e) { return e.count("sample") == 1; }));
}

TEST_F(PkmWeb, CommandsAreRefusedWithoutAllowCommands) {
  for (const char* body : {R"({"cmd":"stop"})", R"({"cmd":"enable"})", R"({"cmd":"move"})"}) {
    const auto r = post_command(body);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 403) << body;
  }
  EXPECT_TRUE(fake_.requests("stop").empty());
  EXPECT_TRUE(fake_.requests("enable").empty());
}

TEST_F(PkmWeb, AtMostEightViewsAndAFreedOneCanBeTakenAgain) {
  std::vector<std::unique_ptr<EventStream>> views;
  for (int i = 0; i < 8; ++i) views.push_back(std::make_unique<EventStream>(port_));
  for (auto& v : views) ASSERT_TRUE(v->wait_for([](EventStream& e) { return e.count("hello") >= 1; }));
  EventStream ninth(port_);
  ASSERT_TRUE(ninth.wait_for([](EventStream& e) { return e.ended(); }));
  EXPECT_EQ(ninth.status(), 503);
  // Ordinary requests are still served while eight streams hold their workers.
  EXPECT_EQ(client().Get("/")->status, 200);
  EXPECT_EQ(client().Get("/api/status")->status, 200);
  views.front()->close();
  views.erase(views.begin());
  // The slot is free once pkm-web notices (its next keep-alive write fails).
  bool again = false;
  for (int attempt = 0; attempt < 20 && !again; ++attempt) {
    EventStream tenth(port_);
    tenth.wait_for([](EventStream& e) { return e.ended() || e.count("hello") >= 1; });
    again = tenth.count("hello") >= 1;
    if (!again) std::this_thread::sleep_for(500ms);
  }
  EXPECT_TRUE(again);
}

TEST_F(PkmWeb, ABrowserThatDoesNotReadLosesLinesButSlowsNoOneElse) {
  // A stalled browser: asks for the stream, then never reads (a small receive buffer).
  UniqueFd stalled = tcp_connect(port_, 4096);
  ASSERT_TRUE(stalled);
  const int stalled_port = local_port(stalled.get());
  ASSERT_TRUE(send_all(stalled.get(), "GET /api/stream HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"));
  EventStream reader(port_);
  ASSERT_TRUE(reader.wait_for([](EventStream& e) { return e.count("hello") >= 1; }));
  // 5000 samples of about 600 bytes at 1000 lines/s: far more than the stalled browser's
  // socket and queue hold, little for a browser that reads.
  const int n = 5000;
  for (int i = 0; i < n; ++i) {
    fake_.emit(fake_sample(static_cast<std::uint64_t>(i) * 2, "enabled", nullptr, 200));
    if (i % 10 == 9) std::this_thread::sleep_for(10ms);
  }
  ASSERT_TRUE(reader.wait_for([&](EventStream& e) { return e.count("sample") >= static_cast<std::size_t>(n); }, 60s))
      << reader.count("sample");
  std::vector<std::uint64_t> cycles;
  for (const json& e : reader.json_events())
    if (e.value("stream", std::string()) == "sample") cycles.push_back(e["cycle"].get<std::uint64_t>());
  ASSERT_EQ(cycles.size(), static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) ASSERT_EQ(cycles[i], static_cast<std::uint64_t>(i) * 2);
  EXPECT_EQ(reader.count("lost"), 0U);
  // pkm-web kept reading pkmd all along (pkmd's buffer for it never grew).
  EXPECT_LT(fake_.max_backlog(), std::size_t{1} << 20);
  // The stalled browser lost lines, and pkm-web says how many when it lets it go.
  stalled.reset();
  const std::regex closed("live view of 127\\.0\\.0\\.1:" + std::to_string(stalled_port) +
                          " closed: [0-9]+ lines sent, ([0-9]+) lost");
  std::smatch m;
  std::string log;
  ASSERT_TRUE(FakePkmd::wait_for(
      [&] {
        log = web_->log();
        return std::regex_search(log, m, closed);
      },
      30s))
      << log;
  EXPECT_GT(std::stoull(m[1]), 0U) << m[0];
}

// A figure, not a check of speed: how long a line takes from pkmd's socket to a browser (here
// the fake's send to the test's HTTP client), at 50 Hz with two views. Printed and recorded
// (ctest's XML); only the delivery itself is asserted.
TEST_F(PkmWeb, LatencyFromPkmdToTheBrowserIsMeasured) {
  EventStream a(port_), b(port_);
  ASSERT_TRUE(a.wait_for([](EventStream& e) { return e.count("hello") >= 1; }));
  ASSERT_TRUE(b.wait_for([](EventStream& e) { return e.count("hello") >= 1; }));
  const std::size_t skip = a.data().size();
  const int n = 150;
  std::vector<Clock::time_point> sent;
  for (int i = 0; i < n; ++i) {
    sent.push_back(Clock::now());
    fake_.emit(fake_sample(static_cast<std::uint64_t>(i) * 40));
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(a.wait_for([&](EventStream& e) { return e.data().size() >= skip + n; }, 30s));
  const auto times = a.times();
  std::vector<double> ms;
  for (int i = 0; i < n; ++i)
    ms.push_back(
        std::chrono::duration<double, std::milli>(times[skip + static_cast<std::size_t>(i)] - sent[i]).count());
  std::sort(ms.begin(), ms.end());
  const double p50 = ms[ms.size() / 2], p99 = ms[ms.size() * 99 / 100], mx = ms.back();
  std::printf("pkm-web latency pkmd -> browser at 50 Hz, 2 views: median %.2f ms, p99 %.2f ms, max %.2f ms\n", p50, p99,
              mx);
  RecordProperty("latency_median_ms", std::to_string(p50));
  RecordProperty("latency_p99_ms", std::to_string(p99));
  RecordProperty("latency_max_ms", std::to_string(mx));
}

TEST_F(PkmWeb, SigtermEndsItCleanlyWithViewsOpen) {
  EventStream a(port_), b(port_);
  ASSERT_TRUE(a.wait_for([](EventStream& e) { return e.count("hello") >= 1; }));
  ASSERT_TRUE(b.wait_for([](EventStream& e) { return e.count("hello") >= 1; }));
  web_->signal(SIGTERM);
  ASSERT_TRUE(web_->wait_exit(10s)) << web_->log();
  EXPECT_EQ(web_->exit_code(), 0);
  EXPECT_TRUE(a.wait_for([](EventStream& e) { return e.ended(); }));
}

TEST_F(PkmWeb, SigintEndsItCleanly) {
  web_->signal(SIGINT);
  ASSERT_TRUE(web_->wait_exit(10s));
  EXPECT_EQ(web_->exit_code(), 0);
}

TEST_F(PkmWeb, ASecondInstanceOnTheSamePortFails) {
  const RunResult r = run_web({"--socket", socket_, "--listen", "127.0.0.1:" + std::to_string(port_), "--assets",
                               PKM_WEB_ASSETS, "--js-dir", PKM_WEB_JS_DIR},
                              dir_.file("second.log"));
  EXPECT_EQ(r.exit_code, 71) << r.log;  // EX_OSERR: bind refused
  EXPECT_NE(r.log.find("cannot listen"), std::string::npos) << r.log;
  EXPECT_EQ(client().Get("/")->status, 200);  // the first one keeps serving
}

// ---- commands enabled --------------------------------------------------------------------

class PkmWebCommands : public PkmWeb {
 protected:
  std::vector<std::string> extra_args() override {
    const std::string t = dir_.write("token", std::string(kToken) + "\n");
    ::chmod(t.c_str(), 0600);
    return {"--allow-commands", "--token-file", t};
  }
};

TEST_F(PkmWebCommands, RefusedWithoutOrWithAWrongTokenAnsweredWithIt) {
  EXPECT_EQ(post_command(R"({"cmd":"stop"})", "")->status, 403);
  EXPECT_EQ(post_command(R"({"cmd":"stop"})", "wrong-token-0123456789")->status, 403);
  EXPECT_EQ(post_command(R"({"cmd":"stop"})", std::string(kToken) + "x")->status, 403);
  EXPECT_TRUE(fake_.requests("stop").empty());
  const auto r = post_command(R"({"cmd":"stop"})");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Cache-Control"), "no-store");
  const json reply = json::parse(r->body);
  EXPECT_EQ(reply["ok"], true);
  EXPECT_EQ(reply["message"], "fake stop");
  const auto stops = fake_.requests("stop");
  ASSERT_EQ(stops.size(), 1U);
  EXPECT_EQ(stops[0].size(), 2U);  // {"cmd":"stop","id":N}: nothing of the browser's but the command
  EXPECT_EQ(post_command(R"({"cmd":"mode","mode":"pid"})")->status, 200);
  EXPECT_EQ(fake_.requests("mode").at(0)["mode"], "pid");
  EXPECT_EQ(post_command(R"({"cmd":"run"})")->status, 200);
  EXPECT_EQ(fake_.requests("run").at(0)["trajectory"], "benchmark");
  // The hello says commands are on.
  EventStream es(port_);
  ASSERT_TRUE(es.wait_for([](EventStream& e) { return e.count("hello") >= 1; }));
  EXPECT_EQ(es.json_events()[0]["commands"], true);
}

TEST_F(PkmWebCommands, OnlyTheFiveCommandsReachPkmd) {
  for (const char* body : {R"({"cmd":"move","pose":[0,0,0.8,0,0,0]})", R"({"cmd":"run","file":"/etc/passwd"})",
                           R"({"cmd":"record","action":"start","file":"/tmp/x"})", R"({"cmd":"reload"})",
                           R"({"cmd":"stop","id":"x"})", "not json", R"({"cmd":"stop"}{"cmd":"enable"})"}) {
    const auto r = post_command(body);
    ASSERT_TRUE(r) << body;
    EXPECT_EQ(r->status, 400) << body;
  }
  const auto form = client().Post("/api/command", {{"Authorization", std::string("Bearer ") + kToken}},
                                  R"({"cmd":"stop"})", "text/plain");
  EXPECT_EQ(form->status, 415);
  const auto cross = post_command(R"({"cmd":"stop"})", kToken, {{"Origin", "http://evil.example"}});
  EXPECT_EQ(cross->status, 403);
  EXPECT_EQ(post_command(std::string(5000, ' '))->status, 413);
  for (const char* cmd : {"move", "run", "record", "reload", "stop", "enable"})
    EXPECT_TRUE(fake_.requests(cmd).empty()) << cmd;
}

TEST_F(PkmWebCommands, ACommandWithoutPkmdIs503) {
  fake_.stop();
  ASSERT_TRUE(FakePkmd::wait_for([&] { return client().Get("/api/status")->status == 503; }, 15s));
  const auto r = post_command(R"({"cmd":"stop"})");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 503);
}

// ---- refusals at start-up ----------------------------------------------------------------

class PkmWebStart : public ::testing::Test {
 protected:
  RunResult run(std::vector<std::string> args, const std::string& assets = PKM_WEB_ASSETS) {
    std::vector<std::string> all = {"--socket", dir_.file("pkmd.sock"), "--assets", assets, "--js-dir", PKM_WEB_JS_DIR};
    all.insert(all.end(), args.begin(), args.end());
    return run_web(all, dir_.file("run" + std::to_string(++runs_) + ".log"));
  }
  std::string token_file(const std::string& text, mode_t mode) {
    const std::string p = dir_.write("token" + std::to_string(++runs_), text);
    ::chmod(p.c_str(), mode);
    return p;
  }
  pkmd::test::TempDir dir_{"pkm-web-start"};
  int runs_ = 0;
};

TEST_F(PkmWebStart, ANonLoopbackAddressIsRefusedWithExit2) {
  for (const char* a : {"0.0.0.0:0", "[::]:0", "192.168.1.10:8080", "10.1.2.3:80"}) {
    const RunResult r = run({"--listen", a});
    EXPECT_EQ(r.exit_code, 2) << a << "\n" << r.log;
    EXPECT_NE(r.log.find("not a loopback address"), std::string::npos) << r.log;
    EXPECT_NE(r.log.find("--allow-remote"), std::string::npos) << r.log;
  }
}

TEST_F(PkmWebStart, AllowRemoteListensWithAWarning) {
  WebProcess p({"--socket", dir_.file("pkmd.sock"), "--assets", PKM_WEB_ASSETS, "--js-dir", PKM_WEB_JS_DIR, "--listen",
                "0.0.0.0:0", "--allow-remote"},
               dir_.file("remote.log"));
  p.start();
  const int port = p.wait_port();
  ASSERT_GT(port, 0) << p.log();
  EXPECT_NE(p.log().find("--allow-remote"), std::string::npos);
  // Any Host is accepted then (the machine's own name, say); tested over loopback only.
  EXPECT_EQ(raw_status(port, "GET / HTTP/1.1\r\nHost: controller.lan:8080\r\n\r\n"), 200);
  p.terminate();
  EXPECT_EQ(p.exit_code(), 0);
}

TEST_F(PkmWebStart, UsageErrorsExit2) {
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"--listen", "nonsense"},
           {"--listen", "127.0.0.1:99999"},
           {"--listen", "example.com:80"},
           {"--rate", "0"},
           {"--rate", "nan"},
           {"--rate", "1e9"},
           {"--token", kToken},   // never on the command line: no such option
           {"--allow-commands"},  // without a token file
           {"--max-views", "0"},
           {"--bogus"},
           {"--token-file", ""},  // an empty path names no file (it was taken as none given)
       }) {
    const RunResult r = run(args);
    EXPECT_EQ(r.exit_code, 2) << args[0] << "\n" << r.log;
  }
  EXPECT_EQ(run({"--help"}).exit_code, 0);
  // The socket path is checked before anything runs: empty, or longer than a Unix socket
  // address (107 bytes), it was logged once and pkm-web served a page that could never connect.
  for (const std::string& s : {std::string(), dir_.file(std::string(120, 's'))}) {
    const RunResult r =
        run_web({"--socket", s, "--assets", PKM_WEB_ASSETS, "--js-dir", PKM_WEB_JS_DIR, "--listen", "127.0.0.1:0"},
                dir_.file("socket" + std::to_string(++runs_) + ".log"));
    EXPECT_EQ(r.exit_code, 2) << s.size() << " bytes\n" << r.log;
    EXPECT_NE(r.log.find("--socket"), std::string::npos) << r.log;
  }
}

// A --socket naming a regular file, a directory or a FIFO is said to be one, not "connection
// refused" as for a pkmd that is not running (which is what connect() answers to all three).
TEST_F(PkmWebStart, ASocketPathThatIsNoSocketIsNamedForWhatItIs) {
  const std::string fifo = dir_.file("fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const auto& [path, what] :
       std::vector<std::pair<std::string, std::string>>{{dir_.write("file", "x"), "a regular file, not a socket"},
                                                        {dir_.path(), "a directory, not a socket"},
                                                        {fifo, "not a socket (a FIFO or a device"}}) {
    WebProcess p({"--socket", path, "--assets", PKM_WEB_ASSETS, "--js-dir", PKM_WEB_JS_DIR, "--listen", "127.0.0.1:0"},
                 dir_.file("nosock" + std::to_string(++runs_) + ".log"));
    p.start();
    ASSERT_GT(p.wait_port(), 0) << p.log();
    EXPECT_TRUE(FakePkmd::wait_for([&] { return p.log().find(what) != std::string::npos; }, 10s)) << p.log();
    EXPECT_EQ(p.log().find("Connection refused"), std::string::npos) << p.log();
    p.terminate();
    EXPECT_EQ(p.exit_code(), 0);
  }
}

TEST_F(PkmWebStart, TheTokenFileMustBePrivateRegularAndSane) {
  const std::string good = std::string(kToken) + "\n";
  // 78 (EX_CONFIG) for a file that is there but will not do, 66 (EX_NOINPUT) for none to read.
  for (const auto& [f, code] : std::vector<std::pair<std::string, int>>{{token_file(good, 0644), 78},
                                                                        {token_file(good, 0606), 78},
                                                                        {token_file("short\n", 0600), 78},
                                                                        {token_file("", 0600), 78},
                                                                        {token_file(std::string(5000, 'a'), 0600), 78},
                                                                        {dir_.file("missing"), 66},
                                                                        {dir_.path(), 66},
                                                                        {std::string("/dev/null"), 66}}) {
    const RunResult r = run({"--listen", "127.0.0.1:0", "--allow-commands", "--token-file", f});
    EXPECT_EQ(r.exit_code, code) << f << "\n" << r.log;
    EXPECT_EQ(r.log.find(kToken), std::string::npos) << "the token must never be logged";
  }
}

TEST_F(PkmWebStart, ThePagesFilesMustBeThere) {
  const RunResult r = run({"--listen", "127.0.0.1:0"}, dir_.path());
  EXPECT_EQ(r.exit_code, 66) << r.log;  // EX_NOINPUT
  EXPECT_NE(r.log.find("index.html"), std::string::npos) << r.log;
}

TEST_F(PkmWebStart, MissingLibrariesOnlyWarn) {
  WebProcess p({"--socket", dir_.file("pkmd.sock"), "--assets", PKM_WEB_ASSETS, "--js-dir", dir_.path(), "--listen",
                "127.0.0.1:0"},
               dir_.file("nolibs.log"));
  p.start();
  const int port = p.wait_port();
  ASSERT_GT(port, 0) << p.log();
  EXPECT_NE(p.log().find("not served: /assets/three.min.js"), std::string::npos) << p.log();
  httplib::Client c("127.0.0.1", port);
  EXPECT_EQ(c.Get("/assets/three.min.js")->status, 404);
  EXPECT_EQ(c.Get("/")->status, 200);
}

}  // namespace
}  // namespace pkmd::web::test
