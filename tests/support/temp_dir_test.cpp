// SPDX-License-Identifier: Apache-2.0
#include "temp_dir.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;
using pkmd::test::TempDir;

TEST(TempDir, MakesAPrivateDirectoryUnderTheTempPathNamedByThePrefix) {
  const TempDir d("pkmd-tempdir-test");
  const fs::path p(d.path());
  ASSERT_TRUE(fs::is_directory(p));
  EXPECT_EQ(p.parent_path(), fs::temp_directory_path());
  EXPECT_EQ(p.filename().string().rfind("pkmd-tempdir-test-", 0), 0U) << p;
  struct stat st {};
  ASSERT_EQ(::stat(d.path().c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0700U);  // others cannot look in
}

TEST(TempDir, TwoAreNeverTheSame) {
  const TempDir a("pkmd-tempdir-test");
  const TempDir b("pkmd-tempdir-test");
  EXPECT_NE(a.path(), b.path());
}

TEST(TempDir, FileNamesAPathInsideAndWriteStoresTheBytes) {
  const TempDir d;
  EXPECT_EQ(d.file("x.yaml"), d.path() + "/x.yaml");
  EXPECT_FALSE(fs::exists(d.file("x.yaml")));  // only named, not created
  const std::string text("a\0b\n", 4);
  const std::string p = d.write("x.yaml", text);
  EXPECT_EQ(p, d.path() + "/x.yaml");
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  EXPECT_EQ(s.str(), text);
}

TEST(TempDir, GoesWithEverythingInIt) {
  std::string path;
  {
    const TempDir d;
    path = d.path();
    d.write("f", "x");
    fs::create_directory(d.file("sub"));
    d.write("sub/g", "y");
  }
  EXPECT_FALSE(fs::exists(path));
}

TEST(TempDir, WriteOutsideAnExistingDirectoryThrows) {
  const TempDir d;
  EXPECT_THROW(d.write("no-such-dir/f", "x"), std::runtime_error);
}

}  // namespace
