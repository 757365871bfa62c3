#include "pkmd/rt/realtime_box.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

namespace {

using pkmd::rt::RealtimeBox;

struct Gains {
  double kp = 1.0;  // [1/s^2]
  double kd = 2.0;  // [1/s]
};

TEST(RealtimeBox, InitialBlockHasVersionZero) {
  RealtimeBox<Gains> box(Gains{3.0, 4.0});
  EXPECT_EQ(box.versionFromNonRT(), 0U);
  EXPECT_FALSE(box.newFromRT());
  const Gains& g = box.readFromRT();
  EXPECT_EQ(g.kp, 3.0);
  EXPECT_EQ(box.versionFromRT(), 0U);
}

TEST(RealtimeBox, VersionsCountWritesAndTheRtSideSeesTheLatest) {
  RealtimeBox<Gains> box;
  EXPECT_EQ(box.writeFromNonRT(Gains{10.0, 1.0}), 1U);
  EXPECT_EQ(box.writeFromNonRT(Gains{20.0, 2.0}), 2U);
  EXPECT_EQ(box.versionFromNonRT(), 2U);
  EXPECT_TRUE(box.newFromRT());
  EXPECT_EQ(box.readFromRT().kp, 20.0);
  EXPECT_EQ(box.versionFromRT(), 2U);
  EXPECT_FALSE(box.newFromRT());
  EXPECT_EQ(box.readFromRT().kp, 20.0);  // nothing new: same block, same version
  EXPECT_EQ(box.versionFromRT(), 2U);
}

// A block whose fields all derive from one number: any mix of two blocks is detectable.
struct Pattern {
  std::uint64_t id;
  std::uint64_t fill[62];  // fill[i] = id ^ (i * 0x0101010101010101)
};
constexpr std::uint64_t pattern(std::uint64_t id, std::uint64_t i) { return id ^ (i * 0x0101010101010101ULL); }

TEST(RealtimeBox, TwoThreadStressReaderNeverSeesATornBlock) {
  constexpr std::uint64_t kWrites = 100'000;
  Pattern initial{};  // id 0, in the pattern too
  for (std::uint64_t i = 0; i < 62; ++i) initial.fill[i] = pattern(0, i);
  RealtimeBox<Pattern> box(initial);
  std::atomic<bool> done{false};
  std::thread writer([&] {
    Pattern p{};
    for (std::uint64_t id = 1; id <= kWrites; ++id) {
      p.id = id;
      for (std::uint64_t i = 0; i < 62; ++i) p.fill[i] = pattern(id, i);
      const std::uint64_t v = box.writeFromNonRT(p);
      if (v != id) std::abort();  // single writer: versions are the write count
    }
    done.store(true, std::memory_order_release);
  });
  // This thread plays the RT side.
  std::uint64_t last_version = 0;
  std::uint64_t torn = 0;
  std::uint64_t backwards = 0;
  std::uint64_t mismatched = 0;
  std::uint64_t seen = 0;
  for (;;) {
    const bool finished = done.load(std::memory_order_acquire);
    const Pattern& p = box.readFromRT();
    const std::uint64_t v = box.versionFromRT();
    for (std::uint64_t i = 0; i < 62; ++i) {
      if (p.fill[i] != pattern(p.id, i)) ++torn;
    }
    if (p.id != v) ++mismatched;  // the version travels with its block
    if (v < last_version) ++backwards;
    if (v != last_version) ++seen;
    last_version = v;
    if (finished && v == kWrites) break;
  }
  writer.join();
  EXPECT_EQ(torn, 0U);
  EXPECT_EQ(mismatched, 0U);
  EXPECT_EQ(backwards, 0U);
  EXPECT_GE(seen, 1U);
}

TEST(RealtimeBox, ConcurrentNonRtWritersAreSerialised) {
  RealtimeBox<Pattern> box(Pattern{});
  std::vector<std::thread> writers;
  for (int w = 0; w < 2; ++w) {
    writers.emplace_back([&box, w] {
      Pattern p{};
      for (std::uint64_t k = 0; k < 2000; ++k) {
        p.id = static_cast<std::uint64_t>(w) * 1'000'000 + k;
        for (std::uint64_t i = 0; i < 62; ++i) p.fill[i] = pattern(p.id, i);
        box.writeFromNonRT(p);
      }
    });
  }
  for (auto& t : writers) t.join();
  EXPECT_EQ(box.versionFromNonRT(), 4000U);
  const Pattern& p = box.readFromRT();
  EXPECT_EQ(box.versionFromRT(), 4000U);
  for (std::uint64_t i = 0; i < 62; ++i) EXPECT_EQ(p.fill[i], pattern(p.id, i));
}

}  // namespace
