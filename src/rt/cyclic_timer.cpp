// SPDX-License-Identifier: Apache-2.0
#include "pkmd/rt/cyclic_timer.hpp"

#include <time.h>

#include <cerrno>

namespace pkmd::rt {
namespace {
constexpr std::int64_t kNsPerS = 1'000'000'000;
}  // namespace

std::int64_t MonotonicClock::now_ns() const noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);  // cannot fail for CLOCK_MONOTONIC with a valid pointer
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerS + ts.tv_nsec;
}

int MonotonicClock::sleep_until_ns(std::int64_t t) noexcept {
  // CLOCK_MONOTONIC never reads below 0 and the kernel rejects a negative tv_sec (EINVAL):
  // a time before 0 is simply already past.
  if (t < 0) t = 0;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t / kNsPerS);
  ts.tv_nsec = static_cast<long>(t % kNsPerS);
  // clock_nanosleep returns the error (it does not set errno). With TIMER_ABSTIME a signal
  // handler's EINTR is simply retried with the same deadline: no remaining-time arithmetic.
  int e = 0;
  do {
    e = ::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
  } while (e == EINTR);
  return e;
}

}  // namespace pkmd::rt
