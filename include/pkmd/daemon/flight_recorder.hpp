// SPDX-License-Identifier: Apache-2.0
#pragma once
// The fault flight recorder (docs/telemetry.md): the supervisor keeps the last `before_s` of
// samples at the full cycle rate in a ring allocated once; when a fault latches it goes on for
// `after_s`, then hands the whole window over to be written (the daemon writes it through a
// Recorder: a new file beneath the recording directory, never over one, never through a
// symlink), and the directory is trimmed to the newest `max_files` fault files.
//
// Supervisor thread only; add() neither allocates nor fails (it runs for every sample drained).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "pkmd/core/motion_core.hpp"
#include "pkmd/system/system_config.hpp"

namespace pkmd::daemon {

class FlightRecorder {
 public:
  // `rate_hz`: the cycle rate. before_s == 0: off (add() and trigger() do nothing).
  FlightRecorder(const FlightRecorderConfig& config, double rate_hz);

  bool enabled() const noexcept { return !ring_.empty(); }
  void add(const core::Telemetry& t) noexcept;
  // A fault latched in `cycle`: the window closes after_s later. A fault while one is being
  // collected belongs to that window (ignored here).
  void trigger(std::uint64_t cycle, std::string cause);
  bool triggered() const noexcept { return trigger_.has_value(); }
  // The window once complete (after_s of samples past the fault, or `force`: at shutdown,
  // what there is), oldest first; then re-armed. Nullopt while none is complete.
  struct Window {
    std::vector<core::Telemetry> samples;
    std::uint64_t fault_cycle = 0;
    std::string cause;
  };
  std::optional<Window> take(bool force = false);

  const FlightRecorderConfig& config() const noexcept { return cfg_; }

 private:
  FlightRecorderConfig cfg_;
  std::vector<core::Telemetry> ring_;
  std::size_t next_ = 0, size_ = 0;
  std::uint64_t after_cycles_ = 0;
  struct Trigger {
    std::uint64_t cycle;
    std::string cause;
  };
  std::optional<Trigger> trigger_;
  std::uint64_t newest_cycle_ = 0;
};

// "fault-20261224T034501.123Z-following_error.csv": UTC wall time of `unix_ms`, the cause with
// anything but [a-z0-9_] replaced by '_' (at most 48 characters).
std::string flight_record_name(std::int64_t unix_ms, const std::string& cause);

// Entries of the directory looked at by one trim at most.
inline constexpr std::size_t kMaxTrimEntries = 100'000;

// Removes the oldest fault-*.csv regular files in the directory `dir_fd` holds (any descriptor
// of it, O_PATH too) until at most `keep` remain, never `written` (the record just written: a
// file named for a later time, copied in or left by a clock stepped back, must not push it
// out). Oldest by modification time, then by name. Everything goes through the descriptor
// (listed, lstat'ed and unlinked beneath it), never through the directory's name: the one the
// record was written into, even if its name has since been moved or swapped for a symlink to
// somewhere else. Returns the names removed; errors are skipped (listed in `errors`, naming
// the directory as `shown_dir`). Never follows a symlink, never touches another file.
std::vector<std::string> trim_flight_records(int dir_fd, const std::string& shown_dir, std::size_t keep,
                                             std::vector<std::string>& errors, const std::string& written = {});

}  // namespace pkmd::daemon
