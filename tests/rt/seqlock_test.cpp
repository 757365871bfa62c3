// SPDX-License-Identifier: Apache-2.0
#include "pkmd/rt/seqlock.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

namespace {

using pkmd::rt::Seqlock;

TEST(Seqlock, RoundTripsValuesOfOddSizes) {
  struct Odd {
    std::uint8_t a;
    std::uint16_t b;
    char tail[13];  // sizeof not a multiple of 8: the last word is partial
  };
  static_assert(sizeof(Odd) % 8 != 0);
  Seqlock<Odd> s(Odd{1, 2, "abcdefghijkl"});
  Odd o = s.read();
  EXPECT_EQ(o.a, 1);
  EXPECT_EQ(o.b, 2);
  EXPECT_STREQ(o.tail, "abcdefghijkl");
  s.write(Odd{9, 300, "xyz"});
  o = s.read();
  EXPECT_EQ(o.a, 9);
  EXPECT_EQ(o.b, 300);
  EXPECT_STREQ(o.tail, "xyz");
}

struct Block {
  std::uint64_t seq;
  std::uint64_t words[40];  // words[i] = seq + i
};

TEST(Seqlock, WriterAndTwoReadersNeverTorn) {
  constexpr std::uint64_t kWrites = 300'000;
  Block initial{};  // seq 0, in the pattern too
  for (std::uint64_t i = 0; i < 40; ++i) initial.words[i] = i;
  Seqlock<Block> s(initial);
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> torn{0};
  std::atomic<std::uint64_t> backwards{0};
  std::vector<std::thread> readers;
  for (int r = 0; r < 2; ++r) {
    readers.emplace_back([&] {
      std::uint64_t last = 0;
      while (!done.load(std::memory_order_acquire)) {
        const Block b = s.read();
        for (std::uint64_t i = 0; i < 40; ++i) {
          if (b.words[i] != b.seq + i) torn.fetch_add(1, std::memory_order_relaxed);
        }
        if (b.seq < last) backwards.fetch_add(1, std::memory_order_relaxed);
        last = b.seq;
      }
    });
  }
  Block b{};
  for (std::uint64_t k = 1; k <= kWrites; ++k) {
    b.seq = k;
    for (std::uint64_t i = 0; i < 40; ++i) b.words[i] = k + i;
    s.write(b);
  }
  done.store(true, std::memory_order_release);
  for (auto& t : readers) t.join();
  EXPECT_EQ(torn.load(), 0U);
  EXPECT_EQ(backwards.load(), 0U);
  EXPECT_EQ(s.read().seq, kWrites);
}

}  // namespace
