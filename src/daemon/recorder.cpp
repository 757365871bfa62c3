// SPDX-License-Identifier: Apache-2.0
// Telemetry recording: where a recording may go, and what it writes (see recorder.hpp).
#include "pkmd/daemon/recorder.hpp"

#include <fcntl.h>
#include <linux/openat2.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <system_error>
#include <utility>

#include "pkmd/common/quoted_text.hpp"
#include "pkmd/common/unique_fd.hpp"
#include "pkmd/control/recording_format.hpp"
#include "pkmd/daemon/sandbox_hint.hpp"
#include "pkmd/model/regular_file.hpp"

namespace pkmd::daemon {

using nlohmann::json;

namespace {

// Rows are collected and written in chunks of this size: one write() per ~150 cycles.
constexpr std::size_t kFlushBytes = 64 * 1024;
constexpr int kCreateFlags = O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC;
constexpr mode_t kFileMode = 0644;  // less the umask (the service's 0027: 0640)

std::string errno_text(int e) { return std::generic_category().message(e); }

struct AllowedDir {
  std::string path;       // absolute, as given (lexically normal)
  std::string canonical;  // the same with symlinks resolved (a request may name either)
  UniqueFd fd;            // O_PATH: the directory as it was at start-up (or found again, refresh())
};

// The directory at `canonical` (an absolute path without symlinks, realpath()'s), reached
// without following any: a directory that was removed or moved is found again only where it
// was, never through a link someone put in its place. The fd or -errno.
int open_dir_no_symlinks(const std::string& canonical, bool use_openat2) {
  if (use_openat2) {
    open_how how{};
    how.flags = O_PATH | O_DIRECTORY | O_CLOEXEC;
    how.resolve = RESOLVE_NO_SYMLINKS | RESOLVE_NO_MAGICLINKS;
    const long r = ::syscall(SYS_openat2, AT_FDCWD, canonical.c_str(), &how, sizeof how);
    if (r >= 0) return static_cast<int>(r);
    if (errno != ENOSYS && errno != EPERM) return -errno;
  }
  // Component by component from "/", none followed.
  UniqueFd cur(::open("/", O_PATH | O_DIRECTORY | O_CLOEXEC));
  if (!cur.valid()) return -errno;
  std::size_t i = 1;
  while (i < canonical.size()) {
    const std::size_t j = std::min(canonical.find('/', i), canonical.size());
    if (j > i) {
      const int next =
          ::openat(cur.get(), canonical.substr(i, j - i).c_str(), O_PATH | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
      if (next < 0) {
        const int e = errno;
        struct stat st {};
        if (e == ENOTDIR && ::fstatat(cur.get(), canonical.substr(i, j - i).c_str(), &st, AT_SYMLINK_NOFOLLOW) == 0 &&
            S_ISLNK(st.st_mode))
          return -ELOOP;
        return -e;
      }
      cur.reset(next);
    }
    i = j + 1;
  }
  return cur.release();
}

bool same_file(const struct stat& a, const struct stat& b) { return a.st_dev == b.st_dev && a.st_ino == b.st_ino; }

// Where an open file or directory is now ("" when /proc does not say): the name it was opened
// by no longer tells once it was moved.
std::string path_of_fd(int fd) {
  char buf[PATH_MAX];
  const std::string link = "/proc/self/fd/" + std::to_string(fd);
  const ssize_t n = ::readlink(link.c_str(), buf, sizeof buf - 1);
  if (n <= 0) return {};
  std::string p(buf, static_cast<std::size_t>(n));
  if (p.empty() || p.front() != '/') return {};
  return p;
}

// The first control byte of a name (a byte below 0x20, or DEL), or npos: such names are
// refused, as the tools refuse them for their output (a newline or an ESC in a file name
// misleads every listing of the directory).
std::size_t control_byte(const std::string& s) {
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x20 || c == 0x7f) return i;
  }
  return std::string::npos;
}

// Why an existing name cannot be recorded to (lstat of the name, not of what it points to).
std::string why_existing(const struct stat& st) {
  if (S_ISREG(st.st_mode)) return "the file exists (a recording never overwrites a file: choose a new name)";
  if (S_ISLNK(st.st_mode)) return "it is a symbolic link (a recording never follows one)";
  return std::string("it exists and is not a regular file (") + file_kind(st.st_mode) + ")";
}

long sys_openat2(int dirfd, const char* path, open_how* how) {
  return ::syscall(SYS_openat2, dirfd, path, how, sizeof *how);
}

// Component by component, each directory opened beneath the last without following a
// symlink: what openat2(RESOLVE_BENEATH | RESOLVE_NO_SYMLINKS) does, for kernels before 5.6.
// ".." and "." never reach here (refused by name). Returns the fd or -errno.
int open_beneath_walk(int dirfd, const std::vector<std::string>& parts) {
  UniqueFd cur;
  int at = dirfd;
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    const int next = ::openat(at, parts[i].c_str(), O_PATH | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    if (next < 0) {
      const int e = errno;
      struct stat st {};
      // O_PATH|O_NOFOLLOW opens a symlink as such, and O_DIRECTORY then says ENOTDIR.
      if (e == ENOTDIR && ::fstatat(at, parts[i].c_str(), &st, AT_SYMLINK_NOFOLLOW) == 0 && S_ISLNK(st.st_mode))
        return -ELOOP;
      return -e;
    }
    cur.reset(next);
    at = cur.get();
  }
  const int fd = ::openat(at, parts.back().c_str(), kCreateFlags, kFileMode);
  return fd >= 0 ? fd : -errno;
}

// "/a/b" split at '/', empty parts dropped.
std::vector<std::string> split(const std::string& rel) {
  std::vector<std::string> parts;
  std::size_t i = 0;
  while (i <= rel.size()) {
    const std::size_t j = std::min(rel.find('/', i), rel.size());
    if (j > i) parts.push_back(rel.substr(i, j - i));
    i = j + 1;
  }
  return parts;
}

}  // namespace

std::vector<std::string> default_record_dirs() {
  if (const char* logs = std::getenv("LOGS_DIRECTORY"); logs && *logs) {
    // systemd lists several directories separated by ':'; pkmd.service has one.
    std::vector<std::string> dirs;
    std::string s(logs);
    for (std::size_t i = 0; i <= s.size();) {
      const std::size_t j = std::min(s.find(':', i), s.size());
      if (j > i) dirs.push_back(s.substr(i, j - i));
      i = j + 1;
    }
    return dirs;
  }
  std::error_code ec;
  const auto cwd = std::filesystem::current_path(ec);
  if (ec || cwd == "/") return {};
  return {cwd.string()};
}

std::string RecordingReport::summary() const {
  std::string s = std::to_string(rows) + (rows == 1 ? " row" : " rows");
  if (rows > 0) s += " (cycles " + std::to_string(first_cycle) + ".." + std::to_string(last_cycle) + ")";
  if (gaps == 0) {
    s += ", no gaps";
  } else {
    char secs[32];
    std::snprintf(secs, sizeof secs, "%.3f", missing_s);
    s += ", " + std::to_string(gaps) + (gaps == 1 ? " gap: " : " gaps: ") + std::to_string(missing_cycles) +
         " cycles (" + secs + " s) missing, the longest " + std::to_string(longest_gap) + " cycles";
    if (dropped > 0)
      s += "; " + std::to_string(dropped) + " samples were lost before the recorder (the supervisor fell behind)";
    if (dropped < missing_cycles)
      s += "; " + std::to_string(missing_cycles - dropped) + " control slots skipped by the RT loop";
  }
  return s;
}

struct Recorder::Impl {
  RecorderOptions opt;
  std::vector<AllowedDir> dirs;
  const AllowedDir* dir_used = nullptr;    // of the last recording started
  ErrorCode refusal = ErrorCode::refused;  // of the last refused start
  std::string notice;                      // said with the last start (a directory found again, moved)
  UniqueFd file;
  std::string buf;
  RecordingReport rep;
  bool have_prev = false;
  std::uint64_t prev_cycle = 0;
  double prev_t = 0;
  std::optional<RecordingReport> failed;  // ended by a write error, waiting for `record stop`

  std::string allowed_list() const {
    if (dirs.empty()) return "none";
    std::string s;
    for (const AllowedDir& d : dirs) s += (s.empty() ? "" : ", ") + shown_path(d.path);
    return s;
  }

  std::string not_allowed(const std::string& path) const {
    std::string m = "cannot record to " + shown_path(path) + ": ";
    struct stat st {};
    // Only to say what it is: a device or /proc file named by mistake reads better as such.
    if (::lstat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
      m += std::string("not a regular file (") + file_kind(st.st_mode) + "), and ";
    m += "not in a directory allowed for recordings (allowed: " + allowed_list() + "; pkmd --record-dir DIR adds one)";
    return m;
  }

  // The allowed directory `path` lies beneath, and the rest of the path; null if none.
  AllowedDir* beneath(const std::string& path, std::string& rel) {
    for (AllowedDir& d : dirs) {
      for (const std::string* base : {&d.path, &d.canonical}) {
        const std::string prefix = *base == "/" ? std::string("/") : *base + "/";
        if (path.size() > prefix.size() && path.compare(0, prefix.size(), prefix) == 0) {
          rel = path.substr(prefix.size());
          return &d;
        }
      }
    }
    return nullptr;
  }

  // The allowed directory as it is now. Removed (no links left) or moved since it was opened:
  // the directory now at its path, reached without a symlink, is taken (a directory created
  // again, or put back, records as one would expect); none there: one that was moved is kept
  // and `notice` says where it is; one that was removed is an error saying what to do.
  std::string refresh(AllowedDir& d) {
    struct stat held {};
    if (::fstat(d.fd.get(), &held) != 0)
      return "the recording directory " + shown_path(d.path) + ": " + errno_text(errno);
    const int fd = open_dir_no_symlinks(d.canonical, opt.use_openat2);
    UniqueFd now(fd >= 0 ? fd : -1);
    struct stat there {};
    if (now.valid() && ::fstat(now.get(), &there) == 0) {
      if (same_file(held, there) && held.st_nlink > 0) return {};
      notice = "the recording directory " + shown_path(d.path) + " was " + (held.st_nlink == 0 ? "removed" : "moved") +
               " since pkmd opened it, and a directory is there again: recording into that one";
      d.fd = std::move(now);
      return {};
    }
    const int e = fd < 0 ? -fd : errno;
    const std::string what = e == ENOENT    ? "no longer exists"
                             : e == ELOOP   ? "is now reached through a symbolic link (not followed)"
                             : e == ENOTDIR ? "is no longer a directory"
                                            : std::string("cannot be opened: ") + errno_text(e);
    if (held.st_nlink == 0) {
      refusal = ErrorCode::io_error;
      return "the recording directory " + shown_path(d.path) + " was removed since pkmd opened it, and " +
             shown_path(d.canonical) + " " + what + ": create it again (mkdir " + shown_path(d.canonical) +
             ") and retry, or restart pkmd with another --record-dir";
    }
    const std::string real = path_of_fd(d.fd.get());
    notice = "the recording directory " + shown_path(d.path) + " was moved since pkmd opened it (" +
             shown_path(d.canonical) + " " + what + "); recording into it where it is now" +
             (real.empty() ? std::string(" (/proc does not say where)") : ", " + shown_path(real));
    return {};
  }

  std::string start(const std::string& given) {
    refusal = ErrorCode::refused;
    notice.clear();
    if (file.valid()) {
      refusal = ErrorCode::busy;
      return "already recording to " + shown_path(rep.path) + " (record stop first)";
    }
    if (given.empty()) return "cannot record: empty file name";
    const std::string refuse = "cannot record to " + shown_path(given) + ": ";
    if (given.front() != '/') return refuse + "the path must be absolute";
    if (given.size() > PATH_MAX - 1)
      return refuse + "the path is longer than " + std::to_string(PATH_MAX - 1) + " bytes";
    if (given.find('\0') != std::string::npos) return refuse + "NUL byte in the path";
    if (const std::size_t at = control_byte(given); at != std::string::npos) {
      char byte[8];
      std::snprintf(byte, sizeof byte, "0x%02X", static_cast<unsigned>(static_cast<unsigned char>(given[at])));
      return refuse + "control byte " + byte + " at byte " + std::to_string(at + 1) +
             " of the path (a file name with one misleads every listing; the tools refuse them too)";
    }
    if (given.back() == '/') return refuse + "names a directory, not a file";
    const std::vector<std::string> all = split(given);
    for (const std::string& p : all)
      if (p == ".." || p == ".") return refuse + "'" + p + "' in the path (name the file directly)";
    // "/dir//x.csv" is "/dir/x.csv": repeated slashes collapsed, so that the part beneath the
    // directory is relative (openat2 refuses an absolute one).
    std::string path;
    for (const std::string& p : all) path += "/" + p;
    if (opt.service && in_private_tmp(path))
      return refuse + "/tmp is private to the service and deleted at stop" +
             sandbox_hint(shown_path(path), FileUse::write, true, "recordings", allowed_list().c_str());
    std::string rel;
    AllowedDir* d = beneath(path, rel);
    if (!d) return not_allowed(path);
    const std::vector<std::string> parts = split(rel);
    for (const std::string& p : parts)
      if (p.size() > NAME_MAX)
        return refuse + "a name in the path is longer than " + std::to_string(NAME_MAX) + " bytes";
    if (std::string why = refresh(*d); !why.empty()) return refuse + why;

    int fd = -ENOSYS;
    if (opt.use_openat2) {
      open_how how{};
      how.flags = static_cast<std::uint64_t>(kCreateFlags);
      how.mode = kFileMode;
      how.resolve = RESOLVE_BENEATH | RESOLVE_NO_SYMLINKS | RESOLVE_NO_MAGICLINKS;
      const long r = sys_openat2(d->fd.get(), rel.c_str(), &how);
      fd = r >= 0 ? static_cast<int>(r) : -errno;
    }
    // ENOSYS: a kernel before 5.6; EPERM: a seccomp filter that does not know openat2.
    if (fd == -ENOSYS || fd == -EPERM) fd = open_beneath_walk(d->fd.get(), parts);
    if (fd < 0) {
      const int e = -fd;
      struct stat st {};
      if (e == EEXIST && ::fstatat(d->fd.get(), rel.c_str(), &st, AT_SYMLINK_NOFOLLOW) == 0)
        return refuse + why_existing(st);
      if (e == ELOOP) return refuse + "a directory in the path is a symbolic link (not followed)";
      if (e == EXDEV) return refuse + "the path leads out of the allowed directory (not followed)";
      if (e == ENOTDIR) return refuse + "a component of the path is not a directory";
      refusal = ErrorCode::io_error;  // the file system's answer, not the policy's
      if (e == ENOENT) return refuse + "a directory in the path does not exist";
      return refuse + errno_text(e);
    }
    UniqueFd f(fd);
    struct stat st {};
    if (::fstat(f.get(), &st) != 0 || !S_ISREG(st.st_mode)) return refuse + "not a regular file";
    file = std::move(f);
    dir_used = d;
    rep = RecordingReport{};
    // Where the file is: beneath the directory as it is now (moved: where it went).
    const std::string real_dir = notice.empty() ? std::string() : path_of_fd(d->fd.get());
    rep.path = real_dir.empty() ? path : real_dir + "/" + rel;
    failed.reset();
    have_prev = false;
    // The layout pkm-sim --record writes too and pkm-identify reads (recording_format.hpp).
    // fresh: bit j-1 set when drive j's position TPDO arrived within the receive window (else
    // its position was extrapolated this cycle). cycle: the RT cycle, to see gaps at a glance.
    buf = recording::header() + "\n";
    return {};
  }

  // Writes the buffer; on an error ends the recording and keeps its report.
  bool flush() {
    std::size_t off = 0;
    while (off < buf.size()) {
      const ssize_t n = ::write(file.get(), buf.data() + off, buf.size() - off);
      if (n > 0) {
        off += static_cast<std::size_t>(n);
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      fail(n < 0 ? errno_text(errno) : "write returned 0");
      return false;
    }
    buf.clear();
    return true;
  }

  void fail(const std::string& why) {
    rep.error =
        "writing " + shown_path(rep.path) + " failed (" + why + "): the recording stopped, the file is incomplete";
    buf.clear();
    file.reset();
    failed = rep;
  }

  bool write(const core::Telemetry& t) {
    if (!file.valid()) return true;
    if (have_prev) {
      // The ring is FIFO and the core counts up: an older sample cannot come, but a row out of
      // order would break every reader that assumes time increases.
      if (t.cycle <= prev_cycle || !(t.t > prev_t)) return true;
      const std::uint64_t by_cycle = t.cycle - prev_cycle - 1;
      const double slots = std::round((t.t - prev_t) / opt.period_s);
      const std::uint64_t by_time = slots > 1 ? static_cast<std::uint64_t>(slots) - 1 : 0;
      const std::uint64_t missing = std::max(by_cycle, by_time);
      if (missing > 0) {
        ++rep.gaps;
        rep.missing_cycles += missing;
        rep.dropped += by_cycle;
        rep.longest_gap = std::max(rep.longest_gap, missing);
        rep.missing_s = static_cast<double>(rep.missing_cycles) * opt.period_s;
      }
    } else {
      rep.first_cycle = t.cycle;
    }
    have_prev = true;
    prev_cycle = t.cycle;
    prev_t = t.t;
    rep.last_cycle = t.cycle;
    recording::append_row(buf, t.t, core::to_string(t.state), to_string(t.mode), t.q_d, t.q, t.error, t.current,
                          t.fresh_mask, t.cycle);
    buf += '\n';
    ++rep.rows;
    if (buf.size() >= kFlushBytes) return flush();
    return true;
  }

  std::optional<RecordingReport> stop() {
    if (!file.valid()) {
      std::optional<RecordingReport> f = std::move(failed);
      failed.reset();
      return f;
    }
    // Removed while it was written (its name, or its directory, deleted): every row went to a
    // file no one can open; moved: it is elsewhere now. Said, not reported as a success.
    struct stat st {};
    if (::fstat(file.get(), &st) == 0 && st.st_nlink == 0) {
      rep.error = "the file " + shown_path(rep.path) +
                  " was removed while it was recorded (it, or its directory, was deleted): the rows are lost";
      buf.clear();
      file.reset();
      failed.reset();
      return rep;
    }
    if (const std::string now = path_of_fd(file.get()); !now.empty() && now != rep.path) rep.moved_to = now;
    if (flush()) {
      // close() reports what write() could not yet (e.g. NFS, quota). No fsync: it could stall
      // the supervisor for seconds on a busy disk.
      if (::close(file.release()) != 0) fail(errno_text(errno));
    }
    failed.reset();
    file.reset();
    return rep;
  }
};

Recorder::Recorder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Recorder::~Recorder() {
  if (impl_->file.valid()) impl_->stop();
}

Result<std::unique_ptr<Recorder>, std::string> Recorder::open(RecorderOptions options) {
  auto impl = std::make_unique<Impl>();
  std::error_code ec;
  for (const std::string& given : options.dirs) {
    if (given.empty()) return std::string("--record-dir: empty directory name");
    std::filesystem::path p(given);
    if (p.is_relative()) p = std::filesystem::current_path(ec) / p;
    AllowedDir d;
    d.path = p.lexically_normal().string();
    if (d.path.size() > 1 && d.path.back() == '/') d.path.pop_back();
    const int fd = ::open(d.path.c_str(), O_PATH | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) return "recording directory " + shown_path(d.path) + ": " + errno_text(errno);
    d.fd.reset(fd);
    char real[PATH_MAX];
    d.canonical = ::realpath(d.path.c_str(), real) ? std::string(real) : d.path;
    impl->dirs.push_back(std::move(d));
  }
  impl->opt = std::move(options);
  return std::unique_ptr<Recorder>(new Recorder(std::move(impl)));
}

RecordAnswer Recorder::request(const cmd::Record& r) {
  RecordAnswer a;
  if (r.action == cmd::Record::Action::start) {
    const std::string why = start(r.file);
    if (!why.empty()) {
      a.reply = error_reply(impl_->refusal, why);
      a.level = RecordAnswer::Level::warn;
      a.log = "record start refused: " + why;
      return a;
    }
    const std::string& file = impl_->rep.path;
    std::string m = "recording to " + shown_path(file);
    if (!impl_->notice.empty()) m += " (" + impl_->notice + ")";
    a.reply = ok_reply({{"message", m}, {"file", file}});
    a.level = impl_->notice.empty() ? RecordAnswer::Level::info : RecordAnswer::Level::warn;
    a.log = m;
    return a;
  }
  const std::optional<RecordingReport> rep = stop();
  if (!rep) {
    a.reply = ok_reply({{"message", "not recording"}});
    a.log = "record stop: not recording";
    return a;
  }
  const std::string file = rep->moved_to.empty() ? rep->path : rep->moved_to;
  const json data = {{"file", file},
                     {"rows", rep->rows},
                     {"gaps", rep->gaps},
                     {"missing_cycles", rep->missing_cycles},
                     {"longest_gap_cycles", rep->longest_gap},
                     {"dropped_samples", rep->dropped}};
  if (!rep->error.empty()) {
    a.reply = error_reply(ErrorCode::io_error, rep->error + "; " + rep->summary());
    a.reply["recording"] = data;
    a.level = RecordAnswer::Level::error;
    a.log = "record stop: " + rep->error + "; " + rep->summary();
    return a;
  }
  json ok = data;
  ok["message"] =
      "recording to " + shown_path(rep->path) + " stopped: " + rep->summary() +
      (rep->moved_to.empty() ? std::string() : "; the file was moved meanwhile: it is " + shown_path(rep->moved_to));
  a.reply = ok_reply(ok);
  a.level = rep->gaps > 0 ? RecordAnswer::Level::warn : RecordAnswer::Level::info;
  a.log = ok["message"].get<std::string>();
  return a;
}

std::string Recorder::start(const std::string& path) { return impl_->start(path); }
const std::string& Recorder::notice() const noexcept { return impl_->notice; }
const std::string& Recorder::path() const noexcept { return impl_->rep.path; }
int Recorder::directory_fd() const noexcept { return impl_->dir_used ? impl_->dir_used->fd.get() : -1; }
bool Recorder::write(const core::Telemetry& t) { return impl_->write(t); }
std::optional<RecordingReport> Recorder::stop() { return impl_->stop(); }
bool Recorder::recording() const noexcept { return impl_->file.valid(); }
const std::string& Recorder::failure() const noexcept { return impl_->rep.error; }
std::string Recorder::allowed_list() const { return impl_->allowed_list(); }

}  // namespace pkmd::daemon
