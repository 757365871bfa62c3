// SPDX-License-Identifier: Apache-2.0
// pkmctl end to end: the real binary (popen) against a ControlServer with a fake daemon in
// this process. Checks what it sends, what it prints and its exit codes.
#include <fcntl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <numbers>
#include <sstream>

#include "server_fixture.hpp"

using namespace pkmd;
using namespace pkmd::daemon;
using namespace pkmd::daemon::test;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

struct Proc {
  int status = -1;
  std::string out;
  std::string err;
};

// Runs `args` through the shell with pkmctl in front; stdout captured, stderr to a file.
Proc pkmctl(const TempDir& dir, const std::string& args, const std::string& env = "") {
  const std::string err_file = dir.file("stderr.txt");
  const std::string cmd = env + " " + PKMCTL + " " + args + " 2>" + err_file;
  Proc r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int rc = pclose(p);
  r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  std::ifstream e(err_file);
  std::stringstream ss;
  ss << e.rdbuf();
  r.err = ss.str();
  return r;
}

// A daemon stand-in with one simulated motion: each status request advances it by 0.5 s of
// its 2 s, so --wait sees 25, 50, 75 % and then the end, whatever the polling rate.
class FakeDaemon {
 public:
  std::optional<double> fault_at;  // the motion faults when t reaches this
  bool enabled = true;
  double step_s = 0.5;  // motion time per status request [s]; 0: the motion never ends
  // At the first status after a motion was accepted, it has ended and another client's
  // motion (the next id) has ended after it: its own outcome is no longer in status.
  bool superseded = false;

  ControlServer::Handler handler() {
    return [this](const Request& r) { return answer(r); };
  }
  std::vector<Request> requests() {
    std::lock_guard<std::mutex> l(m_);
    return requests_;
  }
  Request last() {
    std::lock_guard<std::mutex> l(m_);
    return requests_.empty() ? Request{} : requests_.back();
  }

 private:
  json answer(const Request& r) {
    std::lock_guard<std::mutex> l(m_);
    requests_.push_back(r);
    const Command& c = r.command;
    if (std::holds_alternative<cmd::Status>(c)) return ok_reply(to_json(advance()));
    if (std::holds_alternative<cmd::Stats>(c)) {
      return ok_reply(
          {{"period_us", 500.0},
           {"cycles", 40000},
           {"wake_latency", {{"count", 40000}, {"min_us", 1.5}, {"mean_us", 4.25}, {"max_us", 87.5}}},
           {"compute_time", {{"count", 40000}, {"min_us", 2.0}, {"mean_us", 2.7}, {"max_us", 9.0}}},
           {"overruns", 0},
           {"can_interfaces", json::array({"can0: up, can, 1000000 bit/s (sample point 87.5 %), error-active",
                                           "can1: up, can, 1000000 bit/s, error-passive, tx errors 130"})},
           {"latency_histogram", json::array({{{"lower_us", 0.0}, {"upper_us", 10.0}, {"count", 39990}},
                                              {{"lower_us", 80.0}, {"upper_us", 90.0}, {"count", 10}}})}});
    }
    if (std::holds_alternative<cmd::Run>(c) || std::holds_alternative<cmd::Move>(c) ||
        std::holds_alternative<cmd::Home>(c)) {
      if (!enabled) return error_reply(ErrorCode::not_enabled, "drives are disabled; pkmctl enable first");
      if (status_.motion) return error_reply(ErrorCode::busy, "a motion is running");
      const std::string name = std::holds_alternative<cmd::Run>(c) ? "benchmark" : command_name(c);
      status_.motion = MotionProgress{++next_motion_, name, 0.0, 2.0, 0.0};
      status_.state = "moving";
      return ok_reply(to_json(MotionAccepted{next_motion_, name, 2.0}));
    }
    if (std::holds_alternative<cmd::Drives>(c)) return ok_reply(drives_reply());
    if (std::holds_alternative<cmd::Reload>(c))
      return ok_reply({{"message", "gains reloaded from /etc/pkmd/pkmd.yaml"}});
    return ok_reply();
  }

  // Two drives of the `drives` reply (protocol.hpp): one up, one faulted with a latched EMCY
  // and a bus condition after it.
  static json drives_reply() {
    json up = {{"index", 0},
               {"drive", 1},
               {"node_id", 1},
               {"bus", "can0"},
               {"eds", "built-in (family A)"},
               {"vendor_id", "0x0000504B"},
               {"product_code", "0x00000402"},
               {"startup", "ready"},
               {"startup_error", nullptr},
               {"state", "operation-enabled"},
               {"statusword", "0x1237"},
               {"nmt", "operational"},
               {"heartbeat", "alive"},
               {"heartbeat_age_ms", 14.75},
               {"error_register", "0x00"},
               {"last_emcy", nullptr},
               {"emcy_latched", false},
               {"emcy_latched_code", nullptr},
               {"emcy_count", 0},
               {"emcy_informational", 0},
               {"boot_ups", 0},
               {"recommissioned", 0},
               {"sdo_exchanges", 73},
               {"tpdo_missed", 0},
               {"tpdo_late", 0},
               {"malformed", 0},
               {"faulted", false}};
    json down = up;
    down["index"] = 1;
    down["drive"] = 2;
    down["node_id"] = 12;
    down["bus"] = "can1";
    down["eds"] = "/etc/pkmd/eds/drive.eds";
    down["state"] = "fault";
    down["statusword"] = "0x0218";
    down["heartbeat_age_ms"] = nullptr;
    down["nmt"] = nullptr;
    down["heartbeat"] = "not-seen";
    down["error_register"] = "0x03";
    down["last_emcy"] = {{"code", "0x8120"}, {"meaning", "CAN controller error-passive"}, {"informational", true}};
    down["emcy_latched"] = true;
    down["emcy_latched_code"] = "0x2310";
    down["emcy_count"] = 2;
    down["emcy_informational"] = 1;
    down["tpdo_missed"] = 12345;
    down["startup_error"] = "sdo_timeout";
    return {{"cycle", 4000},
            {"time_s", 2.0},
            {"bus_phase", "operational"},
            {"published_every_ms", 10.0},
            {"drives", json::array({up, down})}};
  }

  StatusReport advance() {
    StatusReport& s = status_;
    if (superseded && s.motion) {
      s.last_motion = MotionOutcome{++next_motion_, "home", "completed", 1.0, 1.0, 3.0};
      s.state = "enabled";
      s.motion.reset();
    }
    if (s.motion) {
      auto& m = *s.motion;
      m.t += step_s;
      m.progress = m.t / m.duration;
      s.max_error_um = 10.0 * m.t;
      if (fault_at && m.t >= *fault_at) {
        s.last_motion = MotionOutcome{m.id, m.name, "faulted", m.t, m.duration, s.max_error_um};
        s.fault = FaultInfo{"following_error", "drive 3: 5.2 mm > 5.0 mm", "immediate"};
        s.state = "faulted";
        s.motion.reset();
      } else if (m.t >= m.duration) {
        s.last_motion = MotionOutcome{m.id, m.name, "completed", m.t, m.duration, s.max_error_um};
        s.state = "enabled";
        s.motion.reset();
      }
    }
    return s;
  }

  std::mutex m_;
  std::vector<Request> requests_;
  StatusReport status_{"enabled",
                       ControlMode::decoupled,
                       true,
                       {},
                       {},
                       {},
                       std::array<double, 6>{0.0, 0.0, 0.82, 0.0, 0.0, 0.0},
                       0.0,
                       0.0,
                       std::nullopt,
                       1234,
                       "0.1.0 (git 1a2b3c4)",
                       kProtocolVersion};
  std::uint64_t next_motion_ = 0;
};

struct Rig {
  TempDir dir;
  FakeDaemon daemon;
  std::unique_ptr<ServerThread> server;
  std::string sock;

  Rig() : sock(dir.file("pkmd.sock")) {
    ControlServerConfig cfg;
    cfg.path = sock;
    server = std::make_unique<ServerThread>(cfg, daemon.handler());
  }
  Proc run(const std::string& args) { return pkmctl(dir, "--socket " + sock + " " + args); }
};

bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

// The output line that starts with `label`, its columns squeezed to single spaces (the
// tables' widths are presentation, not contract).
std::string row_of(const std::string& out, const std::string& label) {
  std::istringstream in(out);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(label, 0) != 0) continue;
    std::string squeezed;
    for (char c : line) {
      if (c == ' ' && !squeezed.empty() && squeezed.back() == ' ') continue;
      squeezed += c;
    }
    return squeezed;
  }
  return "";
}

}  // namespace

TEST(Pkmctl, StatusPrintsATable) {
  Rig rig;
  const Proc p = rig.run("status");
  EXPECT_EQ(p.status, 0) << p.err;
  EXPECT_EQ(row_of(p.out, "state"), "state enabled") << p.out;
  EXPECT_EQ(row_of(p.out, "mode"), "mode decoupled") << p.out;
  EXPECT_EQ(row_of(p.out, "fault"), "fault none") << p.out;
  EXPECT_EQ(row_of(p.out, "motion"), "motion none") << p.out;
  EXPECT_TRUE(contains(row_of(p.out, "pose"), "z +0.8200 m")) << p.out;
  EXPECT_EQ(row_of(p.out, "cycles"), "cycles 1234") << p.out;
  EXPECT_TRUE(p.err.empty()) << p.err;
}

TEST(Pkmctl, JsonPrintsTheRawReply) {
  Rig rig;
  const Proc p = rig.run("status --json");  // global option after the subcommand
  ASSERT_EQ(p.status, 0) << p.err;
  const json j = json::parse(p.out);
  EXPECT_EQ(j["ok"], true);
  EXPECT_EQ(j["state"], "enabled");
  EXPECT_EQ(j["id"], 1);
  EXPECT_EQ(p.out.back(), '\n');
}

TEST(Pkmctl, SocketFromTheEnvironment) {
  Rig rig;
  const Proc p = pkmctl(rig.dir, "--json status", "PKMD_SOCKET=" + rig.sock);
  ASSERT_EQ(p.status, 0) << p.err;
  EXPECT_EQ(json::parse(p.out)["state"], "enabled");
}

TEST(Pkmctl, MoveSendsThePoseInMetresAndRadians) {
  Rig rig;
  Proc p = rig.run("move 0.01 -0.02 0.8 0 0 -0.1 --speed-scale 0.5");
  ASSERT_EQ(p.status, 0) << p.err;
  EXPECT_TRUE(contains(p.out, "move: accepted as motion 1")) << p.out;
  auto m = std::get<cmd::Move>(rig.daemon.last().command);
  EXPECT_EQ(m.pose, (std::array<double, 6>{0.01, -0.02, 0.8, 0.0, 0.0, -0.1}));
  EXPECT_EQ(m.speed_scale, 0.5);
  rig.daemon.enabled = false;  // and the daemon's refusal is exit 1 with its code
  p = rig.run("move 10 -20 800 0 0 90 --mm --deg");
  EXPECT_EQ(p.status, 1);
  EXPECT_TRUE(contains(p.err, "[not_enabled]")) << p.err;
  EXPECT_TRUE(contains(p.err, "drives are disabled")) << p.err;
  m = std::get<cmd::Move>(rig.daemon.last().command);
  EXPECT_NEAR(m.pose[0], 0.01, 1e-15);
  EXPECT_NEAR(m.pose[2], 0.8, 1e-15);
  EXPECT_NEAR(m.pose[5], std::numbers::pi / 2, 1e-15);
}

TEST(Pkmctl, UsageErrorsExitTwoAndSendNothing) {
  Rig rig;
  for (const char* args : {"", "move 1 2 3", "move 1 2 3 4 5 6 7", "mode fast", "run", "run benchmark --file x.csv",
                           "run circle", "record", "record start", "frobnicate", "move 0 0 1 0 0 0 --speed-scale 2"}) {
    const Proc p = rig.run(args);
    EXPECT_EQ(p.status, 2) << args << ": " << p.err;
    EXPECT_FALSE(p.err.empty()) << args;
  }
  EXPECT_TRUE(rig.daemon.requests().empty());
  const Proc help = rig.run("--help");
  EXPECT_EQ(help.status, 0);
  EXPECT_TRUE(contains(help.out, "Exit codes")) << help.out;
}

TEST(Pkmctl, CannotConnectExits69WithAHint) {
  TempDir dir;
  Proc p = pkmctl(dir, "--socket " + dir.file("none.sock") + " status");
  EXPECT_EQ(p.status, 69);
  EXPECT_TRUE(contains(p.err, "cannot connect")) << p.err;
  EXPECT_TRUE(contains(p.err, "Is pkmd running")) << p.err;
  // A stale socket file: nothing listens.
  {
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    const sockaddr_un a = address_of(dir.file("stale.sock"));
    ASSERT_EQ(::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a), 0);
    ::close(fd);
  }
  p = pkmctl(dir, "--socket " + dir.file("stale.sock") + " status");
  EXPECT_EQ(p.status, 69);
  EXPECT_TRUE(contains(p.err, "not running")) << p.err;
  p = pkmctl(dir, "status", "PKMD_SOCKET=" + dir.file("none.sock"));
  EXPECT_EQ(p.status, 69);
  EXPECT_TRUE(contains(p.err, dir.file("none.sock"))) << p.err;
}

TEST(Pkmctl, NoReplyInTimeExits69) {
  TempDir dir;
  ControlServerConfig cfg;
  cfg.path = dir.file("pkmd.sock");
  ServerThread s(cfg, [](const Request&) {
    std::this_thread::sleep_for(600ms);  // a daemon that hangs (the server thread with it)
    return ok_reply();
  });
  const Proc p = pkmctl(dir, "--socket " + cfg.path + " --timeout 0.1 enable");
  EXPECT_EQ(p.status, 69);
  EXPECT_TRUE(contains(p.err, "no reply")) << p.err;
}

TEST(Pkmctl, ServerRefusalsAreErrorReplies) {
  TempDir dir;
  ControlServerConfig cfg;
  cfg.path = dir.file("pkmd.sock");
  cfg.max_clients = 1;
  EventLog log;
  ServerThread s(
      cfg, [](const Request&) { return ok_reply(); }, log.sink());
  TimedClient holder(cfg.path);  // takes the only slot
  ASSERT_TRUE(log.wait_for(ServerEventKind::accepted));
  // (stop, disable and status are still answered on a spare connection; a motion is not.)
  const Proc p = pkmctl(dir, "--socket " + cfg.path + " home");
  EXPECT_EQ(p.status, 1);
  EXPECT_TRUE(contains(p.err, "[busy]")) << p.err;
}

TEST(Pkmctl, RunBenchmarkWaitShowsProgressAndEnds) {
  Rig rig;
  const Proc p = rig.run("run benchmark --wait");
  ASSERT_EQ(p.status, 0) << p.err << p.out;
  // Not a TTY (popen): one line per 10 % step, then the end.
  EXPECT_TRUE(contains(p.out, "run benchmark  25 %  t=0.50/2.00 s  e_max=5 um")) << p.out;
  EXPECT_TRUE(contains(p.out, "run benchmark  50 %  t=1.00/2.00 s  e_max=10 um")) << p.out;
  EXPECT_TRUE(contains(p.out, "run benchmark  75 %  t=1.50/2.00 s  e_max=15 um")) << p.out;
  EXPECT_TRUE(contains(p.out, "run benchmark  completed  t=2.00/2.00 s  e_max=20 um")) << p.out;
  EXPECT_FALSE(contains(p.out, "\r"));
  const auto reqs = rig.daemon.requests();
  ASSERT_GE(reqs.size(), 5u);
  EXPECT_EQ(std::get<cmd::Run>(reqs[0].command).source, cmd::Run::Source::benchmark);
  for (std::size_t i = 1; i < reqs.size(); ++i) EXPECT_TRUE(std::holds_alternative<cmd::Status>(reqs[i].command));
  // A second motion gets a new id and waits for its own end.
  const Proc q = rig.run("home --wait");
  ASSERT_EQ(q.status, 0) << q.err;
  EXPECT_TRUE(contains(q.out, "home  completed")) << q.out;
}

// The motion waited for ended while pkmctl did not look (stopped, say), and another motion
// ended after it: status no longer has its outcome. Before, --wait said "completed" with
// t=0.00/0.00 and exit 0 for a motion that had been stopped.
TEST(Pkmctl, WaitForAMotionWhoseEndWasNotSeenSaysSoAndFails) {
  Rig rig;
  rig.daemon.superseded = true;
  const Proc p = rig.run("run benchmark --wait");
  EXPECT_EQ(p.status, 1) << p.err << p.out;
  EXPECT_FALSE(contains(p.out, "completed")) << p.out;
  EXPECT_TRUE(contains(p.err, "outcome unknown")) << p.err;
  EXPECT_TRUE(contains(p.err, "motion 2")) << p.err;
}

// Ctrl-C while --wait follows a motion stops the waiting, not the machine: exit 130 and a
// message saying the motion goes on (and how to stop it); nothing is sent to stop it. SIGINT
// is sent once pkmctl is polling (its third status request), so its handler is in place.
TEST(Pkmctl, CtrlCDuringWaitStopsWaitingNotTheMotion) {
  Rig rig;
  rig.daemon.step_s = 0.0;
  const std::string out_file = rig.dir.file("out.txt"), err_file = rig.dir.file("err.txt");
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {  // only async-signal-safe calls here: the server thread runs in the parent
    const int out = ::open(out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    const int err = ::open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (out < 0 || err < 0 || ::dup2(out, STDOUT_FILENO) < 0 || ::dup2(err, STDERR_FILENO) < 0) ::_exit(126);
    ::execl(PKMCTL, PKMCTL, "--socket", rig.sock.c_str(), "run", "benchmark", "--wait", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  auto statuses = [&] {
    int n = 0;
    for (const Request& r : rig.daemon.requests()) n += std::holds_alternative<cmd::Status>(r.command) ? 1 : 0;
    return n;
  };
  for (int i = 0; i < 1000 && statuses() < 3; ++i) std::this_thread::sleep_for(10ms);
  ASSERT_GE(statuses(), 3) << "pkmctl did not poll";
  ASSERT_EQ(::kill(pid, SIGINT), 0);
  int status = 0;
  pid_t done = 0;
  for (int i = 0; i < 1000 && done == 0; ++i) {
    done = ::waitpid(pid, &status, WNOHANG);
    if (done == 0) std::this_thread::sleep_for(10ms);
  }
  if (done == 0) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
  }
  ASSERT_EQ(done, pid) << "pkmctl still waiting 10 s after SIGINT";
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
  std::ifstream e(err_file);
  std::stringstream ss;
  ss << e.rdbuf();
  EXPECT_TRUE(contains(ss.str(), "stopped waiting; the motion goes on (pkmctl stop stops it)")) << ss.str();
  for (const Request& r : rig.daemon.requests()) EXPECT_FALSE(std::holds_alternative<cmd::Stop>(r.command));
}

TEST(Pkmctl, WaitReportsAFaultAndExitsOne) {
  Rig rig;
  rig.daemon.fault_at = 1.0;
  const Proc p = rig.run("move 0 0 0.9 0 0 0 --wait");
  EXPECT_EQ(p.status, 1);
  EXPECT_TRUE(contains(p.out, "move  faulted  t=1.00/2.00 s")) << p.out;
  EXPECT_TRUE(contains(p.err, "following_error: drive 3")) << p.err;
}

TEST(Pkmctl, WaitWithJsonPrintsTheAcceptAndTheFinalStatus) {
  Rig rig;
  const Proc p = rig.run("--json run benchmark --wait");
  ASSERT_EQ(p.status, 0) << p.err;
  std::istringstream lines(p.out);
  std::string a, b, extra;
  ASSERT_TRUE(std::getline(lines, a));
  ASSERT_TRUE(std::getline(lines, b));
  EXPECT_FALSE(std::getline(lines, extra)) << p.out;
  EXPECT_EQ(json::parse(a)["motion"]["id"], 1);
  EXPECT_EQ(json::parse(b)["last_motion"]["outcome"], "completed");
}

TEST(Pkmctl, RunFileAndRecordPathsAreMadeAbsolute) {
  Rig rig;
  Proc p = pkmctl(rig.dir, "--socket " + rig.sock + " run --file traj.csv", "cd " + rig.dir.path() + " &&");
  ASSERT_EQ(p.status, 0) << p.err;
  auto run = std::get<cmd::Run>(rig.daemon.last().command);
  EXPECT_EQ(run.source, cmd::Run::Source::file);
  EXPECT_EQ(std::filesystem::path(run.file), std::filesystem::path(rig.dir.path()) / "traj.csv");
  p = pkmctl(rig.dir, "--socket " + rig.sock + " record start ./out/../rec.csv", "cd " + rig.dir.path() + " &&");
  ASSERT_EQ(p.status, 0) << p.err;
  auto rec = std::get<cmd::Record>(rig.daemon.last().command);
  EXPECT_EQ(rec.action, cmd::Record::Action::start);
  EXPECT_EQ(std::filesystem::path(rec.file), std::filesystem::path(rig.dir.path()) / "rec.csv");
  p = rig.run("record stop");
  ASSERT_EQ(p.status, 0) << p.err;
  EXPECT_EQ(std::get<cmd::Record>(rig.daemon.last().command).action, cmd::Record::Action::stop);
}

TEST(Pkmctl, SimpleCommandsAndModes) {
  Rig rig;
  const struct {
    const char* args;
    std::size_t index;  // of the Command alternative
  } cases[] = {{"enable", 1}, {"disable", 2}, {"stop", 4}, {"reload", 6}, {"mode feedforward", 9}};
  for (const auto& c : cases) {
    const Proc p = rig.run(c.args);
    EXPECT_EQ(p.status, 0) << c.args << p.err;
    EXPECT_EQ(rig.daemon.last().command.index(), c.index) << c.args;
  }
  EXPECT_EQ(std::get<cmd::Mode>(rig.daemon.last().command).mode, ControlMode::feedforward);
  EXPECT_TRUE(contains(rig.run("reload").out, "reload: gains reloaded from /etc/pkmd/pkmd.yaml"));
  EXPECT_TRUE(contains(rig.run("enable").out, "enable: ok"));
}

TEST(Pkmctl, StatsTable) {
  Rig rig;
  Proc p = rig.run("stats");
  ASSERT_EQ(p.status, 0) << p.err;
  EXPECT_EQ(row_of(p.out, "period"), "period 500.0 us") << p.out;
  EXPECT_EQ(row_of(p.out, "cycles"), "cycles 40000") << p.out;
  EXPECT_EQ(row_of(p.out, "wake latency"), "wake latency 40000 1.5 4.2 87.5") << p.out;
  EXPECT_EQ(row_of(p.out, "compute time"), "compute time 40000 2.0 2.7 9.0") << p.out;
  EXPECT_EQ(row_of(p.out, "overruns"), "overruns 0") << p.out;
  EXPECT_LT(p.out.find("period"), p.out.find("overruns"));  // period and cycles first
  EXPECT_TRUE(contains(p.out, "latency histogram: 2 rows")) << p.out;
  // The CAN interfaces as the kernel has them, line by line, without --histogram.
  EXPECT_TRUE(contains(
      p.out, "\ncan interfaces\n  can0: up, can, 1000000 bit/s (sample point 87.5 %), error-active\n  can1: up"))
      << p.out;
  p = rig.run("stats --histogram");
  EXPECT_TRUE(contains(p.out, "[   80.0,    90.0) us  10")) << p.out;
}

// One aligned line per drive under a header; what the table shows by code only is spelt out
// below it; --json is the reply as sent.
TEST(Pkmctl, DrivesTable) {
  Rig rig;
  const Proc p = rig.run("drives");
  ASSERT_EQ(p.status, 0) << p.err;
  EXPECT_TRUE(std::holds_alternative<cmd::Drives>(rig.daemon.last().command));
  std::istringstream in(p.out);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_GE(lines.size(), 4u) << p.out;
  EXPECT_EQ(lines[0], "bus operational, cycle 4000 (machine time 2.000 s), published every 10 ms") << p.out;
  EXPECT_EQ(row_of(p.out, "drive  node"),
            "drive node bus vendor product startup state statusword nmt heartbeat age ms err reg last emcy latched "
            "emcy info boot-ups recomm sdo missed late malformed eds")
      << p.out;
  EXPECT_EQ(row_of(p.out, "    1"),
            " 1 1 can0 0x0000504B 0x00000402 ready operation-enabled 0x1237 operational alive 14.8 0x00 - no 0 0 0 "
            "0 73 0 0 0 built-in (family A)")
      << p.out;
  EXPECT_EQ(row_of(p.out, "    2"),
            " 2 12 can1 0x0000504B 0x00000402 ready fault 0x0218 - not-seen - 0x03 0x8120 yes 2 1 0 0 73 12345 0 0 "
            "/etc/pkmd/eds/drive.eds")
      << p.out;
  // Aligned: the columns start where their headers do.
  for (const char* col : {"state", "nmt", "last emcy", "eds"}) {
    const std::size_t at = lines[1].find(col);
    EXPECT_NE(lines[2].substr(at, 1), " ") << col << "\n" << p.out;
    EXPECT_NE(lines[3].substr(at, 1), " ") << col << "\n" << p.out;
  }
  EXPECT_TRUE(contains(p.out, "drive 2 (node 12 on can1): start-up error: sdo_timeout")) << p.out;
  EXPECT_TRUE(contains(p.out,
                       "drive 2 (node 12 on can1): last EMCY 0x8120 CAN controller error-passive (a bus condition, "
                       "ridden through); latched 0x2310 until enable"))
      << p.out;
  EXPECT_FALSE(contains(p.out, "drive 1 (node 1")) << "nothing to say of drive 1\n" << p.out;

  const Proc j = rig.run("drives --json");
  ASSERT_EQ(j.status, 0) << j.err;
  const json r = json::parse(j.out);
  EXPECT_EQ(r["drives"][1]["emcy_latched_code"], "0x2310");
  EXPECT_EQ(r["ok"], true);
}

TEST(Pkmctl, DrivesHelpSaysWhatItShows) {
  Rig rig;
  const Proc top = rig.run("--help");
  EXPECT_EQ(top.status, 0);
  EXPECT_TRUE(contains(top.out, "drives")) << top.out;
  EXPECT_TRUE(contains(top.out, "heartbeat age")) << top.out;
  const Proc sub = rig.run("drives --help");
  EXPECT_EQ(sub.status, 0);
  for (const char* what : {"identity 0x1018", "CiA 402", "NMT", "age ms", "error register 0x1001", "EMCY", "eds"})
    EXPECT_TRUE(contains(sub.out, what)) << what << "\n" << sub.out;
  EXPECT_TRUE(rig.daemon.requests().empty()) << "help sends nothing";
}
