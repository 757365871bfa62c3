// SPDX-License-Identifier: Apache-2.0
#include "pkmd/web/server.hpp"

#include <fcntl.h>
#include <httplib.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <arpa/inet.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <thread>
#include <nlohmann/json.hpp>

#include "pkmd/common/unique_fd.hpp"
#include "pkmd/web/fanout.hpp"
#include "pkmd/web/log.hpp"
#include "pkmd/web/upstream.hpp"

namespace pkmd::web {

namespace {

std::string fnv1a_etag(const std::string& bytes) {
  std::uint64_t h = 1469598103934665603ULL;
  for (const char c : bytes) {
    h ^= static_cast<unsigned char>(c);
    h *= 1099511628211ULL;
  }
  char buf[24];
  std::snprintf(buf, sizeof buf, "\"%016llx\"", static_cast<unsigned long long>(h));
  return buf;
}

// The whole of a regular file, or the reason it cannot be had.
bool read_small_file(const std::string& path, std::string& out, std::string& why) {
  const UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK));
  if (!fd) {
    why = path + ": " + std::strerror(errno);
    return false;
  }
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0 || !S_ISREG(st.st_mode)) {
    why = path + ": not a regular file";
    return false;
  }
  if (st.st_size > static_cast<off_t>(kMaxAssetBytes)) {
    why = path + ": over 16 MiB";
    return false;
  }
  out.assign(static_cast<std::size_t>(st.st_size), '\0');
  std::size_t got = 0;
  while (got < out.size()) {
    const ssize_t n = ::read(fd.get(), out.data() + got, out.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      why = path + ": " + std::strerror(errno);
      return false;
    }
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  out.resize(got);
  return true;
}

// Warnings about refused requests, at most `burst` per `window`: a flood of bad requests must
// not flood the journal. What was held back is counted in the next message.
class RateLimitedLog {
 public:
  void warn(const std::string& msg) {
    const auto now = std::chrono::steady_clock::now();
    std::lock_guard lock(m_);
    if (now - start_ > std::chrono::seconds(10)) {
      if (suppressed_ != 0) log(LogLevel::warning, std::to_string(suppressed_) + " more refusals not logged");
      start_ = now;
      count_ = 0;
      suppressed_ = 0;
    }
    if (++count_ > 10) {
      ++suppressed_;
      return;
    }
    log(LogLevel::warning, msg);
  }

 private:
  std::mutex m_;
  std::chrono::steady_clock::time_point start_{};
  int count_ = 0;
  std::uint64_t suppressed_ = 0;
};

std::string json_error(const char* code, const std::string& message) {
  const nlohmann::json j = {{"ok", false}, {"error", {{"code", code}, {"message", message}}}};
  return j.dump() + "\n";
}

// A body sent through a content provider of known length: httplib compresses set_content()
// bodies of text types (brotli at its default quality took 2.2 s of CPU for three.min.js);
// a provider's bytes go out as they are.
void send_bytes(httplib::Response& res, std::shared_ptr<const std::string> bytes, const std::string& type) {
  const std::size_t n = bytes->size();
  res.set_content_provider(n, type, [bytes](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
    return sink.write(bytes->data() + offset, length);
  });
}

void send_text(httplib::Response& res, std::string body, const std::string& type) {
  send_bytes(res, std::make_shared<const std::string>(std::move(body)), type);
}

// One connection's socket as httplib's Stream, with what httplib 0.11 does not bound: every
// request may consume at most kMaxRequestBytes (request line, headers and body: httplib limits
// a header line, not their number; one client streaming headers grew the process by 100 MB/s)
// and must have been read within kRequestDeadline (a client trickling bytes holds its worker
// that long at most). A read or write that makes no progress for io_timeout fails, as in
// httplib's own stream. Reads are buffered: httplib's line reader takes one byte at a time.
class BoundedStream final : public httplib::Stream {
 public:
  BoundedStream(int fd, std::chrono::milliseconds io_timeout) : fd_(fd), io_timeout_(io_timeout) {}

  void begin_request() {
    consumed_ = 0;
    deadline_ = std::chrono::steady_clock::now() + kRequestDeadline;
  }
  bool buffered() const { return off_ < len_; }
  bool wait_readable(std::chrono::milliseconds t) const { return buffered() || wait(POLLIN, t); }

  bool is_readable() const override { return wait_readable(io_timeout_); }
  bool is_writable() const override { return wait(POLLOUT, io_timeout_); }

  ssize_t read(char* ptr, std::size_t size) override {
    if (consumed_ >= kMaxRequestBytes || std::chrono::steady_clock::now() >= deadline_) return -1;
    size = std::min(size, kMaxRequestBytes - consumed_);
    if (off_ == len_) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline_ - std::chrono::steady_clock::now());
      if (!wait(POLLIN, std::min(io_timeout_, std::max(left, std::chrono::milliseconds(0))))) return -1;
      ssize_t n = 0;
      do {
        n = ::recv(fd_, buf_, sizeof buf_, 0);
      } while (n < 0 && errno == EINTR);
      if (n <= 0) return n;
      off_ = 0;
      len_ = static_cast<std::size_t>(n);
    }
    const std::size_t take = std::min(size, len_ - off_);
    std::memcpy(ptr, buf_ + off_, take);
    off_ += take;
    consumed_ += take;
    return static_cast<ssize_t>(take);
  }

  ssize_t write(const char* ptr, std::size_t size) override {
    if (!wait(POLLOUT, io_timeout_)) return -1;
    ssize_t n = 0;
    do {
      n = ::send(fd_, ptr, size, MSG_NOSIGNAL);
    } while (n < 0 && errno == EINTR);
    return n;
  }

  void get_remote_ip_and_port(std::string& ip, int& port) const override { address(true, ip, port); }
  void get_local_ip_and_port(std::string& ip, int& port) const override { address(false, ip, port); }
  int socket() const override { return fd_; }

  static constexpr std::size_t kMaxRequestBytes = 16 * 1024 + kMaxBodyBytes + 1024;  // head, body, chunking
  static constexpr std::chrono::seconds kRequestDeadline{10};

 private:
  bool wait(short events, std::chrono::milliseconds t) const {
    pollfd p{fd_, events, 0};
    int r = 0;
    do {
      r = ::poll(&p, 1, static_cast<int>(t.count()));
    } while (r < 0 && errno == EINTR);
    return r > 0 && (p.revents & (events | POLLHUP | POLLERR)) != 0;
  }
  void address(bool peer, std::string& ip, int& port) const {
    sockaddr_storage a{};
    socklen_t n = sizeof a;
    const int r = peer ? ::getpeername(fd_, reinterpret_cast<sockaddr*>(&a), &n)
                       : ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n);
    if (r != 0) return;
    char text[INET6_ADDRSTRLEN] = {};
    if (a.ss_family == AF_INET) {
      const auto* v4 = reinterpret_cast<const sockaddr_in*>(&a);
      ::inet_ntop(AF_INET, &v4->sin_addr, text, sizeof text);
      port = ntohs(v4->sin_port);
    } else if (a.ss_family == AF_INET6) {
      const auto* v6 = reinterpret_cast<const sockaddr_in6*>(&a);
      ::inet_ntop(AF_INET6, &v6->sin6_addr, text, sizeof text);
      port = ntohs(v6->sin6_port);
    }
    ip = text;
  }

  const int fd_;
  const std::chrono::milliseconds io_timeout_;
  char buf_[4096];
  std::size_t off_ = 0, len_ = 0;
  std::size_t consumed_ = 0;
  std::chrono::steady_clock::time_point deadline_{};
};

// httplib's server with each connection served through a BoundedStream: up to 100 requests per
// connection, 2 s idle between them (a browser reuses it for the page's assets).
class BoundedServer final : public httplib::Server {
 public:
  explicit BoundedServer(std::chrono::milliseconds io_timeout) : io_timeout_(io_timeout) {}

 private:
  static constexpr std::size_t kRequestsPerConnection = 100;
  static constexpr std::chrono::milliseconds kIdleBetweenRequests{2000};

  bool process_and_close_socket(int sock) override {
    const int one = 1;
    ::setsockopt(sock, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);  // SSE lines go out at once
    BoundedStream strm(sock, io_timeout_);
    bool ok = true;
    for (std::size_t n = 0; n < kRequestsPerConnection && svr_sock_ != INVALID_SOCKET; ++n) {
      if (n > 0 && !strm.wait_readable(kIdleBetweenRequests)) break;
      strm.begin_request();
      bool closed = false;
      ok = process_request(strm, n + 1 == kRequestsPerConnection, closed, nullptr);
      if (!ok || closed) break;
    }
    ::shutdown(sock, SHUT_RDWR);
    ::close(sock);
    return ok;
  }

  const std::chrono::milliseconds io_timeout_;
};

}  // namespace

AssetLoad load_assets(const std::string& assets_dir, const std::string& js_dir) {
  AssetLoad r;
  for (std::size_t i = 0; i < kAssets.size(); ++i) {
    const AssetSpec& a = kAssets[i];
    const std::string path = (a.root == AssetRoot::assets ? assets_dir : js_dir) + "/" + std::string(a.file);
    std::string bytes, why;
    if (!read_small_file(path, bytes, why)) {
      if (a.required) {
        r.error = "cannot load the page's file " + why + " (--assets DIR)";
        return r;
      }
      r.warnings.push_back("not served: " + std::string(a.url) + " (" + why + "; --js-dir DIR)");
      continue;
    }
    r.assets.state.present[i] = true;
    r.assets.state.etag[i] = fnv1a_etag(bytes);
    r.assets.bytes[i] = std::make_shared<const std::string>(std::move(bytes));
  }
  r.ok = true;
  return r;
}

struct WebServer::Impl {
  ServerConfig cfg;
  Assets assets;
  Upstream& upstream;
  Hub& hub;
  BoundedServer svr;
  RateLimitedLog refusals;

  Impl(ServerConfig c, Assets a, Upstream& u, Hub& h)
      : cfg(std::move(c)), assets(std::move(a)), upstream(u), hub(h), svr(std::chrono::milliseconds(cfg.io_timeout)) {
    const std::size_t workers = cfg.max_streams + 8;
    svr.new_task_queue = [workers] { return new httplib::ThreadPool(workers); };
    httplib::Headers defaults;
    for (const Header& h2 : security_headers()) defaults.emplace(h2.name, h2.value);
    defaults.emplace("Cache-Control", "no-store");
    svr.set_default_headers(defaults);
    svr.set_payload_max_length(kMaxBodyBytes);
    // Timeouts, keep-alive and TCP_NODELAY are BoundedServer's (per connection).
    // httplib's default also sets SO_REUSEPORT, with which a second pkm-web on the same port
    // would start and share the connections; SO_REUSEADDR only.
    svr.set_socket_options([](int sock) {
      const int one = 1;
      ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    });
    // The body of a command is read (at most kMaxBodyBytes, else httplib answers 413) before
    // the decision; every other request is decided from its head alone.
    svr.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      if (req.method == "POST") return httplib::Server::HandlerResponse::Unhandled;
      handle(req, res);
      return httplib::Server::HandlerResponse::Handled;
    });
    svr.Post(".*", [this](const httplib::Request& req, httplib::Response& res) { handle(req, res); });
    // httplib's own refusals (malformed request line, 413, 414, ...) get a JSON body too.
    svr.set_error_handler(httplib::Server::HandlerWithResponse([](const httplib::Request&, httplib::Response& res) {
      if (!res.body.empty() || res.content_provider_) return httplib::Server::HandlerResponse::Unhandled;
      const char* code = res.status == 413 ? "payload_too_large" : res.status == 414 ? "uri_too_long" : "bad_request";
      res.set_content(json_error(code, "refused by the HTTP layer (status " + std::to_string(res.status) + ")"),
                      "application/json");
      return httplib::Server::HandlerResponse::Handled;
    }));
  }

  void apply_headers(const HttpResponse& d, httplib::Response& res) {
    for (const Header& h : d.headers) res.headers.erase(h.name);
    for (const Header& h : d.headers)
      if (h.name != "Content-Type") res.headers.emplace(h.name, h.value);
  }

  void handle(const httplib::Request& req, httplib::Response& res) {
    HttpRequest hr;
    hr.method = req.method;
    hr.target = req.target;
    hr.headers.reserve(req.headers.size());
    for (const auto& [k, v] : req.headers) hr.headers.push_back({k, v});
    hr.body = req.body;
    const HttpResponse d = decide(hr, cfg.policy, assets.state);
    res.status = d.status;
    apply_headers(d, res);
    const std::string who = req.remote_addr + ":" + std::to_string(req.remote_port);
    const std::string type = d.header("Content-Type");
    switch (d.route) {
      case Route::none:
        if (d.status == 403 || d.status == 400)
          refusals.warn("refused " + std::to_string(d.status) + " for " + who + " (" + req.method + ")");
        if (!d.body.empty()) send_text(res, d.body, type.empty() ? "text/plain" : type);
        return;
      case Route::asset:
        send_bytes(res, assets.bytes[d.asset], type);  // HEAD: httplib sends the headers only
        return;
      case Route::status: {
        const UpstreamSnapshot s = upstream.snapshot();
        if (!s.connected || s.status.empty()) {
          res.status = 503;
          send_text(res, json_error("unavailable", "pkmd is not connected"), "application/json");
          return;
        }
        send_text(res, s.status + "\n", "application/json");
        return;
      }
      case Route::command: {
        const CommandResult r = upstream.command(d.command, cfg.command_timeout);
        switch (r.kind) {
          case CommandResult::Kind::reply:
            log(LogLevel::info, "command " + d.command + " from " + who + ": " + r.reply);
            send_text(res, r.reply + "\n", "application/json");
            return;
          case CommandResult::Kind::unavailable:
            res.status = 503;
            log(LogLevel::warning, "command " + d.command + " from " + who + ": pkmd is not connected");
            send_text(res, json_error("unavailable", "pkmd is not connected"), "application/json");
            return;
          case CommandResult::Kind::busy:
            res.status = 503;
            send_text(res, json_error("busy", "too many commands in flight"), "application/json");
            return;
          case CommandResult::Kind::timeout:
            res.status = 504;
            log(LogLevel::warning, "command " + d.command + " from " + who + ": no reply from pkmd in time");
            send_text(res, json_error("timeout", "pkmd did not reply in time"), "application/json");
            return;
        }
        return;
      }
      case Route::stream: stream(req, res, who); return;
    }
  }

  void stream(const httplib::Request&, httplib::Response& res, const std::string& who) {
    std::shared_ptr<SseClient> client = hub.attach();
    if (!client) {
      res.status = 503;
      res.set_header("Retry-After", "5");
      send_text(res, json_error("busy", "too many live views open (at most " + std::to_string(cfg.max_streams) + ")"),
                "application/json");
      return;
    }
    log(LogLevel::info, "live view opened by " + who + " (" + std::to_string(hub.clients()) + " open)");
    const auto keepalive = cfg.keepalive;
    auto first = std::make_shared<bool>(true);
    res.set_chunked_content_provider(
        "text/event-stream",
        [client, keepalive, first](std::size_t, httplib::DataSink& sink) {
          std::string out;
          if (*first) {
            out = kSseRetry;
            *first = false;
          }
          out += client->take(out.empty() ? keepalive : std::chrono::milliseconds(0));
          if (client->closed()) {
            sink.done();
            return true;
          }
          if (out.empty()) out = kSseKeepAlive;
          return sink.write(out.data(), out.size());
        },
        [this, client, who](bool) {
          hub.detach(client);
          client->close();
          const ClientCounters c = client->counters();
          log(LogLevel::info, "live view of " + who + " closed: " + std::to_string(c.delivered) + " lines sent, " +
                                  std::to_string(c.lost) + " lost (" + std::to_string(c.lost_samples) + " samples)");
        });
  }
};

WebServer::WebServer(ServerConfig config, Assets assets, Upstream& upstream, Hub& hub)
    : impl_(std::make_unique<Impl>(std::move(config), std::move(assets), upstream, hub)) {}

WebServer::~WebServer() = default;

int WebServer::bind(std::string& error) {
  const std::string& host = impl_->cfg.listen.host;
  const int port = impl_->cfg.listen.port;
  errno = 0;
  int bound = -1;
  if (port == 0) {
    bound = impl_->svr.bind_to_any_port(host);
  } else if (impl_->svr.bind_to_port(host, port)) {
    bound = port;
  }
  if (bound < 0) {
    const int e = errno;
    error = "cannot listen on " + impl_->cfg.listen.url(port) + ": " + (e != 0 ? std::strerror(e) : "bind failed");
  }
  return bound;
}

void WebServer::run() { impl_->svr.listen_after_bind(); }

void WebServer::wait_running() {
  for (int i = 0; i < 1000 && !impl_->svr.is_running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
}

void WebServer::stop() { impl_->svr.stop(); }

}  // namespace pkmd::web
