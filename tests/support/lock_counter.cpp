// SPDX-License-Identifier: Apache-2.0
// Counts pthread mutex acquisitions per thread by interposing pthread_mutex_lock/trylock
// (std::mutex and most library locks go through them), so a test can prove that a thread
// took no lock. Linked into a test binary via pkmd::test_support's lock counter object.
#include <pthread.h>

#include <cstdint>

#include "lock_counter.hpp"
#include "sanitizer.hpp"

namespace {
thread_local std::uint64_t t_locks = 0;
}

namespace pkmd::test {
std::uint64_t thread_locks() noexcept { return t_locks; }
bool counts_locks() noexcept { return !kAddressSanitizer; }
}  // namespace pkmd::test

// Not under AddressSanitizer: with its pthread interceptors the wrappers below end in a null
// call (clang 14); counts_locks() says the counter is off there.
#if !PKMD_TEST_ASAN

// glibc's own entry points, exported only as versioned compatibility symbols: bound by
// .symver so that the wrappers need no dlsym (which itself locks and allocates).
extern "C" int pkmd_real_mutex_lock(pthread_mutex_t*);
extern "C" int pkmd_real_mutex_trylock(pthread_mutex_t*);
__asm__(".symver pkmd_real_mutex_lock, __pthread_mutex_lock@GLIBC_2.2.5");
__asm__(".symver pkmd_real_mutex_trylock, __pthread_mutex_trylock@GLIBC_2.2.5");

extern "C" int pthread_mutex_lock(pthread_mutex_t* m) {
  ++t_locks;
  return pkmd_real_mutex_lock(m);
}
extern "C" int pthread_mutex_trylock(pthread_mutex_t* m) {
  ++t_locks;
  return pkmd_real_mutex_trylock(m);
}
#endif
