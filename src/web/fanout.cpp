// SPDX-License-Identifier: Apache-2.0
#include "pkmd/web/fanout.hpp"

#include <algorithm>

namespace pkmd::web {

std::string sse_event(std::string_view line) {
  std::string out;
  out.reserve(line.size() + 8);
  out += "data: ";
  for (const char c : line) out += (c == '\r' || c == '\n') ? ' ' : c;
  out += "\n\n";
  return out;
}

std::string lost_line(std::uint64_t lines, std::uint64_t samples, std::uint64_t total_lines,
                      std::uint64_t total_samples) {
  return R"({"stream":"lost","by":"pkm-web","lines":)" + std::to_string(lines) + R"(,"samples":)" +
         std::to_string(samples) + R"(,"total_lines":)" + std::to_string(total_lines) + R"(,"total_samples":)" +
         std::to_string(total_samples) + "}";
}

void SseClient::push(const std::shared_ptr<const std::string>& event, LineKind kind) {
  {
    std::lock_guard lock(m_);
    if (closed_) return;
    const std::size_t budget = kind == LineKind::sample ? limits_.bytes / 4 * 3 : limits_.bytes;
    const std::size_t line_budget = kind == LineKind::sample ? limits_.lines / 4 * 3 : limits_.lines;
    if (bytes_ + event->size() > budget || q_.size() + 1 > line_budget) {
      ++lost_since_take_;
      ++counters_.lost;
      if (kind == LineKind::sample) {
        ++lost_samples_since_take_;
        ++counters_.lost_samples;
      }
      return;
    }
    q_.push_back(event);
    bytes_ += event->size();
  }
  cv_.notify_one();
}

std::string SseClient::take(std::chrono::milliseconds timeout) {
  std::unique_lock lock(m_);
  cv_.wait_for(lock, timeout, [&] { return closed_ || !q_.empty() || lost_since_take_ != 0; });
  if (closed_) return {};
  std::string out;
  if (lost_since_take_ != 0) {
    // Told before what follows: the browser knows its view has a gap here.
    out += sse_event(lost_line(lost_since_take_, lost_samples_since_take_, counters_.lost, counters_.lost_samples));
    lost_since_take_ = 0;
    lost_samples_since_take_ = 0;
  }
  out.reserve(out.size() + bytes_);
  for (const auto& e : q_) out += *e;
  counters_.delivered += q_.size();
  q_.clear();
  bytes_ = 0;
  return out;
}

void SseClient::close() {
  {
    std::lock_guard lock(m_);
    closed_ = true;
    q_.clear();
    bytes_ = 0;
  }
  cv_.notify_all();
}

bool SseClient::closed() const {
  std::lock_guard lock(m_);
  return closed_;
}

ClientCounters SseClient::counters() const {
  std::lock_guard lock(m_);
  return counters_;
}

std::shared_ptr<SseClient> Hub::attach() {
  std::lock_guard lock(m_);
  if (closed_ || clients_.size() >= max_) return nullptr;
  auto c = std::make_shared<SseClient>(limits_);
  for (const std::string& e : preamble_) c->push(std::make_shared<const std::string>(e), LineKind::other);
  clients_.push_back(c);
  return c;
}

void Hub::detach(const std::shared_ptr<SseClient>& c) {
  std::lock_guard lock(m_);
  clients_.erase(std::remove(clients_.begin(), clients_.end(), c), clients_.end());
}

void Hub::publish(std::string_view line, LineKind kind) {
  const auto event = std::make_shared<const std::string>(sse_event(line));
  std::lock_guard lock(m_);
  for (const auto& c : clients_) c->push(event, kind);
}

void Hub::set_preamble_and_publish(std::vector<std::string> preamble, const std::vector<std::string>& lines) {
  for (std::string& p : preamble) p = sse_event(p);
  std::lock_guard lock(m_);
  preamble_ = std::move(preamble);
  for (const std::string& l : lines) {
    const auto event = std::make_shared<const std::string>(sse_event(l));
    for (const auto& c : clients_) c->push(event, LineKind::other);
  }
}

void Hub::close_all() {
  std::vector<std::shared_ptr<SseClient>> all;
  {
    std::lock_guard lock(m_);
    closed_ = true;
    all.swap(clients_);
  }
  for (const auto& c : all) c->close();
}

std::size_t Hub::clients() const {
  std::lock_guard lock(m_);
  return clients_.size();
}

}  // namespace pkmd::web
