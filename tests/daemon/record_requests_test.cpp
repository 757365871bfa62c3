// SPDX-License-Identifier: Apache-2.0
// The daemon's side of recording: the recorder set up from the daemon's options, its
// requests answered with a log line at the right level and the client's file name escaped,
// and a recording still running at shutdown ended with its report.
#include "pkmd/daemon/record_requests.hpp"

#include <gtest/gtest.h>

#include <filesystem>

#include "server_fixture.hpp"

using namespace pkmd;
using namespace pkmd::daemon;
using pkmd::daemon::test::TempDir;
using Level = RecordAnswer::Level;

namespace {

cmd::Record start(const std::string& file) {
  cmd::Record r;
  r.action = cmd::Record::Action::start;
  r.file = file;
  return r;
}

}  // namespace

TEST(RecordRequests, OptionsComeFromTheDaemonsOptionsAndRate) {
  const RecorderOptions given = recorder_options({"/srv/a", "/srv/b"}, 2000.0);
  EXPECT_EQ(given.dirs, (std::vector<std::string>{"/srv/a", "/srv/b"}));
  EXPECT_DOUBLE_EQ(given.period_s, 0.0005);
  const RecorderOptions by_default = recorder_options({}, 1000.0);
  EXPECT_EQ(by_default.dirs, default_record_dirs());
  EXPECT_DOUBLE_EQ(by_default.period_s, 0.001);
}

TEST(RecordRequests, StartUpSaysWhereRecordingsMayGo) {
  TempDir dir;
  auto rec = open_recorder({dir.path()}, 2000.0);
  ASSERT_TRUE(rec) << rec.error();
  const LogLine l = allowed_dirs_line(*rec.value());
  EXPECT_EQ(l.level, Level::info);
  EXPECT_NE(l.text.find(dir.path()), std::string::npos) << l.text;

  RecorderOptions none;
  auto nowhere = Recorder::open(none);
  ASSERT_TRUE(nowhere) << nowhere.error();
  const LogLine w = allowed_dirs_line(*nowhere.value());
  EXPECT_EQ(w.level, Level::warn) << "recording nowhere is worth a warning: " << w.text;
  EXPECT_NE(w.text.find("--record-dir"), std::string::npos) << "says how to allow one: " << w.text;
}

TEST(RecordRequests, AnOpenerThatCannotBeSetUpSaysWhy) {
  TempDir dir;
  const auto rec = open_recorder({dir.file("does-not-exist")}, 2000.0);
  ASSERT_FALSE(rec);
  EXPECT_NE(rec.error().find("does-not-exist"), std::string::npos) << rec.error();
}

TEST(RecordRequests, RequestsAreAnsweredAndLoggedWithTheNameEscaped) {
  TempDir dir;
  auto opened = open_recorder({dir.path()}, 2000.0);
  ASSERT_TRUE(opened) << opened.error();
  Recorder& rec = *opened.value();

  // A name with a newline is refused (refused: the policy's), logged as a warning, escaped.
  const std::string forged = dir.file("a\nFAULT: forged.csv");
  const RecordReply bad = answer_record(rec, start(forged));
  EXPECT_FALSE(bad.reply.value("ok", true)) << bad.reply.dump();
  EXPECT_EQ(bad.reply["error"].value("code", ""), "refused") << bad.reply.dump();
  EXPECT_NE(bad.reply["error"].value("message", "").find("control byte 0x0A"), std::string::npos) << bad.reply.dump();
  EXPECT_EQ(bad.log.level, Level::warn);
  EXPECT_EQ(bad.log.text.find('\n'), std::string::npos) << bad.log.text;
  EXPECT_NE(bad.log.text.find("\\x0AFAULT: forged.csv"), std::string::npos) << bad.log.text;
  EXPECT_FALSE(std::filesystem::exists(forged));

  const std::string file = dir.file("run.csv");
  const RecordReply started = answer_record(rec, start(file));
  EXPECT_TRUE(started.reply.value("ok", false)) << started.reply.dump();
  EXPECT_EQ(started.log.level, Level::info);
  EXPECT_NE(started.log.text.find("run.csv"), std::string::npos) << started.log.text;
  EXPECT_TRUE(std::filesystem::exists(file));

  // A second start while one runs is busy; logged as a warning.
  const RecordReply again = answer_record(rec, start(dir.file("other.csv")));
  EXPECT_FALSE(again.reply.value("ok", true)) << again.reply.dump();
  EXPECT_EQ(again.reply["error"].value("code", ""), "busy") << again.reply.dump();
  EXPECT_EQ(again.log.level, Level::warn);

  const RecordReply stopped = answer_record(rec, cmd::Record{});
  EXPECT_TRUE(stopped.reply.value("ok", false)) << stopped.reply.dump();
  EXPECT_EQ(stopped.reply.value("rows", -1), 0) << stopped.reply.dump();
  EXPECT_EQ(stopped.log.text.find('\n'), std::string::npos) << stopped.log.text;

  const RecordReply idle = answer_record(rec, cmd::Record{});
  EXPECT_TRUE(idle.reply.value("ok", false)) << idle.reply.dump();
  EXPECT_NE(idle.reply.value("message", "").find("not recording"), std::string::npos) << idle.reply.dump();
}

TEST(RecordRequests, ARecordingStillRunningAtShutdownIsEndedAndReported) {
  TempDir dir;
  auto opened = open_recorder({dir.path()}, 2000.0);
  ASSERT_TRUE(opened) << opened.error();
  Recorder& rec = *opened.value();
  EXPECT_FALSE(end_at_shutdown(rec)) << "nothing to report without a recording";
  const std::string file = dir.file("run.csv");
  ASSERT_TRUE(answer_record(rec, start(file)).reply.value("ok", false));
  const auto report = end_at_shutdown(rec);
  ASSERT_TRUE(report);
  EXPECT_NE(report->find(file), std::string::npos) << *report;
  EXPECT_FALSE(rec.recording());
  EXPECT_FALSE(end_at_shutdown(rec)) << "reported once";
}
