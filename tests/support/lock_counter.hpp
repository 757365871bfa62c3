// SPDX-License-Identifier: Apache-2.0
#pragma once
#include <cstdint>

namespace pkmd::test {

// pthread mutex lock/trylock calls made by this thread since it started.
std::uint64_t thread_locks() noexcept;
// False where the counter cannot work (AddressSanitizer builds): thread_locks() stays 0.
bool counts_locks() noexcept;

class LockScope {
 public:
  LockScope() noexcept : start_(thread_locks()) {}
  std::uint64_t count() const noexcept { return thread_locks() - start_; }

 private:
  std::uint64_t start_;
};

}  // namespace pkmd::test
