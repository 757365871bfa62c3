// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/sandbox_hint.hpp"

#include <gtest/gtest.h>

#include <cstdlib>

using namespace pkmd::daemon;

TEST(SandboxHint, OutsideTheServiceNothingIsAdded) {
  EXPECT_EQ(sandbox_hint("/home/op/t.csv", FileUse::read, false, "trajectory files", "/var/lib/pkmd"), "");
  EXPECT_EQ(sandbox_hint("/srv/r.csv", FileUse::write, false, "recordings", "/var/log/pkmd"), "");
}

TEST(SandboxHint, HiddenPlacesAreNamedWithWhereFilesGo) {
  EXPECT_EQ(sandbox_hint("/home/op/t.csv", FileUse::read, true, "trajectory files", "/var/lib/pkmd"),
            " (pkmd runs as a service that does not share /home/ with you: put trajectory files in /var/lib/pkmd)");
  EXPECT_EQ(sandbox_hint("/tmp/r.csv", FileUse::write, true, "recordings", "/var/log/pkmd"),
            " (pkmd runs as a service that does not share /tmp/ with you: put recordings in /var/log/pkmd)");
}

TEST(SandboxHint, ReadsElsewhereNeedNoHintWritesDo) {
  EXPECT_EQ(sandbox_hint("/srv/cam/t.csv", FileUse::read, true, "trajectory files", "/var/lib/pkmd"), "");
  EXPECT_EQ(sandbox_hint("/srv/r.csv", FileUse::write, true, "recordings", "/var/log/pkmd"),
            " (as a service pkmd writes only to its own directories: put recordings in /var/log/pkmd)");
}

TEST(SandboxHint, PrivateTmpIsTmpAndVarTmpOnly) {
  EXPECT_TRUE(in_private_tmp("/tmp/r.csv"));
  EXPECT_TRUE(in_private_tmp("/var/tmp/r.csv"));
  EXPECT_FALSE(in_private_tmp("/home/op/r.csv"));
  EXPECT_FALSE(in_private_tmp("/tmpfoo/r.csv"));
  EXPECT_FALSE(in_private_tmp("/var/log/pkmd/r.csv"));
}

TEST(SandboxHint, TheServiceIsRecognisedByItsLogsDirectory) {
  ::unsetenv("LOGS_DIRECTORY");
  EXPECT_FALSE(running_as_service());
  ::setenv("LOGS_DIRECTORY", "/var/log/pkmd", 1);
  EXPECT_TRUE(running_as_service());
  ::unsetenv("LOGS_DIRECTORY");
}
