// SPDX-License-Identifier: Apache-2.0
#pragma once
// The daemon's side of the systemd service protocol (sd_notify(3)): readiness, watchdog pings,
// reload/stop announcements and a one-line status for `systemctl status pkmd`.
//
// A thin wrapper over libsystemd's sd_notify/sd_watchdog_enabled. Every call is harmless when
// the process was not started by systemd (NOTIFY_SOCKET unset: a developer's shell, a test, the
// qemu guest): it sends nothing and returns NotifyStatus::not_under_systemd, so callers never
// need an "am I a service?" branch.
//
// Threading: call these from the SUPERVISOR thread only. Each call is a syscall (sendmsg on a
// Unix socket) and may allocate; none of it belongs on the RT thread. The RT thread's health
// reaches the supervisor through the wait-free exchange (a cycle counter that must advance, no
// latched overrun storm); the supervisor calls notify_watchdog() only while that holds, at the
// period watchdog_interval() gives, so systemd kills and restarts a daemon whose loop stalled.
//
// The unit (systemd/pkmd.service.in) is Type=notify with WatchdogSec=; the expected sequence:
//   start-up, drives brought up over CANopen     -> notify_status("bringing up drives")
//                                                   (notify_extend_timeout if it takes long)
//   RT loop running, drives up                    -> notify_ready()       READY=1
//   every watchdog_interval() while loop healthy  -> notify_watchdog()    WATCHDOG=1
//   SIGHUP / pkmctl reload                        -> notify_reloading()   RELOADING=1
//     ... new file validated and swapped in (or refused) -> notify_ready() READY=1 again
//   SIGTERM: controlled stop begins               -> notify_stopping()    STOPPING=1
#include <chrono>
#include <cstdint>
#include <optional>
#include <string_view>

namespace pkmd::daemon {

enum class NotifyStatus : std::uint8_t {
  sent,               // the service manager's socket accepted the message
  not_under_systemd,  // NOTIFY_SOCKET unset: nothing to do, not an error
  unsupported,        // NOTIFY_SOCKET is set but pkmd was built without libsystemd
                      // (PKMD_WITH_SYSTEMD=OFF): a Type=notify unit will time out at start
  failed              // the send failed; NotifyResult::error holds the errno
};

const char* to_string(NotifyStatus s) noexcept;

struct NotifyResult {
  NotifyStatus status = NotifyStatus::not_under_systemd;
  int error = 0;  // errno of the failed send (positive), 0 otherwise

  bool sent() const noexcept { return status == NotifyStatus::sent; }
  // True unless something went wrong: sent, or nothing to send to.
  bool ok() const noexcept { return status == NotifyStatus::sent || status == NotifyStatus::not_under_systemd; }
};

// READY=1: start-up is complete (drives up, RT loop running); also ends a reload.
// With a non-empty `status`, STATUS=<status> in the same datagram.
NotifyResult notify_ready(std::string_view status = {});

// WATCHDOG=1: the RT loop is healthy. Only call it when it is.
NotifyResult notify_watchdog();

// RELOADING=1 (plus MONOTONIC_USEC=now, which systemd >= 253 expects for Type=notify-reload and
// older versions ignore): a reload has begun; follow it with notify_ready() when done, whether
// the new file was taken or refused.
NotifyResult notify_reloading();

// STOPPING=1: the controlled stop has begun (decelerate, hold, disable).
NotifyResult notify_stopping();

// STATUS=<text>: a free-form one-liner shown by `systemctl status`. Line breaks in `text` are
// replaced by spaces (a newline would start another assignment, e.g. a forged READY=1).
NotifyResult notify_status(std::string_view text);

// EXTEND_TIMEOUT_USEC=<usec>: the start-up (or the stop) needs `extra` more than the unit's
// TimeoutStartSec/TimeoutStopSec; e.g. a slow drive bring-up. Resets the timeout to `extra`
// from now, repeatedly if needed.
NotifyResult notify_extend_timeout(std::chrono::microseconds extra);

// The watchdog configured for this process, from WATCHDOG_USEC (and WATCHDOG_PID, which must be
// this process when set), as sd_watchdog_enabled(3) reads them.
struct WatchdogConfig {
  bool enabled = false;                  // WATCHDOG_USEC set (> 0) and meant for this process
  int error = 0;                         // errno when the variables are unparsable (EINVAL)
  std::chrono::microseconds timeout{0};  // WatchdogSec as configured; 0 when not enabled
};
WatchdogConfig watchdog_config();

// How often the supervisor should call notify_watchdog(): a quarter of the configured timeout
// (sd_watchdog_enabled(3) advises half; a quarter lets the supervisor be busy for half the
// timeout, e.g. checking a long motion, before a kill), or nullopt when no watchdog is
// configured for this process (or its variables are unparsable).
std::optional<std::chrono::microseconds> watchdog_interval();

// True when NOTIFY_SOCKET is set (not whether it works).
bool under_systemd() noexcept;

// True when stderr is connected to the journal (JOURNAL_STREAM names stderr's device and inode,
// as systemd sets it for StandardError=journal). The logger then leaves out its own timestamps
// (journald adds them) and may prefix each line with "<N>" (sd-daemon.h's SD_ERR, SD_WARNING,
// ...), which journald takes as the line's priority (SyslogLevelPrefix=yes, the default).
bool stderr_is_journal() noexcept;

}  // namespace pkmd::daemon
