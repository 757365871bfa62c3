// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/sd_notify.hpp"

#include <sys/stat.h>
#include <time.h>

#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <string>

#if PKMD_HAVE_LIBSYSTEMD
#include <systemd/sd-daemon.h>
#endif

namespace pkmd::daemon {
namespace {

// One datagram to the service manager. unset_environment = 0: NOTIFY_SOCKET stays, so every
// later call (watchdog pings for the daemon's whole life) reaches it too.
NotifyResult send(const std::string& state) {
  if (!under_systemd()) return {NotifyStatus::not_under_systemd, 0};
#if PKMD_HAVE_LIBSYSTEMD
  const int r = ::sd_notify(0, state.c_str());
  if (r > 0) return {NotifyStatus::sent, 0};
  if (r == 0) return {NotifyStatus::not_under_systemd, 0};
  return {NotifyStatus::failed, -r};
#else
  (void)state;
  return {NotifyStatus::unsupported, ENOSYS};
#endif
}

// A value for one assignment: no line breaks (each line of the datagram is an assignment).
std::string one_line(std::string_view text) {
  std::string s(text);
  for (char& c : s) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return s;
}

}  // namespace

const char* to_string(NotifyStatus s) noexcept {
  switch (s) {
    case NotifyStatus::sent: return "sent";
    case NotifyStatus::not_under_systemd: return "not under systemd (NOTIFY_SOCKET unset)";
    case NotifyStatus::unsupported: return "NOTIFY_SOCKET set but built without libsystemd";
    case NotifyStatus::failed: return "failed";
  }
  return "unknown";
}

bool under_systemd() noexcept {
  const char* s = std::getenv("NOTIFY_SOCKET");
  return s != nullptr && *s != '\0';
}

NotifyResult notify_ready(std::string_view status) {
  std::string state = "READY=1";
  if (!status.empty()) state += "\nSTATUS=" + one_line(status);
  return send(state);
}

NotifyResult notify_watchdog() { return send("WATCHDOG=1"); }

NotifyResult notify_reloading() {
  timespec now{};
  ::clock_gettime(CLOCK_MONOTONIC, &now);
  const auto usec = static_cast<std::uint64_t>(now.tv_sec) * 1000000U + static_cast<std::uint64_t>(now.tv_nsec) / 1000U;
  return send("RELOADING=1\nMONOTONIC_USEC=" + std::to_string(usec));
}

NotifyResult notify_stopping() { return send("STOPPING=1"); }

NotifyResult notify_status(std::string_view text) { return send("STATUS=" + one_line(text)); }

NotifyResult notify_extend_timeout(std::chrono::microseconds extra) {
  const auto usec = extra.count() > 0 ? extra.count() : 0;
  return send("EXTEND_TIMEOUT_USEC=" + std::to_string(usec));
}

WatchdogConfig watchdog_config() {
  WatchdogConfig c;
#if PKMD_HAVE_LIBSYSTEMD
  std::uint64_t usec = 0;
  const int r = ::sd_watchdog_enabled(0, &usec);
  if (r < 0) {
    c.error = -r;
  } else if (r > 0 && usec > 0) {
    c.enabled = true;
    c.timeout = std::chrono::microseconds(static_cast<std::chrono::microseconds::rep>(usec));
  }
#endif
  return c;
}

std::optional<std::chrono::microseconds> watchdog_interval() {
  const WatchdogConfig c = watchdog_config();
  if (!c.enabled) return std::nullopt;
  // A quarter of the timeout (sd_watchdog_enabled suggests half; a quarter leaves the
  // supervisor a stall of half the timeout, e.g. a motion check, before a ping is late), at
  // least 1 us (WatchdogSec's smallest value is 1 us).
  const auto quarter = c.timeout / 4;
  return quarter.count() > 0 ? quarter : std::chrono::microseconds(1);
}

bool stderr_is_journal() noexcept {
  const char* s = std::getenv("JOURNAL_STREAM");
  if (s == nullptr || *s == '\0') return false;
  char* end = nullptr;
  errno = 0;
  const unsigned long long dev = std::strtoull(s, &end, 10);
  if (errno != 0 || end == s || *end != ':') return false;
  const char* ino_start = end + 1;
  const unsigned long long ino = std::strtoull(ino_start, &end, 10);
  if (errno != 0 || end == ino_start || *end != '\0') return false;
  struct stat st {};
  if (::fstat(2, &st) != 0) return false;
  return static_cast<unsigned long long>(st.st_dev) == dev && static_cast<unsigned long long>(st.st_ino) == ino;
}

}  // namespace pkmd::daemon
