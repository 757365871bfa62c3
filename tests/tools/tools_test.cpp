// SPDX-License-Identifier: Apache-2.0
// The command-line tools as users call them: their JSON against the library, their exit
// codes and messages on bad input.
#include <gtest/gtest.h>

#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "pkmd/dynamics/actuator_space.hpp"
#include "pkmd/dynamics/inverse_dynamics.hpp"
#include "pkmd/dynamics/mass_matrix.hpp"
#include "temp_dir.hpp"

using namespace pkmd;
using nlohmann::json;

namespace {

struct Proc {
  int status;
  std::string out;
};

Proc run(const std::string& cmd) {
  Proc r{0, {}};
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) r.out += buf.data();
  const int rc = pclose(p);
  r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  return r;
}

// stdout alone in out, stderr in err: for --json, whose stdout must parse whatever else is said.
Proc run_split(const std::string& cmd, std::string& err) {
  const std::string err_file = testing::TempDir() + "/tools_test_stderr." + std::to_string(::getpid());
  const Proc r = [&] {
    Proc p{0, {}};
    FILE* f = popen((cmd + " 2>" + err_file).c_str(), "r");
    std::array<char, 4096> buf{};
    std::size_t n = 0;
    while ((n = std::fread(buf.data(), 1, buf.size(), f)) > 0) p.out.append(buf.data(), n);
    const int rc = pclose(f);
    p.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    return p;
  }();
  std::ifstream in(err_file);
  std::ostringstream ss;
  ss << in.rdbuf();
  err = ss.str();
  std::remove(err_file.c_str());
  return r;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// A directory of its own per test, removed at the end (tests of several engineers share /tmp).
using Scratch = pkmd::test::TempDir;

// Shell-quoted, so file names with any byte reach the tool as they are.
std::string sq(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// A recording as `pkmctl record` writes it, the units in the column names:
// t_s,state,mode,qd1_m..6,q1_m..6,e1_m..6,i1_A..6,fresh (without the cycle: the report reads by name).
const std::string kRecordingHeader =
    "t_s,state,mode,qd1_m,qd2_m,qd3_m,qd4_m,qd5_m,qd6_m,q1_m,q2_m,q3_m,q4_m,q5_m,q6_m,e1_m,e2_m,e3_m,e4_m,e5_m,e6_m,"
    "i1_A,i2_A,i3_A,i4_A,i5_A,i6_A,fresh\n";
// The same as recordings of earlier versions name the columns (without the units).
const std::string kLegacyRecordingHeader =
    "t_s,state,mode,qd1,qd2,qd3,qd4,qd5,qd6,q1,q2,q3,q4,q5,q6,e1,e2,e3,e4,e5,e6,i1,i2,i3,i4,i5,i6,fresh\n";

// One cycle in `state`: q = 0.5 m, the error of drive j is `scale` * j um, currents 0.1 A.
std::string recording_row(int k, const std::string& mode = "pid", const std::string& state = "moving",
                          double scale = 1.0) {
  char t[32];
  std::snprintf(t, sizeof t, "%.4f", 0.0005 * k);
  std::string r = std::string(t) + "," + state + "," + mode;
  for (int j = 1; j <= 6; ++j) r += ",0.5";
  for (int j = 1; j <= 6; ++j) r += ",0.5";
  for (int j = 1; j <= 6; ++j) {
    char e[32];
    std::snprintf(e, sizeof e, ",%.9g", scale * j * 1e-6);
    r += e;
  }
  for (int j = 1; j <= 6; ++j) r += ",0.1";
  return r + ",63\n";
}

std::string recording(int rows, const std::string& mode = "pid", double scale = 1.0) {
  std::string s = kRecordingHeader;
  for (int k = 0; k < rows; ++k) s += recording_row(k, mode, "moving", scale);
  return s;
}

const std::string kConfig = std::string(" --config ") + PKMD_SOURCE_DIR + "/config/palida.yaml";

}  // namespace

TEST(PkmModel, MassMatrixJsonMatchesTheLibrary) {
  const Proc r =
      run(std::string(PKM_MODEL) + " mass-matrix" + kConfig + " --pose 0.05 -0.02 0.82 0.05 -0.03 0.1 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const json j = json::parse(r.out);
  const Model model = make_model(default_machine());
  Pose p;
  p << 0.05, -0.02, 0.82, 0.05, -0.03, 0.1;
  IkData<double> ik;
  inverse_kinematics(model, p, ik);
  Mat6 M;
  mass_matrix(model, ik, M);
  ActuatorSpace as;
  as.compute(actuator_jacobian(ik), 1e-3);
  const Mat6 Mq = as.mass_matrix(M), Jq = actuator_jacobian(ik);
  ASSERT_EQ(j["q"].size(), 6u);
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(j["q"][i].get<double>(), ik.q(i), 1e-12);
    ASSERT_EQ(j["M"][i].size(), 6u);
    for (int c = 0; c < 6; ++c) {
      EXPECT_NEAR(j["M"][i][c].get<double>(), M(i, c), 1e-12);
      EXPECT_NEAR(j["Mq"][i][c].get<double>(), Mq(i, c), 1e-9);
      EXPECT_NEAR(j["Jq"][i][c].get<double>(), Jq(i, c), 1e-12);
    }
  }
}

TEST(PkmModel, InverseDynamicsJsonMatchesTheLibrary) {
  const Proc r = run(std::string(PKM_MODEL) + " inverse-dynamics" + kConfig +
                     " --pose 0 0 0.8 0 0 0 --twist 0.5 0 0.3 0 0.1 0 --accel 2 1 -3 0 0 0.5 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const json j = json::parse(r.out);
  const Model model = make_model(default_machine());
  IkData<double> ik;
  inverse_kinematics(model, model.machine.home_pose, ik);
  Twist tw;
  tw << 0.5, 0, 0.3, 0, 0.1, 0;
  Vec6 acc;
  acc << 2, 1, -3, 0, 0, 0.5;
  const Vec6 Q = inverse_dynamics(model, ik, tw, acc);
  ActuatorSpace as;
  as.compute(actuator_jacobian(ik), 1e-3);
  const StrutVec f = as.strut_forces(Q);
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(j["Q"][i].get<double>(), Q(i), 1e-9);
    EXPECT_NEAR(j["f"][i].get<double>(), f(i), 1e-9);
  }
  // Consistency the tool must show: J_q^T f = Q.
  Vec6 back = actuator_jacobian(ik).transpose() * f;
  EXPECT_LT((back - Q).norm(), 1e-9 * Q.norm());
}

TEST(PkmModel, UnreachablePoseIsAClearErrorAndNonZeroExit) {
  const Proc r = run(std::string(PKM_MODEL) + " mass-matrix --pose 0 0 0.3 0 0 0 --json");
  EXPECT_EQ(r.status, 1);  // the operation ran and failed
  EXPECT_NE(r.out.find("strut shorter than its stroke limit"), std::string::npos) << r.out;
}

TEST(PkmModel, BadConfigNamesFileLineAndKey) {
  const std::string bad = testing::TempDir() + "/bad.yaml";
  FILE* f = std::fopen(bad.c_str(), "w");
  std::fputs("machine:\n  gravity: [0, 0]\n", f);
  std::fclose(f);
  const Proc r = run(std::string(PKM_MODEL) + " summary --config " + bad);
  EXPECT_EQ(r.status, 78);  // EX_CONFIG
  EXPECT_NE(r.out.find(bad), std::string::npos) << r.out;
}

TEST(PkmModel, OpcountJsonHasTheStagesAndMeetsTheTarget) {
  const Proc r = run(std::string(PKM_MODEL) + " opcount" + kConfig + " --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const json j = json::parse(r.out);
  ASSERT_EQ(j["stages"].size(), 5u);
  std::uint64_t sum = 0;
  for (const auto& s : j["stages"]) {
    for (const char* k : {"name", "add", "mul", "div", "sqrt", "trig"}) EXPECT_TRUE(s.contains(k)) << k;
    sum += s["add"].get<std::uint64_t>() + s["mul"].get<std::uint64_t>() + s["div"].get<std::uint64_t>();
  }
  const auto& t = j["total"];
  EXPECT_EQ(sum, t["add"].get<std::uint64_t>() + t["mul"].get<std::uint64_t>() + t["div"].get<std::uint64_t>());
  EXPECT_LE(sum, 1000u);
}

TEST(PkmModel, HelpOnEveryCommand) {
  for (const char* sub : {"", " mass-matrix", " inverse-dynamics", " opcount", " inertia-path", " summary"}) {
    const Proc r = run(std::string(PKM_MODEL) + sub + " --help");
    EXPECT_EQ(r.status, 0) << sub;
    EXPECT_NE(r.out.find("--config"), std::string::npos) << sub;
  }
}

TEST(PkmSim, JsonReportHasEveryDriveAndNoFaults) {
  const Proc r = run(std::string(PKM_SIM) + kConfig + " --mode decoupled --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const json j = json::parse(r.out);
  EXPECT_EQ(j["mode"], "decoupled");
  for (const char* k : {"rms_error_um", "max_error_um", "max_current_a"}) ASSERT_EQ(j[k].size(), 6u) << k;
  EXPECT_TRUE(j["faults"].empty());
  for (int i = 0; i < 6; ++i) EXPECT_LE(j["rms_error_um"][i].get<double>(), j["max_error_um"][i].get<double>());
}

// pkmd --check: the default layout fits (69.5 % per bus: the cyclic frames and the statusword
// TPDOs at their inhibit time's rate); at 500 kbit/s the same frames need 139 % of a cycle
// and the layout is refused with the budget printed.
TEST(PkmdCheck, BudgetOfTheDefaultLayoutAndARefusal) {
  const Proc ok = run(std::string(PKMD) + " --check --json" + kConfig);
  ASSERT_EQ(ok.status, 0) << ok.out;
  const json j = json::parse(ok.out);
  ASSERT_EQ(j["buses"].size(), 3u);
  for (const auto& b : j["buses"]) {
    EXPECT_EQ(b["frames_per_cycle"], 4);
    EXPECT_DOUBLE_EQ(b["bits_per_cycle"].get<double>(), 55 + 2 * 95 + 95 + 2 * 75 / 20.0);
    EXPECT_NEAR(b["load"].get<double>(), 347.5 / 500.0, 1e-12);
  }
  std::ifstream in(std::string(PKMD_SOURCE_DIR) + "/config/palida.yaml");
  std::ostringstream text;
  text << in.rdbuf();
  std::string slow = text.str();
  for (std::size_t at; (at = slow.find("bitrate: 1.0e6")) != std::string::npos;) slow.replace(at, 14, "bitrate: 5.0e5");
  const std::string path = testing::TempDir() + "/slow-buses.yaml";
  std::ofstream(path) << slow;
  const Proc refused = run(std::string(PKMD) + " --check --config " + path);
  EXPECT_EQ(refused.status, 78) << refused.out;  // EX_CONFIG, as an invalid config
  EXPECT_NE(refused.out.find("REFUSED"), std::string::npos) << refused.out;
  EXPECT_NE(refused.out.find("139.0 %"), std::string::npos) << refused.out;
}

// ---- pkm-report -------------------------------------------------------------------------

TEST(PkmReport, TableAndJsonFromARecording) {
  const Scratch s;
  const std::string rec = s.write("run-pid.csv", recording(10));
  const Proc r = run(std::string(PKM_REPORT) + " --json " + sq(rec));
  ASSERT_EQ(r.status, 0) << r.out;
  const json j = json::parse(r.out);
  ASSERT_EQ(j["runs"].size(), 1u);
  EXPECT_EQ(j["runs"][0]["mode"], "pid");
  EXPECT_EQ(j["runs"][0]["cycles"], 10);
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(j["runs"][0]["rms_error_um"][i].get<double>(), i + 1, 1e-6);
    EXPECT_NEAR(j["runs"][0]["max_error_um"][i].get<double>(), i + 1, 1e-6);
  }
}

// File names are bytes: one that is not UTF-8 is still reported (as U+FFFD) in the JSON.
TEST(PkmReport, JsonOfAFileNameThatIsNotUtf8IsWrittenNotAborted) {
  const Scratch s;
  const std::string rec = s.write("run-\xff\xfe.csv", recording(10));
  std::string err;
  const Proc r = run_split(std::string(PKM_REPORT) + " --json " + sq(rec), err);
  ASSERT_EQ(r.status, 0) << r.out << err;
  const json j = json::parse(r.out);
  EXPECT_TRUE(contains(j["runs"][0]["file"].get<std::string>(), "run-\xef\xbf\xbd")) << r.out;
}

TEST(PkmReport, BadCellsAreRefusedNamingFileLineAndColumn) {
  const Scratch s;
  struct Case {
    int column;  // 1-based
    std::string cell;
  };
  const std::vector<Case> cases = {{16, "abc"}, {16, "nan"},  {16, "inf"}, {16, "-inf"}, {16, "1e400"},
                                   {16, ""},    {16, "1.5x"}, {1, "NaN"},  {1, "t"},     {10, "inf"},
                                   {22, "0x"},  {3, "fast"},  {3, "\xff"}};
  for (const auto& c : cases) {
    std::string row = recording_row(1);
    std::vector<std::string> cells;
    std::stringstream ss(row.substr(0, row.size() - 1));
    for (std::string cell; std::getline(ss, cell, ',');) cells.push_back(cell);
    cells[static_cast<std::size_t>(c.column - 1)] = c.cell;
    std::string bad;
    for (std::size_t i = 0; i < cells.size(); ++i) bad += (i ? "," : "") + cells[i];
    const std::string rec = s.write("bad.csv", kRecordingHeader + recording_row(0) + bad + "\n" + recording_row(2));
    const Proc r = run(std::string(PKM_REPORT) + " --json " + sq(rec));
    SCOPED_TRACE("column " + std::to_string(c.column) + " = '" + c.cell + "'");
    EXPECT_EQ(r.status, 1) << r.out;
    EXPECT_TRUE(contains(r.out, rec + ":3: column " + std::to_string(c.column) + " (")) << r.out;
    EXPECT_FALSE(contains(r.out, "{")) << r.out;
  }
  // A refused recording changes nothing: no figure directory either.
  const std::string rec = s.write("bad.csv", kRecordingHeader + recording_row(0) + "x\n");
  EXPECT_EQ(run(std::string(PKM_REPORT) + " --plot " + sq(s.file("plots")) + " " + sq(rec)).status, 1);
  EXPECT_FALSE(std::filesystem::exists(s.file("plots")));
}

TEST(PkmReport, ShortOrLongRowsAreRefusedNamingTheLine) {
  const Scratch s;
  std::string row = recording_row(1);
  const std::string shorter = row.substr(0, row.rfind(',')) + "\n", longer = row.substr(0, row.size() - 1) + ",7\n";
  for (const std::string& bad : {shorter, longer, std::string("\n")}) {
    const std::string rec = s.write("rows.csv", kRecordingHeader + recording_row(0) + bad + recording_row(2));
    const Proc r = run(std::string(PKM_REPORT) + " " + sq(rec));
    EXPECT_EQ(r.status, 1) << r.out;
    EXPECT_TRUE(contains(r.out, rec + ":3: ")) << r.out;
    EXPECT_TRUE(contains(r.out, "28")) << r.out;  // the header's count
  }
}

// The recorder may change the order or add columns: read by name, ignore what is unknown.
TEST(PkmReport, ColumnsAreReadByTheirHeaderName) {
  const Scratch s;
  // e1..e6 first, then an unknown column, then the rest in another order.
  std::string text = "e1,e2,e3,e4,e5,e6,extra,mode,state,t_s,fresh\n";
  for (int k = 0; k < 10; ++k) {
    for (int j = 1; j <= 6; ++j) text += std::to_string(2e-6 * j) + ",";
    text += "junk,feedforward,moving," + std::to_string(0.0005 * k) + ",63\n";
  }
  const std::string rec = s.write("reordered.csv", text);
  const Proc r = run(std::string(PKM_REPORT) + " --json " + sq(rec));
  ASSERT_EQ(r.status, 0) << r.out;
  const json j = json::parse(r.out);
  EXPECT_EQ(j["runs"][0]["mode"], "feedforward");
  EXPECT_EQ(j["runs"][0]["cycles"], 10);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(j["runs"][0]["rms_error_um"][i].get<double>(), 2.0 * (i + 1), 1e-6);
}

TEST(PkmReport, AMissingColumnIsNamed) {
  const Scratch s;
  for (const std::string gone : {"e4_m", "t_s", "state", "mode"}) {
    std::string header = kRecordingHeader, rows = recording(3);
    const std::string rec = s.write("missing.csv", [&] {
      // Drop the column from the header and every row.
      std::vector<std::string> names;
      std::stringstream hs(header.substr(0, header.size() - 1));
      for (std::string n; std::getline(hs, n, ',');) names.push_back(n);
      std::size_t at = 0;
      while (names[at] != gone) ++at;
      std::stringstream in(rows);
      std::string out;
      for (std::string line; std::getline(in, line);) {
        std::vector<std::string> c;
        std::stringstream ls(line);
        for (std::string cell; std::getline(ls, cell, ',');) c.push_back(cell);
        c.erase(c.begin() + static_cast<std::ptrdiff_t>(at));
        for (std::size_t i = 0; i < c.size(); ++i) out += (i ? "," : "") + c[i];
        out += "\n";
      }
      return out;
    }());
    const Proc r = run(std::string(PKM_REPORT) + " " + sq(rec));
    EXPECT_EQ(r.status, 1) << gone << ": " << r.out;
    EXPECT_TRUE(contains(r.out, rec + ":1: ")) << r.out;
    EXPECT_TRUE(contains(r.out, "no column '" + gone + "'")) << r.out;
  }
}

TEST(PkmReport, ADirectoryOrAMissingFileIsAClearError) {
  const Scratch s;
  Proc r = run(std::string(PKM_REPORT) + " " + sq(s.path()));
  EXPECT_EQ(r.status, 66) << r.out;  // EX_NOINPUT: it cannot be read as a recording
  EXPECT_TRUE(contains(r.out, s.path() + ": not a regular file")) << r.out;
  r = run(std::string(PKM_REPORT) + " " + sq(s.file("none.csv")));
  EXPECT_EQ(r.status, 66) << r.out;
  EXPECT_TRUE(contains(r.out, s.file("none.csv") + ": cannot read: No such file or directory")) << r.out;
}

// --plot naming a file (or under one) is refused before anything is printed.
TEST(PkmReport, PlotIntoAFileIsAClearErrorBeforeAnyOutput) {
  const Scratch s;
  const std::string rec = s.write("run.csv", recording(10));
  const std::string file = s.write("afile", "x");
  for (const std::string& dir : {file, file + "/sub"}) {
    std::string err;
    const Proc r = run_split(std::string(PKM_REPORT) + " --plot " + sq(dir) + " " + sq(rec), err);
    EXPECT_EQ(r.status, 73) << err;  // EX_CANTCREAT
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_TRUE(contains(err, "pkm-report: --plot " + dir + ": ")) << err;
    EXPECT_TRUE(contains(err, "not a directory")) << err;
  }
}

// gnuplot warns about the flat line of an error that is zero throughout (empty y range): on
// stderr, never in the JSON on stdout.
TEST(PkmReport, GnuplotMessagesNeverMixWithTheJson) {
  const Scratch s;
  const std::string rec = s.write("run.csv", recording(10, "decoupled", 0.0));
  std::string err;
  const Proc r = run_split(std::string(PKM_REPORT) + " --json --plot " + sq(s.file("plots")) + " " + sq(rec), err);
  ASSERT_EQ(r.status, 0) << r.out << err;
  EXPECT_TRUE(json::accept(r.out)) << r.out;
  EXPECT_TRUE(contains(err, "empty y range")) << err;  // the warning itself is kept
  EXPECT_TRUE(std::filesystem::exists(s.file("plots/errors-drive1.png")));
}

// Without gnuplot on the PATH: a message that says so (never a SIGPIPE), exit 1.
TEST(PkmReport, MissingGnuplotIsAClearError) {
  const Scratch s;
  const std::string rec = s.write("run.csv", recording(10));
  std::filesystem::create_directory(s.file("empty-path"));
  std::string err;
  const Proc r = run_split(
      "PATH=" + sq(s.file("empty-path")) + " " + PKM_REPORT + " --plot " + sq(s.file("plots")) + " " + sq(rec), err);
  EXPECT_EQ(r.status, 1) << err;
  EXPECT_TRUE(contains(err, "pkm-report: no plot: gnuplot not found")) << err;
}

// Recordings of earlier versions (no units in the column names) are read as they were.
TEST(PkmReport, ReadsRecordingsOfEarlierVersions) {
  const Scratch s;
  std::string old = recording(10);
  old.replace(0, kRecordingHeader.size(), kLegacyRecordingHeader);
  const std::string rec_new = s.write("new.csv", recording(10)), rec_old = s.write("old.csv", old);
  const Proc a = run(std::string(PKM_REPORT) + " --json " + sq(rec_new)),
             b = run(std::string(PKM_REPORT) + " --json " + sq(rec_old));
  ASSERT_EQ(a.status, 0) << a.out;
  ASSERT_EQ(b.status, 0) << b.out;
  const json ja = json::parse(a.out), jb = json::parse(b.out);
  EXPECT_EQ(ja["runs"][0]["rms_error_um"], jb["runs"][0]["rms_error_um"]);
  EXPECT_EQ(jb["runs"][0]["cycles"], 10);
  // A bad cell is named by the file's own column name.
  const std::string bad = s.write(
      "old-bad.csv", kLegacyRecordingHeader + recording_row(0) + [] {
        std::string r = recording_row(1);
        const std::size_t at = r.find(",0.1");  // i1
        return r.replace(at, 4, ",x");
      }());
  const Proc c = run(std::string(PKM_REPORT) + " " + sq(bad));
  EXPECT_EQ(c.status, 1) << c.out;
  EXPECT_TRUE(contains(c.out, bad + ":3: column 22 (i1): not a number: 'x'")) << c.out;
  // Without either name: both are said.
  std::string no_e4 = kLegacyRecordingHeader;
  no_e4.replace(no_e4.find(",e4,"), 4, ",x4,");
  const Proc d = run(std::string(PKM_REPORT) + " " + sq(s.write("no-e4.csv", no_e4 + recording_row(0))));
  EXPECT_EQ(d.status, 1) << d.out;
  EXPECT_TRUE(contains(d.out, "no column 'e4_m' (or 'e4')")) << d.out;
}

// ---- pkm-report: flight records ---------------------------------------------------------------

// A synthetic flight record as the flight recorder writes it (the recording format, every
// number in its shortest form): `before` rows moving (the error of drive 3 growing to 10.5 mm,
// the following-error limit crossed), `stopping` rows of a controlled stop, then `after` rows
// faulted (the currents off). t from 61.5 s at 2 kHz; drive j's error j um + the ramp,
// current 0.1 j A.
namespace {
struct FlightRows {
  int before = 4000, stopping = 0, after = 600;
  bool with_cycle = true;
};
std::string flight_record(const FlightRows& f) {
  std::string s = kRecordingHeader.substr(0, kRecordingHeader.size() - 1) + (f.with_cycle ? ",cycle\n" : "\n");
  const int n = f.before + f.stopping + f.after;
  char b[64];
  for (int k = 0; k < n; ++k) {
    const std::string state = k < f.before ? "moving" : k < f.before + f.stopping ? "stopping" : "faulted";
    std::snprintf(b, sizeof b, "%.17g", 61.5 + 0.0005 * k);
    std::string r = std::string(b) + "," + state + ",decoupled";
    for (int j = 1; j <= 12; ++j) r += ",0.8";  // qd, q
    for (int j = 1; j <= 6; ++j) {
      double e = j * 1e-6;
      if (j == 3) e += 0.0105 * std::min(1.0, static_cast<double>(k) / f.before);
      std::snprintf(b, sizeof b, ",%.17g", e);
      r += b;
    }
    for (int j = 1; j <= 6; ++j) {
      std::snprintf(b, sizeof b, ",%.17g", state == "faulted" ? 0.0 : 0.1 * j);
      r += b;
    }
    r += ",63";
    if (f.with_cycle) {
      r += ',';  // appended, not "," + ...: GCC 12 warns falsely (-Wrestrict) on that
      r += std::to_string(123000 + k);
    }
    s += r;
    s += '\n';
  }
  return s;
}

const std::string kFlightName = "fault-20260102T030405.678Z-following_error.csv";  // as pkmd names it
}  // namespace

TEST(PkmReport, AFlightRecordIsSummarisedAroundTheFault) {
  const Scratch s;
  const std::string f = s.write(kFlightName, flight_record({}));
  const Proc r = run(std::string(PKM_REPORT) + " --json " + sq(f));
  ASSERT_EQ(r.status, 0) << r.out;
  const json j = json::parse(r.out);
  EXPECT_TRUE(j["runs"].empty());  // not a run: no table of a motion
  ASSERT_EQ(j["flight_records"].size(), 1u) << r.out;
  const json& fr = j["flight_records"][0];
  EXPECT_EQ(fr["cause"], "following_error");
  EXPECT_EQ(fr["utc"], "20260102T030405.678Z");
  EXPECT_EQ(fr["reference"], "faulted");
  EXPECT_EQ(fr["t_s"].get<double>(), 61.5 + 0.0005 * 4000);  // exactly the first faulted row's
  EXPECT_EQ(fr["line"], 4002);
  EXPECT_NEAR(fr["before_s"].get<double>(), 2.0, 1e-9);
  EXPECT_NEAR(fr["after_s"].get<double>(), 0.2995, 1e-9);
  EXPECT_EQ(fr["rows"], 4600);
  ASSERT_EQ(fr["states"].size(), 2u);
  EXPECT_EQ(fr["states"][0]["state"], "moving");
  EXPECT_NEAR(fr["states"][0]["t_rel_s"].get<double>(), -2.0, 1e-9);
  EXPECT_EQ(fr["states"][1]["state"], "faulted");
  EXPECT_EQ(fr["states"][1]["t_rel_s"].get<double>(), 0.0);
  EXPECT_NEAR(fr["max_error_before_um"][2].get<double>(), 10503.0, 1e-6);
  EXPECT_NEAR(fr["error_before_um"][2].get<double>(), 3.0 + 10500.0 * 3999 / 4000, 1e-6);  // the last cycle before
  EXPECT_NEAR(fr["max_current_A"][5].get<double>(), 0.6, 1e-12);
  EXPECT_NEAR(fr["current_before_A"][5].get<double>(), 0.6, 1e-12);  // the faulted rows have it off
  // The text says the same.
  const Proc t = run(std::string(PKM_REPORT) + " " + sq(f));
  ASSERT_EQ(t.status, 0) << t.out;
  EXPECT_TRUE(contains(t.out, "cause following_error, written 20260102T030405.678Z")) << t.out;
  EXPECT_TRUE(contains(t.out, "state faulted at t = 63.5000 s (line 4002)")) << t.out;
  EXPECT_TRUE(contains(t.out, "states: moving at -2.0000 s, faulted at 0.0000 s")) << t.out;
  EXPECT_TRUE(contains(t.out, "10503.0")) << t.out;
}

// The figure: the data file has the error and current per drive against t relative to the
// fault, and the marker (a vertical line, titled with the cause) exactly on the faulted row.
TEST(PkmReport, AFlightRecordsFigureMarksTheFault) {
  const Scratch s;
  const std::string f = s.write(kFlightName, flight_record({}));
  const std::string plots = s.file("plots");
  const Proc r = run(std::string(PKM_REPORT) + " --plot " + sq(plots) + " " + sq(f));
  ASSERT_EQ(r.status, 0) << r.out;
  const std::string stem = "flight-" + kFlightName.substr(0, kFlightName.size() - 4);
  EXPECT_TRUE(contains(r.out, "figure " + plots + "/" + stem + ".png")) << r.out;
  ASSERT_TRUE(std::filesystem::exists(plots + "/" + stem + ".png"));
  EXPECT_GT(std::filesystem::file_size(plots + "/" + stem + ".png"), 10000u);
  std::ifstream in(plots + "/" + stem + ".csv");
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line,
            "t_rel_s,e1_um,e2_um,e3_um,e4_um,e5_um,e6_um,i1_A,i2_A,i3_A,i4_A,i5_A,i6_A,faulted_e_hi,faulted_e_lo,"
            "faulted_i_hi,faulted_i_lo,stopping_e_hi,stopping_e_lo,stopping_i_hi,stopping_i_lo");
  int rows = 0, marked = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> c;
    std::stringstream ls(line);
    for (std::string cell; std::getline(ls, cell, ',');) c.push_back(cell);
    ASSERT_EQ(c.size(), 21u) << line;
    const bool at_fault = rows == 4000;
    if (at_fault) {
      EXPECT_EQ(c[0], "0");
      EXPECT_NEAR(std::stod(c[13]), 1.05 * 10503.0, 1e-6);  // the error panel's whole height
      EXPECT_EQ(std::stod(c[14]), -std::stod(c[13]));
      EXPECT_NEAR(std::stod(c[15]), 0.63, 1e-12);
    }
    for (int k = 13; k < 17; ++k) marked += c[static_cast<std::size_t>(k)] != "NaN";
    for (int k = 17; k < 21; ++k) EXPECT_EQ(c[static_cast<std::size_t>(k)], "NaN");  // no controlled stop
    ++rows;
  }
  EXPECT_EQ(rows, 4600);
  EXPECT_EQ(marked, 4);
}

// A controlled stop (category 1): the fault latched at the start of stopping, the drives
// disabled at rest: both moments marked, t = 0 at faulted. Cut off while braking (no faulted
// row in the window), the stop is t = 0.
TEST(PkmReport, AFlightRecordOfAControlledStopMarksTheStopToo) {
  const Scratch s;
  const std::string f = s.write("fault-20260102T030405Z-current_saturated.csv", flight_record({4000, 500, 100}));
  const Proc r = run(std::string(PKM_REPORT) + " --json " + sq(f));
  ASSERT_EQ(r.status, 0) << r.out;
  const json fr = json::parse(r.out)["flight_records"][0];
  EXPECT_EQ(fr["cause"], "current_saturated");
  EXPECT_EQ(fr["utc"], "20260102T030405Z");
  EXPECT_EQ(fr["reference"], "faulted");
  ASSERT_EQ(fr["states"].size(), 3u);
  EXPECT_EQ(fr["states"][1]["state"], "stopping");
  EXPECT_NEAR(fr["states"][1]["t_rel_s"].get<double>(), -0.25, 1e-9);
  const Proc p = run(std::string(PKM_REPORT) + " --plot " + sq(s.file("plots")) + " " + sq(f));
  ASSERT_EQ(p.status, 0) << p.out;
  std::ifstream in(s.file("plots/flight-fault-20260102T030405Z-current_saturated.csv"));
  std::string line;
  int stop_marks = 0, fault_marks = 0;
  for (int row = -1; std::getline(in, line); ++row) {
    if (row < 0) continue;
    std::vector<std::string> c;
    std::stringstream ls(line);
    for (std::string cell; std::getline(ls, cell, ',');) c.push_back(cell);
    if (c[17] != "NaN") {
      EXPECT_EQ(row, 4000) << line;
      ++stop_marks;
    }
    if (c[13] != "NaN") {
      EXPECT_EQ(row, 4500) << line;
      ++fault_marks;
    }
  }
  EXPECT_EQ(stop_marks, 1);
  EXPECT_EQ(fault_marks, 1);

  const std::string cut = s.write("fault-20260102T030406Z-current_saturated.csv", flight_record({4000, 300, 0}));
  const Proc c = run(std::string(PKM_REPORT) + " --json " + sq(cut));
  ASSERT_EQ(c.status, 0) << c.out;
  const json fc = json::parse(c.out)["flight_records"][0];
  EXPECT_EQ(fc["reference"], "stopping");
  EXPECT_EQ(fc["line"], 4002);
  const Proc ct = run(std::string(PKM_REPORT) + " --plot " + sq(s.file("plots")) + " " + sq(cut));
  ASSERT_EQ(ct.status, 0) << ct.out;
  EXPECT_TRUE(contains(ct.out, "no row in state faulted; the controlled stop from t = 63.5000 s")) << ct.out;
}

// Any file with --flight; one that shows no fault at all is still drawn (t = 0 its last row).
// A name pkm-report did not choose reaches gnuplot only quoted: a quote in it is no command.
TEST(PkmReport, FlightRecordsOfOtherNamesAndHostileNames) {
  const Scratch s;
  const std::string plain = s.write("renamed.csv", flight_record({}));
  Proc r = run(std::string(PKM_REPORT) + " --flight --json " + sq(plain));
  ASSERT_EQ(r.status, 0) << r.out;
  json fr = json::parse(r.out)["flight_records"][0];
  EXPECT_TRUE(fr["cause"].is_null());
  EXPECT_EQ(fr["reference"], "faulted");
  const std::string calm = s.write("fault-x-none.csv", flight_record({1000, 0, 0}));
  r = run(std::string(PKM_REPORT) + " --json " + sq(calm));
  ASSERT_EQ(r.status, 0) << r.out;
  fr = json::parse(r.out)["flight_records"][0];
  EXPECT_EQ(fr["reference"], "end");
  EXPECT_EQ(fr["line"], 1001);
  const std::string quoted = s.write("fault-it's\"-following_error.csv", flight_record({200, 0, 20}));
  r = run(std::string(PKM_REPORT) + " --plot " + sq(s.file("plots")) + " " + sq(quoted) + " " + sq(calm));
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(std::filesystem::exists(s.file("plots/flight-fault-it's\"-following_error.png")));
  EXPECT_TRUE(std::filesystem::exists(s.file("plots/flight-fault-x-none.png")));
  // The second file of one millisecond and cause (pkmd adds -2), a time with dashes.
  for (const std::string name : {"fault-20260102T030405.678Z-bus-2.csv", "fault-2026-01-02T03:04:05Z-bus.csv"}) {
    r = run(std::string(PKM_REPORT) + " --json " + sq(s.write(name, flight_record({200, 0, 20}))));
    ASSERT_EQ(r.status, 0) << r.out;
    EXPECT_EQ(json::parse(r.out)["flight_records"][0]["cause"], "bus") << name;
  }
  // A cause that is no fault code's spelling is not taken from the name.
  const std::string odd = s.write("fault-2026-Bad Cause.csv", flight_record({200, 0, 20}));
  r = run(std::string(PKM_REPORT) + " --json " + sq(odd));
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(json::parse(r.out)["flight_records"][0]["cause"].is_null()) << r.out;
}

// A flight record needs the currents, increasing time and at least one row; what is wrong is
// named with the line. A run and a flight record in one call: the table and the record.
TEST(PkmReport, FlightRecordRefusalsAndAMixedCall) {
  const Scratch s;
  std::string no_i = flight_record({10, 0, 10});
  no_i.replace(no_i.find("i4_A"), 4, "x4_A");
  Proc r = run(std::string(PKM_REPORT) + " " + sq(s.write("fault-a-bus.csv", no_i)));
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(contains(r.out, ":1: no column 'i4_A' (or 'i4')")) << r.out;
  std::string back = flight_record({10, 0, 10});
  const std::size_t l5 = [&] {
    std::size_t p = 0;
    for (int k = 0; k < 4; ++k) p = back.find('\n', p) + 1;
    return p;
  }();
  back.replace(l5, 4, "61.4");  // line 5 earlier than line 4
  r = run(std::string(PKM_REPORT) + " " + sq(s.write("fault-b-bus.csv", back)));
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "fault-b-bus.csv:5: t = ")) << r.out;
  EXPECT_TRUE(contains(r.out, "does not increase")) << r.out;
  // At most 32 distinct states (a file of made-up names is no flight record).
  std::string states = flight_record({40, 0, 0});
  for (int k = 0, at = 0; k < 40; ++k) {
    at = static_cast<int>(states.find(",moving,", static_cast<std::size_t>(at)));
    states.replace(static_cast<std::size_t>(at), 8, ",s" + std::to_string(100 + k) + ",");
  }
  r = run(std::string(PKM_REPORT) + " " + sq(s.write("fault-d-bus.csv", states)));
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "fault-d-bus.csv:34: more than 32 distinct states")) << r.out;
  r = run(std::string(PKM_REPORT) + " " + sq(s.write("fault-c-bus.csv", kRecordingHeader)));
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "no rows after the header")) << r.out;
  const std::string run_file = s.write("run.csv", recording(10)), f = s.write(kFlightName, flight_record({}));
  r = run(std::string(PKM_REPORT) + " " + sq(run_file) + " " + sq(f));
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "Tracking error per drive while moving")) << r.out;
  EXPECT_TRUE(contains(r.out, "flight record " + f)) << r.out;
}

// ---- pkm-sim: outputs are checked before the simulation --------------------------------------

TEST(PkmSim, BadOutputPathsAreRefusedBeforeTheSimulation) {
  const Scratch s;
  const std::string file = s.write("afile", "x");
  struct Case {
    std::string args, message;
    int status;  // 73 EX_CANTCREAT; 2 options that do not go together
  };
  const std::vector<Case> cases = {
      {" --compare --plot " + sq(file), "pkm-sim: --plot " + file + ": ", 73},
      {" --compare --plot " + sq(file + "/sub"), "pkm-sim: --plot " + file + "/sub: ", 73},
      {" --plot " + sq(s.file("plots")), "--plot needs --compare", 2},
      {" --csv " + sq(s.file("none/trace.csv")), "pkm-sim: --csv " + s.file("none/trace.csv") + ": ", 73},
      {" --csv " + sq(s.path()), "pkm-sim: --csv " + s.path() + ": ", 73},
  };
  for (const auto& c : cases) {
    std::string err;
    const Proc r = run_split(std::string(PKM_SIM) + kConfig + c.args, err);
    EXPECT_EQ(r.status, c.status) << c.args << ": " << err;
    EXPECT_TRUE(r.out.empty()) << c.args << ": the simulation ran first: " << r.out;
    EXPECT_TRUE(contains(err, c.message)) << err;
  }
}

// ---- pkm-sim: trajectory files and recordings (identification data) -----------------------------

namespace {

// A 1 s excitation from home (z 0.8 m) and back, at rest at both ends.
std::string excitation_file() {
  std::string s = "t,x,y,z,a,b,c\n";
  for (int i = 0; i <= 100; ++i) {
    const double t = 0.01 * i, w = std::pow(std::sin(M_PI * t), 2);
    char row[128];
    std::snprintf(row, sizeof row, "%.3f,%.6f,0,%.6f,0,0,0\n", t, 0.02 * w * std::sin(4 * M_PI * t),
                  0.8 + 0.01 * w * std::sin(2 * M_PI * t));
    s += row;
  }
  return s;
}

std::vector<std::string> lines_of(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> v;
  for (std::string l; std::getline(in, l);) v.push_back(l);
  return v;
}

}  // namespace

TEST(PkmSim, RunsATrajectoryFileAndRecordsItAsPkmdDoes) {
  const Scratch s;
  const std::string traj = s.write("excite.csv", excitation_file()), rec = s.file("run.csv");
  std::string err;
  const Proc r = run_split(
      std::string(PKM_SIM) + kConfig + " --mode decoupled --json --trajectory " + sq(traj) + " --record " + sq(rec),
      err);
  ASSERT_EQ(r.status, 0) << r.out << err;
  const json j = json::parse(r.out);
  EXPECT_EQ(j["motion"], traj);
  EXPECT_EQ(j["controller_params"], "config");
  EXPECT_TRUE(j["faults"].empty());
  EXPECT_EQ(j["cycles"], 2100);  // 1 s + 0.05 s settling at 2 kHz
  EXPECT_EQ(j["hold_cycles"], 500);
  for (int i = 0; i < 6; ++i) EXPECT_GT(j["rms_error_um"][i].get<double>(), 0.0);
  const std::vector<std::string> lines = lines_of(rec);
  ASSERT_FALSE(lines.empty());
  // recording::header() (recording_format.hpp; not included here: its namespace would clash
  // with this file's recording()), as pkmd's recorder writes it.
  EXPECT_EQ(lines[0],
            "t_s,state,mode,qd1_m,qd2_m,qd3_m,qd4_m,qd5_m,qd6_m,q1_m,q2_m,q3_m,q4_m,q5_m,q6_m,e1_m,e2_m,e3_m,e4_m,e5_m,"
            "e6_m,i1_A,i2_A,i3_A,i4_A,i5_A,i6_A,fresh,cycle");
  EXPECT_EQ(lines.size(), 1u + 500u + 2100u);
  EXPECT_EQ(j["recording"]["rows"], lines.size() - 1);
  EXPECT_EQ(lines[1].rfind("0,holding,decoupled,", 0), 0u) << lines[1];
  EXPECT_TRUE(contains(lines[501], ",moving,decoupled,")) << lines[501];
  EXPECT_TRUE(contains(lines.back(), ",holding,decoupled,")) << lines.back();
  EXPECT_TRUE(contains(lines.back(), ",63,2599")) << lines.back();
}

TEST(PkmSim, ExactControllerParametersReduceTheBenchmarkError) {
  std::map<std::string, json> by;
  for (const char* p : {"config", "exact"}) {
    const Proc r = run(std::string(PKM_SIM) + kConfig + " --mode decoupled --json --controller-params " + p);
    ASSERT_EQ(r.status, 0) << r.out;
    by[p] = json::parse(r.out);
  }
  const auto sum = [](const json& a) {
    double t = 0;
    for (const auto& x : a) t += x.get<double>();
    return t;
  };
  const auto max = [](const json& a) {
    double t = 0;
    for (const auto& x : a) t = std::max(t, x.get<double>());
    return t;
  };
  const double rc = sum(by["config"]["rms_error_um"]), re = sum(by["exact"]["rms_error_um"]);
  const double mc = max(by["config"]["max_error_um"]), me = max(by["exact"]["max_error_um"]);
  std::printf("pkm-sim decoupled benchmark: config RMS sum %.2f um, max %.2f um; exact RMS sum %.2f um, max %.2f um\n",
              rc, mc, re, me);
  EXPECT_LT(re, 0.25 * rc);
  EXPECT_LT(me, 0.25 * mc);
}

TEST(PkmSim, RefusesATrajectoryThatDoesNotStartAtHomeOrThatTheMotionCheckRefuses) {
  const Scratch s;
  const std::string off = s.write("off.csv", "t,x,y,z,a,b,c\n0,0.001,0,0.8,0,0,0\n1,0,0,0.8,0,0,0\n");
  // Reachable, but closer to the stroke end than the motion check's margin.
  const std::string low = s.write("low.csv", "t,x,y,z,a,b,c\n0,0,0,0.8,0,0,0\n1,0,0,0.545,0,0,0\n2,0,0,0.8,0,0,0\n");
  struct Case {
    std::string file, says;
  };
  for (const Case& c : {Case{off, "does not start at the home pose"}, Case{low, "refused by the motion check"}}) {
    std::string err;
    const Proc r = run_split(
        std::string(PKM_SIM) + kConfig + " --trajectory " + sq(c.file) + " --record " + sq(s.file("never.csv")), err);
    EXPECT_EQ(r.status, 1) << err;
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_TRUE(contains(err, "pkm-sim: --trajectory " + c.file)) << err;
    EXPECT_TRUE(contains(err, c.says)) << err;
    EXPECT_FALSE(std::filesystem::exists(s.file("never.csv"))) << "no recording of a refused run";
  }
}

TEST(PkmSim, TheRecordingIsANewFileNeverAnExistingOneOrASymlink) {
  const Scratch s;
  const std::string existing = s.write("old.csv", "keep me\n");
  const std::string link = s.file("link.csv"), target = s.file("target.csv");
  std::filesystem::create_symlink(target, link);
  struct Case {
    std::string path, says;
  };
  for (const Case& c : {Case{existing, "the file exists"}, Case{link, "it is a symbolic link"}}) {
    std::string err;
    const Proc r = run_split(std::string(PKM_SIM) + kConfig + " --record " + sq(c.path), err);
    EXPECT_EQ(r.status, 73) << err;  // EX_CANTCREAT
    EXPECT_TRUE(r.out.empty()) << "the simulation ran first: " << r.out;
    EXPECT_TRUE(contains(err, "pkm-sim: --record " + c.path + ": " + c.says)) << err;
  }
  EXPECT_EQ(lines_of(existing), std::vector<std::string>{"keep me"});
  EXPECT_FALSE(std::filesystem::exists(target)) << "the link was followed";
}

// ---- numeric options: NaN, inf and absurd values are refused with the option and its range ----

TEST(PkmModel, AbsurdTwistOrAccelerationIsRefusedNamingTheOptionAndTheRange) {
  for (const char* v : {"nan", "inf", "-inf", "1e300", "-1e308", "1e400"}) {
    for (int opt = 0; opt < 2; ++opt) {
      std::string twist = " --twist 0.5 0 0.3 0 0.1 0", accel = " --accel 2 1 -3 0 0 0.5";
      std::string& target = opt == 0 ? twist : accel;
      target.replace(target.find(" 0 "), 3, std::string(" ") + v + " ");
      const Proc r = run(std::string(PKM_MODEL) + " inverse-dynamics --pose 0 0 0.8 0 0 0" + twist + accel + " --json");
      SCOPED_TRACE(twist + accel);
      EXPECT_EQ(r.status, 2) << r.out;  // a usage error
      EXPECT_TRUE(contains(r.out, opt == 0 ? "--twist: " : "--accel: ")) << r.out;
      EXPECT_FALSE(contains(r.out, "nan,")) << r.out;
      // CLI11 reads "-inf" as an option, so that one is "At least 6 required": refused all the same.
      if (std::string(v) == "-inf") continue;
      EXPECT_TRUE(contains(r.out, v)) << r.out;
      EXPECT_TRUE(contains(r.out, "[-")) << r.out;  // the accepted range
    }
  }
}

TEST(PkmModel, AFiniteButAbsurdPoseIsOutOfRangeNotNonFinite) {
  for (const char* sub : {" mass-matrix", " inverse-dynamics --twist 0 0 0 0 0 0 --accel 0 0 0 0 0 0", " opcount"}) {
    Proc r = run(std::string(PKM_MODEL) + sub + " --pose 1e308 0 0.8 0 0 0");
    EXPECT_EQ(r.status, 2) << sub << ": " << r.out;
    EXPECT_TRUE(contains(r.out, "--pose: X = 1e308 is out of range [-10, 10] m")) << r.out;
    EXPECT_FALSE(contains(r.out, "non-finite")) << r.out;
    r = run(std::string(PKM_MODEL) + sub + " --pose 0 0 0.8 0 0 7");
    EXPECT_EQ(r.status, 2) << sub << ": " << r.out;
    EXPECT_TRUE(contains(r.out, "--pose: C = 7 is out of range [-3.14159, 3.14159] rad")) << r.out;
    r = run(std::string(PKM_MODEL) + sub + " --pose 0 nan 0.8 0 0 0");
    EXPECT_EQ(r.status, 2) << sub << ": " << r.out;
    EXPECT_TRUE(contains(r.out, "--pose: Y = nan is not a finite number")) << r.out;
  }
}

// The figure's path is checked before the work; gnuplot is not blamed for a missing directory.
TEST(PkmModel, InertiaPathIntoAMissingDirectoryIsAClearError) {
  const Scratch s;
  const std::string png = s.file("none/inertia.png");
  const Proc r =
      run(std::string(PKM_MODEL) + " inertia-path --samples 8 --csv " + sq(s.file("path.csv")) + " --png " + sq(png));
  EXPECT_EQ(r.status, 73) << r.out;  // EX_CANTCREAT
  EXPECT_TRUE(contains(r.out, "pkm-model: --png " + png + ": no such directory " + s.file("none"))) << r.out;
  EXPECT_FALSE(contains(r.out, "wrote")) << r.out;
}

// CLI::Range lets NaN through: pkm-plant --duration nan ran and exited 0.
TEST(PkmPlant, DurationRefusesNanInfAndNegativeNamingTheRange) {
  for (const char* v : {"nan", "inf", "-1", "1e308"}) {
    std::string err;
    const Proc r = run_split(std::string(PKM_PLANT) + " --self-test --duration " + v, err);
    EXPECT_EQ(r.status, 2) << v << ": " << err;  // its usage error
    EXPECT_TRUE(contains(err, std::string("--duration: ") + v)) << err;
    EXPECT_TRUE(contains(err, "[0, 1e+07] s")) << err;
  }
}

// ---- pkmctl: messages that say what is at the socket path --------------------------------------

TEST(Pkmctl, ASocketPathThatIsNoSocketGetsItsOwnMessage) {
  const Scratch s;
  const std::string file = s.write("afile", "x");
  struct Case {
    std::string path, says;
  };
  const std::vector<Case> cases = {
      {file, "is a regular file, not a socket"},
      {s.path(), "is a directory, not a socket"},
      {s.file("none.sock"), "no socket there"},
      {s.file("nodir/pkmd.sock"), "no directory " + s.file("nodir")},
      {file + "/pkmd.sock", file + " is not a directory"},
  };
  for (const auto& c : cases) {
    std::string err;
    const Proc r = run_split(std::string(PKMCTL) + " --socket " + sq(c.path) + " status", err);
    EXPECT_EQ(r.status, 69) << c.path;  // EX_UNAVAILABLE: pkmd not reachable
    EXPECT_TRUE(contains(err, "cannot connect to " + c.path + ": " + c.says)) << err;
    EXPECT_FALSE(contains(err, "stale")) << err;
  }
  // A socket file nobody listens on is the stale one.
  {
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    const std::string p = s.file("stale.sock");
    std::memcpy(a.sun_path, p.c_str(), p.size() + 1);
    ASSERT_EQ(::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a), 0);
    ::close(fd);
  }
  std::string err;
  const Proc r = run_split(std::string(PKMCTL) + " --socket " + sq(s.file("stale.sock")) + " status", err);
  EXPECT_EQ(r.status, 69);
  EXPECT_TRUE(contains(err, "stale")) << err;
}

// Checked before connecting: a bad value is a usage error (2), whatever the socket.
TEST(Pkmctl, NumericOptionsRefuseNanInfAndAbsurdValuesNamingTheRange) {
  const Scratch s;
  const std::string ctl = std::string(PKMCTL) + " --socket " + sq(s.file("none.sock"));
  struct Case {
    std::string args, message;
  };
  const std::vector<Case> cases = {
      {"--timeout nan status", "--timeout: nan is not a finite number"},
      {"--timeout inf status", "--timeout: inf is not a finite number"},
      {"--timeout -1 status", "--timeout: -1 is out of range [0.001, 86400] s"},
      {"--timeout 1e308 status", "--timeout: 1e308 is out of range [0.001, 86400] s"},
      {"move 0 0 0.8 0 0 0 --speed-scale nan", "--speed-scale: nan is not a finite number"},
      {"move nan 0 0.8 0 0 0", "pose: X = nan is not a finite number"},
      {"move 0 0 0.8 0 0 inf", "pose: C = inf is not a finite number"},
      {"move 1e308 0 0.8 0 0 0", "pose: X = 1e308 is out of range [-10, 10] m"},
      {"move 0 0 1e308 0 0 0 --mm", "pose: Z = 1e308 is out of range [-10000, 10000] mm"},
      {"move 0 0 0.8 0 0 400 --deg", "pose: C = 400 is out of range [-180, 180] deg"},
  };
  for (const auto& c : cases) {
    std::string err;
    const Proc r = run_split(ctl + " " + c.args, err);
    EXPECT_EQ(r.status, 2) << c.args << ": " << err;
    EXPECT_TRUE(contains(err, c.message)) << c.args << ": " << err;
  }
}

// The control protocol carries UTF-8: a path that is not is refused before anything is sent.
TEST(Pkmctl, APathThatIsNotUtf8IsRefusedBeforeSending) {
  const Scratch s;
  const std::string ctl = std::string(PKMCTL) + " --socket " + sq(s.file("none.sock"));
  for (const std::string& args : {"run --file " + sq(s.file("\xff.csv")), "record start " + sq(s.file("\xff.csv"))}) {
    std::string err;
    const Proc r = run_split(ctl + " " + args, err);
    EXPECT_EQ(r.status, 2) << args << ": " << err;
    EXPECT_TRUE(contains(err, "is not valid UTF-8")) << err;
    EXPECT_FALSE(contains(err, "json.exception")) << err;
  }
}

// ---- output files of the figures: new regular files, names without control characters ---------

namespace {

// pkm-sim's recording of the 1 s excitation above: what pkm-identify validate reads.
std::string simulated_recording(const Scratch& s) {
  const std::string traj = s.write("excitation.csv", excitation_file()), rec = s.file("rec.csv");
  const Proc r = run(std::string(PKM_SIM) + kConfig + " --mode decoupled --trajectory " + sq(traj) + " --record " +
                     sq(rec) + " --current-noise 0.001");
  if (r.status != 0) ADD_FAILURE() << r.out;
  return rec;
}

std::string contents(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

// A symlink planted in --plot was followed: force_drive1.csv -> victim overwrote the victim, a
// dangling force_drive2.png -> x.png created x.png. Both refused, nothing written through them.
TEST(PkmIdentify, ValidatePlotRefusesSymlinksAndDirectoriesInThePlotDirectory) {
  const Scratch s;
  const std::string rec = simulated_recording(s);
  const std::string dir = s.file("plots");
  std::filesystem::create_directory(dir);
  const std::string victim = s.write("victim", "keep me\n"), dangling = s.file("x.png");
  struct Case {
    std::string name, says;
    bool dir;
  };
  for (const Case& c :
       {Case{"force_drive1.csv", "is a symbolic link", false}, Case{"force_drive2.png", "is a symbolic link", false},
        Case{"force_drive3.csv", "is a directory", true}}) {
    const std::string path = dir + "/" + c.name;
    if (c.dir)
      std::filesystem::create_directory(path);
    else
      std::filesystem::create_symlink(c.name.ends_with(".png") ? dangling : victim, path);
    std::string err;
    const Proc r = run_split(
        std::string(PKM_IDENTIFY) + " validate" + kConfig + " --record " + sq(rec) + " --plot " + sq(dir), err);
    EXPECT_EQ(r.status, 73) << c.name << ": " << err;  // EX_CANTCREAT
    EXPECT_TRUE(contains(err, path + ": " + c.says)) << c.name << ": " << err;
    EXPECT_TRUE(r.out.empty()) << c.name << ": the validation ran first: " << r.out;
    EXPECT_EQ(contents(victim), "keep me\n") << c.name << ": the link was followed";
    EXPECT_FALSE(std::filesystem::exists(dangling)) << c.name << ": the dangling link was followed";
    std::filesystem::remove(path);
  }
  // Without anything in the way: the figures are written, and a second run replaces the tool's
  // own earlier (regular) files; the victim stays as it was.
  for (int pass = 0; pass < 2; ++pass) {
    std::string err;
    const Proc r = run_split(
        std::string(PKM_IDENTIFY) + " validate" + kConfig + " --record " + sq(rec) + " --plot " + sq(dir), err);
    ASSERT_EQ(r.status, 0) << pass << ": " << r.out << err;
    for (int d = 1; d <= 6; ++d) {
      const std::string base = dir + "/force_drive" + std::to_string(d);
      EXPECT_TRUE(contents(base + ".csv").starts_with("t_s,measured_N,config_N\n")) << base;
      EXPECT_TRUE(contents(base + ".png").starts_with("\x89PNG")) << base;
    }
  }
  EXPECT_EQ(contents(victim), "keep me\n");
}

// plot.cpp's quote() doubled ' but passed a newline: the rest of a --plot path ran as a gnuplot
// command. Every tool refuses an output name with a control character before writing anything.
TEST(ToolsOutput, AControlCharacterInAnOutputNameIsRefusedBeforeAnythingRuns) {
  const Scratch s;
  const std::string pwned = s.file("PWNED");
  const std::string evil = s.file("pl\nsystem \"touch " + pwned + "\"\n");
  const std::string rec = s.write("rec.csv", recording(200));
  struct Case {
    std::string cmd, prefix;
  };
  const std::vector<Case> cases = {
      {std::string(PKM_REPORT) + " --plot " + sq(evil) + " " + sq(rec), "pkm-report: --plot "},
      {std::string(PKM_SIM) + kConfig + " --compare --plot " + sq(evil), "pkm-sim: --plot "},
      {std::string(PKM_SIM) + kConfig + " --csv " + sq(evil), "pkm-sim: --csv "},
      {std::string(PKM_SIM) + kConfig + " --csv " + sq(s.file("tab\there.csv")), "pkm-sim: --csv "},
      {std::string(PKM_IDENTIFY) + " validate" + kConfig + " --record " + sq(rec) + " --plot " + sq(evil),
       "pkm-identify validate: --plot "},
      {std::string(PKM_IDENTIFY) + " excite" + kConfig + " --duration 20 --out " + sq(s.file("x\x7f.csv")),
       "pkm-identify excite: --out "},
  };
  for (const Case& c : cases) {
    std::string err;
    const Proc r = run_split(c.cmd, err);
    EXPECT_EQ(r.status, 73) << c.cmd << ": " << err;  // EX_CANTCREAT: the output is not created
    EXPECT_TRUE(contains(err, c.prefix)) << err;
    EXPECT_TRUE(contains(err, "control character")) << err;
    EXPECT_TRUE(r.out.empty()) << c.cmd << ": ran first: " << r.out;
    EXPECT_FALSE(std::filesystem::exists(pwned)) << c.cmd << ": gnuplot ran the injected command";
  }
  // Nothing was created: the scratch directory holds the recording alone.
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(s.path())) names.push_back(e.path().filename());
  EXPECT_EQ(names, std::vector<std::string>{"rec.csv"});
}

// ---- pkm-identify: its command line --------------------------------------------------------------

// CLI::Range(5, 120) took 5..9.99 s that the design or the estimate refuses later, and NaN;
// CLI11's own exit codes (105, ...) were not pkm-identify's usage code 2.
TEST(PkmIdentify, ExciteDurationBelowWhatTheEstimateTakesOrNanIsAUsageError) {
  const Scratch s;
  for (const char* v : {"5", "10", "14.9", "nan", "inf", "121"}) {
    std::string err;
    const Proc r = run_split(
        std::string(PKM_IDENTIFY) + " excite" + kConfig + " --duration " + v + " --out " + sq(s.file("e.csv")), err);
    EXPECT_EQ(r.status, 2) << v << ": " << err;
    EXPECT_TRUE(contains(err, std::string("--duration: ") + v)) << err;
    EXPECT_TRUE(contains(err, "[15, 120] s")) << err;
  }
  EXPECT_FALSE(std::filesystem::exists(s.file("e.csv")));
  std::string err;
  EXPECT_EQ(run_split(std::string(PKM_IDENTIFY) + " excite --no-such-option", err).status, 2) << err;
}

// --out in a missing directory failed only after the 5 s search.
TEST(PkmIdentify, ExciteOutInAMissingDirectoryIsRefusedBeforeTheSearch) {
  const Scratch s;
  const std::string out = s.file("nodir/x.csv");
  const auto t0 = std::chrono::steady_clock::now();
  std::string err;
  const Proc r = run_split(std::string(PKM_IDENTIFY) + " excite" + kConfig + " --duration 20 --out " + sq(out), err);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.status, 73) << err;  // EX_CANTCREAT
  EXPECT_TRUE(contains(err, "pkm-identify excite: --out " + out + ": no such directory " + s.file("nodir"))) << err;
  EXPECT_LT(seconds, 1.0) << "the search ran first";
  EXPECT_TRUE(r.out.empty()) << r.out;
}

// --states 100000 --per-strut --friction-offset took 11 s and 2.4 GB; --seed -1 became 2^64-1.
TEST(PkmIdentify, BaseStatesOverTheCapAndNegativeOrOverflowingSeedsAreUsageErrors) {
  for (const std::string args :
       {" base --states 3001", " base --states 100000 --per-strut --friction-offset", " base --seed -1",
        " base --seed 18446744073709551616", " base --seed 1.5", " excite --duration 20 --out never.csv --seed -1"}) {
    std::string err;
    const Proc r = run_split(std::string(PKM_IDENTIFY) + args + kConfig, err);
    EXPECT_EQ(r.status, 2) << args << ": " << err;
    EXPECT_TRUE(contains(err, args.find("--seed") != std::string::npos ? "--seed" : "--states")) << err;
    EXPECT_TRUE(r.out.empty()) << args << ": " << r.out;
  }
  EXPECT_FALSE(std::filesystem::exists("never.csv"));
  const Proc ok = run(std::string(PKM_IDENTIFY) + " base --states 60 --seed 18446744073709551615 --json" + kConfig);
  ASSERT_EQ(ok.status, 0) << ok.out;
  EXPECT_EQ(json::parse(ok.out)["seed"].get<std::uint64_t>(), 18446744073709551615ull);
}

// ---- pkm-sim: --overlay with options that would silently drop it ---------------------------------

TEST(PkmSim, OverlayWithExactControllerParamsOrTruthOverlayIsRefused) {
  const Scratch s;
  const std::string overlay = s.write("identified.yaml", "# nothing identified\n");
  for (const std::string& other :
       std::vector<std::string>{" --controller-params exact", " --truth-overlay " + sq(s.file("truth.yaml"))}) {
    std::string err;
    const Proc r = run_split(std::string(PKM_SIM) + kConfig + " --overlay " + sq(overlay) + other, err);
    EXPECT_EQ(r.status, 2) << other << ": " << err;  // a usage error
    EXPECT_TRUE(contains(err, "excludes --overlay")) << err;
    EXPECT_TRUE(r.out.empty()) << other << ": " << r.out;
  }
  EXPECT_FALSE(std::filesystem::exists(s.file("truth.yaml")));
  // The truth overlay's own refusal names what it is.
  const std::string existing = s.write("old.yaml", "keep\n");
  std::string err;
  const Proc r = run_split(std::string(PKM_SIM) + kConfig + " --truth-overlay " + sq(existing), err);
  EXPECT_EQ(r.status, 73) << err;  // EX_CANTCREAT
  EXPECT_TRUE(contains(err, "the truth overlay never overwrites a file")) << err;
  EXPECT_EQ(contents(existing), "keep\n");
}

// ---- a run's outputs never replace its inputs or each other (by file identity) ----------------

namespace {

// The bytes of `path` unchanged since `before` (and the file still there).
void expect_unchanged(const std::string& path, const std::string& before) {
  EXPECT_TRUE(std::filesystem::exists(path)) << path << " is gone";
  EXPECT_EQ(contents(path), before) << path << " was replaced";
}

}  // namespace

// --record x --csv x said "recording: x, 4585 rows", exit 0, and x held the trace; --csv naming
// the trajectory, the config (or a hard link, a symlink or another spelling of them) replaced
// it. Refused before the simulation, exit 73, the input as it was.
TEST(ToolsOutput, PkmSimNeverReplacesItsInputsOrOneOutputByAnother) {
  const Scratch s;
  const std::string traj = s.write("t.csv", excitation_file()), traj_text = contents(traj);
  const std::string config = s.write("config.yaml", contents(std::string(PKMD_SOURCE_DIR) + "/config/palida.yaml"));
  const std::string config_text = contents(config);
  std::filesystem::create_hard_link(traj, s.file("hard.csv"));
  std::filesystem::create_symlink(traj, s.file("link.csv"));
  std::filesystem::create_directory(s.file("plots"));
  const std::string sim = std::string(PKM_SIM) + " --config " + sq(config);
  struct Case {
    std::string args, says;
  };
  const std::vector<Case> cases = {
      {" --record " + sq(s.file("same.csv")) + " --csv " + sq(s.file("same.csv")), "is the same file as --csv"},
      {" --record " + sq(s.file("same.csv")) + " --csv " + sq(s.path() + "/./same.csv"), "is the same file as --csv"},
      {" --trajectory " + sq(traj) + " --csv " + sq(traj), "is the same file as the input --trajectory"},
      {" --trajectory " + sq(traj) + " --csv " + sq(s.file("hard.csv")), "is the same file as the input --trajectory"},
      {" --trajectory " + sq(s.file("link.csv")) + " --csv " + sq(traj), "is the same file as the input --trajectory"},
      {" --trajectory " + sq(traj) + " --csv " + sq(s.file("plots/../t.csv")),
       "is the same file as the input --trajectory"},
      {" --csv " + sq(config), "is the same file as the input --config"},
      {" --compare --plot " + sq(s.file("plots")) + " --csv " + sq(s.file("plots/fig5-effective-inertia.png")),
       "is the same file as --csv"},
  };
  for (const Case& c : cases) {
    std::string err;
    const Proc r = run_split(sim + c.args, err);
    SCOPED_TRACE(c.args);
    EXPECT_EQ(r.status, 73) << err;  // EX_CANTCREAT: that output cannot be created
    EXPECT_TRUE(contains(err, c.says)) << err;
    EXPECT_TRUE(r.out.empty()) << "the simulation ran first: " << r.out;
    expect_unchanged(traj, traj_text);
    expect_unchanged(config, config_text);
    EXPECT_FALSE(std::filesystem::exists(s.file("same.csv")));
  }
}

// pkm-report --plot DIR replaced a recording in DIR named as one of its outputs
// (errors-decoupled.csv, flight-<stem>.csv) by the derived trace, exit 0.
TEST(ToolsOutput, PkmReportNeverReplacesARecordingByItsFigures) {
  const Scratch s;
  std::filesystem::create_directory(s.file("ow"));
  const std::string rec = s.write("ow/errors-decoupled.csv", recording(10, "decoupled"));
  const std::string flight_in = s.write("ow/flight-a.csv", flight_record({200, 0, 20}));
  const std::string other = s.write("a.csv", flight_record({200, 0, 20}));
  const std::string rec_text = contents(rec), flight_text = contents(flight_in);
  for (const std::string& args : {" --plot " + sq(s.file("ow")) + " " + sq(rec),
                                  " --plot " + sq(s.file("ow")) + " " + sq(s.file("ow/../ow/errors-decoupled.csv")),
                                  " --flight --plot " + sq(s.file("ow")) + " " + sq(flight_in) + " " + sq(other)}) {
    std::string err;
    const Proc r = run_split(std::string(PKM_REPORT) + args, err);
    SCOPED_TRACE(args);
    EXPECT_EQ(r.status, 73) << err;
    EXPECT_TRUE(contains(err, "is the same file as the input recording")) << err;
    EXPECT_TRUE(r.out.empty()) << r.out;
    expect_unchanged(rec, rec_text);
    expect_unchanged(flight_in, flight_text);
  }
  // Two records of one name from two directories and a third whose name is the second's
  // figure name: three figures (the third replaced the second's).
  for (const char* d : {"x", "y", "z"}) std::filesystem::create_directory(s.file(d));
  const std::string a = s.write("x/fault-1.csv", flight_record({200, 0, 20}));
  const std::string b = s.write("y/fault-1.csv", flight_record({200, 0, 20}));
  const std::string c = s.write("z/fault-1-2.csv", flight_record({200, 0, 20}));
  const Proc r =
      run(std::string(PKM_REPORT) + " --plot " + sq(s.file("figs")) + " " + sq(a) + " " + sq(b) + " " + sq(c));
  ASSERT_EQ(r.status, 0) << r.out;
  std::vector<std::string> pngs;
  for (const auto& e : std::filesystem::directory_iterator(s.file("figs")))
    if (e.path().extension() == ".png") pngs.push_back(e.path().filename());
  std::sort(pngs.begin(), pngs.end());
  EXPECT_EQ(pngs, (std::vector<std::string>{"flight-fault-1-2-2.png", "flight-fault-1-2.png", "flight-fault-1.png"}));
}

// validate --plot DIR with the recording in DIR as force_drive1.csv replaced it by the figure's
// data; pkm-model's --png naming the --csv replaced the data gnuplot was to read (both gone);
// pkm-plant's --summary-json naming the config replaced it.
TEST(ToolsOutput, IdentifyModelAndPlantNeverReplaceAnInputOrOneOutputByAnother) {
  const Scratch s;
  const std::string rec = simulated_recording(s);
  std::filesystem::create_directory(s.file("plots"));
  const std::string in_plot = s.file("plots/force_drive1.csv");
  std::filesystem::copy_file(rec, in_plot);
  const std::string rec_text = contents(in_plot);
  std::string err;
  Proc r = run_split(
      std::string(PKM_IDENTIFY) + " validate" + kConfig + " --record " + sq(in_plot) + " --plot " + sq(s.file("plots")),
      err);
  EXPECT_EQ(r.status, 73) << err;
  EXPECT_TRUE(contains(err, "is the same file as the input --record")) << err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  expect_unchanged(in_plot, rec_text);

  for (const std::string& png : {s.file("same"), s.path() + "/./same"}) {
    r = run_split(
        std::string(PKM_MODEL) + " inertia-path --samples 8 --csv " + sq(s.file("same")) + " --png " + sq(png), err);
    EXPECT_EQ(r.status, 73) << err;
    EXPECT_TRUE(contains(err, "pkm-model: --png " + png + ": is the same file as --csv")) << err;
    EXPECT_FALSE(contains(r.out, "wrote")) << r.out;
    EXPECT_FALSE(std::filesystem::exists(s.file("same")));
  }

  const std::string config = s.write("plant.yaml", contents(std::string(PKMD_SOURCE_DIR) + "/config/palida.yaml"));
  const std::string config_text = contents(config);
  std::filesystem::create_hard_link(config, s.file("plant-link.yaml"));
  r = run_split(std::string(PKM_PLANT) + " --self-test --duration 0.2 --config " + sq(config) + " --summary-json " +
                    sq(s.file("plant-link.yaml")),
                err);
  EXPECT_EQ(r.status, 73) << err;
  EXPECT_TRUE(contains(err, "is the same file as the input --config")) << err;
  EXPECT_TRUE(r.out.empty()) << "the run came first: " << r.out;
  expect_unchanged(config, config_text);
}

// ---- an empty value for a path is a usage error naming the option -------------------------------

// `--record ""` and others were taken as not given (exit 0, nothing recorded); pkm-model and
// pkm-plant --config "" ran the built-in machine; pkmctl --socket "" was 69.
TEST(ToolsOutput, AnEmptyPathIsAUsageErrorNamingTheOption) {
  const Scratch s;
  const std::string rec = s.write("rec.csv", recording(10));
  const std::string sim = std::string(PKM_SIM) + kConfig, id = std::string(PKM_IDENTIFY);
  const std::string ctl = std::string(PKMCTL) + " --socket " + sq(s.file("none.sock"));
  struct Case {
    std::string cmd, option;
  };
  const std::vector<Case> cases = {
      {std::string(PKM_SIM) + " --config ''", "--config"},
      {sim + " --csv ''", "--csv"},
      {sim + " --compare --plot ''", "--plot"},
      {sim + " --trajectory ''", "--trajectory"},
      {sim + " --record ''", "--record"},
      {sim + " --truth-overlay ''", "--truth-overlay"},
      {sim + " --overlay ''", "--overlay"},
      {std::string(PKM_MODEL) + " summary --config ''", "--config"},
      {std::string(PKM_MODEL) + " inertia-path --samples 8 --csv ''", "--csv"},
      {std::string(PKM_MODEL) + " inertia-path --samples 8 --png ''", "--png"},
      {std::string(PKM_REPORT) + " ''", "recordings"},
      {std::string(PKM_REPORT) + " --plot '' " + sq(rec), "--plot"},
      {std::string(PKM_PLANT) + " --self-test --duration 0.1 --config ''", "--config"},
      {std::string(PKM_PLANT) + " --self-test --duration 0.1 --summary-json ''", "--summary-json"},
      {id + " base --states 50 --config ''", "--config"},
      {id + " excite --duration 20 --out " + sq(s.file("e.csv")) + " --overlay ''", "--overlay"},
      {id + " excite --duration 20 --out ''", "--out"},
      {id + " estimate --record '' --out " + sq(s.file("i.yaml")), "--record"},
      {id + " estimate --record " + sq(rec) + " --out ''", "--out"},
      {id + " validate --record " + sq(rec) + " --plot ''", "--plot"},
      {std::string(PKMCTL) + " --socket '' status", "--socket"},
      {ctl + " run --file ''", "--file"},
      {ctl + " record start ''", "file"},
  };
  for (const Case& c : cases) {
    std::string err;
    const Proc r = run_split(c.cmd, err);
    SCOPED_TRACE(c.cmd);
    EXPECT_EQ(r.status, 2) << err;
    EXPECT_TRUE(contains(err, c.option + ": an empty value names no file")) << err;
    EXPECT_TRUE(r.out.empty()) << "it ran: " << r.out;
  }
}

// ---- --json is JSON, or the combination is refused; no option is accepted and ignored -----------

TEST(ToolsOutput, JsonIsJsonInEveryModeThatTakesIt) {
  const Scratch s;
  struct Case {
    std::string cmd, key;
  };
  const std::vector<Case> cases = {
      {std::string(PKM_MODEL) + " summary --json", "inertia_variation"},
      {std::string(PKM_MODEL) + " inertia-path --samples 8 --json --csv " + sq(s.file("p.csv")) + " --png " +
           sq(s.file("p.png")),
       "inertia_variation"},
      {std::string(PKM_SIM) + kConfig + " --design --json", "rule"},
      {std::string(PKM_SIM) + kConfig + " --truth-overlay " + sq(s.file("truth.yaml")) + " --json", "truth_overlay"},
  };
  for (const Case& c : cases) {
    std::string err;
    const Proc r = run_split(c.cmd, err);
    SCOPED_TRACE(c.cmd);
    ASSERT_EQ(r.status, 0) << err;
    const json j = json::parse(r.out, nullptr, false);
    ASSERT_TRUE(j.is_object()) << r.out;
    EXPECT_TRUE(j.contains(c.key)) << r.out;
  }
  const json design = json::parse(run(std::string(PKM_SIM) + kConfig + " --design --json").out);
  EXPECT_EQ(design["rule"].size(), 3u);
  EXPECT_EQ(design["configured"][0]["margins"].size(), 3u);
}

// --design --csv wrote no CSV, --compare --mode pid ran every mode, validate --per-strut
// predicted with the shared bodies, --self-test --clock wall ran lockstep: each refused (2).
TEST(ToolsOutput, AnOptionTheRunWouldIgnoreIsAUsageError) {
  const Scratch s;
  const std::string x = s.file("x.csv"), traj = s.write("t.csv", excitation_file());
  const std::string overlay = s.write("identified.yaml", "# nothing identified\n");
  const std::string sim = std::string(PKM_SIM) + kConfig;
  struct Case {
    std::string cmd, says;
  };
  const std::vector<Case> cases = {
      {sim + " --design --csv " + sq(x), "--csv does nothing with --design"},
      {sim + " --design --mode pid", "--mode does nothing with --design"},
      {sim + " --design --trajectory " + sq(traj), "--trajectory does nothing with --design"},
      {sim + " --design --current-noise 0.01", "--current-noise does nothing with --design"},
      {sim + " --design --budget", "--budget does nothing with --design"},
      {sim + " --compare --mode pid", "--mode does nothing with --compare"},
      {sim + " --truth-overlay " + sq(s.file("t.yaml")) + " --current-noise 0.01",
       "--current-noise does nothing with --truth-overlay"},
      {sim + " --truth-overlay " + sq(s.file("t.yaml")) + " --csv " + sq(x), "--csv does nothing with --truth-overlay"},
      {sim + " --overlay " + sq(overlay) + " --compare-parameters --csv " + sq(x),
       "--csv does nothing with --compare-parameters"},
      {sim + " --budget --csv " + sq(x), "--csv does nothing with --budget"},
      {std::string(PKM_IDENTIFY) + " validate --per-strut" + kConfig + " --record " + sq(traj), "--per-strut"},
      {std::string(PKM_IDENTIFY) + " validate --friction-offset" + kConfig + " --record " + sq(traj),
       "--friction-offset"},
      {std::string(PKM_PLANT) + " --self-test --duration 0.1 --clock wall", "--clock excludes --self-test"},
      {std::string(PKMCTL) + " --socket " + sq(s.file("none.sock")) + " watch --plain --json",
       "--plain does nothing with --json"},
  };
  for (const Case& c : cases) {
    std::string err;
    const Proc r = run_split(c.cmd, err);
    SCOPED_TRACE(c.cmd);
    EXPECT_EQ(r.status, 2) << err;
    EXPECT_TRUE(contains(err, c.says)) << err;
    EXPECT_TRUE(r.out.empty()) << "it ran: " << r.out;
  }
  EXPECT_FALSE(std::filesystem::exists(x));
  EXPECT_FALSE(std::filesystem::exists(s.file("t.yaml")));
}

// ---- pkm-plant: the summary's names and its path --------------------------------------------------

// A bus name that is not UTF-8 (pkmd --check passes it) aborted --summary-json after the whole
// run (json type_error 316, exit 70, no file); a path that cannot be written failed only at the
// end, after a run that may last hours.
TEST(PkmPlant, TheSummaryTakesNamesThatAreNotUtf8AndItsPathIsCheckedBeforeTheRun) {
  const Scratch s;
  std::string text = contents(std::string(PKMD_SOURCE_DIR) + "/config/palida.yaml");
  for (std::size_t at; (at = text.find("can0")) != std::string::npos;) text.replace(at, 4, "c\xffn0");
  const std::string config = s.write("ff.yaml", text);
  std::string err;
  Proc r = run_split(std::string(PKM_PLANT) + " --self-test --duration 0.3 --config " + sq(config) +
                         " --summary-json " + sq(s.file("ff.json")),
                     err);
  ASSERT_EQ(r.status, 0) << err;
  EXPECT_TRUE(contains(r.out, "c\\xFFn0")) << r.out;  // the text escapes it, as pkmd's messages do
  const json j = json::parse(contents(s.file("ff.json")), nullptr, false);
  ASSERT_TRUE(j.is_object()) << contents(s.file("ff.json"));
  EXPECT_EQ(j["drives"][0]["bus"], "c\xef\xbf\xbdn0");  // U+FFFD
  r = run_split(std::string(PKM_PLANT) + " --self-test --duration 0.3 --summary-json " + sq(s.file("nodir/x.json")),
                err);
  EXPECT_EQ(r.status, 73) << err;
  EXPECT_TRUE(contains(err, "pkm-plant: cannot write --summary-json " + s.file("nodir/x.json") + ": no such directory"))
      << err;
  EXPECT_TRUE(r.out.empty()) << "the run came first: " << r.out;
}

// ---- pkm-report: a BOM, the bounds of a recording, bytes in messages ----------------------------

TEST(PkmReport, ABomIsReadPastAndLongLinesNulBytesAndHugeFilesAreRefused) {
  const Scratch s;
  const std::string plain = s.write("plain.csv", recording(10));
  const std::string bom = s.write("bom.csv", "\xEF\xBB\xBF" + recording(10));
  const Proc a = run(std::string(PKM_REPORT) + " --json " + sq(plain)),
             b = run(std::string(PKM_REPORT) + " --json " + sq(bom));
  ASSERT_EQ(b.status, 0) << b.out;
  EXPECT_EQ(json::parse(a.out)["runs"][0]["rms_error_um"], json::parse(b.out)["runs"][0]["rms_error_um"]);
  struct Case {
    std::string name, says;
  };
  // A header, then 64 MiB of NUL bytes (sparse: no disk space); a 20 KiB line; 5 GiB.
  const std::string nul = s.write("nul.csv", kRecordingHeader);
  std::filesystem::resize_file(nul, kRecordingHeader.size() + (std::uintmax_t{64} << 20));
  s.write("long.csv", kRecordingHeader + recording_row(0) + std::string(20000, '1') + "\n");
  const std::string huge = s.write("huge.csv", kRecordingHeader);
  std::filesystem::resize_file(huge, std::uintmax_t{5} << 30);
  for (const Case& c : {Case{"nul.csv", ":2: a NUL byte at byte 1 of the line"},
                        Case{"long.csv", ":3: a line longer than 16 KiB (16384 bytes)"},
                        Case{"huge.csv", ": 5 GiB, more than the 4 GiB a recording may have"}}) {
    const Proc r = run(std::string(PKM_REPORT) + " " + sq(s.file(c.name)));
    EXPECT_EQ(r.status, 1) << c.name << ": " << r.out;  // a recording refused
    EXPECT_TRUE(contains(r.out, s.file(c.name) + c.says)) << r.out;
  }
  // A cell's bytes above ASCII as \xFF (the project's escaping, as pkm-sim and pkmd print them).
  std::string row = recording_row(1);
  row.replace(row.find(",pid,"), 5, ",p\xffid,");
  const Proc r = run(std::string(PKM_REPORT) + " " + sq(s.write("ff.csv", kRecordingHeader + row)));
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "unknown mode 'p\\xFFid'")) << r.out;
  EXPECT_FALSE(contains(r.out, "\xff")) << r.out;
}

// ---- messages -----------------------------------------------------------------------------------

// A directory or a FIFO at --out was "exists (a file or a symlink)".
TEST(PkmIdentify, AnExistingOutIsNamedForWhatItIs) {
  const Scratch s;
  std::filesystem::create_directory(s.file("d"));
  ASSERT_EQ(::mkfifo(s.file("fifo").c_str(), 0600), 0);
  const std::string rec = s.write("rec.csv", recording(10));
  struct Case {
    std::string cmd, says;
  };
  const std::string id = std::string(PKM_IDENTIFY);
  for (const Case& c :
       {Case{id + " excite" + kConfig + " --duration 20 --out " + sq(s.file("d")), "exists, a directory: refused"},
        Case{id + " excite" + kConfig + " --duration 20 --out " + sq(s.file("fifo")), "exists, a FIFO: refused"},
        Case{id + " estimate" + kConfig + " --record " + sq(rec) + " --out " + sq(s.file("d")),
             "exists, a directory: refused"}}) {
    std::string err;
    const Proc r = run_split(c.cmd, err);
    EXPECT_EQ(r.status, 73) << c.cmd << ": " << err;
    EXPECT_TRUE(contains(err, c.says)) << err;
    EXPECT_FALSE(contains(err, "a file or a symlink")) << err;
  }
}

// 1e309 is a finite literal beyond a double: out of range, not "not a finite number".
TEST(ToolsOutput, ALiteralTooLargeForADoubleIsOutOfRange) {
  const Scratch s;
  for (const std::string v : {"1e309", "-1e5000"}) {
    std::string err;
    Proc r = run_split(std::string(PKM_MODEL) + " mass-matrix --pose 0 " + v + " 0.8 0 0 0", err);
    EXPECT_EQ(r.status, 2) << err;
    EXPECT_TRUE(contains(err, "--pose: Y = " + v + " is out of range [-10, 10] m")) << err;
    EXPECT_FALSE(contains(err, "finite")) << err;
    r = run_split(std::string(PKMCTL) + " --socket " + sq(s.file("none.sock")) + " move 0 " + v + " 0.8 0 0 0", err);
    EXPECT_EQ(r.status, 2) << err;
    EXPECT_TRUE(contains(err, "pose: Y = " + v + " is out of range [-10, 10] m")) << err;
    EXPECT_FALSE(contains(err, "finite")) << err;
  }
}

// CLI11 answered --help and --version before it looked at what was left: `--bogus --version`
// printed the version, exit 0, in every tool.
TEST(ToolsOutput, AnUnknownOptionIsAUsageErrorWhateverElseIsGiven) {
  for (const char* tool : {PKM_MODEL, PKM_SIM, PKM_REPORT, PKMCTL, PKM_PLANT, PKMD, PKM_IDENTIFY}) {
    for (const char* args : {" --bogus --version", " --version --bogus", " --bogus --help", " --help --bogus"}) {
      std::string err;
      const Proc r = run_split(std::string(tool) + args, err);
      SCOPED_TRACE(std::string(tool) + args);
      EXPECT_EQ(r.status, 2) << r.out << err;
      EXPECT_TRUE(contains(err, "--bogus")) << err;
      EXPECT_TRUE(r.out.empty()) << r.out;
    }
    EXPECT_EQ(run(std::string(tool) + " --version").status, 0) << tool;
  }
}

// ---- pkmctl against a stand-in that answers badly -------------------------------------------------

namespace {

// A stand-in pkmd on a Unix socket: to every connection, after its first request line, the
// bytes `reply` as they are (no newline unless given), then it closes; `silent`: no answer, the
// connection held until pkmctl gives up.
class BadPkmd {
 public:
  BadPkmd(const std::string& path, std::string reply, bool silent = false) : reply_(std::move(reply)), silent_(silent) {
    fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::memcpy(a.sun_path, path.c_str(), path.size() + 1);
    if (fd_ < 0 || ::bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0 || ::listen(fd_, 4) != 0)
      ADD_FAILURE() << "cannot listen on " << path;
    thread_ = std::thread([this] { serve(); });
  }
  ~BadPkmd() {
    stop_ = true;
    thread_.join();
    ::close(fd_);
  }
  BadPkmd(const BadPkmd&) = delete;
  BadPkmd& operator=(const BadPkmd&) = delete;

 private:
  // Bounded waits throughout: the test's end (stop_) is seen within 50 ms.
  void serve() {
    while (!stop_) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      const int c = ::accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC);
      if (c < 0) continue;
      std::string in;
      char buf[512];
      while (!stop_ && in.find('\n') == std::string::npos) {
        pollfd q{c, POLLIN, 0};
        if (::poll(&q, 1, 50) <= 0) continue;
        const ssize_t n = ::read(c, buf, sizeof buf);
        if (n <= 0) break;
        in.append(buf, static_cast<std::size_t>(n));
      }
      if (!silent_) {
        (void)!::write(c, reply_.data(), reply_.size());
      } else {
        while (!stop_) {  // until pkmctl closes
          pollfd q{c, POLLIN, 0};
          if (::poll(&q, 1, 50) > 0 && ::read(c, buf, sizeof buf) <= 0) break;
        }
      }
      ::close(c);
    }
  }

  std::string reply_;
  bool silent_;
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace

TEST(Pkmctl, BadRepliesAreNamedForWhatIsWrongWithThem) {
  const Scratch s;
  const std::string sock = s.file("pkmd.sock");
  const std::string ctl = std::string(PKMCTL) + " --socket " + sq(sock);
  struct Case {
    std::string reply, args, says;
  };
  const std::vector<Case> cases = {
      // Cut off mid-line was "closed the connection without a reply".
      {R"({"ok":true,"state":"ena)", "status", "pkmd closed the connection in the middle of a reply (23 bytes"},
      // A byte that is not UTF-8 in an object was "not a JSON object".
      {"{\"ok\":true,\"id\":1,\"message\":\"\xff\"}\n", "status", "not valid UTF-8 (byte 0xFF at offset 29"},
      {"[1,2]\n", "status", "JSON but not an object (array)"},
      {"ok\n", "status", "not JSON: 'ok'"},
      // A status without "state" showed "state disabled" (status_from_json's default).
      {"{\"ok\":true,\"id\":1,\"mode\":\"pid\",\"protocol\":1}\n", "status", "has no \"state\""},
      {"{\"ok\":true,\"id\":1,\"mode\":\"pid\",\"protocol\":1}\n", "settle", "has no state (not in pkmd's reply)"},
  };
  for (const Case& c : cases) {
    std::filesystem::remove(sock);
    const BadPkmd fake(sock, c.reply);
    std::string err;
    const Proc r = run_split(ctl + " " + c.args, err);
    SCOPED_TRACE(c.reply);
    EXPECT_EQ(r.status, 69) << r.out << err;  // a reply that is not pkmd's
    EXPECT_TRUE(contains(err, c.says)) << err;
    EXPECT_FALSE(contains(r.out, "disabled")) << r.out;
    EXPECT_FALSE(contains(err, "\xff")) << err;
    if (c.args == "status" && contains(c.says, "state")) {
      EXPECT_TRUE(contains(r.out, "(not in pkmd's reply)")) << r.out;
    }
  }
  // No reply in time: the timeout as given (was "within 0.250000 s").
  std::filesystem::remove(sock);
  const BadPkmd silent(sock, "", true);
  std::string err;
  const Proc r = run_split(ctl + " --timeout 0.25 status", err);
  EXPECT_EQ(r.status, 69) << err;
  EXPECT_TRUE(contains(err, "no reply from pkmd within 0.25 s\n")) << err;
}
