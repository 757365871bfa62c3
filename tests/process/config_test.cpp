// SPDX-License-Identifier: Apache-2.0
// The config file and the command line at start-up and in `pkmd --check`: what is refused,
// with what message and exit code, without starting anything. Every run is bounded by
// coreutils `timeout` (exit 124 when it hangs).
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>

#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

using PkmdRun = CtlResult;

// `pkmd <args>` with stdout and stderr apart, at most timeout_s seconds.
PkmdRun pkmd(const TempDir& dir, const std::string& args, int timeout_s = 30) {
  return run_bounded(PKMD_BIN, args, timeout_s, dir.file("pkmd.err"));
}

// A config that is not a regular file is refused at start with exit 66 (EX_NOINPUT: it cannot
// be read as a config) and the reason, at once: /dev/zero used to grow pkmd until bad_alloc
// aborted it, a FIFO to block it in open().
TEST(PkmdConfigFile, NotARegularFileIsRefusedAtStartWithExit66) {
  const TempDir dir;
  const std::string fifo = dir.file("fifo.yaml");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const struct { std::string path, says; } cases[] = {{"/dev/zero", "a character device"}, {fifo, "a FIFO"}};
  for (const auto& c : cases) {
    SCOPED_TRACE(c.path);
    for (const std::string mode : {"", "--check "}) {
      const PkmdRun r =
          pkmd(dir, mode + "--config " + shell_quote(c.path) + " --socket " + shell_quote(dir.file("s.sock")));
      EXPECT_EQ(r.exit_code, 66) << mode << r.describe();
      EXPECT_NE((r.out + r.err).find(c.path + ": cannot read the configuration: it is " + c.says), std::string::npos)
          << mode << r.describe();
      EXPECT_FALSE(std::filesystem::exists(dir.file("s.sock")));
    }
  }
}

// pkm-model reads its --config through the same reader.
TEST(PkmdConfigFile, PkmModelRefusesDevZero) {
  const TempDir dir;
  const std::string cmd =
      "timeout -k 5 30 " + shell_quote(PKM_MODEL_BIN) + " summary --config /dev/zero 2>&1 </dev/null";
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int st = ::pclose(p);
  ASSERT_TRUE(WIFEXITED(st)) << out;
  EXPECT_NE(WEXITSTATUS(st), 0) << out;
  EXPECT_NE(WEXITSTATUS(st), 124) << "hung\n" << out;
  EXPECT_NE(out.find("/dev/zero: cannot read the configuration: it is a character device"), std::string::npos) << out;
}

// An unknown level used to switch logging off silently (spdlog reads it as "off").
TEST(PkmdConfigFile, AnUnknownLogLevelIsRefusedListingTheAcceptedOnes) {
  const TempDir dir;
  for (const std::string bad : {"Info", "verbose", "warning", ""}) {
    SCOPED_TRACE(bad);
    const PkmdRun r = pkmd(dir, "--log-level " + shell_quote(bad) + " --check --config " + shell_quote(PKMD_CONFIG));
    EXPECT_NE(r.exit_code, 0) << r.describe();
    EXPECT_NE(r.exit_code, 124) << r.describe();
    EXPECT_NE(r.err.find("--log-level"), std::string::npos) << r.describe();
    EXPECT_NE(r.err.find("trace, debug, info, warn, error, critical, off"), std::string::npos) << r.describe();
  }
  for (const std::string good : {"trace", "debug", "info", "warn", "error", "critical", "off"}) {
    SCOPED_TRACE(good);
    EXPECT_EQ(pkmd(dir, "--log-level " + good + " --check --config " + shell_quote(PKMD_CONFIG)).exit_code, 0);
  }
}

// --json output is JSON whatever bytes the file name or the file holds (0xff used to abort
// pkmd in the JSON library, exit 134): invalid UTF-8 is replaced by U+FFFD.
TEST(PkmdConfigFile, CheckJsonSurvivesBytesThatAreNotUtf8) {
  const TempDir dir;
  const std::string good = read_file(PKMD_CONFIG);
  const std::string odd_name = dir.file("pkmd-\xff.yaml");
  write_file(odd_name, good);
  const std::string odd_key = dir.file("key.yaml");
  write_file(odd_key, replace_once(good, "  mode: decoupled ", "  mode: decoupled\n  \xff\xfe: 1 "));
  const std::string odd_value = dir.file("value.yaml");
  write_file(odd_value, replace_once(good, "  mode: decoupled ", "  mode: \"de\xff\" "));
  const struct {
    std::string path;
    int exit_code;
  } cases[] = {{odd_name, 0}, {odd_key, 78}, {odd_value, 78}};
  for (const auto& c : cases) {
    SCOPED_TRACE(c.path);
    const PkmdRun r = pkmd(dir, "--check --json --config " + shell_quote(c.path));
    EXPECT_EQ(r.exit_code, c.exit_code) << r.describe();
    const json j = json::parse(r.out, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << r.describe();
    EXPECT_EQ(j.value("ok", !c.exit_code), c.exit_code == 0) << r.describe();
    if (c.exit_code != 0) {
      // The byte replaced by U+FFFD, or shown escaped (\xFF) by the message itself.
      const std::string error = j.value("error", "");
      EXPECT_TRUE(error.find("\xef\xbf\xbd") != std::string::npos || error.find("\\xFF") != std::string::npos)
          << r.describe();
    }
  }
  // The text output prints the name as it is.
  const PkmdRun t = pkmd(dir, "--check --config " + shell_quote(odd_name));
  EXPECT_EQ(t.exit_code, 0) << t.describe();
}

// What --check passes must start and run its motions: it checks what start-up checks (bus
// specs included, short of opening them), the benchmark motion as the daemon would, and the
// benchmark in closed loop in simulated time. Each of these used to pass --check and then
// fail at start or fault mid-path.
TEST(PkmdConfigFile, CheckRefusesWhatWouldNotStartOrWouldFault) {
  const TempDir dir;
  const std::string good = read_file(PKMD_CONFIG);
  const std::string bus1 = "- {name: can1, spec: \"loopback:can1\",";
  const struct {
    const char* what;
    std::string text;
    std::string says;
  } cases[] = {
      {"tcp transport", replace_once(good, bus1, "- {name: can1, spec: \"tcp:1.2.3.4\","),
       "key 'can.buses[1].spec': bus spec \"tcp:1.2.3.4\": unknown bus kind"},
      {"16-character interface", replace_once(good, bus1, "- {name: can1, spec: \"socketcan:abcdefghijklmnop\","),
       "longer than 15 characters"},
      {"loopback mixed with socketcan", replace_once(good, bus1, "- {name: can1, spec: \"socketcan:vcan1\","),
       "mix loopback and socketcan"},
      {"no spec", replace_once(good, bus1, "- {name: can1,"), "key 'can.buses[1].spec': missing"},
      {"no can section", good.substr(0, good.find("\ncan:\n") + 1), "key 'can': missing"},
      {"coarse encoder", replace_once(good, "encoder_resolution: 1.0e-6 ", "encoder_resolution: 5.0e-4 "),
       "key 'machine.drives.encoder_resolution': too coarse"},
      {"coarser encoder", replace_once(good, "encoder_resolution: 1.0e-6 ", "encoder_resolution: 1.0e-3 "),
       "key 'machine.drives.encoder_resolution': too coarse"},
      {"platform of 1e300 kg", replace_once(good, "mass: 12.0 ", "mass: 1.0e300 "),
       "key 'machine.bodies.platform.mass': must be in (0, 10000] kg"},
      {"benchmark too fast for the struts", replace_once(good, "speed: 1.0 ", "speed: 3.0 "),
       "the benchmark motion (motion.benchmark) would be refused"},
      {"following-error limit the configured mode's run exceeds",
       replace_once(replace_once(good, "following_error: 0.005 ", "following_error: 0.001 "), "  mode: decoupled ",
                    "  mode: pid "),
       "the benchmark faults in closed loop in mode pid (controller.mode): following error"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.what);
    const std::string path = dir.file("check.yaml");
    write_file(path, c.text);
    const PkmdRun r = pkmd(dir, "--check --config " + shell_quote(path));
    EXPECT_EQ(r.exit_code, 78) << r.describe();  // EX_CONFIG
    EXPECT_NE((r.out + r.err).find(c.says), std::string::npos) << r.describe();
    const PkmdRun j = pkmd(dir, "--check --json --config " + shell_quote(path));
    EXPECT_EQ(j.exit_code, 78) << j.describe();
    const json reply = json::parse(j.out, nullptr, false);
    EXPECT_FALSE(reply.value("ok", true)) << j.describe();
    EXPECT_NE(reply.value("error", "").find(c.says), std::string::npos) << j.describe();
  }

  // The default file passes, saying what was checked.
  const PkmdRun ok = pkmd(dir, "--check --config " + shell_quote(PKMD_CONFIG));
  EXPECT_EQ(ok.exit_code, 0) << ok.describe();
  for (const char* checked : {"every key, its type and range", "3 loopback", "bus budget", "strut-space check passed",
                              "closed loop", "pid: fault-free", "feedforward: fault-free", "decoupled: fault-free"})
    EXPECT_NE(ok.out.find(checked), std::string::npos) << checked << "\n" << ok.describe();
  // A mode other than the configured one that faults is a warning, not a refusal.
  const std::string path = dir.file("pid-tight.yaml");
  write_file(path, replace_once(good, "following_error: 0.005 ", "following_error: 0.001 "));
  const PkmdRun warned = pkmd(dir, "--check --config " + shell_quote(path));
  EXPECT_EQ(warned.exit_code, 0) << warned.describe();
  EXPECT_NE(warned.out.find("pid: FAULT: following error"), std::string::npos) << warned.describe();
  EXPECT_NE(warned.out.find("warning: not the configured mode"), std::string::npos) << warned.describe();
  EXPECT_NE(warned.out.find("decoupled: fault-free"), std::string::npos) << warned.describe();

  const json j = json::parse(pkmd(dir, "--check --json --config " + shell_quote(PKMD_CONFIG)).out, nullptr, false);
  EXPECT_TRUE(j.value("ok", false)) << j.dump();
  EXPECT_TRUE(j["motion"].value("ok", false)) << j.dump();
  ASSERT_EQ(j["closed_loop"].size(), 3u) << j.dump();
  for (const auto& run : j["closed_loop"]) EXPECT_TRUE(run.value("ok", false)) << j.dump();
}

// What the drives or the machine would refuse, --check passed and start-up then failed (exit
// 69, which systemd restarts for ever) or every enable faulted: a rated current above the
// EDS's HighLimit of 0x6075 (the drive's SDO abort at step 35 of 45), an identity its EDS
// contradicts (the start-up check read 0x403), an enable timeout shorter than an enable takes,
// buses that mix loopback and socketcan. Each is now refused by both, with 78 (EX_CONFIG, not
// restarted), at its key.
TEST(PkmdConfigFile, CheckAndStartUpRefuseWhatTheDrivesOrTheMachineWouldRefuse) {
  const TempDir dir;
  const std::string good = read_file(PKMD_CONFIG);
  const std::string drive1 =
      "{node_id: 1, bus: can0, eds: builtin:pkmd-emulated-drive-b.eds, current_unit: per_mille, ";
  const struct {
    const char* what;
    std::string text;
    std::string says;
  } cases[] = {
      {"rated current 100.5 A", replace_once(good, drive1 + "rated_current: 2.5", drive1 + "rated_current: 100.5"),
       "key 'can.drives[0].rated_current': start-up would write 0x6075:00 Motor rated current [mA] = 100500, above "
       "its HighLimit 100000 (pkmd-emulated-drive-b.eds (built in) line 893)"},
      {"rated current 1000 A", replace_once(good, drive1 + "rated_current: 2.5", drive1 + "rated_current: 1000.0"),
       "above its HighLimit 100000"},
      {"product code 0x402", replace_once(good, "identity: {product_code: 0x403}", "identity: {product_code: 0x402}"),
       "key 'can.drives[0].identity.product_code': start-up checks 0x1018:02 Product code == 0x00000402, but the "
       "EDS's DefaultValue is 0x00000403"},
      {"enable timeout 0.02 s", replace_once(good, "enable_timeout: 2.0 ", "enable_timeout: 0.02 "),
       "key 'supervision.enable_timeout': 0.02 s is shorter than an enable can take"},
      {"one bus on socketcan", replace_once(good, "spec: \"loopback:can0\"", "spec: \"socketcan:nope0\""),
       "key 'can.buses[0].spec': can.buses mix loopback and socketcan: 'can0' (socketcan:nope0) is socketcan"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.what);
    const std::string path = dir.file("refused.yaml");
    write_file(path, c.text);
    for (const std::string mode : {"--check ", ""}) {
      const PkmdRun r = pkmd(dir, mode + "--config " + shell_quote(path) + " --socket " +
                                      shell_quote(dir.file("s.sock")) + " --record-dir " + shell_quote(dir.path()));
      EXPECT_EQ(r.exit_code, 78) << mode << r.describe();
      EXPECT_NE((r.out + r.err).find(c.says), std::string::npos) << mode << r.describe();
      EXPECT_FALSE(std::filesystem::exists(dir.file("s.sock"))) << mode;
    }
  }
}

// --check's "checked:" line names each bus and what it is (a mix used to read "3 socketcan").
TEST(PkmdConfigFile, CheckSaysWhatEachBusIs) {
  const TempDir dir;
  std::string real = read_file(PKMD_CONFIG);
  for (const char* b : {"can0", "can1", "can2"})
    real = replace_once(real, std::string("spec: \"loopback:") + b + "\"",
                        std::string("spec: \"socketcan:") + (b == std::string("can2") ? "vcan7" : b) + "\"");
  const std::string path = dir.file("real.yaml");
  write_file(path, real);
  const PkmdRun r = pkmd(dir, "--check --config " + shell_quote(path));
  EXPECT_NE(r.out.find("buses: 3 socketcan (can0 on can0, can1 on can1, can2 on vcan7; interfaces not opened by "
                       "--check)"),
            std::string::npos)
      << r.describe();
  const PkmdRun l = pkmd(dir, "--check --config " + shell_quote(PKMD_CONFIG));
  EXPECT_NE(l.out.find("buses: 3 loopback (can0, can1, can2: the in-process emulated drives and plant"),
            std::string::npos)
      << l.describe();
}

}  // namespace
}  // namespace pkmd::process_test
