// SPDX-License-Identifier: Apache-2.0
#pragma once
// pkm-web's HTTP side: cpp-httplib's server carrying out http_policy's decisions. The page and
// its assets are read once at start-up (load_assets) from constant paths; the event stream is
// fed by the hub; status and commands go through the upstream.
//
// Threads: httplib's pool of max_streams + 8 workers, one per connection: each browser's event
// stream holds one, ordinary requests share the rest (keep-alive connections are let go after
// 5 s idle). A ninth stream is refused (503) before it takes a worker for long.
#include <array>
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "pkmd/web/http_policy.hpp"
#include "pkmd/web/options.hpp"

namespace pkmd::web {

class Hub;
class Upstream;

struct Assets {
  AssetState state;
  std::array<std::shared_ptr<const std::string>, kAssets.size()> bytes{};  // null when absent
};

struct AssetLoad {
  bool ok = false;
  Assets assets;
  std::string error;                  // a required file missing or unreadable
  std::vector<std::string> warnings;  // optional files missing (the page degrades)
};

inline constexpr std::size_t kMaxAssetBytes = std::size_t{16} << 20;  // one file [bytes]

// Reads every entry of kAssets from its directory (each a regular file, at most kMaxAssetBytes).
AssetLoad load_assets(const std::string& assets_dir, const std::string& js_dir);

struct ServerConfig {
  ListenAddress listen;
  Policy policy;
  std::size_t max_streams = 8;                      // event streams at once; more get 503
  std::chrono::milliseconds keepalive{2000};        // SSE comment when nothing else was sent
  std::chrono::milliseconds command_timeout{5000};  // for pkmd's reply to a command
  std::chrono::seconds io_timeout{5};               // a socket read or write that makes no progress
};

class WebServer {
 public:
  WebServer(ServerConfig config, Assets assets, Upstream& upstream, Hub& hub);
  ~WebServer();
  WebServer(const WebServer&) = delete;
  WebServer& operator=(const WebServer&) = delete;

  // Binds the listening socket: the port bound (the kernel's pick for port 0), or -1 with the
  // reason in `error`.
  int bind(std::string& error);
  // Serves until stop() (from another thread).
  void run();
  // Returns once run() serves (stop() before that would be lost), at most after 10 s.
  void wait_running();
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pkmd::web
