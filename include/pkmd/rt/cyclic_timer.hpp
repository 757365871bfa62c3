// SPDX-License-Identifier: Apache-2.0
#pragma once
// Absolute-time periodic wake-up for the RT loop, and the clocks it runs on.
//
// The grid: slot k is due at t_k = t_0 + k * period, computed by multiplication, never by
// accumulating sleeps, so the phase never drifts however late a wake-up is.
//
// Overrun policy (what wait() does when the loop comes back late). Let t_n be the next slot
// and `now` the time wait() is entered:
//   - now <= t_n               : on time. Sleep until t_n (no sleep when exactly due).
//   - t_n <  now <= t_n + period: late by at most one period (an overrun). Do not sleep; run
//                                slot n at once, its latency (now - t_n) says how late. No slot
//                                is lost: being late within one period is better than dropping
//                                a SYNC, and the following slot is still ahead.
//   - now >  t_n + period       : late by more than one period (an overrun with missed cycles).
//                                Running every missed slot back to back would be a catch-up
//                                burst of stale cycles, so skip: the next slot becomes the first
//                                one strictly in the future, t_m with m = n + floor((now-t_n)/period) + 1,
//                                and the m - n slots n..m-1 that never ran are counted as missed.
//                                The grid, and so the SYNC phase, stays where it was.
// A wake-up that the kernel delivers late is not an overrun by itself; it shows in the latency,
// and it becomes one if the cycle then ends after the next slot.
//
// Clocks: anything with `now_ns()` and `sleep_until_ns(t)` (the CycleClock concept); the loop
// is a template on its clock. MonotonicClock is the real one; the tests' clocks
// (tests/support/test_clocks.hpp) make them deterministic on a kernel whose wake-up latency
// reaches milliseconds.
#include <concepts>
#include <cstdint>

namespace pkmd::rt {

template <class C>
concept CycleClock = requires(C& c, const C& cc, std::int64_t t) {
  { cc.now_ns() }
  noexcept->std::same_as<std::int64_t>;
  { c.sleep_until_ns(t) }
  noexcept->std::same_as<int>;
};

// CLOCK_MONOTONIC with clock_nanosleep(TIMER_ABSTIME): immune to wall-clock steps, and an
// absolute deadline survives an interrupting signal unchanged.
class MonotonicClock final {
 public:
  // Current time [ns] on CLOCK_MONOTONIC.
  std::int64_t now_ns() const noexcept;
  // Return once now_ns() >= t [ns]. 0, or an error number (never EINTR: that is retried).
  int sleep_until_ns(std::int64_t t) noexcept;
};

// One wake-up of the loop.
struct CycleTick {
  std::int64_t index = 0;         // k: slot number on the grid, skipped slots included [1]
  std::int64_t scheduled_ns = 0;  // t_k = t_0 + k * period [ns, clock time]
  std::int64_t woke_ns = 0;       // when wait() returned [ns, clock time]
  std::int64_t latency_ns = 0;    // woke - scheduled, clamped at 0 [ns]
  std::uint64_t missed = 0;       // slots skipped just before this one by the overrun policy [cycles]
  bool overrun = false;           // wait() was entered after its slot's time (the last cycle ran long)
  int sleep_error = 0;            // 0, or the error the clock's sleep returned (the tick still counts)
};

// The RT thread owns the timer: start() once, then wait() at the top of every cycle. Nothing
// here allocates, locks or throws; with MonotonicClock the only syscalls are clock_gettime
// (vDSO) and clock_nanosleep.
template <class Clock>
requires CycleClock<Clock>
class CyclicTimer {
 public:
  // period [ns] > 0.
  CyclicTimer(Clock& clock, std::int64_t period_ns) noexcept : clock_(clock), period_(period_ns) {}

  // Slot 0 at `first_slot_ns` [ns, clock time]; the next wait() targets it.
  void start(std::int64_t first_slot_ns) noexcept {
    t0_ = first_slot_ns;
    next_ = 0;
    cycles_ = overruns_ = missed_ = 0;
  }
  // Slot 0 one period from now.
  void start() noexcept { start(clock_.now_ns() + period_); }

  // Sleep until the next slot (see the overrun policy above) and describe the wake-up.
  CycleTick wait() noexcept {
    CycleTick tick;
    std::int64_t target = slot_time(next_);
    const std::int64_t entered = clock_.now_ns();
    if (entered > target) {
      tick.overrun = true;
      ++overruns_;
      const std::int64_t late = entered - target;
      if (late > period_) {
        const std::int64_t skip = late / period_ + 1;  // first slot strictly after `entered`
        next_ += skip;
        tick.missed = static_cast<std::uint64_t>(skip);
        missed_ += tick.missed;
        target = slot_time(next_);
      }
    }
    std::int64_t woke = entered;
    if (woke < target) {
      tick.sleep_error = clock_.sleep_until_ns(target);
      woke = clock_.now_ns();
    }
    tick.index = next_;
    tick.scheduled_ns = target;
    tick.woke_ns = woke;
    tick.latency_ns = woke > target ? woke - target : 0;
    ++next_;
    ++cycles_;
    return tick;
  }

  std::int64_t period_ns() const noexcept { return period_; }
  // Time of slot k [ns].
  std::int64_t slot_time(std::int64_t k) const noexcept { return t0_ + k * period_; }
  // The slot the next wait() aims at (before any skipping) [index].
  std::int64_t next_index() const noexcept { return next_; }
  // Since start(), on the RT thread: wake-ups returned, overruns, slots skipped.
  std::uint64_t cycles() const noexcept { return cycles_; }
  std::uint64_t overruns() const noexcept { return overruns_; }
  std::uint64_t missed_cycles() const noexcept { return missed_; }

 private:
  Clock& clock_;
  std::int64_t period_;
  std::int64_t t0_ = 0;
  std::int64_t next_ = 0;
  std::uint64_t cycles_ = 0;
  std::uint64_t overruns_ = 0;
  std::uint64_t missed_ = 0;
};

}  // namespace pkmd::rt
