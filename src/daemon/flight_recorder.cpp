// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/flight_recorder.hpp"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <system_error>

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

std::vector<std::string> trim_flight_records(const std::string& dir, std::size_t keep, std::vector<std::string>& errors,
                                             const std::string& written) {
  namespace fs = std::filesystem;
  std::vector<std::pair<fs::file_time_type, std::string>> found;
  bool has_written = false;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string n = it->path().filename().string();
    if (n.size() < 10 || n.rfind("fault-", 0) != 0 || n.compare(n.size() - 4, 4, ".csv") != 0) continue;
    std::error_code sec;
    if (!fs::is_regular_file(it->symlink_status(sec)) || sec) continue;  // a symlink or anything else: not ours
    if (n == written) {
      has_written = true;
      continue;
    }
    const auto t = it->last_write_time(sec);
    found.emplace_back(sec ? fs::file_time_type::min() : t, n);
  }
  if (ec) errors.push_back(dir + ": " + ec.message());
  std::sort(found.begin(), found.end());
  std::vector<std::string> names;
  for (auto& f : found) names.push_back(std::move(f.second));
  if (has_written) keep = keep > 0 ? keep - 1 : 0;
  std::vector<std::string> removed;
  for (std::size_t i = 0; names.size() - i > keep; ++i) {
    std::error_code rec;
    if (fs::remove(fs::path(dir) / names[i], rec))
      removed.push_back(names[i]);
    else if (rec)
      errors.push_back(names[i] + ": " + rec.message());
  }
  return removed;
}

}  // namespace pkmd::daemon
