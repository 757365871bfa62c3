// SPDX-License-Identifier: Apache-2.0
// The telemetry recorder: only new regular files beneath an allowed directory (hostile paths
// refused with the reason, nothing they name changed), rows at full precision with strictly
// increasing time, gaps counted, write errors reported.
#include "pkmd/daemon/recorder.hpp"

#include "../support/csv_rows.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "server_fixture.hpp"

using namespace pkmd;
using namespace pkmd::daemon;
using pkmd::daemon::test::TempDir;

namespace {

constexpr double kPeriod = 0.0005;

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void spit(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::unique_ptr<Recorder> recorder_for(const std::vector<std::string>& dirs, bool openat2 = true) {
  RecorderOptions o;
  o.dirs = dirs;
  o.period_s = kPeriod;
  o.use_openat2 = openat2;
  auto r = Recorder::open(o);
  if (!r.ok()) throw std::runtime_error(r.error());
  return std::move(r).value();
}

// A sample as the core makes it in lockstep: t = cycle x period.
core::Telemetry sample(std::uint64_t cycle, double base_s = 0) {
  core::Telemetry t;
  t.cycle = cycle;
  t.t = base_s + static_cast<double>(cycle) * kPeriod;
  t.state = core::MachineState::moving;
  for (std::size_t j = 0; j < 6; ++j) {
    t.q_d[j] = 0.1 + 1e-9 * static_cast<double>(cycle) + 1.0 / 3.0 * static_cast<double>(j);
    t.q[j] = t.q_d[j] - 1.234567891234e-6;
    t.error[j] = t.q_d[j] - t.q[j];
    t.current[j] = 2.0 / 7.0;
  }
  t.fresh_mask = 63;
  return t;
}

std::vector<std::vector<std::string>> rows_of(const std::string& path) { return test_support::csv_rows(slurp(path)); }

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// Each hostile path, with both resolvers: refused with the reason, nothing touched.
class RecorderPaths : public ::testing::TestWithParam<bool> {};

}  // namespace

TEST_P(RecorderPaths, ANewFileInTheAllowedDirectoryIsCreated) {
  TempDir dir;
  auto rec = recorder_for({dir.path()}, GetParam());
  EXPECT_EQ(rec->start(dir.file("run.csv")), "");
  EXPECT_TRUE(rec->recording());
  ASSERT_TRUE(rec->stop());
  EXPECT_TRUE(std::filesystem::is_regular_file(dir.file("run.csv")));
  // Beneath it too, in a real subdirectory.
  std::filesystem::create_directory(dir.file("day1"));
  EXPECT_EQ(rec->start(dir.file("day1/run.csv")), "");
  ASSERT_TRUE(rec->stop());
  EXPECT_TRUE(std::filesystem::is_regular_file(dir.file("day1/run.csv")));
}

TEST_P(RecorderPaths, AnExistingFileIsRefusedAndLeftUnchanged) {
  TempDir dir;
  spit(dir.file("precious.csv"), "precious");
  auto rec = recorder_for({dir.path()}, GetParam());
  const std::string why = rec->start(dir.file("precious.csv"));
  EXPECT_TRUE(contains(why, "exists")) << why;
  EXPECT_FALSE(rec->recording());
  EXPECT_EQ(slurp(dir.file("precious.csv")), "precious");
}

TEST_P(RecorderPaths, ASymlinkToAFileOutsideIsRefusedAndItsTargetUnchanged) {
  TempDir dir, outside;
  spit(outside.file("target"), "target");
  std::filesystem::create_symlink(outside.file("target"), dir.file("link.csv"));
  std::filesystem::create_symlink(outside.file("absent"), dir.file("dangling.csv"));
  auto rec = recorder_for({dir.path()}, GetParam());
  for (const char* name : {"link.csv", "dangling.csv"}) {
    const std::string why = rec->start(dir.file(name));
    EXPECT_TRUE(contains(why, "symbolic link")) << name << ": " << why;
    EXPECT_FALSE(rec->recording());
  }
  EXPECT_EQ(slurp(outside.file("target")), "target");
  EXPECT_FALSE(std::filesystem::exists(outside.file("absent")));
}

TEST_P(RecorderPaths, ASymlinkedDirectoryComponentIsRefused) {
  TempDir dir, outside;
  std::filesystem::create_directory_symlink(outside.path(), dir.file("sub"));
  auto rec = recorder_for({dir.path()}, GetParam());
  const std::string why = rec->start(dir.file("sub/run.csv"));
  EXPECT_TRUE(contains(why, "symbolic link")) << why;
  EXPECT_FALSE(std::filesystem::exists(outside.file("run.csv")));
}

TEST_P(RecorderPaths, DotDotCannotLeaveTheAllowedDirectory) {
  TempDir dir, outside;
  auto rec = recorder_for({dir.path()}, GetParam());
  const std::string escape = dir.path() + "/../" + std::filesystem::path(outside.path()).filename().string() + "/x.csv";
  const std::string why = rec->start(escape);
  EXPECT_TRUE(contains(why, "'..'")) << why;
  EXPECT_FALSE(std::filesystem::exists(outside.file("x.csv")));
}

TEST_P(RecorderPaths, PathsOutsideTheAllowedDirectoriesAreRefusedListingThem) {
  TempDir dir, outside;
  auto rec = recorder_for({dir.path()}, GetParam());
  std::string why = rec->start("/proc/sys/kernel/hostname");
  EXPECT_TRUE(contains(why, "not in a directory allowed for recordings")) << why;
  EXPECT_TRUE(contains(why, dir.path())) << "lists the allowed ones: " << why;
  why = rec->start(outside.file("x.csv"));
  EXPECT_TRUE(contains(why, "not in a directory allowed")) << why;
  EXPECT_FALSE(std::filesystem::exists(outside.file("x.csv")));
  // A sibling that only shares the prefix is not beneath it.
  why = rec->start(dir.path() + "-other/x.csv");
  EXPECT_TRUE(contains(why, "not in a directory allowed")) << why;
  // With no allowed directory at all, every recording is refused.
  auto none = recorder_for({}, GetParam());
  EXPECT_TRUE(contains(none->start(dir.file("x.csv")), "allowed: none")) << none->start(dir.file("x.csv"));
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.csv")));
}

TEST_P(RecorderPaths, FifosDirectoriesAndBadNamesAreRefused) {
  TempDir dir;
  ASSERT_EQ(::mkfifo(dir.file("fifo").c_str(), 0600), 0);
  std::filesystem::create_directory(dir.file("sub"));
  auto rec = recorder_for({dir.path()}, GetParam());
  std::string why = rec->start(dir.file("fifo"));
  EXPECT_TRUE(contains(why, "not a regular file")) << why;
  EXPECT_TRUE(contains(why, "FIFO")) << why;
  why = rec->start(dir.file("sub"));
  EXPECT_TRUE(contains(why, "a directory")) << why;
  why = rec->start(dir.file("sub/"));
  EXPECT_TRUE(contains(why, "directory")) << why;
  EXPECT_TRUE(contains(rec->start(""), "empty")) << rec->start("");
  why = rec->start(dir.file(std::string(300, 'n')));
  EXPECT_TRUE(contains(why, "longer than")) << why;
  why = rec->start(dir.file("missing/run.csv"));
  EXPECT_TRUE(contains(why, "does not exist")) << why;
  why = rec->start(dir.path() + "/" + std::string(5000, 'x'));
  EXPECT_TRUE(contains(why, "longer than")) << why;
  EXPECT_FALSE(rec->recording());
  // A regular file given as a directory.
  spit(dir.file("plain"), "p");
  why = rec->start(dir.file("plain/run.csv"));
  EXPECT_TRUE(contains(why, "not a directory")) << why;
  EXPECT_EQ(slurp(dir.file("plain")), "p");
}

// "/dir//x1.csv" names "/dir/x1.csv": recorded there (it was refused as "a symbolic link": the
// part beneath the directory kept its leading slash, and openat2 refuses an absolute path).
TEST_P(RecorderPaths, RepeatedSlashesAreCollapsedNotTakenForASymlink) {
  TempDir dir;
  std::filesystem::create_directory(dir.file("day"));
  auto rec = recorder_for({dir.path()}, GetParam());
  EXPECT_EQ(rec->start(dir.path() + "//x1.csv"), "");
  EXPECT_EQ(rec->path(), dir.file("x1.csv"));
  ASSERT_TRUE(rec->stop());
  EXPECT_EQ(rec->start(dir.path() + "/day///x2.csv"), "");
  ASSERT_TRUE(rec->stop());
  EXPECT_TRUE(std::filesystem::is_regular_file(dir.file("x1.csv")));
  EXPECT_TRUE(std::filesystem::is_regular_file(dir.file("day/x2.csv")));
}

// Control bytes in a name (which the tools refuse for their own output) are refused, the
// byte named; no such file is created.
TEST_P(RecorderPaths, NamesWithControlBytesAreRefusedNamingTheByte) {
  TempDir dir;
  auto rec = recorder_for({dir.path()}, GetParam());
  for (const std::string& c :
       {std::string("\x01"), std::string("\x1b"), std::string("\t"), std::string("\n"), std::string("\x7f")}) {
    const std::string name = "a" + c + "b.csv";
    const std::string why = rec->start(dir.file(name));
    char byte[8];
    std::snprintf(byte, sizeof byte, "0x%02X", static_cast<unsigned>(static_cast<unsigned char>(c[0])));
    EXPECT_TRUE(contains(why, std::string("control byte ") + byte)) << why;
    EXPECT_EQ(why.find_first_of("\x01\x1b\t\n\x7f"), std::string::npos) << "the message escapes it: " << why;
    EXPECT_FALSE(std::filesystem::exists(dir.file(name))) << why;
  }
  EXPECT_FALSE(rec->recording());
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

// The allowed directory removed while a recording runs (rm -rf): record stop says the file was
// removed, not "stopped: N rows"; a start then names the removed directory and what to do; once
// it is created again, it is recorded into (pkmd held the removed one's descriptor: "a directory
// in the path does not exist" although it did).
TEST_P(RecorderPaths, ARemovedDirectoryIsSaidAndOneCreatedAgainIsUsed) {
  TempDir base;
  namespace fs = std::filesystem;
  const std::string rec_dir = base.file("rec2");
  fs::create_directory(rec_dir);
  auto rec = recorder_for({rec_dir}, GetParam());
  ASSERT_EQ(rec->start(rec_dir + "/r1.csv"), "");
  for (std::uint64_t c = 1; c <= 10; ++c) rec->write(sample(c));
  fs::remove_all(rec_dir);
  const RecordAnswer stopped = rec->request(cmd::Record{cmd::Record::Action::stop, ""});
  EXPECT_EQ(stopped.reply["ok"], false) << stopped.reply.dump();
  EXPECT_EQ(stopped.reply["error"]["code"], "io_error");
  EXPECT_TRUE(contains(stopped.reply["error"].value("message", ""), "was removed while it was recorded"))
      << stopped.reply.dump();

  const std::string why = rec->start(rec_dir + "/r2.csv");
  EXPECT_TRUE(contains(why, "the recording directory " + rec_dir + " was removed")) << why;
  EXPECT_TRUE(contains(why, "mkdir")) << why;
  const RecordAnswer refused = rec->request(cmd::Record{cmd::Record::Action::start, rec_dir + "/r2.csv"});
  EXPECT_EQ(refused.reply["error"]["code"], "io_error") << refused.reply.dump();

  fs::create_directory(rec_dir);
  EXPECT_EQ(rec->start(rec_dir + "/r3.csv"), "");
  EXPECT_TRUE(contains(rec->notice(), "a directory is there again")) << rec->notice();
  rec->write(sample(20));
  const auto rep = rec->stop();
  ASSERT_TRUE(rep);
  EXPECT_TRUE(rep->error.empty()) << rep->error;
  EXPECT_EQ(rows_of(rec_dir + "/r3.csv").size(), 2u) << "the header and the row, in the new directory";

  // Removed again and a symlink put in its place: not followed.
  TempDir elsewhere;
  fs::remove_all(rec_dir);
  ASSERT_EQ(::symlink(elsewhere.path().c_str(), rec_dir.c_str()), 0);
  const std::string linked = rec->start(rec_dir + "/r4.csv");
  EXPECT_TRUE(contains(linked, "symbolic link")) << linked;
  EXPECT_TRUE(fs::is_empty(elsewhere.path()));
}

// The allowed directory moved while pkmd runs (and its name left empty, or made a symlink to
// somewhere else): recordings go on into it where it is now, and every reply names the file
// where it really is.
TEST_P(RecorderPaths, AMovedDirectoryIsRecordedIntoAndNamedWhereItIsNow) {
  TempDir base;
  namespace fs = std::filesystem;
  const std::string rec_dir = base.file("rec"), victim = base.file("victim");
  fs::create_directory(rec_dir);
  fs::create_directory(victim);
  auto rec = recorder_for({rec_dir}, GetParam());
  ASSERT_EQ(rec->start(rec_dir + "/a.csv"), "");
  fs::rename(rec_dir, base.file("rec.old"));
  const auto rep = rec->stop();
  ASSERT_TRUE(rep);
  EXPECT_EQ(rep->moved_to, base.file("rec.old/a.csv"));
  ASSERT_EQ(::symlink(victim.c_str(), rec_dir.c_str()), 0);
  const RecordAnswer a = rec->request(cmd::Record{cmd::Record::Action::start, rec_dir + "/b.csv"});
  ASSERT_EQ(a.reply["ok"], true) << a.reply.dump();
  EXPECT_EQ(a.reply["file"], base.file("rec.old/b.csv")) << a.reply.dump();
  EXPECT_TRUE(contains(a.reply.value("message", ""), "was moved")) << a.reply.dump();
  EXPECT_TRUE(fs::is_regular_file(base.file("rec.old/b.csv")));
  EXPECT_TRUE(fs::is_empty(victim)) << "nothing written through the symlink";
  ASSERT_TRUE(rec->stop());
}

// Only the file removed while it was recorded (its directory kept): said by record stop.
TEST(Recorder, AFileRemovedWhileItWasRecordedIsSaidByStop) {
  TempDir dir;
  auto rec = recorder_for({dir.path()});
  ASSERT_EQ(rec->start(dir.file("gone.csv")), "");
  rec->write(sample(1));
  ASSERT_EQ(::unlink(dir.file("gone.csv").c_str()), 0);
  const auto rep = rec->stop();
  ASSERT_TRUE(rep);
  EXPECT_TRUE(contains(rep->error, "was removed while it was recorded")) << rep->error;
}

INSTANTIATE_TEST_SUITE_P(Openat2AndWalk, RecorderPaths, ::testing::Bool(),
                         [](const ::testing::TestParamInfo<bool>& p) { return p.param ? "Openat2" : "Walk"; });

TEST(Recorder, AnAllowedDirectoryThatDoesNotExistIsAnError) {
  TempDir dir;
  RecorderOptions o;
  o.dirs = {dir.file("absent")};
  auto r = Recorder::open(o);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(contains(r.error(), dir.file("absent"))) << r.error();
}

TEST(Recorder, ASecondStartIsRefusedAndTheFirstRecordingGoesOn) {
  TempDir dir;
  auto rec = recorder_for({dir.path()});
  ASSERT_EQ(rec->start(dir.file("a.csv")), "");
  EXPECT_TRUE(contains(rec->start(dir.file("b.csv")), "already recording to " + dir.file("a.csv")));
  EXPECT_FALSE(std::filesystem::exists(dir.file("b.csv")));
  rec->write(sample(1));
  const auto rep = rec->stop();
  ASSERT_TRUE(rep);
  EXPECT_EQ(rep->rows, 1u);
}

TEST(Recorder, RowsKeepFullPrecisionAndStrictlyIncreasingTime) {
  TempDir dir;
  auto rec = recorder_for({dir.path()});
  ASSERT_EQ(rec->start(dir.file("run.csv")), "");
  // After 100 s of uptime: 6 significant digits would give 1 ms steps, 2 cycles per stamp.
  const std::uint64_t c0 = 200'000;
  std::vector<core::Telemetry> sent;
  for (std::uint64_t c = c0; c < c0 + 613; ++c) {
    sent.push_back(sample(c));
    ASSERT_TRUE(rec->write(sent.back()));
  }
  const auto rep = rec->stop();
  ASSERT_TRUE(rep);
  EXPECT_EQ(rep->rows, 613u);
  EXPECT_EQ(rep->gaps, 0u);
  EXPECT_TRUE(rep->error.empty());
  const auto rows = rows_of(dir.file("run.csv"));
  ASSERT_EQ(rows.size(), 614u);
  const auto& h = rows[0];
  ASSERT_EQ(h.size(), 3u + 24u + 2u);
  EXPECT_EQ(h[0], "t_s");
  EXPECT_EQ(h[3], "qd1_m");
  EXPECT_EQ(h[27], "fresh");
  EXPECT_EQ(h[28], "cycle");
  std::set<double> times;
  double prev = -1;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    const auto& r = rows[i];
    const core::Telemetry& t = sent[i - 1];
    ASSERT_EQ(r.size(), h.size());
    const double ts = std::stod(r[0]);
    EXPECT_EQ(ts, t.t) << r[0];  // exact: reads back to the same double
    EXPECT_GT(ts, prev);
    prev = ts;
    times.insert(ts);
    EXPECT_EQ(r[1], "moving");
    for (std::size_t j = 0; j < 6; ++j) {
      EXPECT_EQ(std::stod(r[3 + j]), t.q_d[j]) << r[3 + j];
      EXPECT_EQ(std::stod(r[9 + j]), t.q[j]) << r[9 + j];
      EXPECT_EQ(std::stod(r[15 + j]), t.error[j]) << r[15 + j];
      EXPECT_EQ(std::stod(r[21 + j]), t.current[j]) << r[21 + j];
    }
    EXPECT_EQ(r[27], "63");
    EXPECT_EQ(r[28], std::to_string(t.cycle));
  }
  EXPECT_EQ(times.size(), 613u);
}

TEST(Recorder, MissingCyclesAreCountedAsGapsAndReported) {
  TempDir dir;
  auto rec = recorder_for({dir.path()});
  ASSERT_EQ(rec->start(dir.file("run.csv")), "");
  for (std::uint64_t c = 1; c <= 10; ++c) rec->write(sample(c));
  // The supervisor fell behind: 1162 samples never reached it (the ring overflowed).
  for (std::uint64_t c = 1173; c <= 1180; ++c) rec->write(sample(c));
  // And 2 slots skipped by the RT loop: consecutive cycles, time moved on by 3 periods.
  core::Telemetry late = sample(1181);
  late.t += 2 * kPeriod;
  rec->write(late);
  core::Telemetry next = sample(1182);
  next.t += 2 * kPeriod;
  rec->write(next);
  const RecordAnswer a = rec->request(cmd::Record{cmd::Record::Action::stop, ""});
  EXPECT_EQ(a.reply["ok"], true) << a.reply.dump();
  EXPECT_EQ(a.reply["rows"], 20);
  EXPECT_EQ(a.reply["gaps"], 2);
  EXPECT_EQ(a.reply["missing_cycles"], 1164);
  EXPECT_EQ(a.reply["longest_gap_cycles"], 1162);
  EXPECT_EQ(a.reply["dropped_samples"], 1162);
  const std::string msg = a.reply["message"];
  EXPECT_TRUE(contains(msg, "2 gaps: 1164 cycles (0.582 s) missing, the longest 1162 cycles")) << msg;
  EXPECT_TRUE(contains(msg, "1162 samples were lost")) << msg;
  EXPECT_TRUE(contains(msg, "2 control slots skipped")) << msg;
  EXPECT_EQ(a.level, RecordAnswer::Level::warn);
  EXPECT_EQ(a.log, msg);
  // Without gaps: said so, at info level.
  ASSERT_EQ(rec->start(dir.file("clean.csv")), "");
  for (std::uint64_t c = 1; c <= 5; ++c) rec->write(sample(c));
  const RecordAnswer b = rec->request(cmd::Record{cmd::Record::Action::stop, ""});
  EXPECT_TRUE(contains(b.reply["message"], "5 rows (cycles 1..5), no gaps")) << b.reply.dump();
  EXPECT_EQ(b.level, RecordAnswer::Level::info);
}

TEST(Recorder, AWriteErrorStopsTheRecordingAndRecordStopFails) {
  if (!std::filesystem::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  TempDir dir;
  auto rec = recorder_for({dir.path()});
  ASSERT_EQ(rec->start(dir.file("run.csv")), "");
  // Swap the file for /dev/full underneath: every write fails with ENOSPC, as on a full disk.
  {
    const int full = ::open("/dev/full", O_WRONLY | O_CLOEXEC);
    ASSERT_GE(full, 0);
    // The recorder's descriptor is the lowest one it got; find it by its inode.
    struct stat want {};
    ASSERT_EQ(::stat(dir.file("run.csv").c_str(), &want), 0);
    bool swapped = false;
    for (int fd = 3; fd < 1024 && !swapped; ++fd) {
      struct stat st {};
      if (fd != full && ::fstat(fd, &st) == 0 && st.st_ino == want.st_ino && st.st_dev == want.st_dev) {
        ASSERT_GE(::dup2(full, fd), 0);
        swapped = true;
      }
    }
    ::close(full);
    ASSERT_TRUE(swapped);
  }
  bool failed = false;
  for (std::uint64_t c = 1; c <= 2000 && !failed; ++c) failed = !rec->write(sample(c));
  ASSERT_TRUE(failed) << "64 KiB of rows must have been written by now";
  EXPECT_FALSE(rec->recording());
  EXPECT_TRUE(contains(rec->failure(), "No space left on device")) << rec->failure();
  const RecordAnswer a = rec->request(cmd::Record{cmd::Record::Action::stop, ""});
  EXPECT_EQ(a.reply["ok"], false) << a.reply.dump();
  EXPECT_EQ(a.reply["error"]["code"], "io_error");
  EXPECT_TRUE(contains(a.reply["error"]["message"], "incomplete")) << a.reply.dump();
  EXPECT_EQ(a.level, RecordAnswer::Level::error);
  // Reported once; then there is nothing to stop.
  EXPECT_EQ(rec->request(cmd::Record{cmd::Record::Action::stop, ""}).reply["ok"], true);
}

// The policy's refusals (an existing file, a name outside, a control byte) are `refused`; one
// while a recording runs `busy`; the file system's own (a missing directory) `io_error`.
TEST(Recorder, RefusalsAreCodedByWhoSaysNoAndNamesThatAreNotUtf8SerializeCleanly) {
  TempDir dir;
  auto rec = recorder_for({dir.path()});
  const std::string bad = dir.path() + "/\xff\xfe.csv";
  spit(bad, "x");
  const RecordAnswer a = rec->request(cmd::Record{cmd::Record::Action::start, bad});
  EXPECT_EQ(a.reply["ok"], false);
  EXPECT_EQ(a.reply["error"]["code"], "refused");
  const auto code = [&](const std::string& p) {
    return rec->request(cmd::Record{cmd::Record::Action::start, p}).reply["error"].value("code", "");
  };
  EXPECT_EQ(code("/etc/x.csv"), "refused");
  EXPECT_EQ(code(dir.path() + "/a\x1b[31m.csv"), "refused");
  EXPECT_EQ(code(dir.path() + "/missing/x.csv"), "io_error");
  EXPECT_EQ(a.level, RecordAnswer::Level::warn);
  const std::string line = serialize_line(a.reply);
  EXPECT_TRUE(nlohmann::json::accept(line)) << line;
  EXPECT_EQ(slurp(bad), "x");
  // Accepted too, and reported.
  const std::string fresh = dir.path() + "/new\xff.csv";
  const RecordAnswer b = rec->request(cmd::Record{cmd::Record::Action::start, fresh});
  EXPECT_EQ(b.reply["ok"], true);
  EXPECT_TRUE(nlohmann::json::accept(serialize_line(b.reply)));
  EXPECT_TRUE(nlohmann::json::accept(serialize_line(rec->request(cmd::Record{cmd::Record::Action::stop, ""}).reply)));
}
