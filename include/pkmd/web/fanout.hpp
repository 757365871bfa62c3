// SPDX-License-Identifier: Apache-2.0
#pragma once
// Fan-out of pkmd's stream lines to the browsers' event streams.
//
// One publisher (the upstream reader) and up to max_clients readers (one HTTP thread per
// browser). Every browser has its own bounded queue: publish() appends to each queue under
// that queue's own lock and returns at once, whatever any browser does; a queue that is full
// drops the line for that browser only and counts it. The browser is told before the next line
// that does reach it (lost_line(): {"stream":"lost","by":"pkm-web",...}). A browser that does
// not read therefore never slows another one nor the upstream reader.
//
// Lines are formatted once as SSE events (sse_event) and shared between the queues.
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

namespace pkmd::web {

// Kinds of line, for the queue's priorities: a sample is dropped first (at 3/4 of the queue's
// byte budget), anything else (events, timing, pkm-web's own notices) only when it is full.
enum class LineKind { sample, other };

// `line` (one JSON object) as one SSE event: "data: <line>\n\n". CR and LF inside the line
// (never in pkmd's JSON; a broken line must not split into two events) become spaces.
std::string sse_event(std::string_view line);
// A comment that keeps the connection alive and finds a browser that went away.
inline constexpr std::string_view kSseKeepAlive = ": keep-alive\n\n";
// Sent first: the browser reconnects 2 s after losing the stream.
inline constexpr std::string_view kSseRetry = "retry: 2000\n\n";

struct QueueLimits {
  std::size_t bytes = 512 * 1024;  // queued event bytes per browser [bytes]
  std::size_t lines = 8192;        // queued events per browser
};

struct ClientCounters {
  std::uint64_t delivered = 0;     // events taken by the HTTP thread
  std::uint64_t lost = 0;          // events dropped because the queue was full
  std::uint64_t lost_samples = 0;  // of those, samples
};

class SseClient {
 public:
  explicit SseClient(QueueLimits limits) : limits_(limits) {}

  // Publisher side: queue `event` (shared), or drop and count it. Never waits for the reader.
  void push(const std::shared_ptr<const std::string>& event, LineKind kind);

  // Reader side: waits up to `timeout` for events, then returns every queued one concatenated
  // (after a lost-line notice when events were dropped since the last take). Empty: nothing
  // came (send a keep-alive) or the client was closed (check closed()).
  std::string take(std::chrono::milliseconds timeout);

  // Ends the stream: a waiting take() returns at once, later pushes are ignored.
  void close();
  bool closed() const;
  ClientCounters counters() const;

 private:
  QueueLimits limits_;
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::deque<std::shared_ptr<const std::string>> q_;
  std::size_t bytes_ = 0;
  std::uint64_t lost_since_take_ = 0, lost_samples_since_take_ = 0;
  ClientCounters counters_;
  bool closed_ = false;
};

// The notice a browser gets after losing lines: {"stream":"lost","by":"pkm-web","lines":N,
// "samples":S,"total_lines":T,"total_samples":U}.
std::string lost_line(std::uint64_t lines, std::uint64_t samples, std::uint64_t total_lines,
                      std::uint64_t total_samples);

class Hub {
 public:
  Hub(std::size_t max_clients, QueueLimits limits) : max_(max_clients), limits_(limits) {}

  // A new browser: its queue already holds the preamble (the hello line, and the upstream
  // notice when pkmd is away). nullptr when max_clients are attached or the hub is closed.
  std::shared_ptr<SseClient> attach();
  void detach(const std::shared_ptr<SseClient>& c);

  // One JSON line to every browser.
  void publish(std::string_view line, LineKind kind);
  // Replaces the preamble new browsers get, and publishes `lines` to the attached ones, in one
  // step (no browser misses or doubles a line between the two).
  void set_preamble_and_publish(std::vector<std::string> preamble, const std::vector<std::string>& lines);

  // Closes every stream (shutdown); attach() refuses from now on.
  void close_all();
  std::size_t clients() const;

 private:
  const std::size_t max_;
  const QueueLimits limits_;
  mutable std::mutex m_;
  std::vector<std::shared_ptr<SseClient>> clients_;
  std::vector<std::string> preamble_;  // SSE events, formatted
  bool closed_ = false;
};

}  // namespace pkmd::web
