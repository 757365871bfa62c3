// SPDX-License-Identifier: Apache-2.0
#pragma once
// A stand-in for pkmd's control socket, for pkm-web's tests: a Unix socket server in the test
// process that answers geometry, status, subscribe and commands the way docs/telemetry.md and
// daemon/protocol.hpp say, records every request line, and sends stream lines the test hands
// it to every subscribed connection. One thread, non-blocking sockets; every wait bounded.
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "pkmd/common/unique_fd.hpp"

namespace pkmd::web::test {

using nlohmann::json;

inline json fake_geometry() {
  json base = json::array(), plat = json::array();
  for (int j = 0; j < 6; ++j) {
    const double ab = (j / 2) * 2.0943951023931953 + (j % 2 ? 0.25 : -0.25);
    const double ap = (j / 2) * 2.0943951023931953 + (j % 2 ? 0.8 : -0.8);
    base.push_back({0.6 * std::cos(ab), 0.6 * std::sin(ab), 0.0});
    plat.push_back({0.25 * std::cos(ap), 0.25 * std::sin(ap), 0.0});
  }
  return {{"base_joints", base},
          {"platform_joints", plat},
          {"home_pose", {0.0, 0.0, 0.8, 0.0, 0.0, 0.0}},
          {"stroke", {0.5, 1.2}},
          {"orientation", "R = Rz(c) Ry(b) Rx(a)"}};
}

// A sample line as pkmd streams it (the keys pkm-web and its page read).
inline std::string fake_sample(std::uint64_t cycle, const std::string& state = "enabled", const json& fault = nullptr,
                               std::size_t pad = 0) {
  const double t = static_cast<double>(cycle) * 0.0005;
  json j = {{"stream", "sample"},
            {"cycle", cycle},
            {"t", t},
            {"state", state},
            {"mode", "decoupled"},
            {"q_d", {0.9, 0.9, 0.9, 0.9, 0.9, 0.9}},
            {"q", {0.9, 0.9, 0.9, 0.9, 0.9, 0.9}},
            {"error", {1e-6, -2e-6, 3e-6, 0.0, 0.0, 1e-7}},
            {"current", {0.5, 0.6, 0.7, 0.8, 0.9, 1.0}},
            {"inertia", {20.0, 21.0, 22.0, 23.0, 24.0, 25.0}},
            {"pose", {0.001 * std::sin(t), 0.0, 0.8, 0.0, 0.0, 0.0}},
            {"pose_d", {0.0, 0.0, 0.8, 0.0, 0.0, 0.0}},
            {"fresh", 63},
            {"saturated", 0},
            {"motion", nullptr},
            {"fault", fault}};
  if (pad != 0) j["pad"] = std::string(pad, 'x');
  return j.dump();
}

class FakePkmd {
 public:
  struct Options {
    bool refuse_subscribe = false;  // answer subscribe with unknown_command (a pkmd too old)
    bool answer_subscribe = true;   // false: never answer it (a hung pkmd)
    bool answer_commands = true;    // false: record commands but never answer them
    double cycle_rate_hz = 2000.0;
  };

  explicit FakePkmd(std::string path) : FakePkmd(std::move(path), Options{}) {}
  FakePkmd(std::string path, Options o) : path_(std::move(path)), opt_(o) {}
  ~FakePkmd() { stop(); }
  FakePkmd(const FakePkmd&) = delete;
  FakePkmd& operator=(const FakePkmd&) = delete;

  void start() {
    stop();
    listen_.reset(::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
    if (!listen_) throw std::runtime_error("socket");
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    if (path_.size() >= sizeof a.sun_path) throw std::runtime_error("socket path too long");
    std::memcpy(a.sun_path, path_.data(), path_.size());
    ::unlink(path_.c_str());
    if (::bind(listen_.get(), reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) throw std::runtime_error("bind");
    if (::listen(listen_.get(), 16) != 0) throw std::runtime_error("listen");
    wake_.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
    stop_ = false;
    thread_ = std::thread([this] { run(); });
  }

  // pkmd gone: every connection closed, the socket removed.
  void stop() {
    if (!thread_.joinable()) return;
    stop_ = true;
    poke();
    thread_.join();
    listen_.reset();
    ::unlink(path_.c_str());
    std::lock_guard lock(m_);
    conns_.clear();
  }

  // Every connection closed (EOF at pkm-web), still listening: pkm-web should come back.
  void drop_clients() {
    std::lock_guard lock(m_);
    drop_ = true;
    poke();
  }

  // `line` (one JSON object, no '\n') to every subscribed connection.
  void emit(const std::string& line) {
    std::lock_guard lock(m_);
    for (Conn& c : conns_)
      if (c.subscribed) c.out += line + "\n";
    poke();
  }

  std::size_t subscribers() const {
    std::lock_guard lock(m_);
    return static_cast<std::size_t>(
        std::count_if(conns_.begin(), conns_.end(), [](const Conn& c) { return c.subscribed; }));
  }
  std::size_t connections_accepted() const {
    std::lock_guard lock(m_);
    return accepted_;
  }
  std::vector<json> requests() const {
    std::lock_guard lock(m_);
    return requests_;
  }
  // Requests whose cmd is `cmd`.
  std::vector<json> requests(const std::string& cmd) const {
    std::vector<json> out;
    for (const json& r : requests())
      if (r.is_object() && r.value("cmd", std::string()) == cmd) out.push_back(r);
    return out;
  }
  // The most bytes ever waiting to go to one connection: grows only while pkm-web does not read.
  std::size_t max_backlog() const {
    std::lock_guard lock(m_);
    return max_backlog_;
  }
  std::size_t backlog() const {
    std::lock_guard lock(m_);
    std::size_t n = 0;
    for (const Conn& c : conns_) n += c.out.size();
    return n;
  }
  void set_status(json s) {
    std::lock_guard lock(m_);
    status_ = std::move(s);
  }

  // Polls pred every 10 ms until it holds or `timeout` passes.
  static bool wait_for(const std::function<bool()>& pred, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (pred()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return pred();
  }

 private:
  struct Conn {
    UniqueFd fd;
    std::string in, out;
    bool subscribed = false;
  };

  void poke() {
    if (!wake_) return;
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(wake_.get(), &one, sizeof one);
  }

  json reply_for(const json& req) {
    // m_ held.
    const json id = req.contains("id") ? req["id"] : json(nullptr);
    const std::string cmd = req.value("cmd", std::string());
    if (cmd == "geometry") return {{"ok", true}, {"id", id}, {"geometry", fake_geometry()}};
    if (cmd == "status") {
      json s = status_;
      s["ok"] = true;
      s["id"] = id;
      return s;
    }
    if (cmd == "subscribe") {
      if (opt_.refuse_subscribe)
        return {{"ok", false},
                {"id", id},
                {"error", {{"code", "unknown_command"}, {"message", "unknown command 'subscribe'"}}}};
      const double rate = req.value("rate_hz", 100.0);
      const double d = std::max(1.0, std::round(opt_.cycle_rate_hz / rate));
      return {{"ok", true},
              {"id", id},
              {"subscribed",
               {{"rate_hz", opt_.cycle_rate_hz / d},
                {"decimation", static_cast<std::uint64_t>(d)},
                {"cycle_rate_hz", opt_.cycle_rate_hz},
                {"buffer_bytes", 131072}}}};
    }
    return {{"ok", true}, {"id", id}, {"message", "fake " + cmd}};
  }

  void run() {
    while (!stop_) {
      std::vector<pollfd> p;
      {
        std::lock_guard lock(m_);
        if (drop_) {
          conns_.clear();
          drop_ = false;
        }
        p.push_back({listen_.get(), POLLIN, 0});
        p.push_back({wake_.get(), POLLIN, 0});
        for (const Conn& c : conns_)
          p.push_back({c.fd.get(), static_cast<short>(POLLIN | (c.out.empty() ? 0 : POLLOUT)), 0});
      }
      if (::poll(p.data(), p.size(), 100) < 0 && errno != EINTR) return;
      if (p[1].revents & POLLIN) {
        std::uint64_t v = 0;
        [[maybe_unused]] const ssize_t n = ::read(wake_.get(), &v, sizeof v);
      }
      std::lock_guard lock(m_);
      if (p[0].revents & POLLIN) {
        const int fd = ::accept4(listen_.get(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (fd >= 0) {
          conns_.push_back(Conn{UniqueFd(fd), {}, {}, false});
          ++accepted_;
        }
      }
      // Only the connections polled this round (a new one is polled next round).
      for (std::size_t i = 2; i < p.size() && i - 2 < conns_.size(); ++i) {
        Conn& c = conns_[i - 2];
        if (p[i].revents & (POLLIN | POLLHUP | POLLERR)) {
          char buf[65536];
          const ssize_t n = ::recv(c.fd.get(), buf, sizeof buf, MSG_DONTWAIT);
          if (n == 0 || (n < 0 && errno != EAGAIN && errno != EINTR)) {
            c.fd.reset();
            continue;
          }
          if (n > 0) c.in.append(buf, static_cast<std::size_t>(n));
          for (auto nl = c.in.find('\n'); nl != std::string::npos; nl = c.in.find('\n')) {
            const std::string line = c.in.substr(0, nl);
            c.in.erase(0, nl + 1);
            const json req = json::parse(line, nullptr, false);
            requests_.push_back(req);
            if (!req.is_object()) continue;
            const std::string cmd = req.value("cmd", std::string());
            if (cmd == "subscribe" && !opt_.answer_subscribe) continue;
            if (!opt_.answer_commands && cmd != "subscribe" && cmd != "geometry" && cmd != "status") continue;
            const json rep = reply_for(req);
            c.out += rep.dump() + "\n";
            if (cmd == "subscribe" && rep.value("ok", false)) c.subscribed = true;
          }
        }
        if (!c.out.empty() && c.fd) {
          const ssize_t n = ::send(c.fd.get(), c.out.data(), c.out.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
          if (n > 0) c.out.erase(0, static_cast<std::size_t>(n));
          if (n < 0 && errno != EAGAIN && errno != EINTR) c.fd.reset();
        }
        max_backlog_ = std::max(max_backlog_, c.out.size());
      }
      conns_.erase(std::remove_if(conns_.begin(), conns_.end(), [](const Conn& c) { return !c.fd; }), conns_.end());
    }
  }

  const std::string path_;
  const Options opt_;
  UniqueFd listen_, wake_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  mutable std::mutex m_;
  std::vector<Conn> conns_;
  std::vector<json> requests_;
  std::size_t accepted_ = 0;
  std::size_t max_backlog_ = 0;
  bool drop_ = false;
  json status_ = {{"state", "disabled"}, {"mode", "decoupled"}, {"fault", nullptr},
                  {"motion", nullptr},   {"pose", nullptr},     {"cycles", 0}};
};

}  // namespace pkmd::web::test
