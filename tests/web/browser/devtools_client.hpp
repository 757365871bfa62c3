// SPDX-License-Identifier: Apache-2.0
#pragma once
// A headless Chromium driven over the DevTools protocol on --remote-debugging-pipe: the
// browser reads commands from its file descriptor 3 and writes replies and events to its
// descriptor 4, each message one JSON text ended by a NUL byte. No websocket, no port: the
// pipes are the child's only way in.
//
// Never leaves a browser behind: the browser gets PR_SET_PDEATHSIG(SIGKILL) (the test binary
// killed by ctest kills it; its children end with it) and its own process group (renderer,
// GPU and utility processes share it), which stop() and the destructor SIGKILL as a whole;
// crashpad's handler, which starts a session of its own, is found by its database path under
// the browser's own HOME and killed by its pid. Every wait here has a deadline; results are
// values (an error text), never exceptions.
#include <sys/types.h>

#include <chrono>
#include <cstddef>
#include <deque>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace pkmd::web_test {

using nlohmann::json;
using namespace std::chrono_literals;

// The Chromium binary to run: $PKMD_CHROMIUM when set (empty: none, so a test can be made to
// skip), else Debian's /usr/lib/chromium/chromium (the real binary: /usr/bin/chromium is a
// shell wrapper that adds extension flags from /etc/chromium.d), /usr/bin/chromium,
// /usr/bin/chromium-browser. nullopt when none of them is an executable file.
std::optional<std::string> find_chromium();

// The answer to one command: the protocol's `result` object, or why there is none (the
// browser's error, a timeout, the browser gone, a message that is not JSON).
struct CdpReply {
  json result = json::object();
  std::string error;  // empty on success
  bool ok() const noexcept { return error.empty(); }
};

struct BrowserOptions {
  std::string binary;  // find_chromium()
  // A fresh directory of the caller's, removed by the caller after stop(): the profile
  // (profile/), the browser's HOME (home/: crashpad's database goes under it, not under the
  // user's) and the browser's stdout and stderr (browser.log).
  std::string work_dir;
  // WebGL on the CPU (SwiftShader) so that a screenshot shows a 3D view; false: no WebGL at
  // all (a page must then do without it).
  bool software_webgl = true;
  std::vector<std::string> extra_args;
};

class Page;

class Browser {
 public:
  Browser() = default;
  ~Browser() { stop(); }
  Browser(const Browser&) = delete;
  Browser& operator=(const Browser&) = delete;

  // Starts the browser (headless, --no-sandbox, about:blank) and waits until it answers
  // Browser.getVersion: empty, or why not (the log file's tail included).
  std::string start(const BrowserOptions& options, std::chrono::milliseconds timeout = 30s);

  // One command and its reply; events that arrive meanwhile are kept for wait_event. The
  // session (Target.attachToTarget, flatten) addresses a page; empty: the browser itself.
  CdpReply call(const std::string& method, const json& params = json::object(), const std::string& session = {},
                std::chrono::milliseconds timeout = 10s);

  // The first event named `method` of `session` that arrived and was not taken yet, waiting
  // up to `timeout` for one; nullopt on timeout or when the browser has gone.
  std::optional<json> wait_event(const std::string& method, const std::string& session,
                                 std::chrono::milliseconds timeout);
  // Every kept event named `method` of `session`, taken (oldest first).
  std::vector<json> take_events(const std::string& method, const std::string& session);
  // Events dropped because more than kMaxEventsPerMethod of one name were waiting.
  std::size_t events_dropped() const noexcept { return events_dropped_; }
  // Messages from the browser that were not JSON objects (dropped).
  std::size_t malformed() const noexcept { return malformed_; }

  // The browser's first tab (a new one if there is none) attached in flat mode, with a
  // viewport of width x height CSS pixels; Page and Runtime domains enabled. Empty, or why
  // not; `timeout` bounds each command (starting a renderer takes seconds on a loaded host).
  std::string open_page(Page& page, int width = 1400, int height = 1000, std::chrono::milliseconds timeout = 30s);

  // SIGKILLs the browser's process group and its crash handler (which leaves the group:
  // found by its database path under work_dir), reaps the browser and waits (bounded) until
  // none of them is alive. Idempotent.
  void stop();
  bool running();
  pid_t pid() const noexcept { return pid_; }
  // Headless Chromium runs its renderers as background processes (nice 5: it has no focused
  // window), which a loaded host then starves; a user's foreground tab runs at nice 0. Sets
  // every thread of the browser's processes whose nice is above 0 to 0 (call it after a
  // navigation: a new renderer starts backgrounded). The number of threads changed.
  int foreground();
  // Why the connection ended, if it did (EOF, a read error, an oversized message).
  const std::string& broken() const noexcept { return broken_; }
  const std::string& log_file() const noexcept { return log_file_; }
  // The crash handler's marker (for tests: live_with_argument(marker())).
  const std::string& marker() const noexcept { return marker_; }

  static constexpr std::size_t kMaxMessageBytes = std::size_t{64} << 20;  // a page's PNG is a few MB
  static constexpr std::size_t kMaxEventsPerMethod = 2000;

 private:
  // Reads what is there (waiting until `deadline` for something when `wait`); complete
  // messages go to replies_ / events_. False when the connection is broken.
  bool pump(std::chrono::steady_clock::time_point deadline);
  void take_messages();
  std::string send_message(const std::string& text, std::chrono::steady_clock::time_point deadline);

  pid_t pid_ = -1;
  bool reaped_ = false;
  int to_browser_ = -1;    // our end of the browser's fd 3
  int from_browser_ = -1;  // our end of the browser's fd 4
  std::string log_file_;
  std::string marker_;  // crashpad's --database= argument: finds the handler by its own text
  std::string inbuf_;
  std::size_t scanned_ = 0;  // inbuf_[0, scanned_) holds no NUL (a big message is scanned once)
  std::map<long long, json> replies_;
  std::set<long long> abandoned_;                   // ids whose call timed out: their replies are dropped
  std::map<std::string, std::deque<json>> events_;  // key: session + '\n' + method
  std::size_t events_dropped_ = 0;
  std::size_t malformed_ = 0;  // messages that were not JSON objects (dropped)
  long long next_id_ = 1;
  std::string broken_;
};

// The result of evaluating an expression in the page: its value (JSON, by value), or the
// exception or protocol error as text.
struct Evaluated {
  json value;
  std::string error;
  bool ok() const noexcept { return error.empty(); }
};

// A tab attached to a Browser (flatten: its commands carry the session id).
class Page {
 public:
  Page() = default;
  const std::string& session() const noexcept { return session_; }
  const std::string& target() const noexcept { return target_; }
  bool attached() const noexcept { return browser_ != nullptr; }

  CdpReply call(const std::string& method, const json& params = json::object(),
                std::chrono::milliseconds timeout = 10s);
  // Navigates and waits for the load event: empty, or why not (the navigation's errorText).
  std::string navigate(const std::string& url, std::chrono::milliseconds timeout = 20s);
  // Runtime.evaluate with returnByValue (a Promise is awaited): the value, or the exception's
  // text. A value that is not JSON-serialisable comes back as null.
  Evaluated evaluate(const std::string& expression, std::chrono::milliseconds timeout = 10s);
  // Evaluates `expression` every `poll` until it is truthy: the last value then, or the
  // error; the last value (falsy) with error "timeout ..." when `timeout` passes first.
  Evaluated wait_until(const std::string& expression, std::chrono::milliseconds timeout,
                       std::chrono::milliseconds poll = 50ms);
  // Source evaluated in every document this page loads, before the document's own scripts.
  std::string add_init_script(const std::string& source);
  // Page.captureScreenshot as a PNG written to `path` (aside, then renamed over it): empty,
  // or why not.
  std::string screenshot(const std::string& path, std::chrono::milliseconds timeout = 20s);
  // Console messages and uncaught exceptions of the page so far, one line each (for a failing
  // test's report), taken.
  std::vector<std::string> take_console();

 private:
  friend class Browser;
  Browser* browser_ = nullptr;
  std::string session_, target_;
};

// Live (not zombie) processes whose process group is `pgid`, from /proc (0 when none).
int live_in_group(pid_t pgid);
// Live processes whose command line contains `text`, from /proc.
std::vector<pid_t> live_with_argument(const std::string& text);

// RFC 4648 base64 to bytes (OpenSSL's decoder, padding handled); nullopt when not base64.
std::optional<std::string> base64_decode(std::string_view text);

}  // namespace pkmd::web_test
