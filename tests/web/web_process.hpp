// SPDX-License-Identifier: Apache-2.0
#pragma once
// Test support for pkm-web as a process: start it (its port read from its log line
// "pkm-web: listening on http://127.0.0.1:PORT/"), stop it, and talk to it over HTTP: plain
// requests (cpp-httplib's client), raw bytes (for what no client sends) and event streams.
// Never leaves a process behind (PR_SET_PDEATHSIG, SIGTERM then SIGKILL); every wait bounded.
#include <arpa/inet.h>
#include <fcntl.h>
#include <httplib.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <fstream>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "pkmd/common/unique_fd.hpp"

#ifndef PKM_WEB_BIN
#error "PKM_WEB_BIN (the pkm-web binary) must be defined by the build"
#endif

namespace pkmd::web::test {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

class WebProcess {
 public:
  WebProcess(std::vector<std::string> args, std::string log) : args_(std::move(args)), log_(std::move(log)) {}
  ~WebProcess() { terminate(); }
  WebProcess(const WebProcess&) = delete;
  WebProcess& operator=(const WebProcess&) = delete;

  void start() {
    std::vector<std::string> argv_s = {PKM_WEB_BIN};
    argv_s.insert(argv_s.end(), args_.begin(), args_.end());
    std::vector<char*> argv;
    for (auto& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int log_fd = ::open(log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (log_fd < 0) throw std::runtime_error("cannot open " + log_);
    const pid_t parent = ::getpid();
    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork");
    if (pid_ == 0) {
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != parent) ::_exit(127);
      ::dup2(log_fd, STDOUT_FILENO);
      ::dup2(log_fd, STDERR_FILENO);
      const int null_fd = ::open("/dev/null", O_RDONLY);
      if (null_fd >= 0) ::dup2(null_fd, STDIN_FILENO);
      sigset_t none;
      sigemptyset(&none);
      ::sigprocmask(SIG_SETMASK, &none, nullptr);
      ::unsetenv("JOURNAL_STREAM");
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    ::close(log_fd);
  }

  // The port from the log's listening line, or 0 when the process ended or 10 s passed.
  int wait_port(std::chrono::milliseconds timeout = 10s) {
    static const std::regex re(R"(pkm-web: listening on http://[^ ]*:([0-9]+)/)");
    const auto end = Clock::now() + timeout;
    while (Clock::now() < end) {
      std::smatch m;
      const std::string text = log();
      if (std::regex_search(text, m, re)) return std::stoi(m[1]);
      if (!running()) return 0;
      std::this_thread::sleep_for(10ms);
    }
    return 0;
  }

  bool running() {
    poll_exit();
    return pid_ > 0 && !status_;
  }
  pid_t pid() const { return pid_; }
  std::string log() const { return slurp(log_); }
  void signal(int sig) {
    if (running()) ::kill(pid_, sig);
  }
  std::optional<int> wait_exit(std::chrono::milliseconds timeout) {
    const auto end = Clock::now() + timeout;
    while (Clock::now() < end) {
      if (!running()) return status_;
      std::this_thread::sleep_for(10ms);
    }
    return running() ? std::nullopt : status_;
  }
  // The exit code once ended by exit(), -1 otherwise (a signal, still running).
  int exit_code() {
    poll_exit();
    return status_ && WIFEXITED(*status_) ? WEXITSTATUS(*status_) : -1;
  }
  void terminate() {
    if (pid_ <= 0 || status_) return;
    signal(SIGTERM);
    if (wait_exit(15s)) return;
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
    if (::waitpid(pid_, &st, WNOHANG) == pid_) status_ = st;
  }
  std::vector<std::string> args_;
  std::string log_;
  pid_t pid_ = -1;
  std::optional<int> status_;
  bool killed_ = false;
};

// pkm-web run to its end (a refusal at start-up): exit code and log. -1: it kept running 10 s.
struct RunResult {
  int exit_code = -1;
  std::string log;
};
inline RunResult run_web(const std::vector<std::string>& args, const std::string& log_path) {
  WebProcess p(args, log_path);
  p.start();
  p.wait_exit(10s);
  RunResult r;
  r.exit_code = p.exit_code();
  p.terminate();
  r.log = p.log();
  return r;
}

// A TCP connection to 127.0.0.1:port (optionally with a small receive buffer: a browser that
// does not read).
inline UniqueFd tcp_connect(int port, int rcvbuf = 0) {
  UniqueFd s(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (!s) return s;
  if (rcvbuf > 0) ::setsockopt(s.get(), SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(s.get(), reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) s.reset();
  return s;
}

inline int local_port(int fd) {
  sockaddr_in a{};
  socklen_t n = sizeof a;
  if (::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n) != 0) return -1;
  return ntohs(a.sin_port);
}

inline bool send_all(int fd, const std::string& bytes) {
  std::size_t off = 0;
  while (off < bytes.size()) {
    const ssize_t n = ::send(fd, bytes.data() + off, bytes.size() - off, MSG_NOSIGNAL);
    if (n <= 0) return false;
    off += static_cast<std::size_t>(n);
  }
  return true;
}

// Reads until the peer closes, `until` is found in what came, or `timeout`.
inline std::string read_some(int fd, std::chrono::milliseconds timeout, const std::string& until = "") {
  std::string out;
  const auto end = Clock::now() + timeout;
  while (Clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now()).count();
    if (::poll(&p, 1, static_cast<int>(std::max<long long>(0, left))) <= 0) break;
    char buf[16384];
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
    if (!until.empty() && out.find(until) != std::string::npos) break;
  }
  return out;
}

// Raw request bytes in, the response's status code out (0: none came): for requests no HTTP
// client would send.
inline int raw_status(int port, const std::string& request, std::string* response = nullptr) {
  UniqueFd s = tcp_connect(port);
  if (!s || !send_all(s.get(), request)) return 0;
  const std::string r = read_some(s.get(), 10s, "\r\n\r\n");
  if (response) *response = r;
  if (r.rfind("HTTP/1.1 ", 0) != 0 || r.size() < 12) return 0;
  return std::stoi(r.substr(9, 3));
}

// One browser's event stream, read on its own thread through cpp-httplib's client.
class EventStream {
 public:
  explicit EventStream(int port, std::string host = "") : port_(port), host_(std::move(host)) {
    thread_ = std::thread([this] { run(); });
  }
  ~EventStream() { close(); }
  EventStream(const EventStream&) = delete;
  EventStream& operator=(const EventStream&) = delete;

  // Ends the stream at once: the client's socket is shut down under its blocking read.
  void close() {
    stop_ = true;
    {
      std::lock_guard lock(m_);
      if (cli_) cli_->stop();
    }
    if (thread_.joinable()) thread_.join();
  }
  int status() {
    std::lock_guard lock(m_);
    return status_;
  }
  bool ended() {
    std::lock_guard lock(m_);
    return ended_;
  }
  // Every event's data so far.
  std::vector<std::string> data() {
    std::lock_guard lock(m_);
    return events_;
  }
  std::vector<nlohmann::json> json_events() {
    std::vector<nlohmann::json> out;
    for (const auto& d : data()) out.push_back(nlohmann::json::parse(d, nullptr, false));
    return out;
  }
  // Receipt times of the events (for the latency figure).
  std::vector<Clock::time_point> times() {
    std::lock_guard lock(m_);
    return times_;
  }
  std::size_t count(const std::string& stream, const std::function<bool(const nlohmann::json&)>& pred = nullptr) {
    std::size_t n = 0;
    for (const auto& e : json_events())
      if (e.is_object() && e.value("stream", std::string()) == stream && (!pred || pred(e))) ++n;
    return n;
  }
  std::string raw() {
    std::lock_guard lock(m_);
    return raw_;
  }
  bool wait_for(const std::function<bool(EventStream&)>& pred, std::chrono::milliseconds timeout = 10s) {
    const auto end = Clock::now() + timeout;
    while (Clock::now() < end) {
      if (pred(*this)) return true;
      std::this_thread::sleep_for(5ms);
    }
    return pred(*this);
  }

 private:
  void run() {
    httplib::Client cli("127.0.0.1", port_);
    {
      std::lock_guard lock(m_);
      cli_ = &cli;
    }
    cli.set_read_timeout(15, 0);
    cli.set_connection_timeout(5, 0);
    httplib::Headers h;
    if (!host_.empty()) h.emplace("Host", host_);
    cli.Get(
        "/api/stream", h,
        [this](const httplib::Response& r) {
          std::lock_guard lock(m_);
          status_ = r.status;
          return r.status == 200 && !stop_;
        },
        [this](const char* d, std::size_t n) {
          std::lock_guard lock(m_);
          raw_.append(d, n);
          pending_.append(d, n);
          std::size_t at;
          while ((at = pending_.find("\n\n")) != std::string::npos) {
            const std::string block = pending_.substr(0, at);
            pending_.erase(0, at + 2);
            if (block.rfind("data: ", 0) == 0) {
              events_.push_back(block.substr(6));
              times_.push_back(Clock::now());
            }
          }
          return !stop_;
        });
    std::lock_guard lock(m_);
    ended_ = true;
    cli_ = nullptr;
  }
  const int port_;
  const std::string host_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::mutex m_;
  httplib::Client* cli_ = nullptr;  // while run() is in the request
  int status_ = 0;
  bool ended_ = false;
  std::string raw_, pending_;
  std::vector<std::string> events_;
  std::vector<Clock::time_point> times_;
};

}  // namespace pkmd::web::test
