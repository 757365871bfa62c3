// SPDX-License-Identifier: Apache-2.0
#include "pkmd/common/unique_fd.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>

namespace pkmd {
namespace {

bool is_open(int fd) { return ::fcntl(fd, F_GETFD) != -1; }

TEST(UniqueFd, ClosesOnceAndMoves) {
  int raw = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  ASSERT_GE(raw, 0);
  {
    UniqueFd a(raw);
    EXPECT_TRUE(a.valid());
    UniqueFd b(std::move(a));
    EXPECT_FALSE(a.valid());  // NOLINT(bugprone-use-after-move): the moved-from state is specified
    EXPECT_EQ(b.get(), raw);
    EXPECT_TRUE(is_open(raw));
  }
  EXPECT_FALSE(is_open(raw));
  UniqueFd c(::open("/dev/null", O_RDONLY | O_CLOEXEC));
  const int r = c.release();
  EXPECT_FALSE(c.valid());
  EXPECT_TRUE(is_open(r));
  ::close(r);
}

}  // namespace
}  // namespace pkmd
