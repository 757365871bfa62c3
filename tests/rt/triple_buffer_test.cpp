#include "pkmd/rt/triple_buffer.hpp"

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <thread>

namespace {

using pkmd::rt::TripleBuffer;

TEST(TripleBuffer, ReadsInitialThenLatest) {
  TripleBuffer<int> b(7);
  EXPECT_FALSE(b.fresh());
  EXPECT_EQ(b.read(), 7);
  b.write(1);
  b.write(2);
  b.write(3);  // intermediate values are skipped: latest wins
  EXPECT_TRUE(b.fresh());
  EXPECT_EQ(b.read(), 3);
  EXPECT_FALSE(b.fresh());
  EXPECT_EQ(b.read(), 3);  // nothing new: the same value again
}

TEST(TripleBuffer, ReferenceStableUntilNextRead) {
  TripleBuffer<int> b(0);
  b.write(10);
  const int& r = b.read();
  b.write(11);
  b.write(12);  // writer cycles through the two slots the reader does not hold
  EXPECT_EQ(r, 10);
  EXPECT_EQ(b.read(), 12);
}

TEST(TripleBuffer, BackCanBeFilledInPlace) {
  TripleBuffer<std::array<int, 4>> b;
  auto& slot = b.back();
  slot = {1, 2, 3, 4};
  b.publish();
  EXPECT_EQ(b.read()[3], 4);
}

struct Block {
  std::uint64_t seq;
  std::uint64_t words[31];  // all = seq * 3 + index: a torn block mixes two seqs
};

TEST(TripleBuffer, TwoThreadStressNeverTornNeverOlder) {
  constexpr std::uint64_t kWrites = 200'000;
  Block initial{};  // seq 0, in the pattern too
  for (std::uint64_t i = 0; i < 31; ++i) initial.words[i] = i;
  TripleBuffer<Block> b(initial);
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t s = 1; s <= kWrites; ++s) {
      Block& blk = b.back();
      blk.seq = s;
      for (std::uint64_t i = 0; i < 31; ++i) blk.words[i] = s * 3 + i;
      b.publish();
    }
    done.store(true, std::memory_order_release);
  });
  std::uint64_t last = 0;
  std::uint64_t torn = 0;
  std::uint64_t backwards = 0;
  std::uint64_t distinct = 0;
  for (;;) {
    const bool finished = done.load(std::memory_order_acquire);
    const Block& blk = b.read();
    for (std::uint64_t i = 0; i < 31; ++i) {
      if (blk.words[i] != blk.seq * 3 + i) ++torn;
    }
    if (blk.seq < last) ++backwards;
    if (blk.seq != last) ++distinct;
    last = blk.seq;
    if (finished && last == kWrites) break;
  }
  writer.join();
  EXPECT_EQ(torn, 0U);
  EXPECT_EQ(backwards, 0U);
  EXPECT_GT(distinct, 0U);
}

}  // namespace
