// SPDX-License-Identifier: Apache-2.0
#pragma once
// Test support for the control socket: a temp directory, a ControlServer on its own thread
// (the test's stand-in for the supervisor) and a blocking line client with timeouts.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "pkmd/daemon/control_server.hpp"
#include "pkmd/daemon/line_client.hpp"
#include "temp_dir.hpp"

namespace pkmd::daemon::test {

using ::pkmd::test::TempDir;

// Events from the server thread, read by the test.
class EventLog {
 public:
  ControlServer::EventSink sink() {
    return [this](const ServerEvent& e) {
      std::lock_guard<std::mutex> l(m_);
      events_.push_back(e);
    };
  }
  std::size_t count(ServerEventKind k) const {
    std::lock_guard<std::mutex> l(m_);
    std::size_t n = 0;
    for (const auto& e : events_) n += e.kind == k ? 1 : 0;
    return n;
  }
  // Whether an event of kind k has a message containing `words`.
  bool has(ServerEventKind k, const std::string& words) const {
    std::lock_guard<std::mutex> l(m_);
    for (const auto& e : events_)
      if (e.kind == k && e.message.find(words) != std::string::npos) return true;
    return false;
  }
  // Waits up to `timeout` for at least n events of kind k.
  bool wait_for(ServerEventKind k, std::size_t n = 1,
                std::chrono::milliseconds timeout = std::chrono::seconds(5)) const {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (count(k) >= n) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return count(k) >= n;
  }

 private:
  mutable std::mutex m_;
  std::vector<ServerEvent> events_;
};

// The server opened on the test thread, then run on its own thread until destruction. With
// `each_round`, that thread calls it after every round (e.g. to publish stream lines, as the
// daemon's supervisor does between rounds), with the server: nothing else may touch it.
class ServerThread {
 public:
  using Round = std::function<void(ControlServer&)>;
  ServerThread(ControlServerConfig cfg, ControlServer::Handler handler, ControlServer::EventSink events = {},
               Round each_round = {}) {
    auto r = ControlServer::open(std::move(cfg), std::move(handler), std::move(events));
    if (!r.ok()) throw std::runtime_error(r.error());
    server_ = std::move(r).value();
    if (each_round)
      thread_ = std::thread([this, round = std::move(each_round)] {
        while (!stop_) {
          server_->run_once(1);
          round(*server_);
        }
      });
    else
      thread_ = std::thread([this] { server_->run(stop_, 10); });
  }
  ~ServerThread() { stop(); }
  void stop() {
    if (thread_.joinable()) {
      stop_ = true;
      thread_.join();
    }
    server_.reset();
  }
  ServerThread(const ServerThread&) = delete;
  ServerThread& operator=(const ServerThread&) = delete;

 private:
  std::unique_ptr<ControlServer> server_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

inline sockaddr_un address_of(const std::string& path) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::memcpy(a.sun_path, path.data(), std::min(path.size(), sizeof a.sun_path - 1));
  return a;
}

// pkmd's own line client (daemon/line_client.hpp) with a timeout on every wait, so that a
// broken server fails a test rather than hanging it (sends too: SO_SNDTIMEO).
class TimedClient {
 public:
  explicit TimedClient(const std::string& path, int timeout_ms = 5000) : timeout_(timeout_ms) {
    connect_errno_ = c_.connect(path);
    if (connect_errno_ != 0) return;
    timeval tv{timeout_ms / 1000, (timeout_ms % 1000) * 1000};
    ::setsockopt(c_.fd(), SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  }

  bool connected() const { return c_.connected(); }
  int connect_errno() const { return connect_errno_; }
  int fd() const { return c_.fd(); }

  bool send(std::string_view s) { return c_.send_all(s) == 0; }
  // The next line without its '\n'; nullopt on EOF, reset or timeout.
  std::optional<std::string> read_line() {
    std::string line;
    if (c_.read_line(line, timeout_) != LineClient::Read::line) return std::nullopt;
    return line;
  }
  nlohmann::json request(std::string_view line) {
    if (!send(std::string(line) + "\n")) return nullptr;
    const auto reply = read_line();
    if (!reply) return nullptr;
    return nlohmann::json::parse(*reply, nullptr, false);
  }
  // True when the server closed the connection (EOF or reset) with no further line.
  bool closed_by_server() { return c_.buffered() == 0 && c_.closed_by_peer(timeout_) && c_.buffered() == 0; }

 private:
  LineClient c_;
  std::chrono::milliseconds timeout_;
  int connect_errno_ = 0;
};

}  // namespace pkmd::daemon::test
