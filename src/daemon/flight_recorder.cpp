// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/flight_recorder.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <ctime>
#include <memory>
#include <system_error>

#include "pkmd/common/quoted_text.hpp"
#include "pkmd/common/unique_fd.hpp"

namespace pkmd::daemon {

FlightRecorder::FlightRecorder(const FlightRecorderConfig& config, double rate_hz) : cfg_(config) {
  if (!(cfg_.before_s > 0.0) || !(rate_hz > 0.0)) return;
  const auto before = static_cast<std::size_t>(std::llround(cfg_.before_s * rate_hz));
  after_cycles_ = static_cast<std::uint64_t>(std::llround(cfg_.after_s * rate_hz));
  ring_.resize(before + after_cycles_ + 1);
}

void FlightRecorder::add(const core::Telemetry& t) noexcept {
  if (ring_.empty()) return;
  ring_[next_] = t;
  next_ = (next_ + 1) % ring_.size();
  size_ = std::min(size_ + 1, ring_.size());
  newest_cycle_ = t.cycle;
}

void FlightRecorder::trigger(std::uint64_t cycle, std::string cause) {
  if (ring_.empty() || trigger_) return;
  trigger_ = Trigger{cycle, std::move(cause)};
}

std::optional<FlightRecorder::Window> FlightRecorder::take(bool force) {
  if (!trigger_) return std::nullopt;
  if (!force && (size_ == 0 || newest_cycle_ < trigger_->cycle + after_cycles_)) return std::nullopt;
  Window w;
  w.fault_cycle = trigger_->cycle;
  w.cause = std::move(trigger_->cause);
  w.samples.reserve(size_);
  const std::size_t first = (next_ + ring_.size() - size_) % ring_.size();
  for (std::size_t i = 0; i < size_; ++i) w.samples.push_back(ring_[(first + i) % ring_.size()]);
  trigger_.reset();
  return w;
}

std::string flight_record_name(std::int64_t unix_ms, const std::string& cause) {
  const std::time_t secs = static_cast<std::time_t>(unix_ms / 1000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char stamp[40];
  std::snprintf(stamp, sizeof stamp, "%04d%02d%02dT%02d%02d%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(unix_ms % 1000));
  std::string c;
  for (char ch : cause.substr(0, 48)) c += (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') || ch == '_' ? ch : '_';
  if (c.empty()) c = "fault";
  return std::string("fault-") + stamp + "-" + c + ".csv";
}

std::vector<std::string> trim_flight_records(int dir_fd, const std::string& shown_dir, std::size_t keep,
                                             std::vector<std::string>& errors, const std::string& written) {
  const auto fail = [&](const std::string& what, int e) {
    errors.push_back(shown_path(shown_dir) + ": " + what + ": " + std::generic_category().message(e));
    return std::vector<std::string>{};
  };
  // A readable descriptor of the very directory dir_fd holds (an O_PATH one cannot be listed):
  // never the name, which may lead elsewhere by now.
  UniqueFd listing(::openat(dir_fd, ".", O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (!listing.valid()) return fail("cannot list it", errno);
  DIR* d = ::fdopendir(listing.get());
  if (d == nullptr) return fail("cannot list it", errno);
  listing.release();  // closedir() closes it
  const std::unique_ptr<DIR, int (*)(DIR*)> closer(d, ::closedir);
  const int fd = ::dirfd(d);
  struct Found {
    std::timespec mtime;
    std::string name;
  };
  std::vector<Found> found;
  bool has_written = false;
  // Bounded: a directory of millions of entries is not read to its end by the supervisor.
  std::size_t seen = 0;
  for (errno = 0; const dirent* e = ::readdir(d); errno = 0) {
    if (++seen > kMaxTrimEntries) {
      errors.push_back(shown_path(shown_dir) + ": more than " + std::to_string(kMaxTrimEntries) +
                       " entries; only the first were looked at");
      break;
    }
    const std::string n = e->d_name;
    if (n.size() < 10 || n.rfind("fault-", 0) != 0 || n.compare(n.size() - 4, 4, ".csv") != 0) continue;
    struct stat st {};
    // lstat beneath the descriptor: a symlink or anything else is not ours.
    if (::fstatat(fd, n.c_str(), &st, AT_SYMLINK_NOFOLLOW) != 0 || !S_ISREG(st.st_mode)) continue;
    if (n == written) {
      has_written = true;
      continue;
    }
    found.push_back(Found{st.st_mtim, n});
  }
  if (errno != 0) errors.push_back(shown_path(shown_dir) + ": " + std::generic_category().message(errno));
  std::sort(found.begin(), found.end(), [](const Found& a, const Found& b) {
    if (a.mtime.tv_sec != b.mtime.tv_sec) return a.mtime.tv_sec < b.mtime.tv_sec;
    if (a.mtime.tv_nsec != b.mtime.tv_nsec) return a.mtime.tv_nsec < b.mtime.tv_nsec;
    return a.name < b.name;
  });
  if (has_written) keep = keep > 0 ? keep - 1 : 0;
  std::vector<std::string> removed;
  for (std::size_t i = 0; found.size() - i > keep; ++i) {
    // unlinkat beneath the same descriptor: the name is looked up in this directory only.
    if (::unlinkat(fd, found[i].name.c_str(), 0) == 0)
      removed.push_back(found[i].name);
    else if (errno != ENOENT)
      errors.push_back(shown_path(found[i].name) + ": " + std::generic_category().message(errno));
  }
  return removed;
}

}  // namespace pkmd::daemon
