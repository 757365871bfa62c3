// SPDX-License-Identifier: Apache-2.0
#pragma once
// Seqlock: one writer (the RT thread) publishes a plain value that any number of readers
// (supervisor, control socket, shutdown log) copy out. The writer never waits: it bumps the
// sequence to odd, stores the value, bumps it to even. A reader copies the value between two
// reads of the sequence and retries if it was odd or changed, so a torn copy is never
// returned. The reader is lock-free, not wait-free: it retries while a write is in progress,
// which is why the writer must be the RT thread (it cannot be preempted by the reader) and
// never a thread the reader could preempt (a reader that preempts the writer would spin).
//
// The value is held as an array of relaxed atomic 64-bit words, not as a plain T, so that the
// concurrent read of a value being written is not a data race in the C++ memory model (the
// usual seqlock over a plain struct is formally undefined and trips ThreadSanitizer). The
// fences are those of Boehm, "Can seqlocks get along with programming language memory
// models?" (2012). On x86-64 the relaxed stores and loads are plain moves.
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <thread>
#include <type_traits>

#include "pkmd/rt/spsc_ring.hpp"  // kCacheLine

namespace pkmd::rt {

template <class T>
class Seqlock {
  static_assert(std::is_trivially_copyable_v<T>, "Seqlock holds trivially copyable values only");
  static_assert(std::atomic<std::uint64_t>::is_always_lock_free);

 public:
  explicit Seqlock(const T& initial = T{}) noexcept { store_words(initial); }
  Seqlock(const Seqlock&) = delete;
  Seqlock& operator=(const Seqlock&) = delete;

  // Writer thread only (one). Wait-free: kWords relaxed stores and two sequence stores.
  void write(const T& value) noexcept {
    const std::uint64_t s = seq_.load(std::memory_order_relaxed);
    seq_.store(s + 1, std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_release);  // odd sequence before any word
    store_words(value);
    seq_.store(s + 2, std::memory_order_release);  // every word before the even sequence
  }

  // Any reader thread. One attempt: false when a write overlapped (out then holds garbage).
  bool try_read(T& out) const noexcept {
    const std::uint64_t s1 = seq_.load(std::memory_order_acquire);
    if ((s1 & 1U) != 0) return false;
    load_words(out);
    std::atomic_thread_fence(std::memory_order_acquire);  // every word before the second sequence
    return seq_.load(std::memory_order_relaxed) == s1;
  }

  // Any reader thread: retry until a consistent copy (a write takes well under a microsecond).
  // After a burst of failed attempts it yields the CPU: the writer may have been preempted
  // mid-write by this very reader (never the case for an RT writer on its own CPU).
  T read() const noexcept {
    T out;
    for (unsigned attempt = 1; !try_read(out); ++attempt) {
      if (attempt % 64 == 0) {
        std::this_thread::yield();
      } else {
#if defined(__x86_64__) || defined(__i386__)
        __builtin_ia32_pause();
#endif
      }
    }
    return out;
  }

 private:
  static constexpr std::size_t kWords = (sizeof(T) + 7) / 8;

  void store_words(const T& value) noexcept {
    const auto* src = reinterpret_cast<const unsigned char*>(&value);
    for (std::size_t i = 0; i < kWords; ++i) {
      std::uint64_t w = 0;
      std::memcpy(&w, src + 8 * i, chunk(i));
      words_[i].store(w, std::memory_order_relaxed);
    }
  }
  void load_words(T& out) const noexcept {
    auto* dst = reinterpret_cast<unsigned char*>(&out);
    for (std::size_t i = 0; i < kWords; ++i) {
      const std::uint64_t w = words_[i].load(std::memory_order_relaxed);
      std::memcpy(dst + 8 * i, &w, chunk(i));
    }
  }
  static constexpr std::size_t chunk(std::size_t i) noexcept {
    return i + 1 < kWords ? 8 : sizeof(T) - 8 * (kWords - 1);
  }

  alignas(kCacheLine) std::atomic<std::uint64_t> seq_{0};  // even: stable; odd: write in progress
  alignas(kCacheLine) std::atomic<std::uint64_t> words_[kWords];
};

}  // namespace pkmd::rt
