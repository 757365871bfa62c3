// SPDX-License-Identifier: Apache-2.0
// Issue #19's browser test: a real pkmd (loopback default, lockstep plant) and pkm-web, the
// page opened in headless Chromium, the benchmark run, and every judgement made from the page
// itself (window.pkmWeb and the DOM, read over the DevTools protocol; no screenshot diff):
//   1. the charts got the stream at its rate: samples = (lastCycle - firstCycle) / d + 1,
//      none lost (by pkmd or by pkm-web), the charts' point counts growing;
//   2. the 3D platform moved along the benchmark circle: the track's points within the
//      circle's part of the motion lie on the circle (radius, plane) and sweep a turn;
//   3. a drive fault injected mid-benchmark (plant.faults, on machine time) shows in the
//      banner, with its cause, within the contract's 200 ms of pkmd's log line.
// The faulted benchmark runs first, then (the fault reset by enable) the whole one that 1 and 2
// judge: the first needs only the page connected and the enable before the scheduled time.
// A screenshot of the page mid-benchmark is written to this test's build directory (printed).
// Skips where Chromium is not installed.
//
// Why the fault is scheduled at 15 s of machine time: the plant's schedule runs on machine
// time from pkmd's power-on, the test's steps on wall time. The browser starts and the page
// loads before pkmd does (they cost no machine time; pkm-web connects to pkmd by itself), and
// 15 s leaves pkm-web's reconnect (its backoff: at most 5 s) and the enable room (7.8 s seen
// with the host's two cores run over threefold); the test asserts that it was early enough.
//
// The 200 ms, on a busy 2-core host. pkmd stamps its log line (spdlog, milliseconds, the
// system clock) and the page stamps the banner (Date.now(), the same clock), so the contract's
// figure is one subtraction. What a busy host adds is the page falling behind the stream: its
// renderer waits for a CPU and the fault's message queues behind samples. So the figure is
// split, from the page's own notes (a probe injected before the page's scripts, whose message
// listener runs on the very dispatch the page's handler gets): delivery (log line to the
// page's dispatch) and the page's reaction (dispatch to banner); and the page's lag behind
// the stream just before the fault (how late it dispatched the last sample before it, against
// when pkmd made that sample: the log line's stamp less the lockstep cycles between them) or
// a stall of its thread (no 10 ms timer ran). Asserted always: the page's reaction <= 200 ms
// (it reacts to the message itself, not on a timer), and the whole figure less the page's lag
// <= 200 ms (pkmd, pkm-web and the page add nothing of their own to a fault, whatever the
// load). Asserted unless the host is measurably saturated (Linux PSI: runnable tasks waited
// for a CPU at least half the time from the faulted run's start to the banner): the whole
// figure <= 200 ms. Every figure is printed. The browser is also kept from making it worse: its
// renderers, which headless Chromium runs backgrounded (nice 5), are set to nice 0 as a
// user's foreground tab; the page is composited in software (--disable-gpu; WebGL still runs
// on SwiftShader), since compositing on SwiftShader stalled the page for a second at a time.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>

#include "browser_checks.hpp"
#include "devtools_client.hpp"
#include "pkmd/control/benchmark_circle.hpp"
#include "pkmd/model/model.hpp"
#include "pkmd/system/system_config.hpp"
#include "pkmd_process.hpp"
#include "web_process.hpp"

#ifndef PKM_WEB_ASSETS
#error "PKM_WEB_ASSETS (the page's directory, web/) must be defined by the build"
#endif
#ifndef PKM_WEB_JS_DIR
#error "PKM_WEB_JS_DIR (/usr/share/javascript) must be defined by the build"
#endif
#ifndef PKM_WEB_BROWSER_OUT_DIR
#error "PKM_WEB_BROWSER_OUT_DIR (where the screenshot goes) must be defined by the build"
#endif

namespace pkmd::web_test {
namespace {

using process_test::RawClient;
using Clock = std::chrono::steady_clock;

constexpr double kFaultAt = 15.0;           // [s] of machine time since pkmd's power-on
constexpr int kFaultDrive = 4;              // 0-based: "drive 5"
constexpr const char* kFaultEmcy = "3210";  // the drive's EMCY code (0x3210: DC link over-voltage)
constexpr double kStreamRate = 50.0;        // [Hz] pkm-web's --rate (its default)
constexpr double kBannerBudgetMs = 200.0;   // the contract's bound
// A host on which runnable tasks waited for a CPU at least this share of the time (PSI) is
// too busy for a wall-clock figure to judge the software by.
constexpr double kBusyHost = 0.5;

// Put into every document before the page's own scripts: an EventSource whose first message
// listener (registered in the constructor, so before the page's onmessage) notes, on the very
// dispatch the page's handler then gets, when the fault came, when the last sample before it
// was dispatched and where each motion started; and a 10 ms timer that records every interval
// in which the main thread ran no timer for more than 50 ms (the page could show nothing then).
constexpr const char* kProbe = R"JS(
(() => {
  const P = { messages: 0, events: [], fault: null, faultMs: null, faultSampleMs: null, motions: {}, gaps: [],
    lastSample: null, before: null, hold: false, held: [], sources: [], holdAt: null, heldAt: null };
  window.__pkmProbe = P;
  // While P.hold, the page gets no message (they are kept, in order); release() hands them
  // over as they came. Only for the screenshot: the page holds still while it is captured.
  // P.holdAt (a share of a motion): the first sample at or past it is the page's last before
  // the hold, however far behind the stream the page is.
  P.release = () => {
    P.hold = false;
    const q = P.held;
    P.held = [];
    for (const [es, data] of q) es.dispatchEvent(new MessageEvent('message', { data }));
    return q.length;
  };
  const Native = window.EventSource;
  if (typeof Native !== 'function') return;
  window.EventSource = class extends Native {
    constructor(url, init) {
      super(url, init);
      P.sources.push(this);
      this.addEventListener('message', (ev) => {
        if (P.hold) {
          P.held.push([this, ev.data]);
          ev.stopImmediatePropagation();
          return;
        }
        const now = Date.now();
        P.messages += 1;
        let m;
        try { m = JSON.parse(ev.data); } catch (e) { return; }
        if (m.stream === 'event') {
          if (P.events.length < 500) P.events.push(Object.assign({ recvMs: now }, m));
          if (m.event === 'fault' && P.fault === null) {
            P.fault = m;
            P.faultMs = now;
            if (P.before === null) P.before = P.lastSample;
          }
        } else if (m.stream === 'sample') {
          if (m.fault && P.faultSampleMs === null) {
            P.faultSampleMs = now;
            if (P.before === null) P.before = P.lastSample;
          }
          if (!m.fault) P.lastSample = { cycle: m.cycle, ms: now };
          if (P.holdAt !== null && m.motion && m.motion.duration > 0 && m.motion.t >= P.holdAt * m.motion.duration) {
            P.holdAt = null;
            P.heldAt = m.cycle;
            P.hold = true;  // this sample still reaches the page; the next ones wait
          }
          if (m.motion && typeof m.motion.id === 'number' && !(m.motion.id in P.motions))
            P.motions[m.motion.id] = { cycle: m.cycle, t: m.motion.t, duration: m.motion.duration };
        }
      });
    }
  };
  let last = Date.now();
  setInterval(() => {
    const now = Date.now();
    if (now - last > 50 && P.gaps.length < 2000) P.gaps.push([last, now]);
    last = now;
  }, 10);
})();
)JS";

// What the page counts, in one evaluation (one instant of the page).
constexpr const char* kCounts =
    "({samples: pkmWeb.samples, firstCycle: pkmWeb.firstCycle, lastCycle: pkmWeb.lastCycle, lost: pkmWeb.lost,"
    " webLost: pkmWeb.webLost === undefined ? 0 : pkmWeb.webLost, chartPoints: pkmWeb.chartPoints,"
    " state: pkmWeb.state, mode: pkmWeb.mode, progress: pkmWeb.progress, connected: pkmWeb.connected,"
    " view3d: pkmWeb.view3d, now: Date.now()})";

double num(const json& j, const char* key, double fallback = -1) {
  return j.is_object() && j.contains(key) && j[key].is_number() ? j[key].get<double>() : fallback;
}

class WebBrowser : public process_test::PkmdTest {
 protected:
  std::string adjust_config(std::string text) const override {
    char entry[256];
    std::snprintf(entry, sizeof entry,
                  "plant:\n  faults:\n    - {at: %.2f, kind: drive_fault, drive: %d, value: 0x%s}\n", kFaultAt,
                  kFaultDrive, kFaultEmcy);
    return process_test::replace_once(std::move(text), "plant:\n", entry);
  }

  // The order: the browser, pkm-web, the page loaded, and only then pkmd. The fault is
  // scheduled on pkmd's machine time from its power-on; the browser's start and the page's load
  // (three.js and dygraphs parsed: 14 s seen with the host's two cores run over threefold)
  // then cost none of it. pkm-web starts without pkmd and connects by itself (the contract), and
  // the open page takes the hello that follows.
  void SetUp() override {
    const auto bin = find_chromium();
    if (!bin) GTEST_SKIP() << "Chromium is not installed (scripts/setup --test-tools installs it)";
    const auto t0 = Clock::now();
    BrowserOptions o;
    o.binary = *bin;
    o.work_dir = browser_dir_.path();
    ASSERT_EQ(browser_.start(o), "");
    ASSERT_EQ(browser_.open_page(page_), "");
    ASSERT_EQ(page_.add_init_script(kProbe), "");
    ASSERT_TRUE(page_.call("Performance.enable").ok());
    browser_s_ = seconds_since(t0);

    const std::string socket = dir_.file("pkmd.sock");  // where PkmdTest::SetUp puts pkmd's
    web_ = std::make_unique<web::test::WebProcess>(
        std::vector<std::string>{"--socket", socket, "--listen", "127.0.0.1:0", "--rate", std::to_string(kStreamRate),
                                 "--assets", PKM_WEB_ASSETS, "--js-dir", PKM_WEB_JS_DIR},
        dir_.file("pkm-web.log"));
    web_->start();
    port_ = web_->wait_port(15s);
    ASSERT_GT(port_, 0) << "pkm-web printed no listening line:\n" << web_->log();

    const auto t1 = Clock::now();
    ASSERT_EQ(page_.navigate("http://127.0.0.1:" + std::to_string(port_) + "/", 60s), "");
    // The page's renderer is made a foreground process as soon as it exists (it starts
    // backgrounded), so that the page loads at the pace a user's tab would.
    Evaluated open;
    for (const auto end = Clock::now() + 60s; Clock::now() < end;) {
      reniced_ += browser_.foreground();
      open = page_.wait_until("window.pkmWeb && pkmWeb.connected && window.__pkmProbe.sources.length > 0", 500ms);
      if (open.ok() || !browser_.broken().empty()) break;
    }
    ASSERT_TRUE(open.ok()) << "the page did not load and open its stream within 60 s: " << open.error;
    load_s_ = seconds_since(t1);

    PkmdTest::SetUp();
  }

  void TearDown() override {
    const bool failed = HasFailure();
    std::vector<std::string> console;
    if (page_.attached() && browser_.broken().empty()) console = page_.take_console();
    browser_.stop();
    if (web_) web_->terminate();
    if (failed) {
      if (web_) std::cerr << "---- pkm-web log ----\n" << web_->log() << "---- end ----\n";
      std::cerr << "---- the page's console ----\n";
      for (const std::string& l : console) std::cerr << l << "\n";
      std::cerr << "---- end ----\n";
      if (!browser_.log_file().empty())
        std::cerr << "---- browser log (tail) ----\n"
                  << tail(process_test::read_file(browser_.log_file()), 3000) << "---- end ----\n";
    }
    PkmdTest::TearDown();
  }

  static double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
  static std::string tail(const std::string& s, std::size_t n) { return s.size() <= n ? s : s.substr(s.size() - n); }
  double machine_time(const json& s) const { return static_cast<double>(s.value("cycles", 0ULL)) / cycle_rate_; }

  // The page's counters (fails the test on an evaluation error).
  json counts() {
    const Evaluated e = page_.evaluate(kCounts);
    EXPECT_TRUE(e.ok()) << e.error;
    return e.ok() ? e.value : json::object();
  }
  // The renderer main thread's CPU time and the wall time of the metrics [s].
  std::pair<double, double> thread_time() {
    const CdpReply r = page_.call("Performance.getMetrics");
    double thread = -1, stamp = -1;
    for (const json& m : r.result.value("metrics", json::array())) {
      if (m.value("name", "") == "ThreadTime") thread = m.value("value", -1.0);
      if (m.value("name", "") == "Timestamp") stamp = m.value("value", -1.0);
    }
    return {thread, stamp};
  }

  // The benchmark circle as pkmd plans it: from the test's config, through pkmd's own code.
  BenchmarkCircle circle() const {
    const SystemConfig cfg = load_system_config(config_);
    auto c = BenchmarkCircle::create(make_model(cfg.base.machine), cfg.benchmark);
    if (!c) throw std::runtime_error("benchmark circle: " + c.error());
    return *c;
  }

  test::TempDir browser_dir_{"pkm-web-browser"};
  Browser browser_;
  Page page_;
  std::unique_ptr<web::test::WebProcess> web_;
  int port_ = 0;
  int reniced_ = 0;
  double browser_s_ = 0, load_s_ = 0;
  double cycle_rate_ = 2000.0;  // from the page's hello (checked against the config)
};

TEST_F(WebBrowser, BenchmarkAndAFaultAsThePageShowsThem) {
  const auto t_start = Clock::now();
  std::string phases;  // wall time of each step since pkmd answered [s], printed at the end
  auto mark = [&](const char* what) {
    char b[64];
    std::snprintf(b, sizeof b, "%s%s %.1f", phases.empty() ? "" : ", ", what, seconds_since(t_start));
    phases += b;
  };
  const BenchmarkCircle bc = circle();
  Circle c;
  c.centre = bc.centre();
  c.radius = bc.radius();
  c.e1 = (bc.pose_at(0.0).head<3>() - bc.centre()) / bc.radius();
  c.e2 = (bc.pose_at(0.5 * std::numbers::pi).head<3>() - bc.centre()) / bc.radius();

  // ---- the page, connected to pkmd through pkm-web ------------------------------------------
  Evaluated hello;
  for (const auto end = Clock::now() + 30s; Clock::now() < end;) {
    reniced_ += browser_.foreground();
    hello = page_.wait_until(
        "window.pkmWeb && pkmWeb.connected && pkmWeb.decimation && pkmWeb.samples > 0 && "
        "({rateHz: pkmWeb.rateHz, decimation: pkmWeb.decimation, cycleRateHz: pkmWeb.cycleRateHz, "
        "view3d: pkmWeb.view3d})",
        500ms);
    if (hello.ok() || !browser_.broken().empty()) break;
  }
  ASSERT_TRUE(hello.ok()) << "the page received no samples within 30 s of pkmd's start: " << hello.error;
  mark("samples");
  const SystemConfig cfg = load_system_config(config_);
  EXPECT_DOUBLE_EQ(num(hello.value, "cycleRateHz"), cfg.base.control.rate_hz) << hello.value.dump();
  cycle_rate_ = cfg.base.control.rate_hz;
  const long long d = std::llround(cycle_rate_ / kStreamRate);
  EXPECT_EQ(num(hello.value, "decimation"), static_cast<double>(d)) << hello.value.dump();
  EXPECT_NEAR(num(hello.value, "rateHz"), cycle_rate_ / static_cast<double>(d), 1e-9) << hello.value.dump();
  reniced_ += browser_.foreground();
  std::cout << "[ browser ] started in " << browser_s_ << " s; page loaded in " << load_s_
            << " s; 3D view: " << hello.value.value("view3d", json("?")).dump() << "; " << reniced_
            << " background threads of the browser set to nice 0\n";

  ASSERT_NO_FATAL_FAILURE(enable());
  mark("enabled");
  json s = raw_status();
  ASSERT_LT(machine_time(s), kFaultAt - 1.5) << "the page and the enable took until machine time " << machine_time(s)
                                             << " s: too late for the fault scheduled at " << kFaultAt << " s";
  RawClient ctl_conn(socket_);

  // ---- 3. a fault mid-benchmark: the banner ---------------------------------------------------
  {
    SCOPED_TRACE("3: the fault's banner");
    s = wait_status([&](const json& j) { return machine_time(j) >= kFaultAt - 1.0; }, 30s);
    ASSERT_GE(machine_time(s), kFaultAt - 1.0) << s.dump();
    ASSERT_TRUE(is_state(s, "enabled")) << s.dump() << log_excerpt();
    browser_.foreground();
    const auto psi0 = cpu_pressure_total_us();
    const auto wall0 = Clock::now();
    const json run = ctl_conn.request(R"({"cmd":"run","trajectory":"benchmark"})");
    ASSERT_TRUE(run.value("ok", false)) << run.dump();
    const double t_run = machine_time(raw_status());
    ASSERT_LT(t_run, kFaultAt - 0.2) << "too late to start the motion before the fault";
    ASSERT_GT(t_run + run["motion"].value("duration", 0.0), kFaultAt + 0.2) << "the motion would end first";
    mark("faulted run");

    const Evaluated shown = page_.wait_until("pkmWeb.banner.visible && pkmWeb.banner.shownAtMs", 15s, 10ms);
    ASSERT_TRUE(shown.ok()) << "no banner: " << shown.error << "\n" << counts().dump();
    mark("banner");
    const auto psi1 = cpu_pressure_total_us();
    // Some runnable task waited for a CPU this share of the time from the run to the banner.
    const double pressure = psi0 && psi1 ? (*psi1 - *psi0) * 1e-6 / seconds_since(wall0) : -1.0;  // -1: no PSI
    s = wait_status([](const json& j) { return is_state(j, "faulted"); }, 15s);
    ASSERT_TRUE(is_state(s, "faulted")) << s.dump();
    ASSERT_TRUE(s["fault"].is_object()) << s.dump();
    const std::string message = s["fault"].value("message", "");
    EXPECT_NE(message.find("drive " + std::to_string(kFaultDrive + 1)), std::string::npos) << message;
    EXPECT_NE(message.find(std::string("EMCY 0x") + kFaultEmcy), std::string::npos) << message;
    EXPECT_EQ(s["last_motion"].value("outcome", ""), "faulted") << s.dump();

    // The page, at one instant: the banner's state, the DOM element, the probe's notes.
    const Evaluated page = page_.evaluate(
        "(() => { const el = document.getElementById('fault-banner'); const cs = el && getComputedStyle(el);"
        " const r = el && el.getBoundingClientRect(); const P = window.__pkmProbe;"
        " return {banner: pkmWeb.banner, el: !!el, hidden: el ? el.hidden : null, display: cs ? cs.display : null,"
        " visibility: cs ? cs.visibility : null, height: r ? r.height : 0, width: r ? r.width : 0,"
        " text: el ? el.textContent : null, fault: P.fault, faultMs: P.faultMs, faultSampleMs: P.faultSampleMs,"
        " before: P.before, gaps: P.gaps}; })()");
    ASSERT_TRUE(page.ok()) << page.error;
    const json& v = page.value;
    ASSERT_TRUE(v.value("el", false)) << "no #fault-banner in the page";
    EXPECT_EQ(v.value("hidden", true), false) << v.dump();
    EXPECT_NE(v.value("display", ""), "none") << v.dump();
    EXPECT_NE(v.value("visibility", ""), "hidden") << v.dump();
    EXPECT_GT(num(v, "height", 0), 0) << v.dump();
    EXPECT_GT(num(v, "width", 0), 0) << v.dump();
    const std::string text = v.value("text", json("")).is_string() ? v["text"].get<std::string>() : "";
    EXPECT_EQ(text, v["banner"].value("text", "")) << v.dump();
    // The cause: pkmd's code and message, as the status has them.
    EXPECT_NE(text.find("drive_fault"), std::string::npos) << text;
    EXPECT_NE(text.find(message), std::string::npos)
        << "banner '" << text << "' lacks pkmd's message '" << message << "'";
    ASSERT_TRUE(v["fault"].is_object()) << "the page never received the fault event: " << v.dump();
    EXPECT_EQ(v["fault"].value("code", ""), "drive_fault") << v.dump();

    // pkmd's log line of the fault and its time stamp (the supervisor's, at the log call:
    // the same loop iteration that streams the event).
    std::optional<std::string> line;
    const auto log_deadline = Clock::now() + 10s;
    while (!(line = line_with(pkmd_->log(), "FAULT: drive fault")) && Clock::now() < log_deadline)
      std::this_thread::sleep_for(20ms);
    ASSERT_TRUE(line) << log_excerpt();
    const auto log_ms = log_stamp_ms(*line);
    ASSERT_TRUE(log_ms) << "pkmd's log line has no millisecond time stamp: " << *line;

    BannerLatency b;
    b.log_ms = static_cast<double>(*log_ms);
    b.shown_ms = num(v["banner"], "shownAtMs");
    b.received_ms = num(v, "faultMs", b.shown_ms);
    if (num(v, "faultSampleMs", -1) > 0) b.received_ms = std::min(b.received_ms, num(v, "faultSampleMs"));
    for (const json& g : v.value("gaps", json::array()))
      if (g.is_array() && g.size() == 2 && g[0].is_number() && g[1].is_number())
        b.gaps.push_back({g[0].get<double>(), g[1].get<double>()});
    // How late the page dispatched the last sample before the fault: pkmd made it when the
    // fault was logged less the cycles between them (lockstep: 1 / cycle rate each).
    const json& before_fault = v["before"];
    const double fault_cycle = num(v["fault"], "cycle");
    if (before_fault.is_object() && fault_cycle > 0)
      b.backlog =
          num(before_fault, "ms") - (b.log_ms - (fault_cycle - num(before_fault, "cycle")) * 1000.0 / cycle_rate_);
    const bool loaded = pressure >= kBusyHost;
    char busy[160] = "unknown (no /proc/pressure/cpu)";
    if (pressure >= 0)
      std::snprintf(busy, sizeof busy, "%.0f %% of the time some task waited for a CPU%s", pressure * 100,
                    loaded ? ": a busy host" : "");
    std::cout << "[ browser ] fault: " << b.describe() << "\n[ browser ] host meanwhile: " << busy
              << "\n[ browser ] log line: " << *line << "\n";
    // The page shows the banner on the dispatch itself (not on a timer or the next sample).
    EXPECT_LE(b.page(), kBannerBudgetMs) << b.describe();
    // The fault took no longer than the budget beyond the page's lag behind the stream: pkmd,
    // pkm-web and the page add nothing of their own to a fault, whatever the host's load.
    EXPECT_LE(b.beyond_lag(), kBannerBudgetMs) << b.describe();
    // The contract itself, end to end, where the host is not so busy that it decides the
    // figure (the run queue's waits, not pkmd, pkm-web or the page): see the file's comment.
    if (!loaded) {
      EXPECT_LE(b.total(), kBannerBudgetMs) << b.describe() << "; host: " << busy;
    }
    // One clock: the banner cannot precede the log line by more than the stamp's rounding.
    EXPECT_GE(b.total(), -1.0) << b.describe();

    // The state follows (its event comes right after the fault's; the page may not have
    // dispatched it yet when the banner was read).
    const Evaluated faulted = page_.wait_until(
        "pkmWeb.state === 'faulted' && document.getElementById('state').textContent === 'faulted'", 5s);
    EXPECT_TRUE(faulted.ok()) << faulted.error << " " << counts().dump();
  }

  // ---- the fault cleared, the benchmark again: 1. the charts and 2. the 3D pose --------------
  ASSERT_NO_FATAL_FAILURE(enable());  // the injected fault is one-shot: enable resets it
  ASSERT_TRUE(page_.wait_until("pkmWeb.state === 'enabled'", 10s).ok()) << counts().dump();
  mark("enabled again");
  const json before = counts();
  const auto [thread0, stamp0] = thread_time();
  ASSERT_TRUE(page_.evaluate("__pkmProbe.holdAt = 0.6").ok());
  const json run = ctl_conn.request(R"({"cmd":"run","trajectory":"benchmark"})");
  ASSERT_TRUE(run.value("ok", false)) << run.dump();
  const auto motion_id = run["motion"].value("id", 0ULL);
  const double duration = run["motion"].value("duration", 0.0);
  ASSERT_GT(duration, bc.duration()) << run.dump();

  // Mid-circle (past its speed-up): the counters then, and the screenshot for the README. The
  // page is held still from the sample at 60 % of the motion while it is captured (its messages
  // kept and handed over after, in order): a capture takes up to seconds on a loaded host,
  // longer than the rest of the motion.
  const Evaluated mid = page_.wait_until(
      "__pkmProbe.hold && pkmWeb.state === 'moving' && pkmWeb.progress >= 0.6 && " + std::string(kCounts), 20s);
  ASSERT_TRUE(mid.ok()) << "the page never showed the benchmark at 60 %: " << mid.error << " " << counts().dump();
  const json during = mid.value;
  const std::string shot = std::string(PKM_WEB_BROWSER_OUT_DIR) + "/pkm-web-benchmark.png";
  const auto t_shot = Clock::now();
  EXPECT_EQ(page_.screenshot(shot), "");
  const Evaluated released = page_.evaluate("__pkmProbe.release()");
  ASSERT_TRUE(released.ok()) << released.error;
  std::cout << "[ browser ] screenshot at " << num(during, "progress") * 100 << " % of the benchmark ("
            << seconds_since(t_shot) << " s to capture, " << released.value << " messages held meanwhile): " << shot
            << "\n";

  s = wait_status(
      [&](const json& j) {
        return j["last_motion"].is_object() && j["last_motion"].value("id", 0ULL) == motion_id && j["motion"].is_null();
      },
      30s);
  ASSERT_TRUE(s["last_motion"].is_object()) << s.dump();
  EXPECT_EQ(s["last_motion"].value("outcome", ""), "completed") << s.dump();
  const auto end_cycle = s.value("cycles", 0ULL);
  mark("benchmark done");
  // The page has seen the whole motion and drawn its charts at least once since.
  ASSERT_TRUE(page_.wait_until("pkmWeb.lastCycle >= " + std::to_string(end_cycle), 10s).ok()) << counts().dump();
  const long long drawn_mid = during["chartPoints"].value("error", 0LL);
  ASSERT_TRUE(page_
                  .wait_until("pkmWeb.chartPoints.error > " + std::to_string(drawn_mid) +
                                  " && pkmWeb.chartPoints.current > 0 && pkmWeb.chartPoints.inertia > 0",
                              5s)
                  .ok());
  const json after = counts();
  const auto [thread1, stamp1] = thread_time();
  mark("page caught up");

  // 1. the stream's rate, nothing lost (through the fault and the benchmark), the charts growing.
  {
    SCOPED_TRACE("1: samples at the stream's rate");
    const SampleCount sc{after.value("samples", 0LL), after.value("firstCycle", 0LL), after.value("lastCycle", 0LL), d};
    EXPECT_TRUE(sc.complete()) << sc.describe();
    EXPECT_EQ(after.value("lost", -1LL), 0) << after.dump();
    EXPECT_EQ(after.value("webLost", -1LL), 0) << after.dump();
    for (const char* k : {"error", "current", "inertia"}) {
      const long long a = before["chartPoints"].value(k, 0LL), m = during["chartPoints"].value(k, 0LL),
                      e = after["chartPoints"].value(k, 0LL);
      EXPECT_LT(a, m) << k << ": the chart drew nothing during the benchmark's first 60 %";
      EXPECT_LT(m, e) << k << ": the chart drew nothing in the benchmark's last 40 %";
      // At least one point per two samples streamed meanwhile (the page may thin faster
      // streams; at 50 Hz it draws every sample).
      EXPECT_GE(2 * (e - a), after.value("samples", 0LL) - before.value("samples", 0LL)) << k << ": " << after.dump();
    }
    std::cout << "[ browser ] " << sc.describe() << "; stream " << cycle_rate_ / static_cast<double>(d)
              << " Hz; chart points " << after["chartPoints"].dump() << "; lost " << after.value("lost", -1LL)
              << " by pkmd, " << after.value("webLost", -1LL) << " by pkm-web\n";
    if (thread0 >= 0 && thread1 > thread0 && stamp1 > stamp0)
      std::cout << "[ browser ] the page's main thread used " << 100 * (thread1 - thread0) / (stamp1 - stamp0)
                << " % of a core during the benchmark\n";
  }

  // 2. the 3D platform along the circle.
  {
    SCOPED_TRACE("2: the 3D pose along the benchmark circle");
    const Evaluated probe = page_.evaluate("window.__pkmProbe && window.__pkmProbe.motions");
    ASSERT_TRUE(probe.ok()) << probe.error;
    const json m = probe.value.is_object() ? probe.value.value(std::to_string(motion_id), json::object()) : json();
    ASSERT_TRUE(m.is_object() && m["cycle"].is_number() && m["t"].is_number())
        << "no sample of motion " << motion_id << ": " << probe.value;
    // The motion's first cycle from its first streamed sample, then the circle's part of it
    // (the approach first, the circle last: make_benchmark_motion).
    const double c0 = m["cycle"].get<double>() - m["t"].get<double>() * cycle_rate_;
    const double circle_from = c0 + (duration - bc.duration()) * cycle_rate_, circle_to = c0 + duration * cycle_rate_;
    const Evaluated tr = page_.evaluate("pkmWeb.platformTrack", 20s);
    ASSERT_TRUE(tr.ok() && tr.value.is_array()) << tr.error;
    std::vector<std::array<double, 4>> track;
    for (const json& p : tr.value)
      if (p.is_array() && p.size() == 4 && p[0].is_number() && p[1].is_number() && p[2].is_number() && p[3].is_number())
        track.push_back({p[0].get<double>(), p[1].get<double>(), p[2].get<double>(), p[3].get<double>()});
    const TrackFit f = fit_track(track, c, circle_from, circle_to);
    const double expected_points = bc.duration() * cycle_rate_ / static_cast<double>(d);
    std::cout << "[ browser ] platform track on the circle (R " << c.radius * 1e3 << " mm about [" << c.centre.x()
              << ", " << c.centre.y() << ", " << c.centre.z() << "] m, cycles " << circle_from << ".." << circle_to
              << "): " << f.describe() << "\n";
    EXPECT_GE(static_cast<double>(f.points), 0.95 * expected_points) << f.describe();
    // The measured pose: the following error is tens of micrometres; 1 mm is far from both it
    // and any wrong drawing (the circle's x, y in the floor plane are 106 mm off its plane).
    EXPECT_LT(f.max_radial, 1e-3) << f.describe();
    EXPECT_LT(f.max_plane, 1e-3) << f.describe();
    EXPECT_GE(f.swept, 0.9 * 2 * std::numbers::pi) << f.describe();
    EXPECT_GE(f.sectors, 11) << f.describe();
  }
  mark("end");
  std::cout << "[ browser ] browser start " << browser_s_ << " s, page load " << load_s_
            << " s, then from pkmd answering: " << phases << " s\n";
}

}  // namespace
}  // namespace pkmd::web_test
