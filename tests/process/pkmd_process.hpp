// SPDX-License-Identifier: Apache-2.0
#pragma once
// Process-level test support: a real `pkmd` child process on the embedded loopback default
// (plant in-process, lockstep), in a temp directory with its own socket and a copy of
// config/palida.yaml; the real `pkmctl` run through popen; a raw Unix-socket client for
// input pkmctl would never send.
//
// Never leaves a process behind: the child gets PR_SET_PDEATHSIG(SIGKILL) (the test binary
// dying, e.g. killed by ctest, kills it), and the fixture's teardown SIGTERMs it, waits
// (bounded) and SIGKILLs it after the timeout. Every wait here is bounded.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "pkmd/daemon/line_client.hpp"
#include "temp_dir.hpp"

#ifndef PKMD_BIN
#error "PKMD_BIN (the pkmd binary) must be defined by the build"
#endif
#ifndef PKMCTL_BIN
#error "PKMCTL_BIN (the pkmctl binary) must be defined by the build"
#endif
#ifndef PKMD_CONFIG
#error "PKMD_CONFIG (config/palida.yaml) must be defined by the build"
#endif

namespace pkmd::process_test {

using nlohmann::json;
using ::pkmd::test::TempDir;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

inline std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void write_file(const std::string& path, const std::string& text) {
  // Written aside and renamed: pkmd never reads a half-written file.
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    if (!out) throw std::runtime_error("cannot write " + tmp);
  }
  std::filesystem::rename(tmp, path);
}

// `text` with the first occurrence of `from` replaced by `to`; throws if absent (the test
// would otherwise test the unchanged file).
inline std::string replace_once(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  if (at == std::string::npos) throw std::runtime_error("config text has no '" + from + "'");
  text.replace(at, from.size(), to);
  return text;
}

// 1-based line number of the first line containing `needle` (0 if none).
inline int line_of(const std::string& text, const std::string& needle) {
  const auto at = text.find(needle);
  if (at == std::string::npos) return 0;
  int line = 1;
  for (std::size_t i = 0; i < at; ++i) line += text[i] == '\n' ? 1 : 0;
  return line;
}

inline std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// ---- a raw client --------------------------------------------------------------------------

// pkmd's own line client (daemon/line_client.hpp) with the test's defaults: optional lines,
// bool sends, a 10 s timeout on every wait.
class RawClient {
 public:
  RawClient() = default;
  explicit RawClient(const std::string& path) { connect_to(path); }

  // errno of a failed connect, 0 on success.
  int connect_to(const std::string& path) { return c_.connect(path); }
  bool connected() const { return c_.connected(); }
  void close() { c_.close(); }

  // Sends everything (false if the peer went away first).
  bool send_all(const std::string& data) { return c_.send_all(data) == 0; }

  // The next line (without '\n'), or nullopt on timeout or when the peer closed first.
  std::optional<std::string> read_line(std::chrono::milliseconds timeout = 10s) {
    std::string line;
    if (c_.read_line(line, timeout) != daemon::LineClient::Read::line) return std::nullopt;
    return line;
  }

  // True when the peer closes the connection (EOF or reset) within `timeout`; data that
  // arrives first is kept for read_line.
  bool closed_by_peer(std::chrono::milliseconds timeout = 10s) { return c_.closed_by_peer(timeout); }

  // One request line, one reply parsed (discarded JSON when the line is not JSON; null when
  // no line came).
  json request(const std::string& line, std::chrono::milliseconds timeout = 10s) {
    if (!send_all(line + "\n")) return nullptr;
    const auto r = read_line(timeout);
    if (!r) return nullptr;
    return json::parse(*r, nullptr, false);
  }

  // Request lines sent in one write, their replies in order (discarded JSON when a line is
  // not JSON); stops at the first reply missing its timeout (fewer replies than lines then).
  std::vector<json> requests(const std::vector<std::string>& lines, std::chrono::milliseconds timeout = 10s) {
    std::vector<json> replies;
    std::string all;
    for (const std::string& l : lines) all += l + "\n";
    if (!send_all(all)) return replies;
    for (std::size_t i = 0; i < lines.size(); ++i) {
      const auto r = read_line(timeout);
      if (!r) break;
      replies.push_back(json::parse(*r, nullptr, false));
    }
    return replies;
  }

 private:
  daemon::LineClient c_;
};

// ---- pkmctl --------------------------------------------------------------------------------

struct CtlResult {
  int exit_code = -1;  // 124: killed by the outer timeout
  std::string out, err;
  std::string describe() const {
    return "exit " + std::to_string(exit_code) + "\nstdout:\n" + out + "\nstderr:\n" + err;
  }
  json out_json() const {
    // --json prints one reply per line; the last one is the final state.
    std::istringstream in(out);
    std::string line, last;
    while (std::getline(in, line))
      if (!line.empty()) last = line;
    return json::parse(last, nullptr, false);
  }
};

// `binary args` under coreutils `timeout` (a hung program cannot hang the test), stdout and
// stderr (through err_file) apart.
inline CtlResult run_bounded(const std::string& binary, const std::string& args, int timeout_s,
                             const std::string& err_file) {
  const std::string cmd = "timeout -k 5 " + std::to_string(timeout_s) + " " + shell_quote(binary) + " " + args + " 2>" +
                          shell_quote(err_file) + " </dev/null";
  CtlResult r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) throw std::runtime_error("popen failed");
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = ::pclose(p);
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
  r.err = read_file(err_file);
  return r;
}

// `pkmctl --socket S <args>`, bounded as above.
inline CtlResult pkmctl(const std::string& socket, const std::string& args, int timeout_s = 30,
                        const std::string& err_file = "") {
  return run_bounded(PKMCTL_BIN, "--socket " + shell_quote(socket) + " " + args, timeout_s,
                     err_file.empty() ? socket + ".pkmctl.err" : err_file);
}

// ---- the pkmd process -----------------------------------------------------------------------

class PkmdProcess {
 public:
  PkmdProcess(std::string config, std::string socket, std::string log, std::vector<std::string> extra = {})
      : config_(std::move(config)), socket_(std::move(socket)), log_(std::move(log)), extra_(std::move(extra)) {}
  ~PkmdProcess() { terminate(); }
  PkmdProcess(const PkmdProcess&) = delete;
  PkmdProcess& operator=(const PkmdProcess&) = delete;

  // Before start(): the child's RLIMIT_FSIZE [bytes] (a write beyond it raises SIGXFSZ, or
  // fails with EFBIG where that is ignored).
  void set_file_size_limit(rlim_t bytes) { file_size_limit_ = bytes; }
  // Before start(): the child's stdout and stderr go to this descriptor instead of the log file
  // (e.g. a pipe whose reader is gone); the caller keeps it and closes it after start().
  void set_output_fd(int fd) { output_fd_ = fd; }

  void start() {
    std::vector<std::string> args = {PKMD_BIN, "--config", config_, "--socket", socket_};
    args.insert(args.end(), extra_.begin(), extra_.end());
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int log_fd = ::open(log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (log_fd < 0) throw std::runtime_error("cannot open " + log_);
    const pid_t parent = ::getpid();
    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
      // Child: async-signal-safe calls only until exec.
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != parent) ::_exit(127);
      const int out_fd = output_fd_ >= 0 ? output_fd_ : log_fd;
      ::dup2(out_fd, STDOUT_FILENO);
      ::dup2(out_fd, STDERR_FILENO);
      if (file_size_limit_) {
        const rlimit lim{*file_size_limit_, *file_size_limit_};
        if (::setrlimit(RLIMIT_FSIZE, &lim) != 0) ::_exit(126);
      }
      const int null_fd = ::open("/dev/null", O_RDONLY);
      if (null_fd >= 0) ::dup2(null_fd, STDIN_FILENO);
      // The test binary blocks nothing; make sure the child starts with default signals.
      sigset_t none;
      sigemptyset(&none);
      ::sigprocmask(SIG_SETMASK, &none, nullptr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    ::close(log_fd);
  }

  pid_t pid() const { return pid_; }
  bool running() {
    poll_exit();
    return pid_ > 0 && !status_;
  }
  // The wait status once the process has ended.
  std::optional<int> exit_status() {
    poll_exit();
    return status_;
  }
  std::string log() const { return read_file(log_); }
  const std::string& socket() const { return socket_; }

  // Until `status` answers ok over the socket (or the process dies, or the timeout).
  bool wait_until_answering(std::chrono::milliseconds timeout = 10s) {
    const auto end = Clock::now() + timeout;
    while (Clock::now() < end) {
      if (!running()) return false;
      RawClient c;
      if (c.connect_to(socket_) == 0) {
        const json r = c.request(R"({"cmd":"status"})", 2s);
        if (r.is_object() && r.value("ok", false)) return true;
      }
      std::this_thread::sleep_for(20ms);
    }
    return false;
  }

  void signal(int sig) {
    if (running()) ::kill(pid_, sig);
  }

  // Waits for the end (bounded); the wait status, or nullopt when it is still running.
  std::optional<int> wait_exit(std::chrono::milliseconds timeout) {
    const auto end = Clock::now() + timeout;
    while (Clock::now() < end) {
      if (!running()) return status_;
      std::this_thread::sleep_for(10ms);
    }
    return running() ? std::nullopt : status_;
  }

  // SIGTERM, bounded wait, SIGKILL: never leaves the process behind.
  void terminate(std::chrono::milliseconds grace = 15s) {
    if (pid_ <= 0 || status_) return;
    signal(SIGTERM);
    if (wait_exit(grace)) return;
    ::kill(pid_, SIGKILL);
    int st = 0;
    if (::waitpid(pid_, &st, 0) == pid_) status_ = st;
    killed_ = true;
  }
  bool was_killed() const { return killed_; }

 private:
  void poll_exit() {
    if (pid_ <= 0 || status_) return;
    int st = 0;
    const pid_t r = ::waitpid(pid_, &st, WNOHANG);
    if (r == pid_) status_ = st;
  }

  std::string config_, socket_, log_;
  std::vector<std::string> extra_;
  std::optional<rlim_t> file_size_limit_;
  int output_fd_ = -1;
  pid_t pid_ = -1;
  std::optional<int> status_;
  bool killed_ = false;
};

inline std::string describe_wait_status(int st) {
  if (WIFEXITED(st)) return "exit " + std::to_string(WEXITSTATUS(st));
  if (WIFSIGNALED(st)) return std::string("signal ") + strsignal(WTERMSIG(st));
  return "status " + std::to_string(st);
}

// ---- the fixture -----------------------------------------------------------------------------

// A pkmd on a temp copy of config/palida.yaml, answering on a temp socket. Its log is printed
// when the test fails.
class PkmdTest : public ::testing::Test {
 protected:
  // Extra command-line arguments of pkmd (override in a derived fixture).
  virtual std::vector<std::string> extra_args() const { return {}; }
  // The config pkmd starts with, from config/palida.yaml's text (override to change it).
  virtual std::string adjust_config(std::string text) const { return text; }
  // The process before it is started (override to set its limits or its output).
  virtual void configure(PkmdProcess&) {}

  void SetUp() override {
    config_text_ = read_file(PKMD_CONFIG);
    ASSERT_FALSE(config_text_.empty()) << PKMD_CONFIG;
    config_text_ = adjust_config(config_text_);
    config_ = dir_.file("pkmd.yaml");
    write_file(config_, config_text_);
    socket_ = dir_.file("pkmd.sock");
    std::vector<std::string> args = extra_args();
    args.insert(args.end(), {"--record-dir", dir_.path()});  // recordings go to the test's temp dir
    pkmd_ = std::make_unique<PkmdProcess>(config_, socket_, dir_.file("pkmd.log"), args);
    configure(*pkmd_);
    pkmd_->start();
    ASSERT_TRUE(pkmd_->wait_until_answering(10s)) << "pkmd did not answer status within 10 s\n" << log_excerpt();
  }

  void TearDown() override {
    if (pkmd_) {
      pkmd_->terminate();
      if (pkmd_->was_killed()) ADD_FAILURE() << "pkmd did not exit within 15 s of SIGTERM; killed";
    }
    if (HasFailure() && pkmd_)
      std::cerr << "---- pkmd log (" << dir_.path() << ") ----\n" << pkmd_->log() << "---- end ----\n";
  }

  std::string log_excerpt() const { return pkmd_ ? "pkmd log:\n" + pkmd_->log() : std::string(); }

  CtlResult ctl(const std::string& args, int timeout_s = 30) { return pkmctl(socket_, args, timeout_s); }

  // `pkmctl --json status` parsed (fails the test on a bad reply).
  json status() {
    const CtlResult r = ctl("--json status", 15);
    EXPECT_EQ(r.exit_code, 0) << r.describe();
    json j = r.out_json();
    EXPECT_TRUE(j.is_object() && j.value("ok", false)) << r.describe();
    return j.is_object() ? j : json::object();
  }

  // Status over a raw connection (fast: no process per poll).
  json raw_status() {
    RawClient c(socket_);
    json j = c.request(R"({"cmd":"status"})", 5s);
    return j.is_object() ? j : json::object();
  }

  // Polls status (raw) until pred holds; the last status either way.
  json wait_status(const std::function<bool(const json&)>& pred, std::chrono::milliseconds timeout = 15s) {
    const auto end = Clock::now() + timeout;
    json s;
    while (Clock::now() < end) {
      s = raw_status();
      if (!s.empty() && pred(s)) return s;
      std::this_thread::sleep_for(20ms);
    }
    return s;
  }

  static bool is_state(const json& s, const char* state) { return s.value("state", std::string()) == state; }

  // pkmctl enable, then wait for state "enabled".
  void enable() {
    const CtlResult r = ctl("enable", 15);
    ASSERT_EQ(r.exit_code, 0) << r.describe();
    const json s = wait_status([](const json& j) { return is_state(j, "enabled") || is_state(j, "faulted"); });
    ASSERT_TRUE(is_state(s, "enabled")) << "not enabled within 15 s: " << s.dump() << "\n" << log_excerpt();
  }

  // The parts of a status that a refused request must not change (the pose, the cycle count
  // and the following error move).
  static json essential(json s) {
    for (const char* k : {"id", "pose", "cycles", "error_um", "ripple_um"}) s.erase(k);
    return s;
  }

  TempDir dir_;
  std::string config_text_, config_, socket_;
  std::unique_ptr<PkmdProcess> pkmd_;
};

}  // namespace pkmd::process_test
