// SPDX-License-Identifier: Apache-2.0
// The DevTools-protocol client itself, on pages of its own (files in a temp dir): values by
// value, exceptions and endless scripts as errors, a promise that never settles bounded, a
// 10 MB value, a flood of events bounded, a navigation that never loads bounded, a PNG
// screenshot of a WebGL canvas, a browser killed under a call, every browser process gone
// after stop(); and against "browsers" of its own (shell scripts): one that never answers,
// one that floods without a message end, one that sends what is not JSON. The tests that need
// Chromium skip (never fail) where it is not installed.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include "devtools_client.hpp"
#include "temp_dir.hpp"

namespace pkmd::web_test {
namespace {

using Clock = std::chrono::steady_clock;

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(WebBrowserClient, Base64DecodesWithAndWithoutPadding) {
  EXPECT_EQ(base64_decode(""), std::string());
  EXPECT_EQ(base64_decode("Zg=="), std::string("f"));
  EXPECT_EQ(base64_decode("Zm8="), std::string("fo"));
  EXPECT_EQ(base64_decode("Zm9v"), std::string("foo"));
  EXPECT_EQ(base64_decode("AAEC/w=="), std::string("\x00\x01\x02\xff", 4));
  EXPECT_FALSE(base64_decode("Zm9"));   // not a multiple of 4
  EXPECT_FALSE(base64_decode("!!!!"));  // not the alphabet
}

TEST(WebBrowserClient, FindChromiumAnEmptyOverrideMeansNone) {
  const char* old = std::getenv("PKMD_CHROMIUM");
  const std::string saved = old ? old : "";
  ::setenv("PKMD_CHROMIUM", "", 1);
  EXPECT_FALSE(find_chromium());
  ::setenv("PKMD_CHROMIUM", "/nonexistent/chromium", 1);
  EXPECT_FALSE(find_chromium());
  if (old)
    ::setenv("PKMD_CHROMIUM", saved.c_str(), 1);
  else
    ::unsetenv("PKMD_CHROMIUM");
}

TEST(WebBrowserClient, AMissingBinaryIsAnErrorAndLeavesNothing) {
  test::TempDir dir("pkm-devtools");
  Browser b;
  BrowserOptions o;
  o.binary = dir.file("no-such-browser");
  o.work_dir = dir.path();
  EXPECT_NE(b.start(o), "");
  EXPECT_FALSE(b.running());
}

// A "browser" of the test's own: a shell script (the same start, pipes and process group).
std::string fake_browser(const test::TempDir& dir, const std::string& body) {
  const std::string p = dir.write("fake-browser", "#!/bin/sh\n" + body + "\n");
  if (::chmod(p.c_str(), 0755) != 0) throw std::runtime_error("chmod " + p);
  return p;
}

TEST(WebBrowserClient, ABrowserThatNeverAnswersIsBoundedAndKilled) {
  test::TempDir dir("pkm-devtools");
  Browser b;
  BrowserOptions o;
  o.binary = fake_browser(dir, "while :; do sleep 1; done");
  o.work_dir = dir.path();
  const auto t0 = Clock::now();
  const std::string e = b.start(o, 1s);
  EXPECT_NE(e.find("timeout"), std::string::npos) << e;
  EXPECT_LT(Clock::now() - t0, 10s);
  EXPECT_FALSE(b.running());
  // The script (its command line holds the profile path) and its sleep are gone.
  EXPECT_TRUE(live_with_argument("--user-data-dir=" + dir.path() + "/profile").empty());
}

TEST(WebBrowserClient, AFloodWithoutAMessageEndIsCutOffAtTheLimit) {
  test::TempDir dir("pkm-devtools");
  Browser b;
  BrowserOptions o;
  o.binary = fake_browser(dir, "exec yes >&4");  // "y\n" for ever, never a NUL
  o.work_dir = dir.path();
  const std::string e = b.start(o, 60s);
  EXPECT_NE(e.find("over"), std::string::npos) << e;
  EXPECT_FALSE(b.running());
}

TEST(WebBrowserClient, MessagesThatAreNotJsonAreDroppedAndCounted) {
  test::TempDir dir("pkm-devtools");
  Browser b;
  BrowserOptions o;
  // Two malformed messages, one that is JSON but no object, then nothing (the reply never comes).
  o.binary = fake_browser(dir, "printf 'not json\\000{\\000[1,2]\\000' >&4; while :; do sleep 1; done");
  o.work_dir = dir.path();
  const std::string e = b.start(o, 1s);
  EXPECT_NE(e.find("timeout"), std::string::npos) << e;
  EXPECT_EQ(b.malformed(), 3u);
}

class WebBrowserClientPage : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto bin = find_chromium();
    if (!bin) GTEST_SKIP() << "Chromium is not installed (scripts/setup --test-tools installs it)";
    BrowserOptions o;
    o.binary = *bin;
    o.work_dir = dir_.path();
    ASSERT_EQ(browser_.start(o), "");
    ASSERT_EQ(browser_.open_page(page_), "");
  }
  void TearDown() override {
    browser_.stop();
    if (HasFailure()) std::cerr << "---- browser log ----\n" << read_all(dir_.file("browser.log")) << "---- end ----\n";
  }
  // A page of the test's own, loaded from a file.
  void load(const std::string& html) {
    const std::string p = dir_.write("page.html", html);
    ASSERT_EQ(page_.navigate("file://" + p), "");
  }

  test::TempDir dir_{"pkm-devtools"};
  Browser browser_;
  Page page_;
};

TEST_F(WebBrowserClientPage, EvaluatesValuesExceptionsAndUndefined) {
  ASSERT_NO_FATAL_FAILURE(load("<p id=p>hello</p><script>window.t = {a: [1, 2.5, 'x'], b: null};</script>"));
  Evaluated v = page_.evaluate("window.t");
  ASSERT_TRUE(v.ok()) << v.error;
  EXPECT_EQ(v.value, json::parse(R"({"a":[1,2.5,"x"],"b":null})"));
  v = page_.evaluate("document.getElementById('p').textContent");
  ASSERT_TRUE(v.ok()) << v.error;
  EXPECT_EQ(v.value, "hello");
  v = page_.evaluate("undefined");
  ASSERT_TRUE(v.ok()) << v.error;
  EXPECT_TRUE(v.value.is_null());
  v = page_.evaluate("(() => { throw new Error('planted'); })()");
  EXPECT_FALSE(v.ok());
  EXPECT_NE(v.error.find("planted"), std::string::npos) << v.error;
  v = page_.evaluate("this is not javascript");
  EXPECT_FALSE(v.ok());
  v = page_.evaluate("Promise.resolve(41).then(x => x + 1)");
  ASSERT_TRUE(v.ok()) << v.error;
  EXPECT_EQ(v.value, 42);
  page_.evaluate("console.log('from the page', 7)");
  bool seen = false;
  for (const std::string& l : page_.take_console()) seen = seen || l.find("from the page 7") != std::string::npos;
  EXPECT_TRUE(seen);
}

TEST_F(WebBrowserClientPage, AnEndlessScriptIsEndedAndThePageStillAnswers) {
  ASSERT_NO_FATAL_FAILURE(load("<p>loop</p>"));
  const auto t0 = Clock::now();
  const Evaluated v = page_.evaluate("for (;;) {}", 500ms);
  EXPECT_FALSE(v.ok());
  EXPECT_LT(Clock::now() - t0, 15s);
  const Evaluated after = page_.evaluate("1 + 1");
  ASSERT_TRUE(after.ok()) << after.error;
  EXPECT_EQ(after.value, 2);
}

TEST_F(WebBrowserClientPage, APromiseThatNeverSettlesTimesOutAndLaterCallsWork) {
  ASSERT_NO_FATAL_FAILURE(load("<p>promise</p>"));
  const auto t0 = Clock::now();
  const Evaluated v = page_.evaluate("new Promise(() => {})", 300ms);
  EXPECT_FALSE(v.ok());
  EXPECT_NE(v.error.find("timeout"), std::string::npos) << v.error;
  EXPECT_LT(Clock::now() - t0, 10s);
  const Evaluated after = page_.evaluate("'still here'");
  ASSERT_TRUE(after.ok()) << after.error;
  EXPECT_EQ(after.value, "still here");
  // wait_until on a condition that never holds ends at its bound with the last value.
  const Evaluated never = page_.wait_until("false", 300ms);
  EXPECT_FALSE(never.ok());
  EXPECT_EQ(never.value, false);
}

TEST_F(WebBrowserClientPage, A10MegabyteValueArrivesWhole) {
  ASSERT_NO_FATAL_FAILURE(load("<p>big</p>"));
  const Evaluated v = page_.evaluate("'x'.repeat(10000000) + 'end'", 30s);
  ASSERT_TRUE(v.ok()) << v.error;
  ASSERT_TRUE(v.value.is_string());
  const std::string s = v.value.get<std::string>();
  EXPECT_EQ(s.size(), 10000003u);
  EXPECT_EQ(s.substr(s.size() - 4), "xend");
}

TEST_F(WebBrowserClientPage, ScreenshotOfAWebGLCanvasIsAPngOfTheViewport) {
  ASSERT_NO_FATAL_FAILURE(
      load("<body style='margin:0'><canvas id=c width=200 height=100></canvas><script>"
           "const gl = document.getElementById('c').getContext('webgl');"
           "window.webgl = !!gl; if (gl) { gl.clearColor(1, 0, 0, 1); gl.clear(gl.COLOR_BUFFER_BIT); }"
           "</script></body>"));
  const Evaluated gl = page_.evaluate("window.webgl");
  ASSERT_TRUE(gl.ok()) << gl.error;
  EXPECT_EQ(gl.value, true) << "no WebGL with --use-angle=swiftshader";
  const std::string png = dir_.file("shot.png");
  ASSERT_EQ(page_.screenshot(png), "");
  const std::string bytes = read_all(png);
  ASSERT_GT(bytes.size(), 24u);
  EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  // IHDR: width and height, big-endian, at bytes 16..23: the viewport set by open_page.
  auto be32 = [&](std::size_t at) {
    return (static_cast<unsigned>(static_cast<unsigned char>(bytes[at])) << 24) |
           (static_cast<unsigned>(static_cast<unsigned char>(bytes[at + 1])) << 16) |
           (static_cast<unsigned>(static_cast<unsigned char>(bytes[at + 2])) << 8) |
           static_cast<unsigned>(static_cast<unsigned char>(bytes[at + 3]));
  };
  EXPECT_EQ(be32(16), 1400u);
  EXPECT_EQ(be32(20), 1000u);
}

TEST_F(WebBrowserClientPage, AFloodOfEventsIsBoundedPerKind) {
  ASSERT_NO_FATAL_FAILURE(load("<p>flood</p>"));
  const Evaluated v = page_.evaluate("for (let i = 0; i < 3000; ++i) console.log('line', i); 'done'", 30s);
  ASSERT_TRUE(v.ok()) << v.error;
  // The console events come before the reply: all are read, at most the bound kept.
  const std::vector<std::string> lines = page_.take_console();
  EXPECT_EQ(lines.size(), Browser::kMaxEventsPerMethod);
  EXPECT_EQ(browser_.events_dropped(), 3000 - Browser::kMaxEventsPerMethod);
  ASSERT_FALSE(lines.empty());
  EXPECT_EQ(lines.back(), "console.log: line 2999");  // the newest kept
  EXPECT_EQ(page_.evaluate("1 + 2").value, 3);
}

TEST_F(WebBrowserClientPage, ANavigationThatNeverLoadsIsBounded) {
  // A server that accepts and never answers: the load event never comes.
  const int srv = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(srv, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(srv, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(::listen(srv, 8), 0);
  socklen_t len = sizeof a;
  ASSERT_EQ(::getsockname(srv, reinterpret_cast<sockaddr*>(&a), &len), 0);
  const auto t0 = Clock::now();
  const std::string e = page_.navigate("http://127.0.0.1:" + std::to_string(ntohs(a.sin_port)) + "/", 2s);
  EXPECT_NE(e, "");
  EXPECT_LT(Clock::now() - t0, 15s);
  ::close(srv);
  EXPECT_EQ(page_.evaluate("'alive'").value, "alive");
}

TEST_F(WebBrowserClientPage, ABrowserKilledUnderACallIsAnErrorNotAHang) {
  ASSERT_NO_FATAL_FAILURE(load("<p>kill</p>"));
  ASSERT_GT(browser_.pid(), 0);
  ASSERT_EQ(::kill(browser_.pid(), SIGKILL), 0);
  const auto t0 = Clock::now();
  const Evaluated v = page_.evaluate("1", 20s);
  EXPECT_FALSE(v.ok());
  EXPECT_LT(Clock::now() - t0, 10s) << "the call waited for its whole timeout on a dead browser";
  EXPECT_FALSE(browser_.broken().empty());
}

TEST_F(WebBrowserClientPage, StopLeavesNoProcessOfTheBrowser) {
  ASSERT_NO_FATAL_FAILURE(load("<p>stop</p>"));
  const pid_t group = browser_.pid();
  EXPECT_GE(live_in_group(group), 2) << "a browser with a page runs more than one process";
  browser_.stop();
  EXPECT_EQ(live_in_group(group), 0);
  EXPECT_TRUE(live_with_argument(browser_.marker()).empty()) << "the crash handler is still running";
  EXPECT_FALSE(browser_.running());
  const Evaluated v = page_.evaluate("1", 1s);
  EXPECT_FALSE(v.ok());
}

}  // namespace
}  // namespace pkmd::web_test
