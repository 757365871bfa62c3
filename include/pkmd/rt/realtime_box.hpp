#pragma once
// A parameter block (gains, limits) handed from the non-RT side to the RT thread whole: the
// supervisor parses and validates a new block off the RT thread, then writeFromNonRT() swaps
// it in; the RT thread's readFromRT() returns the newest complete block, never a mixture of
// two, without locking or waiting. A block is only ever written after validation, so the RT
// side only ever sees validated blocks.
//
// Sides:
//   non-RT (any number of threads, serialised among themselves by a mutex the RT side never
//           touches): writeFromNonRT, versionFromNonRT.
//   RT     (exactly one thread): readFromRT, versionFromRT, newFromRT.
// Every write gets the next version number (1, 2, ...; the initial block is 0), so the RT
// thread can tell that a new block arrived (e.g. to start blending gains at standstill) by
// comparing versionFromRT() with the one it last applied. Versions seen by the RT side only
// grow; intermediate blocks written faster than the RT side reads are skipped (latest wins).
// Built on TripleBuffer (see there for why not a seqlock).
#include <atomic>
#include <cstdint>
#include <mutex>
#include <type_traits>

#include "pkmd/rt/triple_buffer.hpp"

namespace pkmd::rt {

template <class T>
class RealtimeBox {
  // Plain data: no pointer in a block may refer to memory that one side could free while the
  // other reads it, and the copy into the buffer can neither allocate nor throw.
  static_assert(std::is_trivially_copyable_v<T>, "RealtimeBox holds trivially copyable blocks only");
  static_assert(std::atomic<std::uint64_t>::is_always_lock_free);

 public:
  explicit RealtimeBox(const T& initial = T{}) noexcept : buffer_(Versioned{initial, 0}) {}

  // Non-RT. Publish a validated block; returns its version. Never blocks the RT side (the
  // mutex only orders concurrent non-RT writers).
  std::uint64_t writeFromNonRT(const T& block) {
    std::lock_guard<std::mutex> lock(writer_mutex_);
    const std::uint64_t v = written_.load(std::memory_order_relaxed) + 1;
    Versioned& b = buffer_.back();
    b.value = block;
    b.version = v;
    buffer_.publish();
    written_.store(v, std::memory_order_release);
    return v;
  }
  // Non-RT (any thread): version of the last block written.
  std::uint64_t versionFromNonRT() const noexcept { return written_.load(std::memory_order_acquire); }

  // RT. The newest block; the reference stays valid and unchanged until the next readFromRT().
  const T& readFromRT() noexcept {
    current_ = &buffer_.read();
    return current_->value;
  }
  // RT. Version of the block the last readFromRT() returned (0 before the first write).
  std::uint64_t versionFromRT() const noexcept { return current_ != nullptr ? current_->version : 0; }
  // RT. Would readFromRT() now return a block newer than the last one it returned?
  bool newFromRT() const noexcept { return buffer_.fresh(); }

 private:
  struct Versioned {
    T value;
    std::uint64_t version;  // [writes]
  };
  TripleBuffer<Versioned> buffer_;
  const Versioned* current_ = nullptr;     // RT side's last read
  std::mutex writer_mutex_;                // non-RT writers only
  std::atomic<std::uint64_t> written_{0};  // last version written [writes]
};

}  // namespace pkmd::rt
