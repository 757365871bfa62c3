// SPDX-License-Identifier: Apache-2.0
#include "pkmd/web/upstream.hpp"

#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>

#include "pkmd/web/fanout.hpp"
#include "pkmd/web/log.hpp"

namespace pkmd::web {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

namespace {

int ms_until(Clock::time_point t) {
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(t - Clock::now()).count();
  return static_cast<int>(std::clamp<decltype(ms)>(ms, 0, INT_MAX));
}

// One message per cause: a pkmd that stays away is reported once, not every backoff.
std::string reason_text(int err) { return std::strerror(err); }

// connect() answers "connection refused" to anything at the path that is not a socket; say what
// is there instead, so that a wrong --socket is told from a pkmd that is not running.
std::string connect_reason(const std::string& path, int err) {
  struct stat st {};
  if (err == ECONNREFUSED && ::stat(path.c_str(), &st) == 0 && !S_ISSOCK(st.st_mode)) {
    if (S_ISDIR(st.st_mode)) return "it is a directory, not a socket (is --socket right?)";
    if (S_ISREG(st.st_mode)) return "it is a regular file, not a socket (is --socket right?)";
    return "it is not a socket (a FIFO or a device; is --socket right?)";
  }
  return reason_text(err);
}

}  // namespace

Upstream::Upstream(UpstreamConfig config, Hub& hub) : cfg_(std::move(config)), hub_(hub) {}

Upstream::~Upstream() { stop(); }

int Upstream::start() {
  const int fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (fd < 0) return errno;
  wake_fd_.reset(fd);
  announce(false);  // the browsers that come before pkmd does learn that it is away
  thread_ = std::thread([this] { run(); });
  return 0;
}

void Upstream::stop() {
  {
    std::lock_guard lock(m_);
    stop_ = true;
  }
  wake();
  if (thread_.joinable()) thread_.join();
}

void Upstream::wake() {
  if (!wake_fd_) return;
  const std::uint64_t one = 1;
  // EAGAIN: the counter is already non-zero, the thread wakes anyway.
  [[maybe_unused]] const ssize_t n = ::write(wake_fd_.get(), &one, sizeof one);
}

UpstreamSnapshot Upstream::snapshot() const {
  std::lock_guard lock(m_);
  return snap_;
}

std::string Upstream::hello_line() const {
  std::lock_guard lock(m_);
  return hello_line_locked();
}

std::string Upstream::hello_line_locked() const {
  // Ordered: "stream" first, as every line of the stream has it.
  using ojson = nlohmann::ordered_json;
  ojson h = {{"stream", "hello"}};
  const bool known = snap_.decimation != 0;
  h["rate_hz"] = known ? ojson(snap_.rate_hz) : ojson(nullptr);
  h["decimation"] = known ? ojson(snap_.decimation) : ojson(nullptr);
  h["cycle_rate_hz"] = known ? ojson(snap_.cycle_rate_hz) : ojson(nullptr);
  h["geometry"] = snap_.geometry.empty() ? ojson(nullptr) : ojson::parse(snap_.geometry, nullptr, false);
  h["status"] = snap_.status.empty() ? ojson(nullptr) : ojson::parse(snap_.status, nullptr, false);
  h["commands"] = cfg_.commands_enabled;
  h["upstream_connected"] = snap_.connected;
  return h.dump(-1, ' ', false, ojson::error_handler_t::replace);
}

void Upstream::announce(bool connected) {
  std::lock_guard lock(m_);
  snap_.connected = connected;
  const std::string hello = hello_line_locked();
  const std::string notice = std::string(R"({"stream":"upstream","connected":)") + (connected ? "true" : "false") + "}";
  if (connected)
    hub_.set_preamble_and_publish({hello}, {hello, notice});
  else
    hub_.set_preamble_and_publish({hello, notice}, {notice});
}

std::uint64_t Upstream::queue_internal(const char* cmd_json, Purpose p) {
  // m_ held by the caller.
  const std::uint64_t id = next_id_++;
  json j = json::parse(cmd_json);
  j["id"] = id;
  out_ += j.dump() + "\n";
  purpose_[id] = p;
  return id;
}

void Upstream::fail_pending() {
  std::map<std::uint64_t, std::shared_ptr<Pending>> all;
  {
    std::lock_guard lock(m_);
    all.swap(pending_);
    purpose_.clear();
    status_in_flight_ = false;
  }
  for (auto& [id, p] : all) {
    {
      std::lock_guard lock(p->m);
      p->done = true;
      p->lost = true;
    }
    p->cv.notify_all();
  }
}

CommandResult Upstream::command(const std::string& request, std::chrono::milliseconds timeout) {
  CommandResult r;
  auto p = std::make_shared<Pending>();
  std::uint64_t id = 0;
  {
    std::lock_guard lock(m_);
    if (!snap_.connected || !fd_) return r;  // unavailable
    if (pending_.size() >= cfg_.max_pending) {
      r.kind = CommandResult::Kind::busy;
      return r;
    }
    json j = json::parse(request, nullptr, false);
    if (!j.is_object()) return r;
    id = next_id_++;
    j["id"] = id;
    out_ += j.dump() + "\n";
    purpose_[id] = Purpose::command;
    pending_[id] = p;
  }
  wake();
  bool done = false, lost = false;
  {
    std::unique_lock lock(p->m);
    done = p->cv.wait_for(lock, timeout, [&] { return p->done; });
    lost = p->lost;
    if (done && !lost) r.reply = std::move(p->reply);
  }
  {
    std::lock_guard lock(m_);
    pending_.erase(id);  // a reply after the timeout finds no waiter and is dropped
  }
  if (!done)
    r.kind = CommandResult::Kind::timeout;
  else if (lost)
    r.kind = CommandResult::Kind::unavailable;
  else
    r.kind = CommandResult::Kind::reply;
  return r;
}

void Upstream::run() {
  auto backoff = cfg_.backoff_min;
  for (;;) {
    {
      std::lock_guard lock(m_);
      if (stop_) break;
    }
    const bool streamed = session();
    fail_pending();
    {
      std::lock_guard lock(m_);
      if (stop_) break;
    }
    if (streamed) backoff = cfg_.backoff_min;
    // Wait out the backoff, or until stop() wakes us.
    pollfd p{wake_fd_.get(), POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(backoff.count()));
    if (r > 0) {
      std::uint64_t v = 0;
      [[maybe_unused]] const ssize_t n = ::read(wake_fd_.get(), &v, sizeof v);
    }
    backoff = std::min(backoff * 2, cfg_.backoff_max);
  }
}

bool Upstream::session() {
  UniqueFd s(::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
  if (!s) {
    log(LogLevel::error, "socket(AF_UNIX): " + reason_text(errno));
    return false;
  }
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (cfg_.socket.empty() || cfg_.socket.size() >= sizeof addr.sun_path) {
    if (last_errno_ != ENAMETOOLONG)
      log(LogLevel::error, "the socket path does not fit a Unix socket address: " + cfg_.socket);
    last_errno_ = ENAMETOOLONG;
    return false;
  }
  std::memcpy(addr.sun_path, cfg_.socket.data(), cfg_.socket.size());
  // Non-blocking: a pkmd whose backlog is full answers EAGAIN instead of holding this thread.
  if (::connect(s.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    const int e = errno;
    if (e != last_errno_)
      log(LogLevel::warning,
          "cannot reach pkmd at " + cfg_.socket + ": " + connect_reason(cfg_.socket, e) + " (retrying)");
    last_errno_ = e;
    return false;
  }
  last_errno_ = -1;
  refusal_.clear();
  {
    std::lock_guard lock(m_);
    fd_ = std::move(s);
    out_.clear();
    purpose_.clear();
    status_in_flight_ = true;
    queue_internal(R"({"cmd":"geometry"})", Purpose::geometry);
    queue_internal(R"({"cmd":"status"})", Purpose::status);
    json sub = {{"cmd", "subscribe"}, {"rate_hz", cfg_.rate_hz}};
    queue_internal(sub.dump().c_str(), Purpose::subscribe);
  }
  bool streaming = false, ended = false;
  std::string why;
  std::string in;
  const auto handshake_end = Clock::now() + cfg_.handshake_timeout;
  auto last_rx = Clock::now();
  auto next_status = Clock::now() + cfg_.status_period;
  const int fd = [&] {
    std::lock_guard lock(m_);
    return fd_.get();
  }();
  while (!ended) {
    bool want_out = false;
    {
      std::lock_guard lock(m_);
      if (stop_) break;
      want_out = !out_.empty();
      if (streaming && Clock::now() >= next_status) {
        if (!status_in_flight_) {
          queue_internal(R"({"cmd":"status"})", Purpose::status);
          status_in_flight_ = true;
          want_out = true;
        }
        next_status = Clock::now() + cfg_.status_period;
      }
    }
    auto until = last_rx + cfg_.silence_limit;
    if (!streaming) until = std::min(until, handshake_end);
    if (streaming) until = std::min(until, next_status);
    pollfd p[2] = {{fd, static_cast<short>(POLLIN | (want_out ? POLLOUT : 0)), 0}, {wake_fd_.get(), POLLIN, 0}};
    const int r = ::poll(p, 2, ms_until(until));
    if (r < 0) {
      if (errno == EINTR) continue;
      why = "poll: " + reason_text(errno);
      break;
    }
    if (p[1].revents & POLLIN) {
      std::uint64_t v = 0;
      [[maybe_unused]] const ssize_t n = ::read(wake_fd_.get(), &v, sizeof v);
    }
    if (p[0].revents & POLLOUT) {
      std::lock_guard lock(m_);
      while (!out_.empty()) {
        const ssize_t n = ::send(fd, out_.data(), out_.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        if (n < 0) {
          if (errno == EINTR) continue;
          if (errno != EAGAIN && errno != EWOULDBLOCK) {
            why = "send: " + reason_text(errno);
            ended = true;
          }
          break;
        }
        out_.erase(0, static_cast<std::size_t>(n));
      }
    }
    if (p[0].revents & (POLLIN | POLLHUP | POLLERR)) {
      // A bounded amount per wake-up, so that commands and the timers are not starved.
      for (int i = 0; i < 16 && !ended; ++i) {
        char buf[65536];
        const ssize_t n = ::recv(fd, buf, sizeof buf, MSG_DONTWAIT);
        if (n < 0) {
          if (errno == EINTR) continue;
          if (errno == EAGAIN || errno == EWOULDBLOCK) break;
          why = "recv: " + reason_text(errno);
          ended = true;
          break;
        }
        if (n == 0) {
          why = "pkmd closed the connection";
          ended = true;
          break;
        }
        last_rx = Clock::now();
        std::size_t scanned = in.size();
        in.append(buf, static_cast<std::size_t>(n));
        std::size_t start = 0;
        for (std::size_t nl = in.find('\n', scanned); nl != std::string::npos && !ended; nl = in.find('\n', start)) {
          std::string line = in.substr(start, nl - start);
          start = nl + 1;
          handle_line(line, streaming, ended);
          if (ended) why = refusal_;
        }
        in.erase(0, start);
        if (in.size() > cfg_.max_line_bytes) {
          why = "a line from pkmd over " + std::to_string(cfg_.max_line_bytes) + " bytes";
          ended = true;
        }
      }
    }
    const auto now = Clock::now();
    if (!ended && !streaming && now >= handshake_end) {
      why = "pkmd did not answer subscribe within " + std::to_string(cfg_.handshake_timeout.count()) + " ms";
      ended = true;
    }
    if (!ended && now - last_rx >= cfg_.silence_limit) {
      why = "nothing from pkmd for " + std::to_string(cfg_.silence_limit.count()) + " ms";
      ended = true;
    }
  }
  {
    std::lock_guard lock(m_);
    fd_.reset();
    out_.clear();
  }
  if (streaming) {
    announce(false);
    bool stopping = false;
    {
      std::lock_guard lock(m_);
      stopping = stop_;
    }
    if (!stopping) log(LogLevel::warning, "lost pkmd (" + why + "); reconnecting");
  } else if (!why.empty() && why != last_failure_) {
    // Once per cause: a pkmd that keeps refusing is not logged at every backoff.
    log(LogLevel::warning, "pkmd connection ended before streaming (" + why + "); retrying");
  }
  last_failure_ = streaming ? std::string() : why;
  return streaming;
}

void Upstream::handle_line(std::string& line, bool& streaming, bool& ended) {
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line.empty()) return;
  const json j = json::parse(line, nullptr, false);
  if (!j.is_object()) {
    std::lock_guard lock(m_);
    ++snap_.bad_lines;
    return;
  }
  const auto st = j.find("stream");
  if (st != j.end() && st->is_string()) {
    if (!streaming) return;  // not ours yet (cannot happen with pkmd: it replies first)
    const bool sample = *st == "sample";
    hub_.publish(line, sample ? LineKind::sample : LineKind::other);
    std::lock_guard lock(m_);
    ++snap_.lines;
    return;
  }
  const auto okit = j.find("ok");
  const auto idit = j.find("id");
  if (okit == j.end() || !okit->is_boolean() || idit == j.end() || !idit->is_number_unsigned()) {
    std::lock_guard lock(m_);
    ++snap_.bad_lines;
    return;
  }
  const bool ok = okit->get<bool>();
  const std::uint64_t id = idit->get<std::uint64_t>();
  std::unique_lock lock(m_);
  const auto pit = purpose_.find(id);
  if (pit == purpose_.end()) return;  // a command whose waiter timed out, or not ours
  const Purpose purpose = pit->second;
  purpose_.erase(pit);
  const std::string message = j.contains("error") ? j["error"].value("message", std::string()) : std::string();
  switch (purpose) {
    case Purpose::geometry: {
      if (ok && j.contains("geometry") && j["geometry"].is_object()) {
        snap_.geometry = j["geometry"].dump(-1, ' ', false, json::error_handler_t::replace);
      } else {
        lock.unlock();
        log(LogLevel::warning, "pkmd's geometry reply carries no geometry: " + message);
      }
      return;
    }
    case Purpose::status: {
      status_in_flight_ = false;
      if (ok) {
        snap_.status = line;
        // New browsers get a hello with this status.
        if (streaming) {
          const std::string hello = hello_line_locked();
          hub_.set_preamble_and_publish({hello}, {});
        }
      }
      return;
    }
    case Purpose::subscribe: {
      const auto sub = j.find("subscribed");
      if (!ok || sub == j.end() || !sub->is_object()) {
        refusal_ = "pkmd refused subscribe: " + (message.empty() ? line : message) +
                   (message.find("unknown") != std::string::npos ? " (a pkmd without the live stream?)" : "");
        ended = true;
        return;
      }
      snap_.rate_hz = sub->value("rate_hz", 0.0);
      snap_.decimation = sub->value("decimation", std::uint64_t{0});
      snap_.cycle_rate_hz = sub->value("cycle_rate_hz", 0.0);
      ++snap_.connections;
      streaming = true;
      const double rate = snap_.rate_hz;
      const std::uint64_t d = snap_.decimation;
      lock.unlock();
      announce(true);
      char buf[160];
      std::snprintf(buf, sizeof buf, "connected to pkmd: streaming at %.6g Hz (every %llu. cycle)", rate,
                    static_cast<unsigned long long>(d));
      log(LogLevel::info, std::string(buf) + " from " + cfg_.socket);
      return;
    }
    case Purpose::command: {
      const auto w = pending_.find(id);
      if (w == pending_.end()) return;
      const auto p = w->second;
      pending_.erase(w);
      lock.unlock();
      {
        std::lock_guard plock(p->m);
        p->done = true;
        p->reply = line;
      }
      p->cv.notify_all();
      return;
    }
  }
}

}  // namespace pkmd::web
