// SPDX-License-Identifier: Apache-2.0
#pragma once
// Telemetry recording (`pkmctl record start F.csv` / `record stop`), on the supervisor thread.
//
// Where: only a NEW regular file beneath one of the allowed directories (--record-dir, default
// $LOGS_DIRECTORY under the service, else the working directory unless that is "/"). The file
// is created with O_CREAT|O_EXCL|O_NOFOLLOW, resolved beneath the directory's descriptor
// (openat2 RESOLVE_BENEATH|RESOLVE_NO_SYMLINKS, or a component-by-component walk where the
// kernel lacks openat2), so that an existing file is never truncated, a symlink (last or any
// component) is never followed and ".." cannot leave the directory. pkmd may run as root: a
// recording to /proc/sys/kernel/hostname must not rename the host. Every refusal says why;
// names with control bytes are refused, repeated slashes collapsed ("/dir//x.csv").
//
// The allowed directories are held open from start-up. One removed (or moved) since is looked
// for again at every start, at its real path (realpath() at start-up) reached without any
// symlink: a directory there again is taken; none there, a moved one is kept and the reply
// says where it is now, a removed one is refused saying what to do (mkdir it). A recording
// whose file was removed meanwhile (st_nlink 0) or moved is said to be so by `record stop`.
//
// What: one CSV row per RT cycle, t_s,state,mode,qd1_m..,q1_m..,e1_m..,i1_A..,fresh,cycle; every
// number in the shortest form that reads back to the same double (full precision), rows in
// strictly increasing cycle and time. Samples the supervisor never got (the telemetry ring
// overflowed while it stalled) or slots the RT loop skipped are gaps: counted (cycles missing,
// longest gap) and reported by `record stop`. A write error ends the recording at once; `record
// stop` then fails with io_error. Buffered: one write() per 64 KiB, none per row.
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "pkmd/core/motion_core.hpp"
#include "pkmd/daemon/protocol.hpp"

namespace pkmd::daemon {

struct RecorderOptions {
  std::vector<std::string> dirs;  // allowed directories (absolute, or relative to the working directory)
  double period_s = 0.0005;       // the control period, to tell skipped slots from a normal step
  bool use_openat2 = true;        // false: always the portable walk (tests exercise both)
  bool service = false;           // running as pkmd.service (private /tmp: refused with a hint)
};

// The allowed directories by default: $LOGS_DIRECTORY, else the working directory (none when
// it is "/", which would allow the whole file system).
std::vector<std::string> default_record_dirs();

// What a recording produced, as `record stop` reports it.
struct RecordingReport {
  std::string path;
  std::uint64_t rows = 0;
  std::uint64_t first_cycle = 0, last_cycle = 0;
  std::uint64_t gaps = 0;            // places where cycles are missing
  std::uint64_t missing_cycles = 0;  // in all gaps
  std::uint64_t longest_gap = 0;     // [cycles]
  std::uint64_t dropped = 0;         // of missing_cycles: samples the supervisor never got (ring full)
  double missing_s = 0.0;            // missing_cycles x period [s]
  std::string error;                 // non-empty: a write error ended the recording early, or the file was removed
  std::string moved_to;              // non-empty: the file is no longer at `path` but here
  std::string summary() const;       // "N rows, no gaps" / "... K gaps: M cycles (x s) missing ..."
};

// One answer to a record request: the reply, and the log line with its level.
struct RecordAnswer {
  enum class Level { info, warn, error };
  nlohmann::json reply;
  Level level = Level::info;
  std::string log;
};

class Recorder {
 public:
  // Opens the allowed directories (each must exist and be a directory), or says why not.
  static Result<std::unique_ptr<Recorder>, std::string> open(RecorderOptions options);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // `record start F` / `record stop`.
  RecordAnswer request(const cmd::Record& r);

  // Starts a recording to a new file: "" or why not (nothing changed then).
  std::string start(const std::string& path);
  // After start(): what it found about the directory ("" nothing: it was where it was opened).
  const std::string& notice() const noexcept;
  // The file being (or last) recorded to, where it really is (a moved directory: its place now).
  const std::string& path() const noexcept;
  // The directory of the last recording started, as it was opened (-1: none yet): what the
  // flight recorder trims, so that a name swapped for a symlink since leads nowhere else.
  int directory_fd() const noexcept;
  // One telemetry sample. False only when the recording failed just now (write error):
  // failure() says why; the rest of the run is not recorded.
  bool write(const core::Telemetry& t);
  // Ends the recording (flushes, closes) and reports it; the report of a recording that
  // failed by itself, if one is pending; nullopt when there was none.
  std::optional<RecordingReport> stop();

  bool recording() const noexcept;
  const std::string& failure() const noexcept;
  // The allowed directories as given ("/var/log/pkmd, /srv/rec").
  std::string allowed_list() const;

 private:
  struct Impl;
  explicit Recorder(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace pkmd::daemon
