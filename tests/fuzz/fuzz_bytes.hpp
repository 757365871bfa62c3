// SPDX-License-Identifier: Apache-2.0
#pragma once
// A cursor over the fuzzer's input: reads past the end give zeros, so every byte string is a
// valid (if short) program. Plain C++ (no FuzzedDataProvider) so that the targets also build
// with GCC as corpus-replay tests.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

namespace pkmd::fuzz {

class Bytes {
 public:
  Bytes(const std::uint8_t* data, std::size_t size) noexcept : p_(data), n_(size) {}
  bool empty() const noexcept { return n_ == 0; }
  std::size_t remaining() const noexcept { return n_; }
  std::uint8_t u8() noexcept {
    if (n_ == 0) return 0;
    --n_;
    return *p_++;
  }
  std::uint16_t u16() noexcept {
    const std::uint16_t lo = u8();
    return static_cast<std::uint16_t>(lo | (u8() << 8U));
  }

 private:
  const std::uint8_t* p_;
  std::size_t n_;
};

// An invariant of the code under test was violated: report and abort (libFuzzer and the
// replay driver both treat the abort as a crash and keep the input).
[[noreturn]] inline void fail(const char* what, const char* file, int line) noexcept {
  std::fprintf(stderr, "fuzz invariant violated at %s:%d: %s\n", file, line, what);
  std::abort();
}

}  // namespace pkmd::fuzz

#define PKMD_FUZZ_CHECK(cond)                                   \
  do {                                                          \
    if (!(cond)) ::pkmd::fuzz::fail(#cond, __FILE__, __LINE__); \
  } while (0)
