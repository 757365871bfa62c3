// SPDX-License-Identifier: Apache-2.0
// The flight recorder's window (flight_recorder.hpp) on synthetic samples: exactly before_s
// before the fault and after_s after it, oldest first; names; the directory trimmed to the
// newest files without touching symlinks or other files.
#include "pkmd/daemon/flight_recorder.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "pkmd/common/unique_fd.hpp"
#include "temp_dir.hpp"

using namespace pkmd;
using namespace pkmd::daemon;

namespace {

core::Telemetry sample(std::uint64_t cycle) {
  core::Telemetry t;
  t.cycle = cycle;
  t.t = static_cast<double>(cycle) / 1000.0;
  return t;
}

// The directory as the daemon holds it (O_PATH, as the recorder opens it).
UniqueFd dir_fd(const std::string& path) { return UniqueFd(::open(path.c_str(), O_PATH | O_DIRECTORY | O_CLOEXEC)); }

FlightRecorderConfig cfg(double before, double after, std::uint32_t files = 20) {
  FlightRecorderConfig c;
  c.before_s = before;
  c.after_s = after;
  c.max_files = files;
  return c;
}

void touch(const std::string& path, const std::string& text = "x\n") { std::ofstream(path) << text; }

}  // namespace

TEST(FlightRecorder, WindowIsBeforeAndAfterTheFault) {
  FlightRecorder r(cfg(2.0, 0.3), 1000.0);  // 2000 cycles before, 300 after
  for (std::uint64_t k = 0; k < 10000; ++k) r.add(sample(k));
  r.trigger(10000, "following_error");
  EXPECT_TRUE(r.triggered());
  std::uint64_t k = 10000;
  for (; k < 10300; ++k) {
    r.add(sample(k));
    ASSERT_FALSE(r.take()) << "complete before 0.3 s after the fault, at cycle " << k;
  }
  r.add(sample(k));             // cycle 10300: 300 cycles after
  r.trigger(10100, "another");  // while collecting: part of this window
  auto w = r.take();
  ASSERT_TRUE(w);
  EXPECT_EQ(w->fault_cycle, 10000u);
  EXPECT_EQ(w->cause, "following_error");
  ASSERT_EQ(w->samples.size(), 2301u);
  EXPECT_EQ(w->samples.front().cycle, 8000u);
  EXPECT_EQ(w->samples.back().cycle, 10300u);
  for (std::size_t i = 1; i < w->samples.size(); ++i) ASSERT_EQ(w->samples[i].cycle, w->samples[i - 1].cycle + 1);
  EXPECT_FALSE(r.triggered()) << "re-armed";
  EXPECT_FALSE(r.take());
}

TEST(FlightRecorder, AFaultSoonAfterStartHasWhatThereIs) {
  FlightRecorder r(cfg(2.0, 0.1), 1000.0);
  for (std::uint64_t k = 0; k < 50; ++k) r.add(sample(k));
  r.trigger(49, "drive_fault");
  for (std::uint64_t k = 50; k <= 149; ++k) r.add(sample(k));
  const auto w = r.take();
  ASSERT_TRUE(w);
  EXPECT_EQ(w->samples.size(), 150u);
  EXPECT_EQ(w->samples.front().cycle, 0u);
}

TEST(FlightRecorder, ForcedAtShutdownAndOff) {
  FlightRecorder r(cfg(1.0, 0.3), 1000.0);
  for (std::uint64_t k = 0; k < 2000; ++k) r.add(sample(k));
  r.trigger(1999, "x");
  r.add(sample(2000));
  EXPECT_FALSE(r.take());
  const auto w = r.take(true);
  ASSERT_TRUE(w);
  EXPECT_EQ(w->samples.back().cycle, 2000u);
  EXPECT_EQ(w->samples.size(), 1301u) << "the ring holds before + after + 1";
  FlightRecorder off(cfg(0.0, 0.3), 1000.0);
  EXPECT_FALSE(off.enabled());
  off.add(sample(1));
  off.trigger(1, "x");
  EXPECT_FALSE(off.triggered());
  EXPECT_FALSE(off.take(true));
}

TEST(FlightRecorder, NamesAreTimeStampedAndSafe) {
  // 2026-12-24 03:45:01.123 UTC
  EXPECT_EQ(flight_record_name(1798083901123, "following_error"), "fault-20261224T034501.123Z-following_error.csv");
  EXPECT_EQ(flight_record_name(1798083901123, "../../etc/passwd"), "fault-20261224T034501.123Z-______etc_passwd.csv");
  EXPECT_EQ(flight_record_name(0, ""), "fault-19700101T000000.000Z-fault.csv");
  EXPECT_EQ(flight_record_name(0, std::string(200, 'a')).size(),
            std::string("fault-19700101T000000.000Z-.csv").size() + 48);
  // Names sort as the times do.
  EXPECT_LT(flight_record_name(1798083901123, "z"), flight_record_name(1798083901124, "a"));
}

// Files named for a later time (copied in, or left by a clock stepped back) must not push out
// the record just written: it is never removed, and age is the files' modification time.
TEST(FlightRecorder, TrimNeverRemovesTheRecordJustWritten) {
  test::TempDir dir;
  namespace fs = std::filesystem;
  const auto now = fs::file_time_type::clock::now();
  int k = 0;
  for (const char* n :
       {"fault-20990101T000000.000Z-a.csv", "fault-20990102T000000.000Z-b.csv", "fault-20990103T000000.000Z-c.csv"}) {
    touch(dir.file(n));
    fs::last_write_time(dir.file(n), now - std::chrono::hours(10 - k++));  // a: oldest
  }
  const std::string written = "fault-20261224T045419.321Z-drive_fault.csv";
  touch(dir.file(written));
  std::vector<std::string> errors;
  const UniqueFd fd = dir_fd(dir.path());
  const auto removed = trim_flight_records(fd.get(), dir.path(), 3, errors, written);
  EXPECT_EQ(removed, (std::vector<std::string>{"fault-20990101T000000.000Z-a.csv"}));
  EXPECT_TRUE(fs::exists(dir.file(written)));
  EXPECT_EQ(trim_flight_records(fd.get(), dir.path(), 1, errors, written).size(), 2u);
  EXPECT_TRUE(fs::exists(dir.file(written))) << "kept even when only one may stay";
}

TEST(FlightRecorder, TrimKeepsTheNewestRealFaultFilesOnly) {
  test::TempDir dir;
  for (const char* n : {"fault-20260101T000000.000Z-a.csv", "fault-20260102T000000.000Z-b.csv",
                        "fault-20260103T000000.000Z-c.csv", "fault-20260104T000000.000Z-d.csv"})
    touch(dir.file(n));
  touch(dir.file("target.csv"), "keep\n");
  ASSERT_EQ(::symlink(dir.file("target.csv").c_str(), dir.file("fault-20000101T000000.000Z-link.csv").c_str()), 0);
  std::filesystem::create_directory(dir.file("fault-19990101T000000.000Z-dir.csv"));
  touch(dir.file("fault-notes.txt"));
  touch(dir.file("other.csv"));
  std::vector<std::string> errors;
  const UniqueFd fd = dir_fd(dir.path());
  const auto removed = trim_flight_records(fd.get(), dir.path(), 2, errors);
  EXPECT_TRUE(errors.empty());
  EXPECT_EQ(removed,
            (std::vector<std::string>{"fault-20260101T000000.000Z-a.csv", "fault-20260102T000000.000Z-b.csv"}));
  for (const char* n : {"fault-20260103T000000.000Z-c.csv", "fault-20260104T000000.000Z-d.csv", "target.csv",
                        "fault-notes.txt", "other.csv"})
    EXPECT_TRUE(std::filesystem::exists(dir.file(n))) << n;
  EXPECT_TRUE(std::filesystem::is_symlink(dir.file("fault-20000101T000000.000Z-link.csv")));
  EXPECT_TRUE(std::filesystem::is_directory(dir.file("fault-19990101T000000.000Z-dir.csv")));
  EXPECT_TRUE(trim_flight_records(fd.get(), dir.path(), 2, errors).empty()) << "nothing more to remove";
  EXPECT_TRUE(trim_flight_records(-1, dir.file("missing"), 2, errors).empty());
  EXPECT_EQ(errors.size(), 1u) << "a directory that cannot be listed is an error, said";
}

// The record directory moved away and its name made a symlink to another directory (the
// daemon's writer holds the directory it opened at start-up): the trim goes through that
// directory's descriptor, never the name, so the other directory's fault-*.csv files stay.
// (It went by name: four files of the victim directory were deleted.)
TEST(FlightRecorder, TrimGoesThroughTheDescriptorNeverTheNameNowASymlink) {
  test::TempDir base;
  namespace fs = std::filesystem;
  const std::string rec = base.file("rec"), victim = base.file("victim");
  fs::create_directory(rec);
  fs::create_directory(victim);
  const UniqueFd fd = dir_fd(rec);
  ASSERT_TRUE(fd.valid());
  const std::vector<std::string> names = {"fault-20000101T000000.000Z-x.csv", "fault-20000102T000000.000Z-x.csv",
                                          "fault-20000103T000000.000Z-x.csv"};
  for (const std::string& n : names) touch(victim + "/" + n, "precious\n");
  touch(rec + "/fault-19990101T000000.000Z-old.csv");
  touch(rec + "/fault-19990102T000000.000Z-new.csv");
  fs::rename(rec, base.file("rec.old"));
  ASSERT_EQ(::symlink(victim.c_str(), rec.c_str()), 0);
  std::vector<std::string> errors;
  const auto removed = trim_flight_records(fd.get(), rec, 1, errors, "fault-19990102T000000.000Z-new.csv");
  EXPECT_TRUE(errors.empty()) << errors.front();
  EXPECT_EQ(removed, (std::vector<std::string>{"fault-19990101T000000.000Z-old.csv"}));
  for (const std::string& n : names) EXPECT_TRUE(fs::exists(victim + "/" + n)) << n << " of the other directory";
  EXPECT_TRUE(fs::exists(base.file("rec.old/fault-19990102T000000.000Z-new.csv")));
  EXPECT_FALSE(fs::exists(base.file("rec.old/fault-19990101T000000.000Z-old.csv")));
}
