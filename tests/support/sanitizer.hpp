// SPDX-License-Identifier: Apache-2.0
#pragma once
// Whether this test binary runs under AddressSanitizer: a few mechanisms cannot be tested
// there (ASan owns malloc, runs functions on fake stacks, intercepts pthread), and their tests
// say so with GTEST_SKIP instead of failing or proving nothing.
#if defined(__SANITIZE_ADDRESS__)
#define PKMD_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define PKMD_TEST_ASAN 1
#endif
#endif
#ifndef PKMD_TEST_ASAN
#define PKMD_TEST_ASAN 0
#endif

namespace pkmd::test {
inline constexpr bool kAddressSanitizer = PKMD_TEST_ASAN != 0;
}  // namespace pkmd::test
