// SPDX-License-Identifier: Apache-2.0
// The recording reader: the recorder's layout read back exactly; every malformed, truncated
// or non-consecutive file refused naming file, line and reason; special files refused.
#include "pkmd/identification/recording.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <string>

#include "pkmd/control/recording_format.hpp"
#include "temp_dir.hpp"

namespace pkmd::ident {
namespace {

Recording small(std::size_t rows = 5) {
  Recording r;
  for (std::size_t k = 0; k < rows; ++k) {
    StrutVec q = StrutVec::Constant(0.9 + 1e-6 * static_cast<double>(k)), i = StrutVec::Constant(0.1);
    i(2) = -1.0 / 3.0;
    append_row(r, 0.0005 * static_cast<double>(k), k == 0 ? "holding" : "moving", "decoupled", q, q, i, 0x3f, 7 + k);
  }
  return r;
}

// Row k (0-based) of the CSV text replaced.
std::string with_row(const std::string& csv, std::size_t row, const std::string& line) {
  std::size_t pos = 0;
  for (std::size_t k = 0; k <= row; ++k) pos = csv.find('\n', pos) + 1;
  const std::size_t end = csv.find('\n', pos);
  return csv.substr(0, pos) + line + csv.substr(end);
}

std::string refusal(const std::string& text) {
  try {
    (void)parse_recording(text, "rec.csv");
  } catch (const Refusal& r) {
    return r.what();
  }
  return "accepted";
}

TEST(Recording, RoundTripsExactly) {
  const Recording r = small();
  const Recording b = parse_recording(recording_csv(r), "rec.csv");
  ASSERT_EQ(b.size(), r.size());
  for (std::size_t k = 0; k < r.size(); ++k) {
    EXPECT_EQ(b.t[k], r.t[k]);
    EXPECT_EQ(b.q[k], r.q[k]);
    EXPECT_EQ(b.current[k], r.current[k]);  // -1/3 to the last bit
    EXPECT_EQ(b.cycle[k], r.cycle[k]);
  }
  EXPECT_TRUE(b.usable(0));
  EXPECT_EQ(b.where(3), "rec.csv:5");
}

// Every column names its unit; the recorder's header is exactly this (docs/recordings.md).
TEST(Recording, TheHeaderNamesEveryUnit) {
  EXPECT_EQ(recording::header(),
            "t_s,state,mode,qd1_m,qd2_m,qd3_m,qd4_m,qd5_m,qd6_m,q1_m,q2_m,q3_m,q4_m,q5_m,q6_m,e1_m,e2_m,e3_m,e4_m,e5_m,"
            "e6_m,i1_A,i2_A,i3_A,i4_A,i5_A,i6_A,fresh,cycle");
  EXPECT_EQ(recording::legacy_header(),
            "t_s,state,mode,qd1,qd2,qd3,qd4,qd5,qd6,q1,q2,q3,q4,q5,q6,e1,e2,e3,e4,e5,e6,i1,i2,i3,i4,i5,i6,fresh,cycle");
  EXPECT_TRUE(recording_csv(small()).starts_with(recording::header() + "\n"));
}

// Recordings of earlier versions (no units in the names, the same columns) are read as they
// were, and messages name their columns as the file does.
TEST(Recording, ReadsTheLegacyHeader) {
  const Recording r = small();
  std::string csv = recording_csv(r);
  csv.replace(0, recording::header().size(), recording::legacy_header());
  const Recording b = parse_recording(csv, "old.csv");
  ASSERT_EQ(b.size(), r.size());
  for (std::size_t k = 0; k < r.size(); ++k) {
    EXPECT_EQ(b.t[k], r.t[k]);
    EXPECT_EQ(b.q_d[k], r.q_d[k]);
    EXPECT_EQ(b.q[k], r.q[k]);
    EXPECT_EQ(b.current[k], r.current[k]);
    EXPECT_EQ(b.fresh[k], r.fresh[k]);
    EXPECT_EQ(b.cycle[k], r.cycle[k]);
  }
  std::string line = "0.0015,moving,decoupled";
  for (int k = 0; k < 24; ++k) line += k == 8 ? ",abc" : ",0.9";
  line += ",63,10";
  const std::string bad = refusal(with_row(csv, 3, line));
  EXPECT_NE(bad.find("rec.csv:5: column q3: 'abc' is not a number"), std::string::npos) << bad;
  // Written again, it has today's header.
  EXPECT_TRUE(recording_csv(b).starts_with(recording::header() + "\n"));
}

// Half of each is neither layout: refused, naming both.
TEST(Recording, RefusesAHeaderMixingTheLayouts) {
  std::string csv = recording_csv(small());
  const std::size_t at = csv.find("e1_m");
  ASSERT_NE(at, std::string::npos);
  csv.replace(at, 4, "e1");
  const std::string why = refusal(csv);
  EXPECT_NE(why.find("rec.csv:1: not a pkmd recording"), std::string::npos) << why;
  EXPECT_NE(why.find("without the units"), std::string::npos) << why;
}

TEST(Recording, RefusesAWrongHeader) {
  std::string csv = recording_csv(small());
  csv.replace(0, 3, "time");
  EXPECT_NE(refusal(csv).find("rec.csv:1: not a pkmd recording"), std::string::npos) << refusal(csv);
}

TEST(Recording, RefusesATruncatedLastLine) {
  std::string csv = recording_csv(small());
  csv.resize(csv.size() - 10);
  EXPECT_NE(refusal(csv).find("rec.csv:6: truncated"), std::string::npos) << refusal(csv);
}

TEST(Recording, RefusesANonNumberAndANaN) {
  const std::string csv = recording_csv(small());
  std::string line = "0.0015,moving,decoupled";
  for (int k = 0; k < 24; ++k) line += k == 8 ? ",abc" : ",0.9";
  line += ",63,10";
  EXPECT_NE(refusal(with_row(csv, 3, line)).find("rec.csv:5: column q3_m: 'abc' is not a number"), std::string::npos)
      << refusal(with_row(csv, 3, line));
  std::string nan_line = "0.0015,moving,decoupled";
  for (int k = 0; k < 24; ++k) nan_line += k == 20 ? ",nan" : ",0.9";
  nan_line += ",63,10";
  EXPECT_NE(refusal(with_row(csv, 3, nan_line)).find("rec.csv:5: column i3_A: 'nan' is not finite"), std::string::npos)
      << refusal(with_row(csv, 3, nan_line));
}

TEST(Recording, RefusesWrongFieldCounts) {
  const std::string csv = recording_csv(small());
  EXPECT_NE(refusal(with_row(csv, 2, "0.001,moving")).find("rec.csv:4: 2 fields, expected 29"), std::string::npos);
  EXPECT_NE(refusal(with_row(csv, 2, "")).find("rec.csv:4: 1 fields, expected 29 (empty line)"), std::string::npos);
}

TEST(Recording, RefusesGaps) {
  Recording r = small(6);
  r.cycle[4] += 2;
  for (std::size_t k = 5; k < r.size(); ++k) r.cycle[k] += 2;
  EXPECT_NE(refusal(recording_csv(r)).find("rec.csv:6: gap: cycle 13 follows cycle 10"), std::string::npos)
      << refusal(recording_csv(r));
  Recording s = small(6);
  for (std::size_t k = 3; k < s.size(); ++k) s.t[k] += 0.001;  // 2 periods more
  EXPECT_NE(refusal(recording_csv(s)).find("rec.csv:5: gap: t steps by 1.5 ms"), std::string::npos)
      << refusal(recording_csv(s));
  Recording u = small(6);
  u.t[2] = u.t[1];
  EXPECT_NE(refusal(recording_csv(u)).find("rec.csv:4: t = "), std::string::npos) << refusal(recording_csv(u));
}

TEST(Recording, RefusesAnotherRate) {
  const std::string csv = recording_csv(small());
  RecordingOptions o;
  o.period = 0.002;  // a 500 Hz config
  try {
    (void)parse_recording(csv, "rec.csv", o);
    FAIL();
  } catch (const Refusal& r) {
    EXPECT_NE(std::string(r.what()).find("rec.csv:3: t steps by 0.5 ms, less than half"), std::string::npos)
        << r.what();
  }
}

TEST(Recording, RefusesHeaderOnlyAndLongLines) {
  EXPECT_NE(refusal(recording::header() + "\n").find("no rows"), std::string::npos);
  EXPECT_NE(refusal(recording::header() + "\n" + std::string(5000, '1') + "\n").find("longer than 4096"),
            std::string::npos);
}

TEST(Recording, LongestHoldingOrMovingRun) {
  Recording r = small(10);
  r.state_names.push_back("disabled");
  r.state[3] = 2;
  const RowRange rr = usable_rows(r);
  EXPECT_EQ(rr.begin, 4u);
  EXPECT_EQ(rr.end, 10u);
  EXPECT_EQ(rr.dropped, 4u);
}

TEST(Recording, ReadsFilesAndRefusesSpecialOnes) {
  const test::TempDir dir("recording-test");
  const std::string path = dir.write("rec.csv", recording_csv(small()));
  EXPECT_EQ(read_recording(path).size(), 5u);
  const std::string fifo = dir.file("fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  try {
    (void)read_recording(fifo);
    FAIL();
  } catch (const Refusal& r) {
    EXPECT_NE(std::string(r.what()).find("not a regular file"), std::string::npos) << r.what();
  }
  const std::string link = dir.file("link");
  ASSERT_EQ(::symlink("/dev/zero", link.c_str()), 0);
  EXPECT_THROW((void)read_recording(link), Refusal);
  RecordingOptions o;
  o.max_bytes = 100;
  try {
    (void)read_recording(path, o);
    FAIL();
  } catch (const Refusal& r) {
    EXPECT_NE(std::string(r.what()).find("more than"), std::string::npos) << r.what();
  }
  EXPECT_THROW((void)read_recording(dir.file("missing")), Refusal);
}

}  // namespace
}  // namespace pkmd::ident
