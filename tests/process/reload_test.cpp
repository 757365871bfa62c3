// SPDX-License-Identifier: Apache-2.0
// Gain reload (pkmctl reload and SIGHUP): a good file changes the gains in effect (at
// standstill), a bad one is refused with file:line and key and changes nothing.
#include <sys/stat.h>
#include <unistd.h>

#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

constexpr double kKp = 37703.3;  // decoupled kp in config/palida.yaml
const std::string kKpText = "decoupled:   {kp: 37703.3,";

std::string with_decoupled_kp(const std::string& config, double kp) {
  char b[64];
  std::snprintf(b, sizeof b, "decoupled:   {kp: %.4f,", kp);
  return replace_once(config, kKpText, b);
}

double decoupled_kp(const json& status) {
  if (!status.contains("gains") || !status["gains"].is_object()) return -1;
  return status["gains"].value("decoupled", json::object()).value("kp", -1.0);
}

bool gains_pending(const json& status) {
  return status.contains("gains") && status["gains"].is_object() && status["gains"].value("pending", true);
}

class PkmdReload : public PkmdTest {
 protected:
  // Waits until the reloaded gains are in effect (pending false) with decoupled kp == kp.
  json wait_kp(double kp) {
    return wait_status([&](const json& s) { return !gains_pending(s) && std::abs(decoupled_kp(s) - kp) < 1e-6 * kp; });
  }

  struct Broken {
    const char* what;
    std::string text;
    int line;         // the line that was broken
    std::string key;  // the key the error must name ("" for a YAML syntax error)
    // What the error must say about where: "<file>:<line>:" of the broken line, or (a YAML
    // syntax error, found by the parser at the next token) of the line after it; for a
    // misspelt key the loader reports the missing key at its section and names the misspelt
    // one with its line.
    std::vector<std::string> where(const std::string& file) const {
      const std::string at = file + ":" + std::to_string(line) + ":";
      if (key.empty()) return {at, file + ":" + std::to_string(line + 1) + ":"};
      if (key == "nominal_inertai") return {"'nominal_inertai' on line " + std::to_string(line)};
      return {at};
    }
  };

  std::vector<Broken> broken_configs() const {
    std::vector<Broken> v;
    {  // an out-of-range value (README's example)
      const std::string from = "      mass: 2.5 ";
      v.push_back({"negative slider mass", replace_once(config_text_, from, "      mass: -2.5"),
                   line_of(config_text_, from), "machine.bodies.slider.mass"});
    }
    {  // a misspelt key
      const std::string from = "  nominal_inertia: 5.0";
      v.push_back({"misspelt key", replace_once(config_text_, from, "  nominal_inertai: 5.0"),
                   line_of(config_text_, from), "nominal_inertai"});
    }
    {  // not YAML: an unterminated flow mapping
      const std::string from = "    feedforward: {kp: 38470.4, ki: 362575.1, kd: 353.652}";
      v.push_back({"invalid YAML",
                   replace_once(config_text_, from, "    feedforward: {kp: 38470.4, ki: 362575.1, kd: 353.652"),
                   line_of(config_text_, from), ""});
    }
    return v;
  }
};

TEST_F(PkmdReload, GoodFileChangesGainsAtStandstill) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const json before = status();
  ASSERT_NEAR(decoupled_kp(before), kKp, 1e-9) << before.dump();
  EXPECT_FALSE(gains_pending(before)) << before.dump();

  const double kp = 0.8 * kKp;  // less gain: stays stable
  write_file(config_, with_decoupled_kp(config_text_, kp));
  const CtlResult r = ctl("reload", 15);
  ASSERT_EQ(r.exit_code, 0) << r.describe() << "\n" << log_excerpt();
  EXPECT_NE(r.out.find("in effect"), std::string::npos) << r.describe();
  EXPECT_EQ(r.out.find("NOT applied"), std::string::npos) << r.describe();

  const json after = wait_kp(kp);
  EXPECT_NEAR(decoupled_kp(after), kp, 1e-6 * kp) << after.dump() << "\n" << log_excerpt();
  EXPECT_FALSE(gains_pending(after)) << after.dump();
  EXPECT_EQ(after.value("state", ""), "enabled") << after.dump();
  // Only the decoupled kp changed.
  json g0 = before["gains"], g1 = after["gains"];
  g0["decoupled"].erase("kp");
  g1["decoupled"].erase("kp");
  EXPECT_EQ(g0, g1);

  // And the machine still runs the benchmark with them.
  const CtlResult run = ctl("run benchmark --wait", 60);
  EXPECT_EQ(run.exit_code, 0) << run.describe() << "\n" << log_excerpt();
  const json s = status();
  EXPECT_EQ(s.value("last_motion", json::object()).value("outcome", ""), "completed") << s.dump();
}

// A reload applies the gains only. Any other key the file changed is named in the reply
// (and its JSON "not_applied") and in a log warning, and keeps its start-up value: here the
// mode and the following-error limit.
TEST_F(PkmdReload, ChangedKeysOtherThanGainsAreNamedAndNotApplied) {
  // Disabled: the new gains wait for the next enable, and the reply says so.
  const double kp = 0.8 * kKp;
  std::string text = with_decoupled_kp(config_text_, kp);
  text = replace_once(text, "  mode: decoupled ", "  mode: pid       ");
  text = replace_once(text, "    following_error: 0.005 ", "    following_error: 0.00001 ");
  write_file(config_, text);
  const CtlResult j = ctl("--json reload", 15);
  ASSERT_EQ(j.exit_code, 0) << j.describe() << "\n" << log_excerpt();
  const json reply = j.out_json();
  EXPECT_EQ(reply.value("not_applied", json::array()), (json{"controller.mode", "controller.limits.following_error"}))
      << j.describe();
  const std::string msg = reply.value("message", "");
  EXPECT_NE(msg.find("when the drives are next enabled"), std::string::npos) << msg;
  EXPECT_NE(msg.find("NOT applied"), std::string::npos) << msg;
  EXPECT_NE(msg.find("pkmctl mode"), std::string::npos) << msg;
  const auto end = Clock::now() + 10s;
  while (Clock::now() < end && pkmd_->log().find("[warning] reload") == std::string::npos)
    std::this_thread::sleep_for(20ms);
  EXPECT_NE(pkmd_->log().find("controller.limits.following_error"), std::string::npos) << log_excerpt();

  // Enabled: the gains are in effect, the mode and the limit are the start-up ones.
  ASSERT_NO_FATAL_FAILURE(enable());
  const json s = wait_kp(kp);
  EXPECT_NEAR(decoupled_kp(s), kp, 1e-6 * kp) << s.dump();
  EXPECT_EQ(s.value("mode", ""), "decoupled") << s.dump();
  // The limit too: applied, 10 um would fault the benchmark (decoupled error up to ~80 um).
  const CtlResult run = ctl("run benchmark --wait", 60);
  EXPECT_EQ(run.exit_code, 0) << run.describe() << "\n" << log_excerpt();
}

TEST_F(PkmdReload, GoodFileDuringMotionWaitsForStandstill) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const CtlResult run = ctl("run benchmark", 15);
  ASSERT_EQ(run.exit_code, 0) << run.describe();
  json s = wait_status([](const json& j) { return is_state(j, "moving"); });
  ASSERT_TRUE(is_state(s, "moving")) << s.dump();

  const double kp = 0.9 * kKp;
  write_file(config_, with_decoupled_kp(config_text_, kp));
  const CtlResult r = ctl("reload", 15);
  ASSERT_EQ(r.exit_code, 0) << r.describe();
  s = raw_status();
  if (is_state(s, "moving")) {
    // Never a step during motion: pending, the old gains still in effect.
    EXPECT_NE(r.out.find("standstill"), std::string::npos) << r.describe();
    EXPECT_TRUE(gains_pending(s)) << s.dump();
    EXPECT_NEAR(decoupled_kp(s), kKp, 1e-9) << s.dump();
  }
  s = wait_status([](const json& j) { return is_state(j, "enabled") && j["motion"].is_null(); }, 30s);
  ASSERT_TRUE(is_state(s, "enabled")) << s.dump();
  EXPECT_EQ(s.value("last_motion", json::object()).value("outcome", ""), "completed") << s.dump();
  s = wait_kp(kp);
  EXPECT_NEAR(decoupled_kp(s), kp, 1e-6 * kp) << s.dump() << "\n" << log_excerpt();
  EXPECT_FALSE(gains_pending(s)) << s.dump();
}

TEST_F(PkmdReload, BadFileChangesNothing) {
  ASSERT_NO_FATAL_FAILURE(enable());
  // A first good reload, so that "unchanged" is not just "the start-up values".
  const double kp = 0.8 * kKp;
  const std::string good = with_decoupled_kp(config_text_, kp);
  write_file(config_, good);
  ASSERT_EQ(ctl("reload", 15).exit_code, 0);
  const json before = wait_kp(kp);
  ASSERT_NEAR(decoupled_kp(before), kp, 1e-6 * kp) << before.dump();

  for (const Broken& b : broken_configs()) {
    SCOPED_TRACE(b.what);
    ASSERT_GT(b.line, 0);
    // The broken file also carries a different kp: if any of it were taken, this would show.
    write_file(config_, with_decoupled_kp(b.text, 0.5 * kKp));
    const CtlResult r = ctl("reload", 15);
    EXPECT_EQ(r.exit_code, 1) << r.describe();
    EXPECT_NE(r.err.find("[config_error]"), std::string::npos) << r.describe();
    bool located = false;
    for (const std::string& w : b.where(config_)) located = located || r.err.find(w) != std::string::npos;
    EXPECT_TRUE(located) << "expected one of: " << testing::PrintToString(b.where(config_)) << "\n" << r.describe();
    EXPECT_NE(r.err.find(config_ + ":"), std::string::npos) << r.describe();
    if (!b.key.empty()) {
      EXPECT_NE(r.err.find(b.key), std::string::npos) << "expected key " << b.key << "\n" << r.describe();
    }

    // JSON reply: the code on the wire.
    const CtlResult j = ctl("--json reload", 15);
    EXPECT_EQ(j.exit_code, 1) << j.describe();
    const json reply = j.out_json();
    EXPECT_FALSE(reply.value("ok", true)) << j.describe();
    EXPECT_EQ(reply.value("error", json::object()).value("code", ""), "config_error") << j.describe();

    // Nothing changed; the daemon keeps running.
    ASSERT_TRUE(pkmd_->running()) << log_excerpt();
    const json after = status();
    EXPECT_EQ(after["gains"], before["gains"]) << after.dump();
    EXPECT_EQ(essential(after), essential(before));
  }
  const std::string log = pkmd_->log();
  EXPECT_NE(log.find("refused, nothing changed"), std::string::npos) << log;

  // Still reloadable and still moving after the refusals.
  write_file(config_, good);
  const CtlResult r = ctl("reload", 15);
  EXPECT_EQ(r.exit_code, 0) << r.describe();
  const CtlResult run = ctl("run benchmark --wait", 60);
  EXPECT_EQ(run.exit_code, 0) << run.describe() << "\n" << log_excerpt();
}

TEST_F(PkmdReload, SighupReloadsAGoodFileAndRefusesABadOne) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const double kp = 0.9 * kKp;
  write_file(config_, with_decoupled_kp(config_text_, kp));
  pkmd_->signal(SIGHUP);
  json s = wait_kp(kp);
  EXPECT_NEAR(decoupled_kp(s), kp, 1e-6 * kp) << s.dump() << "\n" << log_excerpt();
  EXPECT_EQ(s.value("state", ""), "enabled") << s.dump();
  // Wait for the log line (the logger is asynchronous).
  const auto end = Clock::now() + 10s;
  while (Clock::now() < end && pkmd_->log().find("reload (SIGHUP)") == std::string::npos)
    std::this_thread::sleep_for(20ms);
  EXPECT_NE(pkmd_->log().find("reload (SIGHUP)"), std::string::npos) << log_excerpt();

  // A bad file over SIGHUP: refused, logged with file:line and key, nothing changes.
  const Broken b = broken_configs().front();
  write_file(config_, b.text);
  pkmd_->signal(SIGHUP);
  const std::string where = config_ + ":" + std::to_string(b.line) + ": key '" + b.key + "'";
  const auto end2 = Clock::now() + 10s;
  while (Clock::now() < end2 && pkmd_->log().find(where) == std::string::npos) std::this_thread::sleep_for(20ms);
  EXPECT_NE(pkmd_->log().find(where), std::string::npos) << "expected '" << where << "'\n" << log_excerpt();
  ASSERT_TRUE(pkmd_->running()) << log_excerpt();
  const json after = status();
  EXPECT_NEAR(decoupled_kp(after), kp, 1e-6 * kp) << after.dump();
  EXPECT_FALSE(gains_pending(after)) << after.dump();
  EXPECT_EQ(after.value("state", ""), "enabled") << after.dump();
}

// The config path replaced by something that is not a config file, during a benchmark: every
// reload (SIGHUP and pkmctl reload) is refused with the reason and logged, the motion runs to
// its end, the daemon keeps answering, and SIGTERM still stops it cleanly. (A FIFO used to
// block the supervisor in open(), /dev/zero to grow it until bad_alloc aborted it.)
TEST_F(PkmdReload, UnreadableReplacementsDuringAMotionAreRefusedAndTheMotionCompletes) {
  ASSERT_NO_FATAL_FAILURE(enable());
  const CtlResult run = ctl("run benchmark", 15);
  ASSERT_EQ(run.exit_code, 0) << run.describe();
  ASSERT_TRUE(is_state(wait_status([](const json& j) { return is_state(j, "moving"); }), "moving"));

  const auto replace = [&](const std::function<void()>& make) {
    std::filesystem::remove_all(config_);
    make();
  };
  const struct {
    const char* what;
    std::function<void()> make;
    const char* says;
  } cases[] = {
      {"/dev/zero", [&] { std::filesystem::create_symlink("/dev/zero", config_); }, "a character device"},
      {"a FIFO", [&] { ASSERT_EQ(::mkfifo(config_.c_str(), 0600), 0); }, "a FIFO"},
      {"a 1 GiB file",
       [&] {
         write_file(config_, config_text_);
         ASSERT_EQ(::truncate(config_.c_str(), off_t{1} << 30), 0);  // sparse: no disk used
       },
       "1 GiB"},
      {"a directory", [&] { std::filesystem::create_directory(config_); }, "a directory"},
  };
  int refusals = 0;
  for (const auto& c : cases) {
    SCOPED_TRACE(c.what);
    replace(c.make);
    pkmd_->signal(SIGHUP);
    const CtlResult r = ctl("reload", 15);
    EXPECT_EQ(r.exit_code, 1) << r.describe();
    EXPECT_NE(r.err.find("[config_error]"), std::string::npos) << r.describe();
    EXPECT_NE(r.err.find(config_), std::string::npos) << r.describe();
    EXPECT_NE(r.err.find(c.says), std::string::npos) << r.describe();
    refusals += 2;
    ASSERT_TRUE(pkmd_->running()) << log_excerpt();
  }
  // Every refusal is logged (the logger is asynchronous: bounded wait).
  const auto count = [&] {
    const std::string log = pkmd_->log();
    int n = 0;
    for (auto at = log.find("refused, nothing changed"); at != std::string::npos;
         at = log.find("refused, nothing changed", at + 1))
      ++n;
    return n;
  };
  const auto end = Clock::now() + 15s;
  while (Clock::now() < end && count() < refusals) std::this_thread::sleep_for(20ms);
  EXPECT_EQ(count(), refusals) << log_excerpt();

  const json s = wait_status([](const json& j) { return is_state(j, "enabled") && j["motion"].is_null(); }, 30s);
  EXPECT_EQ(s.value("last_motion", json::object()).value("outcome", ""), "completed") << s.dump() << log_excerpt();
  EXPECT_NEAR(decoupled_kp(status()), kKp, 1e-9);

  pkmd_->signal(SIGTERM);
  const auto st = pkmd_->wait_exit(15s);
  ASSERT_TRUE(st.has_value()) << "pkmd still running 15 s after SIGTERM\n" << log_excerpt();
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << describe_wait_status(*st) << "\n" << log_excerpt();
  EXPECT_FALSE(std::filesystem::exists(socket_)) << "socket left behind";
}

}  // namespace
}  // namespace pkmd::process_test

namespace pkmd::process_test {
namespace {

// pkmd --overlay identified.yaml: the overlay's bodies are the controller's from the start, and
// a reload re-reads the overlay and applies changed bodies at standstill, like gains.
class PkmdOverlay : public PkmdTest {
 protected:
  static std::string overlay(double platform_mass) {
    char b[200];
    std::snprintf(b, sizeof b,
                  "identified: {from_recording: rec.csv}\nmachine:\n  bodies:\n    platform:\n      mass: %.3f  # kg\n",
                  platform_mass);
    return b;
  }
  void SetUp() override {
    overlay_ = dir_.file("identified.yaml");
    write_file(overlay_, overlay(13.0));
    PkmdTest::SetUp();
  }
  std::vector<std::string> extra_args() const override { return {"--overlay", overlay_}; }
  static double platform_mass(const json& s) {
    return s.value("parameters", json::object()).value("platform_mass", -1.0);
  }
  static bool parameters_pending(const json& s) { return s.value("parameters", json::object()).value("pending", true); }
  std::string overlay_;
};

TEST_F(PkmdOverlay, ItsBodiesAreInEffectFromTheStartAndAReloadAppliesNewOnesAtStandstill) {
  const json s0 = status();
  EXPECT_DOUBLE_EQ(platform_mass(s0), 13.0) << s0.dump();
  EXPECT_EQ(s0["parameters"].value("overlay", ""), overlay_) << s0.dump();
  ASSERT_NO_FATAL_FAILURE(enable());

  write_file(overlay_, overlay(14.5));
  const CtlResult r = ctl("reload", 15);
  ASSERT_EQ(r.exit_code, 0) << r.describe() << "\n" << log_excerpt();
  EXPECT_NE(r.out.find("body parameters"), std::string::npos) << r.describe();
  EXPECT_EQ(r.out.find("NOT applied"), std::string::npos) << r.describe();
  const json s1 = wait_status([](const json& s) { return !parameters_pending(s) && platform_mass(s) == 14.5; });
  EXPECT_DOUBLE_EQ(platform_mass(s1), 14.5) << s1.dump() << "\n" << log_excerpt();
  EXPECT_EQ(s1.value("state", ""), "enabled") << s1.dump();
  // And the machine runs on them.
  const CtlResult run = ctl("run benchmark --wait", 60);
  EXPECT_EQ(run.exit_code, 0) << run.describe() << "\n" << log_excerpt();
}

TEST_F(PkmdOverlay, ABadOverlayAtReloadIsRefusedNamingItsLineAndNothingChanges) {
  ASSERT_NO_FATAL_FAILURE(enable());
  write_file(overlay_, "machine:\n  bodies:\n    platform:\n      mass: -3\n");
  CtlResult r = ctl("reload", 15);
  EXPECT_NE(r.exit_code, 0) << r.describe();
  EXPECT_NE(r.err.find(overlay_ + ":4:"), std::string::npos) << r.describe();
  write_file(overlay_, "machine:\n  gravity: [0, 0, -1]\n");
  r = ctl("reload", 15);
  EXPECT_NE(r.exit_code, 0) << r.describe();
  EXPECT_NE(r.err.find(overlay_ + ":2:"), std::string::npos) << r.describe();
  EXPECT_NE(r.err.find("machine.gravity"), std::string::npos) << r.describe();
  const json s = status();
  EXPECT_DOUBLE_EQ(platform_mass(s), 13.0) << s.dump();
  EXPECT_EQ(s.value("state", ""), "enabled") << s.dump();
}

// A config file whose name carries a newline (a name outside text chose): its reload's log
// line and reply name it escaped, so that it cannot forge a line of the log ("reloaded from
// <path>" went into the log raw), a good reload and a refused one alike.
TEST(PkmdReloadNames, AConfigNameWithANewlineCannotForgeALogLine) {
  TempDir dir;
  const std::string forged = "[2026-01-01 00:00:00.000] [pkmd] [error] FAULT: forged";
  const std::string cfg = dir.file("pk\n" + forged + ".yaml");
  const std::string text = read_file(PKMD_CONFIG);
  write_file(cfg, text);
  PkmdProcess p(cfg, dir.file("pkmd.sock"), dir.file("pkmd.log"), {"--record-dir", dir.path()});
  p.start();
  ASSERT_TRUE(p.wait_until_answering()) << p.log();
  const CtlResult ok = pkmctl(dir.file("pkmd.sock"), "reload", 30);
  EXPECT_EQ(ok.exit_code, 0) << ok.describe();
  EXPECT_EQ(ok.out.find("\n" + forged), std::string::npos) << ok.describe();
  write_file(cfg, with_decoupled_kp(text, -1.0));
  const CtlResult bad = pkmctl(dir.file("pkmd.sock"), "reload", 30);
  EXPECT_EQ(bad.exit_code, 1) << bad.describe();
  p.terminate();
  const std::string log = p.log();
  EXPECT_EQ(log.find("\n" + forged), std::string::npos) << log;
  EXPECT_NE(log.find("reloaded from " + dir.path() + "/pk\\x0A" + forged), std::string::npos) << log;
}

}  // namespace
}  // namespace pkmd::process_test
