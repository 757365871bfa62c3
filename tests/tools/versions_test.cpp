// SPDX-License-Identifier: Apache-2.0
// What every executable says of itself and how it ends (docs/exit-codes.md): --version, the
// usage errors (exit 2, the option named, never CLI11's own codes), the exit codes at the end
// of --help, the installed default config found from the executable's own location
// (tools/default_paths.hpp, pure functions and the build tree's binaries), and pkmctl's
// warning when pkmd speaks another protocol (against a stand-in pkmd on a socket).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "default_paths.hpp"
#include "pkmd/build_info.hpp"
#include "pkmd/daemon/control_server.hpp"
#include "pkmd/daemon/protocol.hpp"
#include "server_fixture.hpp"

namespace {

using nlohmann::json;
using pkmd::daemon::test::ServerThread;
using pkmd::daemon::test::TempDir;

struct Proc {
  int status = -1;
  std::string out, err;
};

// `cmd` through the shell, in `cwd`, stdout and stderr apart.
Proc run(const std::string& cmd, const std::string& cwd = "") {
  const TempDir errs("pkmd-versions-err");
  const std::string err_file = errs.file("stderr");
  const std::string full = (cwd.empty() ? "" : "cd '" + cwd + "' && ") + cmd + " 2>" + err_file + " </dev/null";
  Proc r;
  FILE* p = ::popen(full.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  std::size_t n = 0;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  std::ifstream e(err_file);
  std::stringstream ss;
  ss << e.rdbuf();
  r.err = ss.str();
  return r;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

struct Tool {
  const char* name;
  const char* path;
};
const std::vector<Tool> kTools = {
    {"pkmd", PKMD},           {"pkmctl", PKMCTL},         {"pkm-plant", PKM_PLANT},       {"pkm-sim", PKM_SIM},
    {"pkm-model", PKM_MODEL}, {"pkm-report", PKM_REPORT}, {"pkm-identify", PKM_IDENTIFY},
#ifdef PKM_WEB
    {"pkm-web", PKM_WEB}
#endif
};

std::string tool_path(const std::string& name) {
  for (const Tool& t : kTools)
    if (name == t.name) return t.path;
  ADD_FAILURE() << "no tool " << name;
  return "false";
}

// ---- --version ---------------------------------------------------------------------------

TEST(Versions, EveryExecutableSaysItsNameAndTheProjectVersionOnOneLine) {
  // "pkm-sim 0.1.0 (git 1a2b3c4)": the commit when built from a checkout (this one may be a copy),
  // the same for all (pkmd's, compared with: this test may not have been relinked since).
  const std::string pkmd = run(std::string(PKMD) + " --version").out;
  ASSERT_EQ(pkmd.rfind("pkmd ", 0), 0u) << pkmd;
  for (const Tool& t : kTools) {
    SCOPED_TRACE(t.name);
    const Proc r = run(std::string(t.path) + " --version");
    EXPECT_EQ(r.status, 0) << r.err;
    const std::regex line(std::string(t.name) + " " +
                          std::regex_replace(PKMD_PROJECT_VERSION, std::regex("\\."), "\\.") +
                          "\\S*( \\(git [0-9a-f]{7,40}\\))?\n");
    EXPECT_TRUE(std::regex_match(r.out, line)) << "[" << r.out << "]";
    EXPECT_TRUE(r.err.empty()) << r.err;
    EXPECT_EQ(r.out, std::string(t.name) + pkmd.substr(4));
  }
}

TEST(Versions, TheVersionTextIsTheProjectVersionAndTheCommit) {
  const std::string v(pkmd::build_info::version());
  EXPECT_EQ(v.rfind(PKMD_PROJECT_VERSION, 0), 0u) << v;
  const std::string commit(pkmd::build_info::git_commit());
  EXPECT_TRUE(std::regex_match(commit, std::regex("([0-9a-f]{7,40})?"))) << commit;
  EXPECT_EQ(pkmd::build_info::version_text(), commit.empty() ? v : v + " (git " + commit + ")");
  EXPECT_EQ(pkmd::build_info::version_line("pkmd"), "pkmd " + pkmd::build_info::version_text());
}

// ---- usage errors --------------------------------------------------------------------------

// CLI11's own codes (105 .. 115) leaked out of pkmd, pkm-sim, pkm-model and pkm-report, and
// pkm-sim's, pkm-model's and pkm-report's usage code was 1. Every usage error is 2 now, with
// CLI11's message naming the option on stderr.
TEST(UsageErrors, AnUnknownOptionExits2AndTheMessageNamesIt) {
  std::vector<std::string> cases;
  for (const Tool& t : kTools) cases.push_back(std::string(t.name) + " --no-such-option");
  // Where a subcommand or an argument is required, the unknown option is still what is named
  // (CLI11 checks requirements first: "A subcommand is required").
  for (const char* c :
       {"pkmctl status --no-such-option", "pkmctl --no-such-option status", "pkm-model --no-such-option",
        "pkm-model summary --no-such-option", "pkm-identify base --no-such-option", "pkm-report --no-such-option"})
    cases.push_back(c);
  for (const std::string& c : cases) {
    SCOPED_TRACE(c);
    const std::string name = c.substr(0, c.find(' '));
    const Proc r = run(tool_path(name) + c.substr(name.size()));
    EXPECT_EQ(r.status, 2) << r.err;
    EXPECT_TRUE(contains(r.err, "--no-such-option")) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
}

TEST(UsageErrors, ABadValueExits2AndTheMessageNamesTheOption) {
  const TempDir dir("pkmd-versions");
  const struct {
    std::string tool, args, option;
  } cases[] = {
      {"pkmd", "--log-level Info --check", "--log-level"},
      {"pkmd", "--rt-priority 100 --check", "--rt-priority"},
      {"pkmd", "--receive-deadline-us nan --check", "--receive-deadline-us"},
      {"pkmd", "--rt-cpu x", "--rt-cpu"},
      {"pkmctl", "--timeout nan status", "--timeout"},
      {"pkmctl", "move 0 0 0.8 0 0 0 --speed-scale 2", "--speed-scale"},
      {"pkmctl", "mode fast", "mode"},
      {"pkm-plant", "--clock sundial", "--clock"},
      {"pkm-plant", "--duration -1", "--duration"},
      {"pkm-sim", "--mode fast", "--mode"},
      {"pkm-sim", "--current-noise 1", "--current-noise"},
      {"pkm-model", "mass-matrix --pose 1 2", "pose"},
      {"pkm-model", "inertia-path --samples 3", "--samples"},
      {"pkm-report", "--plot", "--plot"},
      {"pkm-identify", "excite --duration nan --out " + dir.file("x.csv"), "--duration"},
      {"pkm-web", "--rate nan", "--rate"},
      {"pkm-web", "--max-views 0", "--max-views"},
  };
  for (const auto& c : cases) {
#ifndef PKM_WEB
    if (c.tool == "pkm-web") continue;
#endif
    SCOPED_TRACE(c.tool + " " + c.args);
    const Proc r = run(tool_path(c.tool) + " " + c.args);
    EXPECT_EQ(r.status, 2) << r.err;
    EXPECT_TRUE(contains(r.err, c.option)) << r.err;
  }
}

// ---- --help ----------------------------------------------------------------------------------

// The lines of `text` after the last "Exit codes:" line: every one "  <code>  <meaning>", and
// nothing after them.
std::vector<int> exit_codes_footer(const std::string& text) {
  const std::size_t at = text.rfind("\nExit codes:\n");
  if (at == std::string::npos) return {};
  std::istringstream in(text.substr(at + 13));
  std::vector<int> codes;
  std::string line;
  const std::regex row("  ([0-9]+) +\\S.*");
  std::smatch m;
  while (std::getline(in, line)) {
    if (!std::regex_match(line, m, row)) {
      ADD_FAILURE() << "not an exit code line at the end of --help: [" << line << "]";
      return {};
    }
    codes.push_back(std::stoi(m[1]));
  }
  return codes;
}

TEST(Help, EveryHelpEndsWithTheToolsExitCodes) {
  for (const Tool& t : kTools) {
    SCOPED_TRACE(t.name);
    const Proc r = run(std::string(t.path) + " --help");
    EXPECT_EQ(r.status, 0) << r.err;
    EXPECT_TRUE(contains(r.out, "--version")) << r.out;
    const std::vector<int> codes = exit_codes_footer(r.out);
    ASSERT_FALSE(codes.empty()) << r.out;
    for (int c : {0, 2, 70}) EXPECT_NE(std::find(codes.begin(), codes.end(), c), codes.end()) << c << "\n" << r.out;
    // Only 0, 1, 2, the sysexits codes and 130 (pkmctl's Ctrl-C), never CLI11's.
    for (int c : codes) EXPECT_TRUE(c <= 2 || (c >= 64 && c <= 78) || c == 130) << c;
  }
  // The daemon's causes, the names systemd shows; pkm-plant the same codes for the same causes.
  const std::vector<int> pkmd = exit_codes_footer(run(std::string(PKMD) + " --help").out);
  EXPECT_EQ(pkmd, (std::vector<int>{0, 1, 2, 66, 69, 70, 73, 77, 78}));
  const std::vector<int> plant = exit_codes_footer(run(std::string(PKM_PLANT) + " --help").out);
  EXPECT_EQ(plant, (std::vector<int>{0, 1, 2, 66, 69, 70, 73, 78}));
}

// ---- pkm-plant: pkmd's codes for the same causes ------------------------------------------------

TEST(PkmPlantExit, AConfigThatCannotBeReadIs66AnInvalidOne78) {
  const TempDir dir("pkmd-versions");
  const std::string bad = dir.write("bad.yaml", "machine:\n  gravity: [0, 0]\n");
  for (const auto& [config, code, says] :
       std::vector<std::tuple<std::string, int, std::string>>{{dir.file("none.yaml"), 66, "cannot read the config"},
                                                              {dir.path(), 66, "cannot read the config"},
                                                              {bad, 78, "invalid config"}}) {
    SCOPED_TRACE(config);
    const Proc r = run(std::string(PKM_PLANT) + " --config '" + config + "' --self-test --duration 0.1");
    EXPECT_EQ(r.status, code) << r.err;
    EXPECT_TRUE(contains(r.err, says)) << r.err;
  }
}

// ---- the installed default config ------------------------------------------------------------

using pkmd::build_info::InstallLayout;
using pkmd::tools::config_spec;
using pkmd::tools::default_candidates;
using pkmd::tools::install_path;
using pkmd::tools::install_prefix;
using pkmd::tools::web_spec;

TEST(DefaultPaths, ThePrefixIsFoundFromTheExecutablesPlace) {
  EXPECT_EQ(install_prefix("/opt/pkmd/bin/pkm-sim", "bin", "/usr/local"), "/opt/pkmd");
  EXPECT_EQ(install_prefix("/usr/bin/pkmd", "bin", "/usr/local"), "/usr");
  EXPECT_EQ(install_prefix("/bin/pkmd", "bin", "/usr/local"), "/");
  EXPECT_EQ(install_prefix("/p/lib/x86_64/bin/pkmd", "lib/x86_64/bin", "/usr/local"), "/p");
  EXPECT_EQ(install_prefix("/p/bin/pkmd", "./bin/", "/usr/local"), "/p");
  // An absolute bindir says nothing of the prefix; nor does an unknown executable.
  EXPECT_EQ(install_prefix("/somewhere/pkmd", "/usr/bin", "/usr/local"), "/usr/local");
  EXPECT_EQ(install_prefix("", "bin", "/usr/local"), "/usr/local");
}

TEST(DefaultPaths, TheConfigIsWhereTheInstallPutsIt) {
  // cmake/install_config.cmake's rule: under the prefix, but /etc for the prefixes / and /usr.
  EXPECT_EQ(install_path("/opt/p", "etc/pkmd", true), "/opt/p/etc/pkmd");
  EXPECT_EQ(install_path("/usr", "etc/pkmd", true), "/etc/pkmd");
  EXPECT_EQ(install_path("/usr/", "etc/pkmd", true), "/etc/pkmd");
  EXPECT_EQ(install_path("/", "etc/pkmd", true), "/etc/pkmd");
  EXPECT_EQ(install_path("/usr", "share/pkmd/web", false), "/usr/share/pkmd/web");
  EXPECT_EQ(install_path("/opt/p", "/etc/pkmd", true), "/etc/pkmd");  // Debian: sysconfdir /etc

  const InstallLayout local{"/usr/local", "bin", "etc", "share"};
  const InstallLayout debian{"/usr", "bin", "/etc", "share"};
  EXPECT_EQ(default_candidates("/tmp/x/p/bin/pkm-sim", "", local, config_spec(local)),
            std::vector<std::string>{"/tmp/x/p/etc/pkmd/pkmd.yaml"});
  EXPECT_EQ(default_candidates("/usr/bin/pkmd", "", local, config_spec(local)),
            std::vector<std::string>{"/etc/pkmd/pkmd.yaml"});
  EXPECT_EQ(default_candidates("/tmp/stage/usr/bin/pkmd", "", debian, config_spec(debian)),
            std::vector<std::string>{"/etc/pkmd/pkmd.yaml"});
  EXPECT_EQ(default_candidates("/opt/p/bin/pkm-web", "", local, web_spec(local)),
            std::vector<std::string>{"/opt/p/share/pkmd/web"});
  // The build tree: the marker's file. No executable known: the configured prefix.
  EXPECT_EQ(default_candidates("/b/tools/pkm-sim", "/src/config/palida.yaml", local, config_spec(local)),
            std::vector<std::string>{"/src/config/palida.yaml"});
  EXPECT_EQ(default_candidates("", "", local, config_spec(local)),
            std::vector<std::string>{"/usr/local/etc/pkmd/pkmd.yaml"});
  // Never the working directory's config/palida.yaml.
  for (const auto& c : default_candidates("/x/bin/pkm-sim", "", local, config_spec(local)))
    EXPECT_TRUE(std::filesystem::path(c).is_absolute()) << c;
}

TEST(DefaultPaths, TheMarkersLinesAreReadByKey) {
  using pkmd::tools::marker_value;
  const std::string text = "# comment config=/no\nconfigx=/wrong\nconfig=/src/config/palida.yaml\r\nweb=/src/web\n";
  EXPECT_EQ(marker_value(text, "config"), "/src/config/palida.yaml");
  EXPECT_EQ(marker_value(text, "web"), "/src/web");
  EXPECT_EQ(marker_value(text, "other"), "");
  EXPECT_EQ(marker_value("", "config"), "");
  EXPECT_EQ(marker_value("config=", "config"), "");
  EXPECT_EQ(marker_value("config", "config"), "");
}

TEST(DefaultPaths, AFakeExecutableFindsItsMarkerOrItsInstall) {
  const TempDir dir("pkmd-versions");
  const InstallLayout local{"/usr/local", "bin", "etc", "share"};
  std::filesystem::create_directories(dir.file("p/bin"));
  std::filesystem::create_directories(dir.file("p/etc/pkmd"));
  const std::string exe = dir.file("p/bin/pkm-sim");
  // Installed: the file under the prefix, found (or not, still named).
  auto d = pkmd::tools::resolve_default(exe, local, config_spec(local));
  EXPECT_EQ(d.path, dir.file("p/etc/pkmd/pkmd.yaml"));
  EXPECT_FALSE(d.found);
  EXPECT_FALSE(d.build_tree);
  EXPECT_TRUE(contains(pkmd::tools::missing_default(d, "config"), dir.file("p/etc/pkmd/pkmd.yaml")));
  dir.write("p/etc/pkmd/pkmd.yaml", "x");
  d = pkmd::tools::resolve_default(exe, local, config_spec(local));
  EXPECT_TRUE(d.found);
  EXPECT_TRUE(contains(pkmd::tools::describe_default(d), "(installed)"));
  // A marker next to it: the build tree's file.
  const std::string marker = dir.file("p/bin/pkmd-build-tree");
  dir.write("p/bin/pkmd-build-tree", "config=" + dir.file("src.yaml") + "\n");
  d = pkmd::tools::resolve_default(exe, local, config_spec(local));
  EXPECT_TRUE(d.build_tree);
  EXPECT_EQ(d.path, dir.file("src.yaml"));
  EXPECT_FALSE(d.found);
  // A marker that is a directory, a FIFO (it must not block) or far too long is no marker.
  std::filesystem::remove(marker);
  std::filesystem::create_directory(marker);
  EXPECT_FALSE(pkmd::tools::resolve_default(exe, local, config_spec(local)).build_tree);
  std::filesystem::remove(marker);
  ASSERT_EQ(::mkfifo(marker.c_str(), 0600), 0);
  EXPECT_FALSE(pkmd::tools::resolve_default(exe, local, config_spec(local)).build_tree);
  std::filesystem::remove(marker);
  dir.write("p/bin/pkmd-build-tree", std::string(8192, '#') + "\nconfig=/late\n");
  EXPECT_FALSE(pkmd::tools::resolve_default(exe, local, config_spec(local)).build_tree);
}

TEST(DefaultPaths, ThisExecutableIsWhereTheKernelSays) {
  std::array<char, 4096> buf{};
  const ssize_t n = ::readlink("/proc/self/exe", buf.data(), buf.size() - 1);
  ASSERT_GT(n, 0);
  EXPECT_EQ(pkmd::tools::self_exe(), std::string(buf.data(), static_cast<std::size_t>(n)));
}

// Run from the build tree, from any working directory, a tool takes the source tree's config:
// pkm-sim's and pkm-identify's default was config/palida.yaml in the working directory.
TEST(DefaultPaths, TheBuildTreesToolsTakeTheSourceConfigFromAnyDirectory) {
  const std::string source_config = std::string(PKMD_SOURCE_DIR) + "/config/palida.yaml";
  for (const char* t : {"pkmd", "pkm-sim", "pkm-identify base"}) {
    SCOPED_TRACE(t);
    const std::string name = std::string(t).substr(0, std::string(t).find(' '));
    const Proc help = run(tool_path(name) + std::string(t).substr(name.size()) + " --help");
    EXPECT_TRUE(contains(help.out, "default " + source_config + " (the source tree's")) << help.out;
  }
  const Proc sim = run(std::string(PKM_SIM) + " --design", "/");
  EXPECT_EQ(sim.status, 0) << sim.err;
  EXPECT_TRUE(contains(sim.out, "design: crossover")) << sim.out;
  const Proc base = run(std::string(PKM_IDENTIFY) + " base --states 50 --json", "/");
  EXPECT_EQ(base.status, 0) << base.err;
}

// ---- pkmctl and the protocol version --------------------------------------------------------

// A stand-in pkmd that says `protocol` (none: states none, as before protocol 1) in its
// replies; a motion it accepts has ended at the next status.
class FakePkmd {
 public:
  explicit FakePkmd(std::optional<json> protocol) : protocol_(std::move(protocol)) {
    pkmd::daemon::ControlServerConfig cfg;
    cfg.path = dir_.file("pkmd.sock");
    server_ = std::make_unique<ServerThread>(cfg, [this](const pkmd::daemon::Request& r) { return answer(r); });
  }
  Proc ctl(const std::string& args) {
    return run(std::string(PKMCTL) + " --socket " + dir_.file("pkmd.sock") + " " + args);
  }
  int statuses() {
    std::lock_guard<std::mutex> l(m_);
    return statuses_;
  }

 private:
  json answer(const pkmd::daemon::Request& r) {
    using namespace pkmd::daemon;
    std::lock_guard<std::mutex> l(m_);
    json reply;
    if (std::holds_alternative<cmd::Status>(r.command)) {
      ++statuses_;
      StatusReport s;
      s.state = "enabled";
      // An accepted motion runs for three status requests, then has completed.
      if (accepted_ && ++polls_ <= 3) {
        s.state = "moving";
        s.motion = MotionProgress{1, "benchmark", 0.5 * polls_, 2.0, 0.25 * polls_};
      } else if (accepted_) {
        s.last_motion = MotionOutcome{1, "benchmark", "completed", 2.0, 2.0, 5.0};
      }
      reply = ok_reply(to_json(s));
      reply.erase("protocol");
      reply.erase("version");
      if (protocol_) {
        reply["version"] = "9.9.9 (git abcdef0)";
        reply["protocol"] = *protocol_;
      }
      return reply;
    }
    if (std::holds_alternative<cmd::Run>(r.command)) {
      accepted_ = true;
      reply = ok_reply(to_json(MotionAccepted{1, "benchmark", 2.0}));
    } else {
      reply = ok_reply({{"message", "done"}});
    }
    if (protocol_) reply["protocol"] = *protocol_;
    return reply;
  }

  TempDir dir_{"pkmd-fake"};
  std::optional<json> protocol_;
  std::mutex m_;
  int statuses_ = 0;
  bool accepted_ = false;
  int polls_ = 0;  // status requests since the motion was accepted
  std::unique_ptr<ServerThread> server_;
};

std::size_t count_of(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = s.find(what); at != std::string::npos; at = s.find(what, at + 1)) ++n;
  return n;
}

TEST(ProtocolVersion, ADaemonOfThisProtocolGetsNoWarningAndItsVersionIsShown) {
  FakePkmd fake{json(pkmd::daemon::kProtocolVersion)};
  const Proc r = fake.ctl("status");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  EXPECT_TRUE(std::regex_search(r.out, std::regex("\npkmd +9\\.9\\.9 \\(git abcdef0\\), protocol 1\n"))) << r.out;
  const Proc e = fake.ctl("enable");
  EXPECT_EQ(e.status, 0) << e.err;
  EXPECT_TRUE(e.err.empty()) << e.err;
}

TEST(ProtocolVersion, ANewerDaemonIsNamedInOneWarningAndPkmctlStillWorks) {
  FakePkmd fake{json(2)};
  const std::string warning = "pkmctl: pkmd speaks protocol 2, this pkmctl 1: pkmd is newer";
  Proc r = fake.ctl("status");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(count_of(r.err, warning), 1u) << r.err;
  EXPECT_TRUE(contains(r.out, "state")) << r.out;
  // Any reply that says it: a command's too.
  r = fake.ctl("enable");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(count_of(r.err, warning), 1u) << r.err;
  EXPECT_TRUE(contains(r.out, "enable: done")) << r.out;
  // Once per run, however many replies say it (--wait polls status).
  r = fake.ctl("run benchmark --wait");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_GE(fake.statuses(), 5);
  EXPECT_EQ(count_of(r.err, "pkmd speaks protocol"), 1u) << r.err;
  EXPECT_TRUE(contains(r.out, "completed")) << r.out;
  // --json: stdout stays the replies alone.
  r = fake.ctl("--json status");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_FALSE(json::parse(r.out, nullptr, false).is_discarded()) << r.out;
  EXPECT_EQ(count_of(r.err, warning), 1u) << r.err;
}

TEST(ProtocolVersion, ADaemonBeforeProtocolOneIsOlder) {
  FakePkmd fake{std::nullopt};
  // A command's reply without a protocol says nothing (the server's own replies have none).
  Proc r = fake.ctl("enable");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  // A status reply without one is a pkmd before versions.
  r = fake.ctl("status");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(count_of(r.err, "pkmctl: pkmd speaks protocol 0, this pkmctl 1: pkmd is older"), 1u) << r.err;
  EXPECT_TRUE(std::regex_search(r.out, std::regex("\npkmd +version not stated, protocol not stated\n"))) << r.out;
}

TEST(ProtocolVersion, AProtocolThatIsNoIntegerOrAbsurdBreaksNothing) {
  for (const json& p : {json("1"), json(1.5), json(nullptr), json::array({1}), json(18446744073709551615ull),
                        json(-9223372036854775807LL - 1)}) {
    SCOPED_TRACE(p.dump());
    FakePkmd fake{p};
    const Proc r = fake.ctl("status");
    EXPECT_EQ(r.status, 0) << r.err;
    EXPECT_LE(count_of(r.err, "pkmd speaks protocol"), 1u) << r.err;
    if (p.is_number_integer()) {
      EXPECT_EQ(count_of(r.err, "pkmd speaks protocol"), 1u) << r.err;
    }
  }
}

TEST(ProtocolVersion, TheStatusReportCarriesVersionAndProtocol) {
  pkmd::daemon::StatusReport s;
  s.version = "0.1.0 (git 1a2b3c4)";
  const json j = pkmd::daemon::to_json(s);
  EXPECT_EQ(j["version"], "0.1.0 (git 1a2b3c4)");
  EXPECT_EQ(j["protocol"], pkmd::daemon::kProtocolVersion);
  const pkmd::daemon::StatusReport back = pkmd::daemon::status_from_json(j);
  EXPECT_EQ(back.version, s.version);
  EXPECT_EQ(back.protocol, pkmd::daemon::kProtocolVersion);
  json old = j;
  old.erase("protocol");
  old.erase("version");
  EXPECT_EQ(pkmd::daemon::status_from_json(old).protocol, 0);
  EXPECT_EQ(pkmd::daemon::status_from_json(old).version, "");
  EXPECT_EQ(pkmd::daemon::protocol_of(json{{"protocol", 7}}), 7);
  EXPECT_EQ(pkmd::daemon::protocol_of(json{{"protocol", "7"}}), std::nullopt);
  EXPECT_EQ(pkmd::daemon::protocol_of(json::array()), std::nullopt);
  EXPECT_EQ(pkmd::daemon::protocol_of(json{{"protocol", 18446744073709551615ull}}), INT64_MAX);
}

}  // namespace
