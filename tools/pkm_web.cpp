// SPDX-License-Identifier: Apache-2.0
// pkm-web: the live web view of pkmd. A separate process: one connection to pkmd's control
// socket (subscribe, geometry, status; commands when allowed), one page served on a loopback
// address. docs/web.md says how to reach it (an SSH tunnel) and what it lets a browser do.
//
// Exit codes (docs/exit-codes.md): 0 after SIGTERM/SIGINT, 2 usage (a non-loopback --listen
// without --allow-remote, --allow-commands without --token-file), 66 the token file or the
// page's files cannot be read, 71 the port cannot be bound (taken), 78 a token file that is not
// private or not a token.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>

#include "pkmd/web/fanout.hpp"
#include "pkmd/web/log.hpp"
#include "pkmd/web/options.hpp"
#include "pkmd/web/server.hpp"
#include "pkmd/web/upstream.hpp"
#include "default_paths.hpp"
#include "tool_support.hpp"

namespace {

namespace ec = pkmd::exit_code;
constexpr int kExitOk = ec::ok;
constexpr int kExitUsage = ec::usage;
constexpr int kExitOs = ec::os_error;  // the port cannot be bound, a thread or signal mask refused

constexpr double kMaxRateHz = 2000.0;  // pkmd's cycle rate on the default machine

using pkmd::web::log;
using pkmd::web::LogLevel;

int fail(const std::string& message, int code) {
  log(LogLevel::error, message);
  return code;
}
int usage_error(const std::string& message) { return fail(message, kExitUsage); }

int web_main(int argc, char** argv) {
  CLI::App app{
      "pkm-web: pkmd's live web view (strip charts, 3D view, state and faults; read-only unless --allow-commands).\n"
      "Serves one page on a loopback address; reach it from another machine through an SSH tunnel:\n"
      "  ssh -L 8080:127.0.0.1:8080 controller    then open http://localhost:8080/"};
  std::string socket_path = "/run/pkmd/pkmd.sock";
  std::string listen_text = "127.0.0.1:8080";
  double rate_hz = 50.0;
  const pkmd::tools::DefaultFile default_assets = pkmd::tools::default_web_assets();
  std::string assets_dir = default_assets.path;
  std::string js_dir = "/usr/share/javascript";
  bool allow_commands = false, allow_remote = false;
  std::string token_file;
  std::size_t max_streams = 8;
  bool verbose = false;
  app.add_option("--socket", socket_path, "pkmd's control socket")
      ->check(pkmd::tools::a_path(107))
      ->capture_default_str();
  app.add_option("--listen", listen_text, "ADDR:PORT to serve on (PORT 0: any free port, printed at start)")
      ->capture_default_str();
  app.add_option("--rate", rate_hz, "stream rate asked of pkmd [Hz]")
      ->check(pkmd::tools::finite_in(0.1, kMaxRateHz, "Hz"))
      ->capture_default_str();
  app.add_option("--assets", assets_dir,
                 "directory of the page's files (index.html, pkm-web.js, pkm-web.css); default " +
                     pkmd::tools::describe_default(default_assets))
      ->check(pkmd::tools::a_path());
  app.add_option("--js-dir", js_dir, "Debian's JavaScript libraries (three/three.min.js, dygraphs/dygraph.min.js)")
      ->check(pkmd::tools::a_path())
      ->capture_default_str();
  app.add_flag("--allow-commands", allow_commands,
               "let the page send stop, enable, disable, mode and run benchmark (needs --token-file)");
  app.add_option("--token-file", token_file,
                 "file holding the bearer token for commands (a private regular file, <= 4 KiB; never on the "
                 "command line)")
      ->check(pkmd::tools::a_path());
  app.add_flag("--allow-remote", allow_remote,
               "listen on a non-loopback address and accept any Host header (unencrypted: prefer an SSH tunnel)");
  app.add_option("--max-views", max_streams, "live views (event streams) at once; more are refused (503)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{64}))
      ->capture_default_str();
  app.add_flag("--verbose", verbose, "log debug messages");
  pkmd::tools::add_version_flag(app, "pkm-web");
  pkmd::tools::set_footer(
      app, "",
      {{kExitOk, "after SIGTERM or SIGINT"},
       {kExitUsage,
        "usage: an unknown option, a bad value, a non-loopback --listen without --allow-remote, "
        "--allow-commands without --token-file"},
       {ec::no_input, "the token file or the page's files cannot be read"},
       {ec::software, "internal error"},
       {kExitOs, "the address cannot be bound (the port is taken), or a thread could not be started"},
       {ec::config, "the token file is not private (others may read it) or holds no usable token"}});
  if (const auto rc = pkmd::tools::parse_command_line(app, argc, argv)) return *rc;
  if (verbose) pkmd::web::set_log_level(LogLevel::debug);

  const pkmd::web::ListenParse listen = pkmd::web::parse_listen(listen_text);
  if (!listen.ok) return usage_error(listen.error);
  if (!listen.address.loopback && !allow_remote)
    return usage_error("refusing to listen on " + listen_text +
                       ": not a loopback address (anyone on the network could watch; reach a loopback address "
                       "through an SSH tunnel: ssh -L 8080:127.0.0.1:8080 controller). --allow-remote overrides.");
  if (allow_remote)
    log(LogLevel::warning, "--allow-remote: any Host accepted, and on " + listen_text +
                               " the page is reachable unencrypted by whoever can route to it");

  pkmd::web::Policy policy;
  policy.allow_remote = allow_remote;
  policy.extra_hosts.push_back(listen.address.host);
  if (allow_commands) {
    if (token_file.empty()) return usage_error("--allow-commands needs --token-file FILE (the bearer token)");
    const pkmd::web::TokenRead t = pkmd::web::read_token_file(token_file);
    if (!t.ok) return fail(t.error, ec::readable_regular_file(token_file) ? ec::config : ec::no_input);
    policy.commands_enabled = true;
    policy.token = t.token;
  } else if (!token_file.empty()) {
    log(LogLevel::warning, "--token-file without --allow-commands: the page stays read-only");
  }

  if (app.count("--assets") == 0 && !default_assets.found)
    return fail(pkmd::tools::missing_default(default_assets, "page directory", "--assets", "DIR"), ec::no_input);
  pkmd::web::AssetLoad assets = pkmd::web::load_assets(assets_dir, js_dir);
  if (!assets.ok) return fail(assets.error, ec::no_input);
  for (const std::string& w : assets.warnings) log(LogLevel::warning, w);

  // SIGTERM and SIGINT are taken by sigwait below; every thread started from here on
  // inherits the mask. SIGPIPE: a browser that went away is an EPIPE, not a signal.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  if (pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr) != 0) {
    log(LogLevel::error, "cannot block SIGTERM/SIGINT");
    return kExitOs;
  }
  ::signal(SIGPIPE, SIG_IGN);

  pkmd::web::Hub hub(max_streams, pkmd::web::QueueLimits{});
  pkmd::web::UpstreamConfig ucfg;
  ucfg.socket = socket_path;
  ucfg.rate_hz = rate_hz;
  ucfg.commands_enabled = policy.commands_enabled;
  pkmd::web::Upstream upstream(ucfg, hub);

  pkmd::web::ServerConfig scfg;
  scfg.listen = listen.address;
  scfg.policy = policy;
  scfg.max_streams = max_streams;
  pkmd::web::WebServer server(scfg, std::move(assets.assets), upstream, hub);
  std::string error;
  const int port = server.bind(error);
  if (port < 0) {
    log(LogLevel::error, error);
    return kExitOs;
  }
  if (const int e = upstream.start(); e != 0) {
    log(LogLevel::error, std::string("cannot start the upstream thread: ") + std::strerror(e));
    return kExitOs;
  }
  std::thread http([&] { server.run(); });
  // Until the server runs, its stop() would do nothing and the join below never return.
  server.wait_running();
  // Exactly this line: tests and scripts read the port from it.
  log(LogLevel::info, "listening on " + listen.address.url(port));
  log(LogLevel::info, std::string(policy.commands_enabled ? "commands enabled" : "read-only") + ", pkmd at " +
                          socket_path + ", stream at " + pkmd::tools::num(rate_hz) + " Hz");

  int sig = 0;
  while (sigwait(&stop_signals, &sig) != 0) {}
  log(LogLevel::info, std::string("stopping (") + strsignal(sig) + ")");
  hub.close_all();  // the streams end, so their workers are free for the server to join
  server.stop();
  http.join();
  upstream.stop();
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  return pkmd::tools::guarded_main("pkm-web", [&] { return web_main(argc, argv); });
}
