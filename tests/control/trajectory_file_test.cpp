// SPDX-License-Identifier: Apache-2.0
// CSV playback: parsing (header, comments, blank lines, CRLF), C2 quintic Hermite
// interpolation through the rows, rest at the ends, and refusals that name the line.
#include "pkmd/control/trajectory_file.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fcntl.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <future>
#include <thread>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>

#include "independent.hpp"
#include "pkmd/control/point_to_point.hpp"
#include "temp_dir.hpp"

namespace pkmd {
namespace {

const Model& model() {
  static const Model m = make_model(default_machine());
  return m;
}

std::string error_of(const std::string& csv, const FileLimits& lim = {}) {
  auto f = TrajectoryFile::parse(model(), csv, lim, "test.csv");
  EXPECT_FALSE(f) << "accepted:\n" << csv;
  return f ? std::string() : f.error();
}

#define EXPECT_CONTAINS(haystack, needle) EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << (haystack)

const char* kSmall =
    "# a small move about home\r\n"
    "t, x, y, z, a, b, c\r\n"
    "\r\n"
    "1.0, 0.0, 0.0, 0.80, 0.0, 0.0, 0.0   # rest\r\n"
    "1.5, 0.02, 0.0, 0.80, 0.0, 0.0, 0.01\r\n"
    "2.0, 0.04, 0.01, +0.81, 0.01, 0.0, 0.02\n"
    "2.5, 0.05, 0.01, 0.81, 0.01, -0.01, 0.02\n";

TEST(TrajectoryFile, ParsesHeaderCommentsBlankLinesAndCrlf) {
  auto f = TrajectoryFile::parse(model(), kSmall);
  ASSERT_TRUE(f) << f.error();
  ASSERT_EQ(f->rows(), 4u);
  EXPECT_DOUBLE_EQ(f->duration(), 1.5);  // time relative to the first row
  EXPECT_EQ(f->row_time(0), 0.0);
  Pose p3;
  p3 << 0.05, 0.01, 0.81, 0.01, -0.01, 0.02;
  EXPECT_EQ(f->row_pose(3), p3);
  // Passes through every row; at rest at the first and last.
  for (std::size_t i = 0; i < f->rows(); ++i)
    EXPECT_LT((test::pose_at(*f, f->row_time(i)) - f->row_pose(i)).norm(), 1e-15) << i;
  TrajectorySample s0, s1, after;
  f->sample(0.0, s0);
  f->sample(f->duration(), s1);
  f->sample(f->duration() + 1.0, after);
  EXPECT_EQ(s0.twist, Twist::Zero());
  EXPECT_EQ(s1.twist, Twist::Zero());
  EXPECT_EQ(s1.accel, Vec6::Zero());
  EXPECT_EQ(after.pose, p3);
  EXPECT_LT((s1.q - test::strut_lengths_ref(model(), p3)).norm(), 1e-13);
}

TEST(TrajectoryFile, InterpolationIsC2AtTheRows) {
  auto f = TrajectoryFile::parse(model(), kSmall);
  ASSERT_TRUE(f) << f.error();
  for (std::size_t i = 0; i < f->rows(); ++i) {
    const double t = f->row_time(i);
    for (double d : {1e-6, 1e-8}) {
      TrajectorySample l, r;
      f->sample(t - d, l);
      f->sample(t + d, r);
      EXPECT_LT((l.pose - r.pose).norm(), 1e3 * d) << "row " << i;
      EXPECT_LT((l.twist - r.twist).norm(), 1e3 * d) << "row " << i;
      EXPECT_LT((l.accel - r.accel).norm(), 1e4 * d) << "row " << i;  // jerk bounded
      EXPECT_LT((l.q_ddot - r.q_ddot).norm(), 1e4 * d) << "row " << i;
    }
  }
  // The sample's rates are the derivatives of its poses.
  const double h = 1e-6;
  for (double t = 0.011; t < f->duration(); t += 0.0731) {
    TrajectorySample s;
    f->sample(t, s);
    const auto pose = [&](double x) { return test::pose_at(*f, x); };
    EXPECT_LT((s.twist.head<3>() - (pose(t + h) - pose(t - h)).head<3>() / (2 * h)).norm(), 1e-7);
    EXPECT_LT((s.twist.tail<3>() - test::angular_velocity_ref(pose, t, h)).norm(), 1e-7);
  }
}

// A file written from a known motion (at rest at both ends) plays it back closely.
TEST(TrajectoryFile, ReproducesASampledMotion) {
  Pose a = model().machine.home_pose, b = a;
  b << 0.1, -0.05, 0.85, 0.05, 0.0, -0.1;
  auto m = PointToPoint::create(model(), a, b);
  ASSERT_TRUE(m);
  std::ostringstream csv;
  csv.precision(17);
  csv << "t,x,y,z,a,b,c\n";
  const double step = 0.01;
  const int n = static_cast<int>(std::ceil(m->duration() / step));
  for (int k = 0; k <= n; ++k) {
    const double t = std::min(k * step, m->duration());
    const Pose p = test::pose_at(*m, t);
    csv << t << ',' << p(0) << ',' << p(1) << ',' << p(2) << ',' << p(3) << ',' << p(4) << ',' << p(5) << '\n';
  }
  auto f = TrajectoryFile::parse(model(), csv.str());
  ASSERT_TRUE(f) << f.error();
  double err = 0.0;
  for (double t = 0.0; t <= m->duration(); t += 1e-3)
    err = std::max(err, (test::pose_at(*f, t) - test::pose_at(*m, t)).head<3>().norm());
  EXPECT_LT(err, 2e-5);  // [m], rows 10 ms apart
  RecordProperty("playback_error_m", std::to_string(err));
}

TEST(TrajectoryFile, RefusesBadRowsNamingTheLine) {
  const std::string head = "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n";
  std::string e = error_of(head + "0.5,0.01,0,0.8,0,0,zero\n");
  EXPECT_CONTAINS(e, "test.csv:3:");
  EXPECT_CONTAINS(e, "column 'c': not a number: 'zero'");
  e = error_of(head + "0.5,0.01,0,0.8,0,0\n");
  EXPECT_CONTAINS(e, "test.csv:3:");
  EXPECT_CONTAINS(e, "expected 7 columns");
  e = error_of(head + "0.5,0.01,0,0.8,0,0,0,1\n");
  EXPECT_CONTAINS(e, "found 8");
  e = error_of(head + "0.5,0.01,0,nan,0,0,0\n");
  EXPECT_CONTAINS(e, "test.csv:3:");
  EXPECT_CONTAINS(e, "column 'z': not finite");
  e = error_of(head + "0.5,1.5e,0,0.8,0,0,0\n");
  EXPECT_CONTAINS(e, "column 'x': not a number");
  e = error_of(head + "0.5,,0,0.8,0,0,0\n");
  EXPECT_CONTAINS(e, "column 'x': not a number: ''");
}

TEST(TrajectoryFile, RefusesNonMonotonicTime) {
  const std::string e = error_of(
      "# header-less\n"
      "0.0,0,0,0.8,0,0,0\n"
      "0.5,0.01,0,0.8,0,0,0\n"
      "\n"
      "0.5,0.02,0,0.8,0,0,0\n");
  EXPECT_CONTAINS(e, "test.csv:5:");
  EXPECT_CONTAINS(e, "not after the previous row's 0.5 s (line 3)");
  EXPECT_CONTAINS(error_of("0,0,0,0.8,0,0,0\n-1,0,0,0.8,0,0,0\n"), "test.csv:2:");
}

TEST(TrajectoryFile, RefusesUnreachablePoses) {
  const std::string e = error_of(
      "t,x,y,z,a,b,c\n"
      "0,0,0,0.8,0,0,0\n"
      "1,0,0,0.9,0,0,0\n"
      "2,0,0,1.4,0,0,0\n");  // 0.6 m above home: struts beyond 1.15 m
  EXPECT_CONTAINS(e, "test.csv:4:");
  EXPECT_CONTAINS(e, "pose unreachable");
  EXPECT_CONTAINS(e, "longer than its stroke limit");
  EXPECT_CONTAINS(e, "stroke [0.7, 1.15] m");
}

TEST(TrajectoryFile, RefusesTooFastOrTooHardMotion) {
  // 0.2 m in 0.1 s: the interpolated TCP speed passes 2 m/s between lines 3 and 4.
  std::string e = error_of(
      "t,x,y,z,a,b,c\n"
      "0,0,0,0.8,0,0,0\n"
      "1,0,0,0.8,0,0,0\n"
      "1.1,0.1,0.1,0.8,0,0,0\n"
      "2.1,0.1,0.1,0.8,0,0,0\n");
  EXPECT_CONTAINS(e, "test.csv:3-4:");
  EXPECT_CONTAINS(e, "TCP speed");
  EXPECT_CONTAINS(e, "exceeds the limit 1.5 m/s");
  // Slow enough but with an acceleration limit of 0.1 m/s^2.
  FileLimits lim;
  lim.max_linear_acceleration = 0.1;
  e = error_of(kSmall, lim);
  EXPECT_CONTAINS(e, "test.csv:4-5:");
  EXPECT_CONTAINS(e, "TCP acceleration");
  // Rotation: 0.5 rad in 0.2 s.
  e = error_of("0,0,0,0.8,0,0,0\n0.2,0,0,0.8,0,0,0.5\n");
  EXPECT_CONTAINS(e, "test.csv:1-2:");
  EXPECT_CONTAINS(e, "angular");
}

TEST(TrajectoryFile, RefusesBadHeaderAndTooFewRows) {
  EXPECT_CONTAINS(error_of("time,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n1,0,0,0.8,0,0,0\n"),
                  "test.csv:1: header must be 't,x,y,z,a,b,c'");
  EXPECT_CONTAINS(error_of("t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n"), "needs at least two rows, found 1");
  EXPECT_CONTAINS(error_of("# nothing\n\n"), "found 0");
  // A header only as the first line: later it is a bad number.
  EXPECT_CONTAINS(error_of("0,0,0,0.8,0,0,0\nt,x,y,z,a,b,c\n"), "test.csv:2: column 't': not a number");
}

TEST(TrajectoryFile, LoadsFromDiskAndReportsMissingFiles) {
  const std::string path = testing::TempDir() + "pkmd_trajectory_file_test.csv";
  {
    std::ofstream out(path);
    out << kSmall;
  }
  auto f = TrajectoryFile::load(model(), path);
  ASSERT_TRUE(f) << f.error();
  EXPECT_EQ(f->rows(), 4u);
  std::remove(path.c_str());
  auto missing = TrajectoryFile::load(model(), path);
  ASSERT_FALSE(missing);
  EXPECT_CONTAINS(missing.error(), path + ": cannot open");
  // Errors name the file on disk.
  {
    std::ofstream out(path);
    out << "0,0,0,0.8,0,0,0\n1,0,0,0.8,0,0\n";
  }
  auto bad = TrajectoryFile::load(model(), path);
  ASSERT_FALSE(bad);
  EXPECT_CONTAINS(bad.error(), path + ":2:");
  std::remove(path.c_str());
}

// The name is judged where it is read: swapped between a regular file and a FIFO while
// load() runs again and again (a check of the name, then an open of the name, would now and
// then open the FIFO and block for good: seen within 217 requests through pkmd). Every load
// must return within 5 s; one that does not is released by writing to the FIFO (kept under a
// second name) and fails the test.
TEST(TrajectoryFile, ANameSwappedForAFifoWhileItIsLoadedNeverBlocks) {
  const pkmd::test::TempDir scratch;
  const std::string dir = scratch.path() + "/";
  const std::string target = dir + "t.csv", keeper = dir + "fifo.keep", regular = dir + "regular.csv";
  ASSERT_EQ(::mkfifo(keeper.c_str(), 0600), 0);
  { std::ofstream(regular) << "0,0,0,0.8,0,0,0\n"; }
  std::atomic<bool> done{false};
  std::thread racer([&] {
    const std::string tmp_fifo = dir + "swap.fifo", tmp_reg = dir + "swap.csv";
    for (int i = 0; !done && i < 200000; ++i) {
      // The same FIFO inode each time (linked from the keeper), so a blocked open can be released.
      if (i % 2 == 0) {
        ::link(keeper.c_str(), tmp_fifo.c_str());
        ::rename(tmp_fifo.c_str(), target.c_str());
      } else {
        ::link(regular.c_str(), tmp_reg.c_str());
        ::rename(tmp_reg.c_str(), target.c_str());
      }
    }
  });
  int blocked = 0, loads = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (std::chrono::steady_clock::now() < until && blocked == 0) {
    auto job = std::async(std::launch::async, [&] { return TrajectoryFile::load(model(), target).has_value(); });
    if (job.wait_for(std::chrono::seconds(5)) != std::future_status::ready) {
      ++blocked;
      const int w = ::open(keeper.c_str(), O_WRONLY | O_NONBLOCK);  // releases the reader
      if (w >= 0) ::close(w);
    }
    job.wait();
    ++loads;
  }
  done = true;
  racer.join();
  std::printf("[ measured ] %d loads during the swapping\n", loads);
  EXPECT_EQ(blocked, 0) << "a load blocked on the FIFO swapped in after the name was checked";
  EXPECT_GT(loads, 10);
}

// What the supervisor must not read: a FIFO (open() would block it until someone writes), a
// device or a directory, a file over the size limit (a sparse one: no disk used).
TEST(TrajectoryFile, RefusesFifosDevicesDirectoriesAndHugeFiles) {
  const std::string fifo = testing::TempDir() + "pkmd_trajectory_fifo";
  std::remove(fifo.c_str());
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& p : {fifo, std::string("/dev/zero"), testing::TempDir()}) {
    auto f = TrajectoryFile::load(model(), p);
    ASSERT_FALSE(f) << p;
    EXPECT_CONTAINS(f.error(), "not a regular file");
  }
  std::remove(fifo.c_str());
  const std::string huge = testing::TempDir() + "pkmd_trajectory_huge.csv";
  { std::ofstream out(huge); }
  ASSERT_EQ(::truncate(huge.c_str(), static_cast<off_t>(kMaxFileBytes) + 1), 0);
  auto f = TrajectoryFile::load(model(), huge);
  ASSERT_FALSE(f);
  EXPECT_CONTAINS(f.error(),
                  "33554433 bytes (32.0 MiB), more than a trajectory file may have (33554432 bytes = 32 MiB)");
  // 33 MiB: the two sizes must read differently, not "32 MiB, more than 32 MiB".
  ASSERT_EQ(::truncate(huge.c_str(), static_cast<off_t>(33) * 1024 * 1024), 0);
  f = TrajectoryFile::load(model(), huge);
  ASSERT_FALSE(f);
  EXPECT_CONTAINS(f.error(), "34603008 bytes (33.0 MiB), more than");
  std::remove(huge.c_str());
}

// The time span is bounded by what a motion may last before any sample is taken: a file
// spanning 1e15 s (or 1e4 s) would otherwise be sampled for hours (or 14 s) on the
// supervisor. Refused at the row that passes the limit, naming it.
TEST(TrajectoryFile, RefusesASpanLongerThanAMotionMayLastAtItsRow) {
  for (const double last : {1e15, 1e4, 120.5}) {
    // A check period of a tenth of the span keeps the unbounded code fast enough to show
    // that it accepted the file.
    FileLimits coarse;
    coarse.check_period = last / 10.0;
    const std::string csv = "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n" + std::to_string(last) + ",0,0,0.8,0,0,0\n";
    std::string e = error_of(csv, coarse);
    EXPECT_CONTAINS(e, "test.csv:3:");
    EXPECT_CONTAINS(e, "more than the 120 s a motion may last");
    e = error_of(csv);  // the default limits: refused as quickly
    EXPECT_CONTAINS(e, "test.csv:3:");
    EXPECT_CONTAINS(e, "more than the 120 s a motion may last");
  }
  // The limit is the caller's (the daemon passes its motion limit), measured from the first row.
  FileLimits lim;
  lim.max_duration = 2.0;
  EXPECT_CONTAINS(error_of("5,0,0,0.8,0,0,0\n6,0,0,0.8,0,0,0\n7.5,0,0,0.8,0,0,0\n", lim),
                  "test.csv:3: time 7.5 s is 2.5 s after the first row (line 1), more than the 2 s a motion may last");
  EXPECT_TRUE(TrajectoryFile::parse(model(), "5,0,0,0.8,0,0,0\n7,0,0,0.8,0,0,0\n", lim));
  lim.max_duration = std::numeric_limits<double>::infinity();
  EXPECT_CONTAINS(error_of("0,0,0,0.8,0,0,0\n1,0,0,0.8,0,0,0\n", lim), "file limits must be finite and > 0");
}

// Rows closer than the check period cannot be checked between them (the interpolant's
// inside went unsampled: a 1 mm step in 1e-160 s was accepted), and in 1e-300 s the rates
// overflowed into "TCP speed -nan m/s". Refused, naming the rows and the step.
TEST(TrajectoryFile, RefusesRowsCloserThanTheCheckPeriod) {
  for (const char* t1 : {"1e-300", "1e-160", "1e-5"}) {
    const std::string e = error_of(std::string("t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n") + t1 + ",0.001,0,0.8,0,0,0\n");
    EXPECT_CONTAINS(e, "test.csv:3: time step ");
    EXPECT_CONTAINS(e, "after line 2 is shorter than the check period 0.00025 s");
    EXPECT_EQ(e.find("nan"), std::string::npos) << e;
  }
  // Rows a control period apart (what `pkmctl record` writes) are fine, and so are rows a
  // check period apart whose decimal time stamps differ from it by round-off.
  for (const double step : {0.0005, 0.00025}) {
    std::string csv;
    char row[64];
    for (int i = 0; i <= 2000; ++i) {
      std::snprintf(row, sizeof row, "%.5f,0,0,0.8,0,0,0\n", 100.0 + i * step);
      csv += row;
    }
    const auto f = TrajectoryFile::parse(model(), csv);
    EXPECT_TRUE(f) << f.error();
  }
}

// A segment as short as the check period is still sampled inside: rest at both rows, so
// sampling only its ends saw no motion at all.
TEST(TrajectoryFile, SamplesInsideEveryShortSegment) {
  // 0.1 mm in 0.25 ms between rows at rest: 0.75 m/s at the middle, above a 0.5 m/s limit.
  FileLimits lim;
  lim.max_linear_velocity = 0.5;
  lim.max_linear_acceleration = 1e9;
  const std::string e = error_of("0,0,0,0.8,0,0,0\n0.00025,0.0001,0,0.8,0,0,0\n", lim);
  EXPECT_CONTAINS(e, "test.csv:1-2: TCP speed");
}

TEST(TrajectoryFile, AcceptsALeadingByteOrderMark) {
  auto f = TrajectoryFile::parse(model(), std::string("\xEF\xBB\xBF") + kSmall);
  ASSERT_TRUE(f) << f.error();
  EXPECT_EQ(f->rows(), 4u);
  // Elsewhere it is no number: named as the byte order mark, not shown as an invisible
  // character in front of the field.
  const std::string e = error_of(
      "0,0,0,0.8,0,0,0\n\xEF\xBB\xBF"
      "1,0,0,0.8,0,0,0\n");
  EXPECT_CONTAINS(e, "test.csv:2:1: UTF-8 byte order mark");
}

// A NUL or another control byte is named with its line and column; no message carries the
// byte itself (a NUL cut "not a number: '" short wherever the text went through c_str()).
TEST(TrajectoryFile, RefusesControlBytesNamingLineAndColumn) {
  const std::string head = "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n";
  std::string e = error_of(head + std::string("0.5,0.01,0,0.8,0,\0,0\n", 21));
  EXPECT_CONTAINS(e, "test.csv:3:18: control byte 0x00 (NUL)");
  EXPECT_EQ(e.find('\0'), std::string::npos);
  e = error_of(head + "0.5,0.01,0,0.8,0,0,0 # esc \x1b[2J\n");
  EXPECT_CONTAINS(e, "test.csv:3:28: control byte 0x1B");
  e = error_of(head + "0.5,0.01,0,0.8,0,0,\x7f\n");
  EXPECT_CONTAINS(e, "test.csv:3:20: control byte 0x7F");
  // Tabs and CRLF line ends are whitespace, as before.
  EXPECT_TRUE(TrajectoryFile::parse(model(), "0,\t0,0,0.8,0,0,0\r\n1,0,0,0.8,0,0,0\r\n"));
  // Bytes above ASCII in a field are shown escaped, not raw.
  e = error_of(head + "0.5,0.01,0,0.8,0,0,\xff\n");
  EXPECT_CONTAINS(e, "not a number: '\\xFF'");
  // A path with a NUL would be opened cut short at it.
  auto f = TrajectoryFile::load(model(), std::string("/etc/passwd\0.csv", 16));
  ASSERT_FALSE(f);
  EXPECT_CONTAINS(f.error(), "/etc/passwd\\x00.csv: the file name contains a NUL byte");
}

// Refusals quote a few dozen bytes of what they refuse, whatever its length: a first line of
// 'a' and 32 MiB of 0xff was quoted whole (a 128 MiB message, 168 MB as a reply line); a field
// of 1 MiB the same; a line of 16 million commas is counted, never split into 16 million
// fields; a name of 4000 bytes is shown by its head and tail.
TEST(TrajectoryFile, ARefusalQuotesAFewDozenBytesWhateverTheInput) {
  const std::size_t big = kMaxFileBytes - 100;
  std::string header(1, 'a');  // (appended: gcc 12 warns about a + std::string(n, c) here)
  header.append(big - 20, '\xff').append("\n0,0,0,0.8,0,0,0\n");
  std::string e = error_of(header);
  EXPECT_CONTAINS(e, "test.csv:1: header must be 't,x,y,z,a,b,c', got 'a\\xFF\\xFF");
  EXPECT_CONTAINS(e, "... (" + std::to_string(big - 19) + " bytes)");
  EXPECT_LT(e.size(), 400u);
  header.clear();
  header.shrink_to_fit();

  const std::string head = "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n";
  const auto row = [&](const std::string& start, std::size_t n, char c) {
    std::string r = head;
    r.append(start).append(n, c).append("\n");
    return r;
  };
  e = error_of(row("0.5,0,0,0.8,0,0,", 1 << 20, '\xff'));
  EXPECT_CONTAINS(e, "test.csv:3: column 'c': not a number: '\\xFF");
  EXPECT_LT(e.size(), 400u);
  e = error_of(row("0.5,0,0,0.8,0,0,1e", 1 << 20, '9'));
  EXPECT_LT(e.size(), 400u) << e.substr(0, 400);

  e = error_of(row("", 16u << 20, ','));
  EXPECT_CONTAINS(e, "test.csv:3: expected 7 columns t,x,y,z,a,b,c, found " + std::to_string((16u << 20) + 1));
  EXPECT_LT(e.size(), 400u);

  std::string name = "/srv/";
  name.append(4000, '\x01').append("/end.csv");
  auto f = TrajectoryFile::parse(model(), "x\n", {}, name);
  ASSERT_FALSE(f);
  EXPECT_LT(f.error().size(), 1200u) << f.error().substr(0, 1200);
  EXPECT_CONTAINS(f.error(), "/end.csv:1: header must be");
  EXPECT_CONTAINS(f.error(), "bytes left out");
}

// A single long line (a row of 4 MiB) keeps the supervisor alive while it is scanned: the
// keep-alive counted rows only, and a one-row file called it not at all.
TEST(TrajectoryFile, ALongLineKeepsTheSupervisorAliveWhileItIsScanned) {
  int calls = 0;
  const KeepAlive alive = [&] { ++calls; };
  std::string text = "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0 #";
  text.append(4u << 20, 'x').append("\n");
  auto f = TrajectoryFile::parse(model(), text, {}, "long.csv", alive);
  ASSERT_FALSE(f);
  EXPECT_GE(calls, 8) << "4 MiB scanned with " << calls << " keep-alive calls";
}

}  // namespace
}  // namespace pkmd
