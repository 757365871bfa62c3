// SPDX-License-Identifier: Apache-2.0
#include "devtools_client.hpp"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <openssl/evp.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

namespace pkmd::web_test {

namespace {

using Clock = std::chrono::steady_clock;

bool executable_file(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(p.c_str(), X_OK) == 0;
}

int remaining_ms(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return static_cast<int>(std::clamp<long long>(left, 0, INT_MAX));
}

std::string errno_text(const char* what) { return std::string(what) + ": " + std::strerror(errno); }

std::string tail_of_file(const std::string& path, std::size_t bytes = 2000) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  const std::string all = s.str();
  return all.size() <= bytes ? all : all.substr(all.size() - bytes);
}

}  // namespace

int live_in_group(pid_t pgid) {
  DIR* d = ::opendir("/proc");
  if (d == nullptr) return 0;
  int n = 0;
  while (const dirent* e = ::readdir(d)) {
    if (e->d_name[0] < '0' || e->d_name[0] > '9') continue;
    std::ifstream in(std::string("/proc/") + e->d_name + "/stat");
    std::string stat;
    if (!std::getline(in, stat)) continue;
    // "pid (comm) state ppid pgrp ...": comm may hold spaces and parentheses.
    const auto close = stat.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream f(stat.substr(close + 1));
    char state = 0;
    long long ppid = 0, pgrp = 0;
    if (!(f >> state >> ppid >> pgrp)) continue;
    if (pgrp == pgid && state != 'Z' && state != 'X') ++n;
  }
  ::closedir(d);
  return n;
}

std::vector<pid_t> live_with_argument(const std::string& text) {
  std::vector<pid_t> out;
  if (text.empty()) return out;
  DIR* d = ::opendir("/proc");
  if (d == nullptr) return out;
  while (const dirent* e = ::readdir(d)) {
    if (e->d_name[0] < '0' || e->d_name[0] > '9') continue;
    const std::string dir = std::string("/proc/") + e->d_name;
    std::ifstream cmd(dir + "/cmdline", std::ios::binary);
    std::ostringstream s;
    s << cmd.rdbuf();
    std::string args = s.str();
    std::replace(args.begin(), args.end(), '\0', ' ');
    if (args.find(text) == std::string::npos) continue;
    std::ifstream st(dir + "/stat");
    std::string stat;
    if (!std::getline(st, stat)) continue;
    const auto close = stat.rfind(')');
    if (close == std::string::npos || close + 2 >= stat.size()) continue;
    const char state = stat[close + 2];
    if (state != 'Z' && state != 'X') out.push_back(static_cast<pid_t>(std::stol(e->d_name)));
  }
  ::closedir(d);
  return out;
}

namespace {

std::string event_key(const std::string& session, const std::string& method) { return session + "\n" + method; }

}  // namespace

std::optional<std::string> find_chromium() {
  if (const char* env = std::getenv("PKMD_CHROMIUM"); env != nullptr) {
    if (*env == '\0' || !executable_file(env)) return std::nullopt;
    return std::string(env);
  }
  for (const char* p : {"/usr/lib/chromium/chromium", "/usr/bin/chromium", "/usr/bin/chromium-browser"})
    if (executable_file(p)) return std::string(p);
  return std::nullopt;
}

std::optional<std::string> base64_decode(std::string_view text) {
  if (text.size() % 4 != 0 || text.size() > static_cast<std::size_t>(INT_MAX)) return std::nullopt;
  if (text.empty()) return std::string();
  std::string out(text.size() / 4 * 3, '\0');
  const int n = EVP_DecodeBlock(reinterpret_cast<unsigned char*>(out.data()),
                                reinterpret_cast<const unsigned char*>(text.data()), static_cast<int>(text.size()));
  if (n < 0) return std::nullopt;
  // EVP_DecodeBlock counts the padding as zero bytes: drop one per '='.
  std::size_t pad = 0;
  if (text.back() == '=') ++pad;
  if (text.size() >= 2 && text[text.size() - 2] == '=') ++pad;
  out.resize(static_cast<std::size_t>(n) - pad);
  return out;
}

// ---- Browser ---------------------------------------------------------------------------------

std::string Browser::start(const BrowserOptions& o, std::chrono::milliseconds timeout) {
  if (pid_ > 0) return "already started";
  reaped_ = false;
  broken_.clear();
  inbuf_.clear();
  scanned_ = 0;
  replies_.clear();
  abandoned_.clear();
  events_.clear();
  if (!executable_file(o.binary)) return "not an executable file: " + o.binary;
  const std::string profile = o.work_dir + "/profile", home = o.work_dir + "/home";
  for (const std::string& d : {profile, home})
    if (::mkdir(d.c_str(), 0700) != 0 && errno != EEXIST) return errno_text(("mkdir " + d).c_str());
  // (--disable-crashpad-for-testing would keep every process in the group, but with it this
  // Chromium's network service crashes in a loop: "FD ownership violation".)
  marker_ = "--database=" + home + "/";
  std::vector<std::string> args = {o.binary,
                                   "--headless",
                                   "--no-sandbox",
                                   "--remote-debugging-pipe",
                                   "--user-data-dir=" + profile,
                                   "--no-first-run",
                                   "--no-default-browser-check",
                                   "--disable-extensions",
                                   "--disable-background-networking",
                                   "--disable-component-update",
                                   "--disable-sync",
                                   "--disable-default-apps",
                                   "--window-size=1400,1000",
                                   "--hide-scrollbars",
                                   "--disable-renderer-backgrounding",
                                   "--disable-background-timer-throttling",
                                   "--disable-backgrounding-occluded-windows",
                                   "--mute-audio"};
  // No GPU process compositing: with --use-angle=swiftshader the page's frames are composited
  // on the CPU too, and on a loaded host the renderer then stalls for a second at a time
  // waiting for frames. --disable-gpu composites in software and still gives WebGL on
  // SwiftShader where allowed (--enable-unsafe-swiftshader).
  args.push_back("--disable-gpu");
  if (o.software_webgl)
    args.push_back("--enable-unsafe-swiftshader");
  else
    args.push_back("--disable-3d-apis");
  args.insert(args.end(), o.extra_args.begin(), o.extra_args.end());
  args.push_back("about:blank");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  // The environment without the user's HOME and XDG directories: the browser's state stays
  // in work_dir.
  std::vector<std::string> env;
  for (char** e = environ; e != nullptr && *e != nullptr; ++e) {
    const std::string_view v(*e);
    if (v.starts_with("HOME=") || v.starts_with("XDG_CONFIG_HOME=") || v.starts_with("XDG_CACHE_HOME=") ||
        v.starts_with("XDG_DATA_HOME="))
      continue;
    env.emplace_back(v);
  }
  env.push_back("HOME=" + home);
  env.push_back("XDG_CONFIG_HOME=" + home + "/.config");
  env.push_back("XDG_CACHE_HOME=" + home + "/.cache");
  env.push_back("XDG_DATA_HOME=" + home + "/.local/share");
  std::vector<char*> envp;
  for (auto& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  const std::string log_file = o.work_dir + "/browser.log";

  int p3[2] = {-1, -1}, p4[2] = {-1, -1};
  if (::pipe2(p3, O_CLOEXEC) != 0) return errno_text("pipe2");
  if (::pipe2(p4, O_CLOEXEC) != 0) {
    const std::string e = errno_text("pipe2");
    ::close(p3[0]);
    ::close(p3[1]);
    return e;
  }
  const int log_fd = ::open(log_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW, 0644);
  const int null_fd = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  auto close_all = [&] {
    for (int fd : {p3[0], p3[1], p4[0], p4[1], log_fd, null_fd})
      if (fd >= 0) ::close(fd);
  };
  if (log_fd < 0 || null_fd < 0) {
    const std::string e = errno_text(log_fd < 0 ? "open log file" : "open /dev/null");
    close_all();
    return e + " (" + log_file + ")";
  }
  // A write to a browser that has gone must be an error (EPIPE), not the end of the test.
  struct sigaction ign {};
  ign.sa_handler = SIG_IGN;
  if (::sigaction(SIGPIPE, &ign, nullptr) != 0) {
    const std::string e = errno_text("sigaction(SIGPIPE)");
    close_all();
    return e;
  }

  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) {
    const std::string e = errno_text("fork");
    close_all();
    return e;
  }
  if (pid == 0) {
    // Child: async-signal-safe calls only until exec.
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(127);
    ::setpgid(0, 0);
    // Out of the way of 0..4 first (any of them may be one of 0..4 now), then into place;
    // dup2's copies are not close-on-exec.
    const int r = ::fcntl(p3[0], F_DUPFD, 10), w = ::fcntl(p4[1], F_DUPFD, 10);
    const int l = ::fcntl(log_fd, F_DUPFD, 10), n = ::fcntl(null_fd, F_DUPFD, 10);
    if (r < 0 || w < 0 || l < 0 || n < 0) ::_exit(126);
    if (::dup2(n, 0) < 0 || ::dup2(l, 1) < 0 || ::dup2(l, 2) < 0 || ::dup2(r, 3) < 0 || ::dup2(w, 4) < 0) ::_exit(126);
    ::close_range(5, ~0U, 0);
    struct sigaction dfl {};
    dfl.sa_handler = SIG_DFL;
    ::sigaction(SIGPIPE, &dfl, nullptr);
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    ::execve(argv[0], argv.data(), envp.data());
    ::_exit(127);
  }
  ::setpgid(pid, pid);  // also here: whichever runs first, the group exists before a kill
  pid_ = pid;
  log_file_ = log_file;
  to_browser_ = p3[1];
  from_browser_ = p4[0];
  ::close(p3[0]);
  ::close(p4[1]);
  ::close(log_fd);
  ::close(null_fd);
  for (int fd : {to_browser_, from_browser_}) {
    const int fl = ::fcntl(fd, F_GETFL);
    if (fl < 0 || ::fcntl(fd, F_SETFL, fl | O_NONBLOCK) != 0) {
      const std::string e = errno_text("fcntl(O_NONBLOCK)");
      stop();
      return e;
    }
  }
  const CdpReply v = call("Browser.getVersion", json::object(), {}, timeout);
  if (!v.ok()) {
    const std::string e = "browser did not answer Browser.getVersion: " + v.error + "\n---- browser log tail ----\n" +
                          tail_of_file(log_file_);
    stop();
    return e;
  }
  return {};
}

int Browser::foreground() {
  if (pid_ <= 0) return 0;
  int changed = 0;
  DIR* d = ::opendir("/proc");
  if (d == nullptr) return 0;
  while (const dirent* e = ::readdir(d)) {
    if (e->d_name[0] < '0' || e->d_name[0] > '9') continue;
    const std::string dir = std::string("/proc/") + e->d_name;
    std::ifstream st(dir + "/stat");
    std::string stat;
    if (!std::getline(st, stat)) continue;
    const auto close = stat.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream f(stat.substr(close + 1));
    char state = 0;
    long long ppid = 0, pgrp = 0;
    if (!(f >> state >> ppid >> pgrp) || pgrp != pid_) continue;
    // Nice is per thread: every thread of the process.
    DIR* tasks = ::opendir((dir + "/task").c_str());
    if (tasks == nullptr) continue;
    while (const dirent* t = ::readdir(tasks)) {
      if (t->d_name[0] < '0' || t->d_name[0] > '9') continue;
      const id_t tid = static_cast<id_t>(std::stol(t->d_name));
      errno = 0;
      const int nice = ::getpriority(PRIO_PROCESS, tid);
      if (errno == 0 && nice > 0 && ::setpriority(PRIO_PROCESS, tid, 0) == 0) ++changed;
    }
    ::closedir(tasks);
  }
  ::closedir(d);
  return changed;
}

bool Browser::running() {
  if (pid_ <= 0) return false;
  int st = 0;
  const pid_t r = ::waitpid(pid_, &st, WNOHANG);
  if (r == pid_) {
    if (broken_.empty()) broken_ = "browser exited (status " + std::to_string(st) + ")";
    reaped_ = true;
  }
  return !reaped_;
}

void Browser::stop() {
  if (to_browser_ >= 0) ::close(std::exchange(to_browser_, -1));
  if (from_browser_ >= 0) ::close(std::exchange(from_browser_, -1));
  if (pid_ <= 0) return;
  const pid_t group = pid_;
  ::kill(-group, SIGKILL);
  if (!reaped_) ::kill(pid_, SIGKILL);
  const auto end = Clock::now() + 10s;
  while (!reaped_ && Clock::now() < end) {
    int st = 0;
    const pid_t r = ::waitpid(pid_, &st, WNOHANG);
    if (r == pid_ || (r < 0 && errno == ECHILD))
      reaped_ = true;
    else
      std::this_thread::sleep_for(5ms);
  }
  // The renderers and the GPU process were orphaned by the browser's death; SIGKILL has
  // reached them too, but wait (bounded) until none runs, so that the caller may remove
  // the profile directory under them. The crash handler has a session of its own: it is
  // found by its database path (unique to this browser) and killed by its pid.
  const auto end_group = Clock::now() + 5s;
  for (;;) {
    const std::vector<pid_t> handlers = live_with_argument(marker_);
    for (pid_t h : handlers) ::kill(h, SIGKILL);
    if ((live_in_group(group) == 0 && handlers.empty()) || Clock::now() >= end_group) break;
    ::kill(-group, SIGKILL);
    std::this_thread::sleep_for(10ms);
  }
  pid_ = -1;
  if (broken_.empty()) broken_ = "browser stopped";
}

std::string Browser::send_message(const std::string& text, Clock::time_point deadline) {
  std::size_t sent = 0;
  while (sent < text.size()) {
    if (to_browser_ < 0) return broken_.empty() ? "browser stopped" : broken_;
    pollfd fds[2] = {{to_browser_, POLLOUT, 0}, {from_browser_, POLLIN, 0}};
    const int left = remaining_ms(deadline);
    const int r = ::poll(fds, 2, left);
    if (r < 0) {
      if (errno == EINTR) continue;
      return errno_text("poll");
    }
    if (r == 0) return "timeout writing to the browser";
    // Read while writing: the browser may be blocked writing to us until we do.
    if (fds[1].revents != 0 && !pump(Clock::now())) return broken_;
    if (fds[0].revents & (POLLERR | POLLHUP | POLLNVAL)) {
      broken_ = "the browser closed its command pipe";
      return broken_;
    }
    if (fds[0].revents & POLLOUT) {
      const ssize_t n = ::write(to_browser_, text.data() + sent, text.size() - sent);
      if (n < 0) {
        if (errno == EAGAIN || errno == EINTR) continue;
        broken_ = errno_text("write to the browser");
        return broken_;
      }
      sent += static_cast<std::size_t>(n);
    }
  }
  return {};
}

bool Browser::pump(Clock::time_point deadline) {
  if (from_browser_ < 0) return false;
  bool waited = false;
  for (;;) {
    char buf[1 << 16];
    const ssize_t n = ::read(from_browser_, buf, sizeof buf);
    if (n > 0) {
      inbuf_.append(buf, static_cast<std::size_t>(n));
      take_messages();
      if (!broken_.empty() && from_browser_ < 0) return false;
      continue;
    }
    if (n == 0) {
      broken_ = "the browser closed its message pipe";
      ::close(std::exchange(from_browser_, -1));
      return false;
    }
    if (errno == EINTR) continue;
    if (errno != EAGAIN) {
      broken_ = errno_text("read from the browser");
      ::close(std::exchange(from_browser_, -1));
      return false;
    }
    // Nothing more now: wait once (until the deadline) unless something was read already.
    if (waited) return true;
    pollfd fd = {from_browser_, POLLIN, 0};
    const int r = ::poll(&fd, 1, remaining_ms(deadline));
    if (r < 0 && errno != EINTR) {
      broken_ = errno_text("poll");
      return false;
    }
    if (r <= 0) return true;
    waited = true;
  }
}

void Browser::take_messages() {
  for (;;) {
    const auto end = inbuf_.find('\0', scanned_);
    if (end == std::string::npos) {
      scanned_ = inbuf_.size();
      if (inbuf_.size() > kMaxMessageBytes) {
        broken_ = "a message from the browser over " + std::to_string(kMaxMessageBytes) + " bytes";
        ::close(std::exchange(from_browser_, -1));
        inbuf_.clear();
        scanned_ = 0;
      }
      return;
    }
    json m = json::parse(std::string_view(inbuf_).substr(0, end), nullptr, false);
    inbuf_.erase(0, end + 1);
    scanned_ = 0;
    if (m.is_discarded() || !m.is_object()) {
      ++malformed_;
      continue;
    }
    if (m.contains("id") && m["id"].is_number_integer()) {
      const long long id = m["id"].get<long long>();
      if (abandoned_.erase(id) == 0) replies_[id] = std::move(m);
      continue;
    }
    if (!m.contains("method") || !m["method"].is_string()) {
      ++malformed_;
      continue;
    }
    const std::string session = m.value("sessionId", std::string());
    auto& q = events_[event_key(session, m["method"].get<std::string>())];
    q.push_back(std::move(m));
    while (q.size() > kMaxEventsPerMethod) {
      q.pop_front();
      ++events_dropped_;
    }
  }
}

CdpReply Browser::call(const std::string& method, const json& params, const std::string& session,
                       std::chrono::milliseconds timeout) {
  CdpReply reply;
  const auto deadline = Clock::now() + timeout;
  const long long id = next_id_++;
  json m = {{"id", id}, {"method", method}, {"params", params}};
  if (!session.empty()) m["sessionId"] = session;
  if (std::string e = send_message(m.dump() + std::string(1, '\0'), deadline); !e.empty()) {
    reply.error = method + ": " + e;
    return reply;
  }
  for (;;) {
    if (auto it = replies_.find(id); it != replies_.end()) {
      json r = std::move(it->second);
      replies_.erase(it);
      if (r.contains("error")) {
        reply.error = method + ": " + r["error"].value("message", r["error"].dump());
        if (r["error"].contains("data")) reply.error += " (" + r["error"]["data"].dump() + ")";
      } else if (r.contains("result") && r["result"].is_object()) {
        reply.result = std::move(r["result"]);
      }
      return reply;
    }
    if (!broken_.empty() && from_browser_ < 0) {
      reply.error = method + ": " + broken_;
      return reply;
    }
    if (Clock::now() >= deadline) {
      abandoned_.insert(id);  // its reply, if it ever comes, is dropped
      reply.error = method + ": timeout after " + std::to_string(timeout.count()) + " ms";
      return reply;
    }
    if (!pump(deadline) && replies_.find(id) == replies_.end()) {
      reply.error = method + ": " + broken_;
      return reply;
    }
  }
}

std::optional<json> Browser::wait_event(const std::string& method, const std::string& session,
                                        std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  const std::string key = event_key(session, method);
  for (;;) {
    if (auto it = events_.find(key); it != events_.end() && !it->second.empty()) {
      json e = std::move(it->second.front());
      it->second.pop_front();
      return e;
    }
    if (Clock::now() >= deadline) return std::nullopt;
    if (!pump(deadline)) {
      // What arrived before the end still counts.
      if (auto it = events_.find(key); it != events_.end() && !it->second.empty()) continue;
      return std::nullopt;
    }
  }
}

std::vector<json> Browser::take_events(const std::string& method, const std::string& session) {
  pump(Clock::now());  // what is already in the pipe counts
  std::vector<json> out;
  if (auto it = events_.find(event_key(session, method)); it != events_.end()) {
    for (auto& e : it->second) out.push_back(std::move(e));
    it->second.clear();
  }
  return out;
}

std::string Browser::open_page(Page& page, int width, int height, std::chrono::milliseconds timeout) {
  // The tab the browser opened at start (about:blank) if it is there: a new one would start
  // a second renderer, seconds on a loaded machine.
  std::string target;
  const CdpReply targets = call("Target.getTargets", json::object(), {}, timeout);
  if (!targets.ok()) return targets.error;
  for (const json& t : targets.result.value("targetInfos", json::array()))
    if (t.value("type", std::string()) == "page" && !t.value("attached", false)) {
      target = t.value("targetId", std::string());
      break;
    }
  if (target.empty()) {
    const CdpReply created = call("Target.createTarget", {{"url", "about:blank"}}, {}, timeout);
    if (!created.ok()) return created.error;
    target = created.result.value("targetId", std::string());
    if (target.empty()) return "Target.createTarget: no targetId in " + created.result.dump();
  }
  const CdpReply attached = call("Target.attachToTarget", {{"targetId", target}, {"flatten", true}}, {}, timeout);
  if (!attached.ok()) return attached.error;
  const std::string session = attached.result.value("sessionId", std::string());
  if (session.empty()) return "Target.attachToTarget: no sessionId in " + attached.result.dump();
  page.browser_ = this;
  page.session_ = session;
  page.target_ = target;
  for (const char* domain : {"Page.enable", "Runtime.enable"})
    if (const CdpReply r = page.call(domain, json::object(), timeout); !r.ok()) return r.error;
  const CdpReply vp =
      page.call("Emulation.setDeviceMetricsOverride",
                {{"width", width}, {"height", height}, {"deviceScaleFactor", 1}, {"mobile", false}}, timeout);
  if (!vp.ok()) return vp.error;
  return {};
}

// ---- Page ------------------------------------------------------------------------------------

CdpReply Page::call(const std::string& method, const json& params, std::chrono::milliseconds timeout) {
  if (browser_ == nullptr) return CdpReply{json::object(), method + ": page not attached"};
  return browser_->call(method, params, session_, timeout);
}

std::string Page::navigate(const std::string& url, std::chrono::milliseconds timeout) {
  if (browser_ == nullptr) return "page not attached";
  const auto deadline = Clock::now() + timeout;
  browser_->take_events("Page.loadEventFired", session_);  // an earlier document's
  const CdpReply r = call("Page.navigate", {{"url", url}}, timeout);
  if (!r.ok()) return r.error;
  if (const std::string e = r.result.value("errorText", std::string()); !e.empty())
    return "Page.navigate " + url + ": " + e;
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
  if (!browser_->wait_event("Page.loadEventFired", session_, std::max(left, 0ms)))
    return "no load event within " + std::to_string(timeout.count()) + " ms of navigating to " + url +
           (browser_->broken().empty() ? std::string() : " (" + browser_->broken() + ")");
  return {};
}

Evaluated Page::evaluate(const std::string& expression, std::chrono::milliseconds timeout) {
  Evaluated out;
  // The renderer ends a script that runs longer than `timeout` (an endless loop in the page
  // must not hang the tab); the reply gets a little longer.
  const json params = {{"expression", expression},
                       {"returnByValue", true},
                       {"awaitPromise", true},
                       {"timeout", std::max<long long>(1, timeout.count())}};
  const CdpReply r = call("Runtime.evaluate", params, timeout + 2s);
  if (!r.ok()) {
    out.error = r.error;
    return out;
  }
  if (r.result.contains("exceptionDetails")) {
    const json& d = r.result["exceptionDetails"];
    std::string text = d.value("text", std::string("exception"));
    if (d.contains("exception") && d["exception"].is_object())
      text = d["exception"].value("description", d["exception"].value("value", json(text)).dump());
    out.error = "exception: " + text;
    return out;
  }
  const json& obj = r.result.value("result", json::object());
  out.value = obj.contains("value") ? obj["value"] : json(nullptr);
  return out;
}

Evaluated Page::wait_until(const std::string& expression, std::chrono::milliseconds timeout,
                           std::chrono::milliseconds poll) {
  const auto deadline = Clock::now() + timeout;
  Evaluated last;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    last = evaluate(expression, std::clamp(left, 100ms, 10000ms));
    if (!last.ok() && (browser_ == nullptr || !browser_->broken().empty())) return last;
    const json& v = last.value;
    const bool truthy = last.ok() && !v.is_null() && !(v.is_boolean() && !v.get<bool>()) &&
                        !(v.is_number() && v.get<double>() == 0.0) && !(v.is_string() && v.get<std::string>().empty());
    if (truthy) return last;
    if (Clock::now() >= deadline) {
      if (last.ok()) last.error = "timeout after " + std::to_string(timeout.count()) + " ms: " + expression;
      return last;
    }
    std::this_thread::sleep_for(std::min(poll, std::chrono::duration_cast<std::chrono::milliseconds>(
                                                   std::max(deadline - Clock::now(), Clock::duration::zero()))));
  }
}

std::string Page::add_init_script(const std::string& source) {
  const CdpReply r = call("Page.addScriptToEvaluateOnNewDocument", {{"source", source}});
  return r.error;
}

std::string Page::screenshot(const std::string& path, std::chrono::milliseconds timeout) {
  const CdpReply r = call("Page.captureScreenshot", {{"format", "png"}}, timeout);
  if (!r.ok()) return r.error;
  const auto png = base64_decode(r.result.value("data", std::string()));
  if (!png || png->size() < 8 || png->compare(0, 8, "\x89PNG\r\n\x1a\n") != 0)
    return "Page.captureScreenshot: the data is not a base64 PNG";
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW, 0644);
  if (fd < 0) return errno_text(("open " + tmp).c_str());
  std::size_t done = 0;
  while (done < png->size()) {
    const ssize_t n = ::write(fd, png->data() + done, png->size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string e = errno_text(("write " + tmp).c_str());
      ::close(fd);
      return e;
    }
    done += static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0) return errno_text(("close " + tmp).c_str());
  if (::rename(tmp.c_str(), path.c_str()) != 0) return errno_text(("rename to " + path).c_str());
  return {};
}

std::vector<std::string> Page::take_console() {
  std::vector<std::string> lines;
  if (browser_ == nullptr) return lines;
  // Appended piece by piece: GCC 12's -Wrestrict misfires on chains of string operator+.
  for (const json& e : browser_->take_events("Runtime.consoleAPICalled", session_)) {
    const json p = e.value("params", json::object());
    std::string line = "console.";
    line.append(p.value("type", std::string("log"))).append(":");
    for (const json& a : p.value("args", json::array())) {
      line.append(" ");
      if (!a.contains("value"))
        line.append(a.value("description", a.value("type", std::string("?"))));
      else if (a["value"].is_string())
        line.append(a["value"].get<std::string>());
      else
        line.append(a["value"].dump());
    }
    lines.push_back(std::move(line));
  }
  for (const json& e : browser_->take_events("Runtime.exceptionThrown", session_)) {
    const json d = e.value("params", json::object()).value("exceptionDetails", json::object());
    std::string line = "uncaught: ";
    line.append(d.value("text", std::string("exception")));
    if (d.contains("exception") && d["exception"].is_object())
      line.append(" ").append(d["exception"].value("description", std::string()));
    line.append(" (").append(d.value("url", std::string())).append(":");
    line.append(std::to_string(d.value("lineNumber", 0))).append(")");
    lines.push_back(std::move(line));
  }
  return lines;
}

}  // namespace pkmd::web_test
