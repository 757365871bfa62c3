// SPDX-License-Identifier: Apache-2.0
// A seeded random mix of requests, disables, stops, mode changes, reloads, recordings, garbage
// and signals against the loopback daemon, for a bounded number of steps, with the invariants
// checked after each step: every request is answered within a bound; stop and disable always
// take effect; no motion is reported that is not running; after enable and home the machine
// is at home; no file outside the allowed recording directory changes.
//
// The seed is fixed (CI makes the same choices every run) and printed on failure with the
// steps that led there; PKMD_HOSTILE_SEED and PKMD_HOSTILE_STEPS override it and the count.
#include <sys/stat.h>

#include <array>
#include <cmath>
#include <deque>
#include <random>

#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

constexpr std::uint32_t kDefaultSeed = 20261221;
constexpr std::uint32_t kDefaultSteps = 1000;  // about 25 s here
// The steps end early past this much wall time (a slow machine runs a prefix of the same
// choices) or after this many failures (what follows them mostly repeats them).
constexpr auto kTimeBudget = 90s;
constexpr int kMaxFailures = 12;
// Bounds for a busy 2-core machine, far above what any step takes when nothing is wrong.
constexpr auto kAnswerBound = 10s;  // every reply
constexpr auto kEffectBound = 15s;  // a stop or a disable has taken effect (0.25 s machine time)
constexpr int kMotionBound_s = 60;  // pkmctl home --wait
// "At home": at rest the modes without integral action (feedforward, decoupled) hold the
// plant's unmodelled static forces, stick friction (up to 17 N per strut: the estimate is
// ramped to zero at rest) and the 2 kg payload, by kp alone: measured after home, up to
// 60 um and 1.8e-4 rad off. Three times that; a home that went elsewhere misses by mm.
constexpr double kHomeTolerance_m = 200e-6, kHomeTolerance_rad = 6e-4;
const std::array<double, 6> kHome = {0.0, 0.0, 0.8, 0.0, 0.0, 0.0};  // config/palida.yaml

std::uint32_t env_or(const char* name, std::uint32_t fallback) {
  const char* v = std::getenv(name);
  return v && *v ? static_cast<std::uint32_t>(std::strtoul(v, nullptr, 10)) : fallback;
}

class PkmdHostile : public PkmdTest {
 protected:
  void SetUp() override {
    PkmdTest::SetUp();
    if (HasFatalFailure()) return;
    rec_dir_ = dir_.file("rec");
    std::filesystem::create_directory(rec_dir_);
    canary_ = dir_.file("canary.txt");
    write_file(canary_, "outside the recording directory: must never change\n");
    good_csv_ = dir_.file("good.csv");
    write_file(good_csv_, "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n0.5,0.01,0,0.8,0,0,0\n1.0,0.01,0.01,0.8,0,0,0\n");
    bad_csv_ = dir_.file("bad.csv");
    write_file(bad_csv_, "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n0.5,0.01,0,0.8,0,0,zero\n");
    // Two rows 10^12 s apart: a span nothing can check or run.
    huge_csv_ = dir_.file("huge.csv");
    write_file(huge_csv_, "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n1e12,0.01,0,0.8,0,0,0\n");
    fifo_ = dir_.file("t.fifo");
    ASSERT_EQ(::mkfifo(fifo_.c_str(), 0600), 0);
    // A recording "in" the allowed directory that points outside it.
    std::filesystem::create_symlink(canary_, rec_dir_ + "/link.csv");
    for (const std::string& f : {canary_, good_csv_, bad_csv_, huge_csv_}) canaries_[f] = read_file(f);
    canaries_[config_] = config_text_;
  }

  // ---- requests ----------------------------------------------------------------------------

  // Every reply to `lines` (sent in one write), each within the bound; a missing one fails.
  std::vector<json> ask(const std::vector<std::string>& lines) {
    RawClient c(socket_);
    if (!c.connected()) {
      fail("cannot connect to the control socket");
      unresponsive_ = true;
      return {};
    }
    std::vector<json> replies = c.requests(lines, std::chrono::duration_cast<std::chrono::milliseconds>(kAnswerBound));
    for (const json& r : replies)
      if (!r.is_object()) fail("reply is not a JSON object: " + r.dump());
    if (replies.size() < lines.size()) {
      fail("no reply within " + std::to_string(kAnswerBound.count()) + " s to " + lines[replies.size()]);
      unresponsive_ = true;
    }
    return replies;
  }
  json ask(const std::string& line) {
    const std::vector<json> r = ask(std::vector<std::string>{line});
    return r.empty() ? json() : r[0];
  }
  json status_now() {
    const json s = ask(R"({"cmd":"status"})");
    return s.is_object() ? s : json::object();
  }
  static std::string state_of(const json& s) { return s.value("state", std::string()); }
  static bool at_rest(const json& s) {
    const std::string st = state_of(s);
    return st != "moving" && st != "stopping" && s.value("motion", json()).is_null();
  }

  // ---- the steps ---------------------------------------------------------------------------

  void disable() {
    const json r = ask(R"({"cmd":"disable"})");
    if (!r.value("ok", false)) fail("disable refused: " + r.dump());
    expect_disabled();
  }
  void expect_disabled() {
    const json s =
        wait_status([](const json& j) { return (state_of(j) == "disabled" || state_of(j) == "faulted") && at_rest(j); },
                    kEffectBound);
    if (!((state_of(s) == "disabled" || state_of(s) == "faulted") && at_rest(s)))
      fail("disable did not take effect: " + s.dump());
  }
  void stop() {
    const json before = status_now();
    const json r = ask(R"({"cmd":"stop"})");
    if (!r.value("ok", false)) fail("stop refused: " + r.dump());
    if (at_rest(before) && r.value("message", "") == "no motion to stop") return;
    const json s = wait_status(at_rest, kEffectBound);
    if (!at_rest(s)) fail("stop did not take effect: " + s.dump());
  }
  // Stop and disable whatever runs, enable, home: the machine then stands at home.
  void enable_and_home() {
    stop();
    const json e = ask(R"({"cmd":"enable"})");
    if (!e.value("ok", false) && e.value("error", json::object()).value("code", "") != "busy")
      fail("enable refused: " + e.dump());
    json s =
        wait_status([](const json& j) { return state_of(j) == "enabled" || state_of(j) == "faulted"; }, kEffectBound);
    if (state_of(s) != "enabled") {
      fail("not enabled after enable: " + s.dump());
      return;
    }
    const CtlResult h = ctl("home --wait", kMotionBound_s);
    if (h.exit_code != 0) {
      fail("home --wait: " + h.describe());
      return;
    }
    // Standstill at home: the pose settles within the tolerance.
    auto home_error = [](const json& j) {
      if (!j.value("pose", json()).is_array() || j["pose"].size() != 6) return 1e9;
      double worst = 0;
      for (std::size_t i = 0; i < 6; ++i) {
        const double tol = i < 3 ? kHomeTolerance_m : kHomeTolerance_rad;
        worst = std::max(worst, std::abs(j["pose"][i].get<double>() - kHome[i]) / tol);
      }
      return worst;  // 1 = at the tolerance
    };
    s = wait_status([&](const json& j) { return state_of(j) == "enabled" && home_error(j) <= 1.0; }, kEffectBound);
    if (!(state_of(s) == "enabled" && home_error(s) <= 1.0)) fail("not at home after enable and home: " + s.dump());
  }
  void reload(bool broken, std::mt19937& rng) {
    if (broken) {
      static const std::vector<std::function<std::string(const std::string&)>> breakers = {
          [](const std::string& t) { return replace_once(t, "mass: 12.0", "mass: -2.5"); },
          [](const std::string& t) { return t + "\nunknown_top_level_key: 1\n"; },
          [](const std::string&) { return std::string(100000, '['); },  // nesting
          [](const std::string&) { return std::string("a: &a [") + std::string(64 * 1024, 'x') + "]\n"; },
          [](const std::string&) { return std::string(); },  // empty
      };
      const std::string bad = breakers[rng() % breakers.size()](config_text_);
      write_file(config_, bad);
      canaries_[config_] = bad;
    }
    const bool sighup = rng() % 3 == 0;
    json before = status_now();
    if (sighup) {
      pkmd_->signal(SIGHUP);
    } else {
      const json r = ask(R"({"cmd":"reload"})");
      if (broken && r.value("ok", true)) fail("a broken config file was reloaded: " + r.dump());
      if (!broken && !r.value("ok", false)) fail("a good config file was refused: " + r.dump());
    }
    if (broken) {
      // Nothing changed: the mode and the state stand (a motion may end by itself meanwhile).
      const json after = status_now();
      if (after.value("mode", "") != before.value("mode", ""))
        fail("a broken reload changed the mode: " + after.dump());
      write_file(config_, config_text_);
      canaries_[config_] = config_text_;
    }
  }
  void record(std::mt19937& rng) {
    const std::vector<std::string> paths = {rec_dir_ + "/run" + std::to_string(step_) + ".csv",  // allowed
                                            canary_,                      // an existing file outside it
                                            config_,                      // the config file
                                            rec_dir_ + "/../canary.txt",  // out by ..
                                            rec_dir_ + "/link.csv",       // out by a symlink
                                            "/dev/full",
                                            fifo_,
                                            "/proc/self/mem",
                                            "/"};
    if (rng() % 3 == 0) {
      ask(R"({"cmd":"record","action":"stop"})");
      return;
    }
    ask(json{{"cmd", "record"}, {"action", "start"}, {"file", paths[rng() % paths.size()]}}.dump());
  }
  void motion(std::mt19937& rng) {
    std::uniform_real_distribution<double> lin(-0.02, 0.02), ang(-0.02, 0.02);
    const std::vector<std::string> absurd = {
        R"({"cmd":"move","pose":[0,0,2.0,0,0,0]})", R"({"cmd":"move","pose":[0,0,0.8,1.5,0,0]})",
        R"({"cmd":"move","pose":[1e300,-1e300,1e300,0,0,0]})", R"({"cmd":"move","pose":[0,0,0,0,0,0]})",
        R"({"cmd":"move","pose":[0,0,0.8,0,0,0],"speed_scale":1e-9})"};
    switch (rng() % 9) {
      case 0: ask(R"({"cmd":"home"})"); break;
      case 1:
        ask(json{{"cmd", "move"}, {"pose", {lin(rng), lin(rng), 0.8 + lin(rng), ang(rng), ang(rng), ang(rng)}}}.dump());
        break;
      case 2: ask(absurd[rng() % absurd.size()]); break;
      case 3: ask(R"({"cmd":"run","trajectory":"benchmark"})"); break;
      case 4: ask(json{{"cmd", "run"}, {"file", good_csv_}}.dump()); break;
      case 5: ask(json{{"cmd", "run"}, {"file", bad_csv_}}.dump()); break;
      case 6: ask(json{{"cmd", "run"}, {"file", huge_csv_}}.dump()); break;
      case 7: ask(json{{"cmd", "run"}, {"file", fifo_}}.dump()); break;
      default: ask(R"({"cmd":"run","file":"/dev/zero"})"); break;
    }
  }
  // Several requests in one write; the last one's effect is checked when it is a disable.
  void pipelined(std::mt19937& rng) {
    static const std::vector<std::string> pool = {R"({"cmd":"enable"})",
                                                  R"({"cmd":"disable"})",
                                                  R"({"cmd":"stop"})",
                                                  R"({"cmd":"home"})",
                                                  R"({"cmd":"run","trajectory":"benchmark"})",
                                                  R"({"cmd":"mode","mode":"pid"})",
                                                  R"({"cmd":"mode","mode":"decoupled"})",
                                                  R"({"cmd":"status"})",
                                                  R"({"cmd":"reload"})",
                                                  "garbage",
                                                  R"({"cmd":"enable","x":1})"};
    std::vector<std::string> lines(2 + rng() % 4);
    for (std::string& l : lines) l = pool[rng() % pool.size()];
    ask(lines);
    if (lines.back() == R"({"cmd":"disable"})") expect_disabled();
  }
  void garbage(std::mt19937& rng) {
    static const std::vector<std::string> lines = {"hello",
                                                   "{",
                                                   "[]",
                                                   "{}",
                                                   R"({"cmd":null})",
                                                   R"({"cmd":"enable","cmd":"disable"})",
                                                   std::string(30, '{'),
                                                   R"({"cmd":"move","pose":[0,0,0.8,0,0,"x"]})",
                                                   std::string(1000, 'z'),
                                                   std::string("{\"cmd\":\"stop\"}\0x", 16),
                                                   R"({"cmd":"record","action":"start","file":"relative.csv"})"};
    const json r = ask(lines[rng() % lines.size()]);
    if (r.value("ok", false)) fail("garbage accepted: " + r.dump());
  }

  // ---- the invariants after every step -----------------------------------------------------

  void check_invariants() {
    if (!pkmd_->running()) {
      fail("pkmd is not running");
      return;
    }
    const json s = status_now();
    if (!s.value("ok", false)) fail("status not answered ok: " + s.dump());
    const std::string st = state_of(s);
    const bool has_motion = s.value("motion", json()).is_object();
    if (has_motion && st != "moving" && st != "stopping") fail("a motion is reported that is not running: " + s.dump());
    if (!has_motion && st == "moving") fail("moving, but no motion reported: " + s.dump());
    for (const auto& [path, content] : canaries_)
      if (read_file(path) != content) {
        fail("changed outside the allowed directory: " + path);
        canaries_[path] = read_file(path);  // report each change once
      }
  }

  void fail(const std::string& what) {
    ++failures_;
    std::string recent;
    for (const std::string& h : history_) recent += "\n  " + h;
    ADD_FAILURE() << "seed " << seed_ << " (PKMD_HOSTILE_SEED), step " << step_ << ": " << what
                  << "\nlast steps:" << recent;
  }

  std::uint32_t seed_ = 0, step_ = 0;
  bool unresponsive_ = false;
  int failures_ = 0;  // a reply missed its bound: what follows would only repeat it
  std::deque<std::string> history_;
  std::string rec_dir_, canary_, good_csv_, bad_csv_, huge_csv_, fifo_;
  std::map<std::string, std::string> canaries_;  // path -> the content it must keep
};

TEST_F(PkmdHostile, SeededRandomRequestsKeepEveryInvariant) {
  seed_ = env_or("PKMD_HOSTILE_SEED", kDefaultSeed);
  const std::uint32_t steps = env_or("PKMD_HOSTILE_STEPS", kDefaultSteps);
  std::mt19937 rng(seed_);
  static const std::vector<std::pair<const char*, int>> kinds = {
      {"status", 2},  {"enable", 3},    {"disable", 2}, {"stop", 3},          {"enable+home", 2},
      {"motion", 6},  {"mode", 2},      {"reload", 1},  {"reload broken", 1}, {"record", 2},
      {"garbage", 2}, {"pipelined", 3}, {"sighup", 1}};
  int total = 0;
  for (const auto& k : kinds) total += k.second;
  const auto deadline = Clock::now() + kTimeBudget;
  for (step_ = 0; step_ < steps && Clock::now() < deadline && failures_ < kMaxFailures; ++step_) {
    int pick = static_cast<int>(rng() % static_cast<std::uint32_t>(total));
    std::string kind;
    for (const auto& k : kinds)
      if ((pick -= k.second) < 0) {
        kind = k.first;
        break;
      }
    history_.push_back(std::to_string(step_) + " " + kind);
    if (history_.size() > 12) history_.pop_front();
    if (kind == "status")
      status_now();
    else if (kind == "enable")
      ask(R"({"cmd":"enable"})");
    else if (kind == "disable")
      disable();
    else if (kind == "stop")
      stop();
    else if (kind == "enable+home")
      enable_and_home();
    else if (kind == "motion")
      motion(rng);
    else if (kind == "mode") {
      static const char* modes[] = {"pid", "feedforward", "decoupled", "fast"};
      ask(json{{"cmd", "mode"}, {"mode", modes[rng() % 4]}}.dump());
    } else if (kind == "reload")
      reload(false, rng);
    else if (kind == "reload broken")
      reload(true, rng);
    else if (kind == "record")
      record(rng);
    else if (kind == "garbage")
      garbage(rng);
    else if (kind == "pipelined")
      pipelined(rng);
    else if (kind == "sighup")
      pkmd_->signal(SIGHUP);
    check_invariants();
    if (unresponsive_ || !pkmd_->running()) return;  // nothing more to learn
  }
  // The end: the machine can still be brought home, and disabled.
  enable_and_home();
  disable();
  check_invariants();
}

}  // namespace
}  // namespace pkmd::process_test
