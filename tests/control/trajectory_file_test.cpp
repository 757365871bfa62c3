// CSV playback: parsing (header, comments, blank lines, CRLF), C2 quintic Hermite
// interpolation through the rows, rest at the ends, and refusals that name the line.
#include "pkmd/control/trajectory_file.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "independent.hpp"
#include "pkmd/control/point_to_point.hpp"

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

#define EXPECT_CONTAINS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << (haystack)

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
  EXPECT_CONTAINS(f.error(), "more than a trajectory file may have (32 MiB)");
  std::remove(huge.c_str());
}

}  // namespace
}  // namespace pkmd
