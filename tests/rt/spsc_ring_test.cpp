// SPDX-License-Identifier: Apache-2.0
#include "pkmd/rt/spsc_ring.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <stdexcept>
#include <thread>

namespace {

using pkmd::rt::SpscRing;

TEST(SpscRing, RejectsCapacityThatIsNotAPowerOfTwo) {
  EXPECT_THROW(SpscRing<int>(0), std::invalid_argument);
  EXPECT_THROW(SpscRing<int>(1), std::invalid_argument);
  EXPECT_THROW(SpscRing<int>(6), std::invalid_argument);
  EXPECT_EQ(SpscRing<int>(8).capacity(), 8U);
}

TEST(SpscRing, FifoOrderFullAndEmpty) {
  SpscRing<int> r(4);
  int out = -1;
  EXPECT_FALSE(r.try_pop(out));
  EXPECT_EQ(out, -1);  // untouched when empty
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(r.try_push(i));
  EXPECT_FALSE(r.try_push(99));  // full: all four slots usable, the fifth refused
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(r.try_pop(out));
    EXPECT_EQ(out, i);
  }
  EXPECT_FALSE(r.try_pop(out));
}

TEST(SpscRing, WrapsAroundManyTimes) {
  SpscRing<std::uint32_t> r(8);
  std::uint32_t next_in = 0;
  std::uint32_t next_out = 0;
  // Uneven batches so every slot offset meets every fill level.
  for (int round = 0; round < 1000; ++round) {
    const int batch = 1 + round % 7;
    for (int i = 0; i < batch; ++i) ASSERT_TRUE(r.try_push(next_in++));
    for (int i = 0; i < batch; ++i) {
      std::uint32_t v = 0;
      ASSERT_TRUE(r.try_pop(v));
      ASSERT_EQ(v, next_out++);
    }
  }
  EXPECT_EQ(r.overflows(), 0U);
}

// The consumer's peek (the loopback bus merges its senders' rings by the head's sequence
// number): front() shows the oldest value and leaves it, pop_front() frees exactly that one,
// and the freed slot is the producer's again. peek(): the head's value, -1 when empty.
int peek(SpscRing<int>& r) {
  const int* f = r.front();
  return f != nullptr ? *f : -1;
}

TEST(SpscRing, FrontPeeksWithoutTakingAndPopFrontFreesTheSlot) {
  SpscRing<int> r(2);
  EXPECT_EQ(peek(r), -1);
  ASSERT_TRUE(r.try_push(10));
  ASSERT_TRUE(r.try_push(11));
  EXPECT_FALSE(r.try_push(12));                        // full
  for (int i = 0; i < 3; ++i) EXPECT_EQ(peek(r), 10);  // peeking takes nothing
  r.pop_front();
  EXPECT_EQ(peek(r), 11);
  EXPECT_TRUE(r.try_push(12));  // the freed slot
  r.pop_front();
  EXPECT_EQ(peek(r), 12);
  int v = 0;
  ASSERT_TRUE(r.try_pop(v));
  EXPECT_EQ(v, 12);
  EXPECT_EQ(peek(r), -1);
}

TEST(SpscRing, CountsOverflowsAndKeepsTheOldest) {
  SpscRing<int> r(2);
  EXPECT_TRUE(r.try_push(1));
  EXPECT_TRUE(r.try_push(2));
  EXPECT_FALSE(r.try_push(3));
  EXPECT_FALSE(r.try_push(4));
  EXPECT_EQ(r.overflows(), 2U);
  int v = 0;
  ASSERT_TRUE(r.try_pop(v));
  EXPECT_EQ(v, 1);
  EXPECT_TRUE(r.try_push(5));
  ASSERT_TRUE(r.try_pop(v));
  EXPECT_EQ(v, 2);
  ASSERT_TRUE(r.try_pop(v));
  EXPECT_EQ(v, 5);
  EXPECT_EQ(r.overflows(), 2U);
}

// A value bigger than a word, so a torn copy would show as a mismatch between its fields.
struct Item {
  std::uint64_t seq;
  std::uint64_t check;  // derived from seq
  std::uint32_t pad[6];
};
constexpr std::uint64_t mix(std::uint64_t x) { return x * 0x9E3779B97F4A7C15ULL ^ (x >> 7); }

TEST(SpscRing, TwoThreadStressMillionItems) {
  constexpr std::uint64_t kItems = 1'000'000;
  SpscRing<Item> r(1024);
  std::thread producer([&] {
    for (std::uint64_t i = 1; i <= kItems; ++i) {
      Item it{i, mix(i), {}};
      for (auto& p : it.pad) p = static_cast<std::uint32_t>(i);
      while (!r.try_push(it)) std::this_thread::yield();
    }
  });
  std::uint64_t expected = 1;
  std::uint64_t sum = 0;
  std::uint64_t bad = 0;
  while (expected <= kItems) {
    // Every other item through the peek (front() then pop_front(), the loopback bus's way):
    // the slot must be whole while the producer refills the others.
    Item it{};
    if (expected % 2 == 0) {
      const Item* head = r.front();
      if (head == nullptr) {
        std::this_thread::yield();
        continue;
      }
      it = *head;
      r.pop_front();
    } else if (!r.try_pop(it)) {
      std::this_thread::yield();
      continue;
    }
    if (it.seq != expected || it.check != mix(it.seq)) ++bad;
    for (auto p : it.pad) {
      if (p != static_cast<std::uint32_t>(it.seq)) ++bad;
    }
    sum += it.seq;
    ++expected;
  }
  producer.join();
  EXPECT_EQ(bad, 0U);
  EXPECT_EQ(sum, kItems * (kItems + 1) / 2);
  Item rest{};
  EXPECT_FALSE(r.try_pop(rest));
}

}  // namespace
