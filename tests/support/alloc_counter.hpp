// SPDX-License-Identifier: Apache-2.0
#pragma once
// Counts heap allocations made by the calling thread, by replacing the global operator new
// and (outside sanitizer builds) malloc/calloc/realloc in any test binary that links
// pkmd::test_support. This is how the tests prove "no allocation on the RT path".
#include <cstdint>

namespace pkmd::test {

// Allocations made by this thread since the program started.
std::uint64_t thread_allocations() noexcept;

// Counts the allocations of the current thread while it lives.
class AllocationScope {
 public:
  AllocationScope() noexcept : start_(thread_allocations()) {}
  std::uint64_t count() const noexcept { return thread_allocations() - start_; }

 private:
  std::uint64_t start_;
};

// True when malloc itself is counted (not only operator new): false under ASan, which
// owns malloc.
bool counts_malloc() noexcept;

}  // namespace pkmd::test
