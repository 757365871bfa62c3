// SPDX-License-Identifier: Apache-2.0
#pragma once
// Bounded single-producer single-consumer ring of plain values: the RT thread's exchange with
// the rest of the process (telemetry and events out of it, commands into it), and the loopback
// CAN bus's queue per (sender, receiver) pair (drivers/loopback.cpp; header-only, std only, so
// the drivers floor uses it without linking the rt library). Exactly one
// thread calls try_push (the producer) and exactly one calls try_pop (the consumer); either may
// be the RT thread. Both are wait-free (a bounded number of steps, never a retry loop), never
// allocate, never lock, never throw: the storage is allocated once, at construction.
//
// Algorithm: Lamport's ring with free-running indices. The producer publishes a slot by a
// release store of head_ after writing it, the consumer frees a slot by a release store of
// tail_ after reading it; each side acquires the other's index. Each side also caches the
// other's index, so the shared cache line is only read when the cached view says full/empty.
// head_ and tail_ live on separate cache lines so the two cores do not false-share.
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <type_traits>

namespace pkmd::rt {

// One destructive-interference unit. Fixed at 64 (x86-64, most ARM64) rather than
// std::hardware_destructive_interference_size, whose value GCC warns may change between flags.
inline constexpr std::size_t kCacheLine = 64;

template <class T>
class SpscRing {
  // Copied in and out with plain assignment on the RT path: no constructor may allocate or
  // throw there, and a slot can be overwritten without destroying anything.
  static_assert(std::is_trivially_copyable_v<T>, "SpscRing holds trivially copyable values only");
  static_assert(std::atomic<std::size_t>::is_always_lock_free);
  static_assert(std::atomic<std::uint64_t>::is_always_lock_free);

 public:
  // capacity: a power of two >= 2 (index wrap is a mask); allocated and zeroed here, off the
  // RT thread. Throws std::invalid_argument otherwise.
  explicit SpscRing(std::size_t capacity) : mask_(checked(capacity) - 1), slots_(std::make_unique<T[]>(capacity)) {}

  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  std::size_t capacity() const noexcept { return mask_ + 1; }

  // Producer thread. False when full: the value is dropped and counted in overflows().
  bool try_push(const T& value) noexcept {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_cache_ > mask_) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (head - tail_cache_ > mask_) {
        // Single writer: load + store, no read-modify-write needed.
        overflows_.store(overflows_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
        return false;
      }
    }
    slots_[head & mask_] = value;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  // Consumer thread. False when empty (`out` untouched).
  bool try_pop(T& out) noexcept {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_cache_) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail == head_cache_) return false;
    }
    out = slots_[tail & mask_];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  // Consumer thread. The oldest value without taking it, or nullptr when empty; valid until
  // pop_front() (the producer never writes a slot the consumer has not freed). The loopback
  // bus peeks at the head of every sender's ring to merge them in send order.
  const T* front() noexcept {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_cache_) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail == head_cache_) return nullptr;
    }
    return &slots_[tail & mask_];
  }

  // Consumer thread. Frees the value front() returned; only after a non-null front().
  void pop_front() noexcept { tail_.store(tail_.load(std::memory_order_relaxed) + 1, std::memory_order_release); }

  // Any thread. Pushes refused because the ring was full, since construction [items].
  std::uint64_t overflows() const noexcept { return overflows_.load(std::memory_order_relaxed); }

 private:
  static std::size_t checked(std::size_t c) {
    if (c < 2 || (c & (c - 1)) != 0) throw std::invalid_argument("SpscRing capacity must be a power of two >= 2");
    return c;
  }

  const std::size_t mask_;
  const std::unique_ptr<T[]> slots_;
  // Producer's line: its index, its view of the consumer's, its overflow count.
  alignas(kCacheLine) std::atomic<std::size_t> head_{0};  // next slot to write [free-running index]
  std::size_t tail_cache_ = 0;                            // producer's last view of tail_
  std::atomic<std::uint64_t> overflows_{0};               // refused pushes [items]
  // Consumer's line.
  alignas(kCacheLine) std::atomic<std::size_t> tail_{0};  // next slot to read [free-running index]
  std::size_t head_cache_ = 0;                            // consumer's last view of head_
  // (alignas rounds sizeof up to a whole line, so nothing after the ring shares this one.)
};

}  // namespace pkmd::rt
