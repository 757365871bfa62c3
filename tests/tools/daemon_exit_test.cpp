// SPDX-License-Identifier: Apache-2.0
// pkmd's exit codes at start-up, each through the real binary (docs/exit-codes.md: the names
// systemd shows, and pkmd.service's RestartPreventExitStatus= 2 66 77 78), and what a running
// pkmd says of its version: the first log line, and status (the version and the protocol, in
// every reply).
#include <grp.h>
#include <pwd.h>
#include <sys/stat.h>
#include <unistd.h>

#include <regex>

#include "pkmd/daemon/protocol.hpp"
#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

// `pkmd <args>` (bounded), stdout and stderr apart.
CtlResult pkmd(const TempDir& dir, const std::string& args, int timeout_s = 60) {
  return run_bounded(PKMD_BIN, args, timeout_s, dir.file("pkmd.err"));
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// The config, a socket in the temp dir and recordings there: everything but `extra` valid.
std::string args(const TempDir& dir, const std::string& config, const std::string& extra = "") {
  return "--config " + shell_quote(config) + " --socket " + shell_quote(dir.file("s.sock")) + " --record-dir " +
         shell_quote(dir.path()) + " " + extra;
}

TEST(PkmdExitCodes, AConfigThatCannotBeReadIs66) {
  const TempDir dir;
  const std::string good = dir.file("pkmd.yaml");
  write_file(good, read_file(PKMD_CONFIG));
  for (const std::string mode : {"", "--check ", "--check --json "}) {
    SCOPED_TRACE(mode);
    CtlResult r = pkmd(dir, mode + args(dir, dir.file("none.yaml")));
    EXPECT_EQ(r.exit_code, 66) << r.describe();
    EXPECT_TRUE(contains(r.out + r.err, dir.file("none.yaml") + ": cannot open the configuration")) << r.describe();
    // An overlay that is not there is a named input as well.
    r = pkmd(dir, mode + args(dir, good, "--overlay " + shell_quote(dir.file("none-identified.yaml"))));
    EXPECT_EQ(r.exit_code, 66) << r.describe();
  }
  EXPECT_FALSE(std::filesystem::exists(dir.file("s.sock")));
}

TEST(PkmdExitCodes, AnInvalidConfigOrABusBudgetExceededIs78) {
  const TempDir dir;
  const std::string bad = dir.file("bad.yaml");
  write_file(bad, replace_once(read_file(PKMD_CONFIG), "mass: 12.0 ", "mass: -2.5 "));
  std::string slow = read_file(PKMD_CONFIG);
  for (std::size_t at; (at = slow.find("bitrate: 1.0e6")) != std::string::npos;) slow.replace(at, 14, "bitrate: 5.0e5");
  const std::string over = dir.file("slow-buses.yaml");
  write_file(over, slow);
  for (const std::string mode : {"", "--check "}) {
    SCOPED_TRACE(mode);
    CtlResult r = pkmd(dir, mode + args(dir, bad));
    EXPECT_EQ(r.exit_code, 78) << r.describe();
    EXPECT_TRUE(contains(r.out + r.err, "key 'machine.bodies.platform.mass'")) << r.describe();
    r = pkmd(dir, mode + args(dir, over));
    EXPECT_EQ(r.exit_code, 78) << r.describe();
    EXPECT_TRUE(contains(r.out + r.err, "139.0 %")) << r.describe();
  }
}

// Refused values of options that only start-up can judge: usage errors too, naming the option,
// and --check refuses them alike (it passed --receive-deadline-us 499.9 and an unknown
// --socket-group, which start-up then refused with 2; `--socket ""` silently meant the default
// socket).
TEST(PkmdExitCodes, OptionValuesRefusedAtStartUpAre2) {
  const TempDir dir;
  const std::string config = "--config " + shell_quote(PKMD_CONFIG) + " ";
  const struct {
    std::string args, says;
  } cases[] = {
      {args(dir, PKMD_CONFIG, "--receive-deadline-us 460"),
       "--receive-deadline-us 460: must be at most 90 % of the period"},
      {args(dir, PKMD_CONFIG, "--receive-deadline-us 499.9"),
       "--receive-deadline-us 499.9: must be at most 90 % of the period (450 us"},
      {args(dir, PKMD_CONFIG, "--socket-group no-such-group-of-pkmd"), "--socket-group"},
      {args(dir, PKMD_CONFIG, "--log-level Info"), "--log-level"},
      {config + "--socket '' --record-dir " + shell_quote(dir.path()), "--socket: an empty value names no file"},
      {config + "--socket " + shell_quote(dir.file("s.sock")) + " --record-dir ''",
       "--record-dir: an empty value names no file"},
      {config + "--socket " + shell_quote(dir.file(std::string(120, 's'))) + " --record-dir " + shell_quote(dir.path()),
       "--socket: the value has"},
      {args(dir, PKMD_CONFIG, "--rt-cpu -5"), "--rt-cpu"},
  };
  for (const auto& c : cases) {
    for (const std::string mode : {"", "--check ", "--check --json "}) {
      SCOPED_TRACE(mode + c.args);
      const CtlResult r = pkmd(dir, mode + c.args);
      EXPECT_EQ(r.exit_code, 2) << r.describe();
      EXPECT_TRUE(contains(r.err, c.says)) << r.describe();
      EXPECT_FALSE(std::filesystem::exists(dir.file("s.sock")));
    }
  }
}

TEST(PkmdExitCodes, ASocketOrRecordingDirectoryThatCannotBeCreatedIs73) {
  const TempDir dir;
  const std::string file = dir.file("afile");
  write_file(file, "x");
  const struct {
    std::string args, says;
  } cases[] = {
      {"--config " + shell_quote(PKMD_CONFIG) + " --record-dir " + shell_quote(dir.path()) + " --socket " +
           shell_quote(dir.file("none/s.sock")),
       "control socket"},
      {"--config " + shell_quote(PKMD_CONFIG) + " --record-dir " + shell_quote(dir.path()) + " --socket " +
           shell_quote(file),
       "exists and is not a socket"},
      {"--config " + shell_quote(PKMD_CONFIG) + " --socket " + shell_quote(dir.file("s.sock")) + " --record-dir " +
           shell_quote(dir.file("none")),
       dir.file("none")},
      {"--config " + shell_quote(PKMD_CONFIG) + " --socket " + shell_quote(dir.file("s.sock")) + " --record-dir " +
           shell_quote(dir.path()) + " --record-dir /nonexistent/x",
       "/nonexistent/x"},
  };
  // --check judges them as start-up does (it passed a --record-dir that start-up refused).
  for (const auto& c : cases) {
    for (const std::string mode : {"", "--check "}) {
      SCOPED_TRACE(mode + c.args);
      const CtlResult r = pkmd(dir, mode + c.args);
      EXPECT_EQ(r.exit_code, 73) << r.describe();
      EXPECT_TRUE(contains(r.err, c.says)) << r.describe();
    }
  }
}

// 77 (NOPERM): no permission on the socket's directory, and real time refused under
// --require-rt. Run as an unprivileged user: as root (this test's usual user), through
// setpriv as nobody.
TEST(PkmdExitCodes, NoPermissionIs77) {
  std::string as_user;
  if (::geteuid() == 0) {
    if (::access("/usr/bin/setpriv", X_OK) != 0) GTEST_SKIP() << "root, and no setpriv to run pkmd as nobody";
    const passwd* nobody = ::getpwnam("nobody");
    if (!nobody) GTEST_SKIP() << "root, and no user nobody to run pkmd as";
    as_user = "/usr/bin/setpriv --reuid=" + std::to_string(nobody->pw_uid) +
              " --regid=" + std::to_string(nobody->pw_gid) + " --clear-groups ";
    // The build tree may be in a home directory nobody cannot enter.
    if (std::system((as_user + "test -x " + shell_quote(PKMD_BIN)).c_str()) != 0)
      GTEST_SKIP() << "nobody cannot run " << PKMD_BIN << " (a directory on its path is closed)";
  }
  const TempDir dir;
  // What the unprivileged pkmd reads and writes: the config, a directory it may write in, and
  // one it may not.
  ASSERT_EQ(::chmod(dir.path().c_str(), 0755), 0);
  const std::string config = dir.file("pkmd.yaml");
  write_file(config, read_file(PKMD_CONFIG));
  ASSERT_EQ(::chmod(config.c_str(), 0644), 0);
  const std::string open = dir.file("open"), shut = dir.file("shut");
  std::filesystem::create_directory(open);
  std::filesystem::create_directory(shut);
  ASSERT_EQ(::chmod(open.c_str(), 0777), 0);
  ASSERT_EQ(::chmod(shut.c_str(), 0555), 0);
  const std::string base = "--config " + shell_quote(config) + " --record-dir " + shell_quote(open);
  const auto run_as = [&](const std::string& a) {
    return run_bounded("/bin/sh", "-c " + shell_quote(as_user + shell_quote(PKMD_BIN) + " " + a), 60,
                       dir.file("pkmd.err"));
  };
  for (const std::string mode : {"", " --check"}) {
    const CtlResult r = run_as(base + mode + " --socket " + shell_quote(shut + "/s.sock"));
    EXPECT_EQ(r.exit_code, 77) << mode << r.describe();
    EXPECT_TRUE(contains(r.err, "Permission denied")) << mode << r.describe();
  }
  // --check tries the real-time set-up as start-up runs it: what start-up refuses below.
  const CtlResult check = run_as(base + " --check --require-rt --rt-priority 99");
  CtlResult r;
  // Real time refused: or this user may have it (then pkmd starts; stopped here at once).
  r = run_as(base + " --socket " + shell_quote(open + "/s.sock") + " --require-rt --rt-priority 99 & p=$!; " +
             "i=0; while [ $i -lt 300 ] && kill -0 $p 2>/dev/null && [ ! -S " + shell_quote(open + "/s.sock") +
             " ]; do sleep 0.1; i=$((i+1)); done; " + "if [ -S " + shell_quote(open + "/s.sock") +
             " ]; then kill $p; wait $p; exit 200; fi; wait $p");
  if (r.exit_code == 200) {
    EXPECT_EQ(check.exit_code, 0) << check.describe();
    GTEST_SKIP() << "this user may use real time: --require-rt was not refused";
  }
  EXPECT_EQ(r.exit_code, 77) << r.describe();
  EXPECT_TRUE(contains(r.err, "real-time set-up refused (--require-rt)")) << r.describe();
  EXPECT_EQ(check.exit_code, 77) << check.describe();
  EXPECT_TRUE(contains(check.err, "real-time set-up refused (--require-rt)")) << check.describe();
}

// ---- what a running pkmd says of its version ---------------------------------------------------

class PkmdVersion : public PkmdTest {};

TEST_F(PkmdVersion, TheFirstLogLineAndStatusNameTheVersionAndEveryReplyTheProtocol) {
  // What `pkmd --version` says after the name (not this test's own build_info: a build may have
  // relinked the tools after a commit and not this test).
  const TempDir dir;
  std::string version = pkmd(dir, "--version").out;
  ASSERT_EQ(version.rfind("pkmd ", 0), 0u) << version;
  version = version.substr(5, version.size() - 6);
  // The journal's first line of this pkmd.
  std::istringstream log(pkmd_->log());
  std::string first;
  std::getline(log, first);
  EXPECT_TRUE(contains(first, "pkmd " + version + " (protocol 1) starting, config ")) << first;
  const CtlResult st = pkmctl(pkmd_->socket(), "--json status");
  ASSERT_EQ(st.exit_code, 0) << st.describe();
  const json j = st.out_json();
  EXPECT_EQ(j.value("version", ""), version) << j.dump();
  EXPECT_EQ(j.value("protocol", 0), daemon::kProtocolVersion) << j.dump();
  // Every reply of the daemon, refusals too.
  for (const std::string cmd : {"stats", "disable", "mode pid", "record stop"}) {
    const CtlResult r = pkmctl(pkmd_->socket(), "--json " + cmd);
    const json reply = r.out_json();
    EXPECT_EQ(reply.value("protocol", 0), daemon::kProtocolVersion) << cmd << ": " << r.describe();
    EXPECT_FALSE(contains(r.err, "speaks protocol")) << r.describe();
  }
  const CtlResult text = pkmctl(pkmd_->socket(), "status");
  EXPECT_TRUE(std::regex_search(
      text.out, std::regex("\npkmd +" + std::regex_replace(version, std::regex("[.()]"), "\\$&") + ", protocol 1\n")))
      << text.describe();
  EXPECT_TRUE(text.err.empty()) << text.describe();
}

}  // namespace
}  // namespace pkmd::process_test
