// SPDX-License-Identifier: Apache-2.0
#pragma once
// Clocks for the tests of the cyclic timer and of loops built on it (CycleClock, see
// pkmd/rt/cyclic_timer.hpp): time moves only when the test says, so a test is deterministic
// on a kernel whose wake-up latency reaches milliseconds.
#include <atomic>
#include <cstdint>
#include <limits>

namespace pkmd::test {

// Single-threaded test clock: time moves only when told. sleep_until_ns jumps to the target
// (or stays, if already past it) plus a configurable wake-up latency; advance_ns models the
// loop's compute time. Not thread-safe.
class ManualClock final {
 public:
  explicit ManualClock(std::int64_t start_ns = 0) noexcept : now_(start_ns) {}

  std::int64_t now_ns() const noexcept { return now_; }
  int sleep_until_ns(std::int64_t t) noexcept {
    ++sleeps_;
    now_ = (t > now_ ? t : now_) + wake_latency_;
    return 0;
  }

  void advance_ns(std::int64_t d) noexcept { now_ += d; }
  void set_ns(std::int64_t t) noexcept { now_ = t; }
  // Added to every later sleep's wake-up time [ns] (>= 0).
  void set_wake_latency_ns(std::int64_t l) noexcept { wake_latency_ = l; }
  // Sleeps made (wait() skips the sleep when its slot is already due) [1].
  std::uint64_t sleeps() const noexcept { return sleeps_; }

 private:
  std::int64_t now_;
  std::int64_t wake_latency_ = 0;
  std::uint64_t sleeps_ = 0;
};

// Two-thread test clock, for running a real loop thread in lockstep with a driver thread of the
// test: the loop thread's sleep_until_ns blocks until a driver thread advances time
// to the target. The driver can wait until the loop sleeps, so each cycle is a handshake and
// the sequence of times is exact. Atomics and futex waits only (C++20 atomic wait): no lock,
// no allocation on the sleeping side.
class LockstepClock final {
 public:
  explicit LockstepClock(std::int64_t start_ns = 0) noexcept : now_(start_ns) {}

  // Any thread.
  std::int64_t now_ns() const noexcept { return now_.load(std::memory_order_acquire); }

  // The loop thread.
  int sleep_until_ns(std::int64_t t) noexcept {
    sleeping_until_.store(t, std::memory_order_release);
    bump();
    for (;;) {
      const std::uint32_t g = generation_.load(std::memory_order_acquire);
      if (now_.load(std::memory_order_acquire) >= t) break;
      generation_.wait(g, std::memory_order_acquire);
    }
    sleeping_until_.store(kAwake, std::memory_order_release);
    bump();
    return 0;
  }

  // The driver: block until the loop thread sleeps for a time in the future; returns that time [ns].
  std::int64_t wait_for_sleeper_ns() const noexcept {
    for (;;) {
      const std::uint32_t g = generation_.load(std::memory_order_acquire);
      const std::int64_t s = sleeping_until_.load(std::memory_order_acquire);
      if (s != kAwake && s > now_.load(std::memory_order_acquire)) return s;
      generation_.wait(g, std::memory_order_acquire);
    }
  }
  // The driver: set the time [ns] (never backwards) and wake the loop thread if it is due.
  void advance_to_ns(std::int64_t t) noexcept {
    if (t > now_.load(std::memory_order_relaxed)) now_.store(t, std::memory_order_release);
    bump();
  }
  // The driver: wait for the loop to sleep, then wake it `latency_ns` after its slot; returns
  // the slot it was waiting for [ns].
  std::int64_t step(std::int64_t latency_ns = 0) noexcept {
    const std::int64_t t = wait_for_sleeper_ns();
    advance_to_ns(t + latency_ns);
    return t;
  }

 private:
  static constexpr std::int64_t kAwake = std::numeric_limits<std::int64_t>::min();
  // Every state change bumps the generation after it is made, so a waiter that read the old
  // generation before checking its condition cannot miss the change.
  void bump() noexcept {
    generation_.fetch_add(1, std::memory_order_acq_rel);
    generation_.notify_all();
  }
  std::atomic<std::int64_t> now_;
  std::atomic<std::int64_t> sleeping_until_{kAwake};
  mutable std::atomic<std::uint32_t> generation_{0};
};

}  // namespace pkmd::test
