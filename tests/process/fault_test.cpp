// SPDX-License-Identifier: Apache-2.0
// A fault injected in the in-process plant (plant.faults, the rig's fault schedule, on machine
// time since power-on: lockstep, so it fires at a determined cycle): a drive fault while
// holding, and one mid-benchmark, latches, disables the drives (currents zero in the recorded
// telemetry), refuses motions with `faulted`, and `enable` clears it (the injected fault is
// one-shot) so that the benchmark runs again.
#include "pkmd_process.hpp"

namespace pkmd::process_test {
namespace {

constexpr double kRate = 2000.0;  // control.rate_hz of config/palida.yaml

// One drive fault per test, at a machine time the test reaches early: the test's own steps
// take wall time (process spawns on a loaded machine), the schedule runs on machine time.
struct ScheduledFault {
  double at;  // [s] of machine time since power-on
  int drive;  // 0..5
  const char* value;
};

class PkmdFault : public PkmdTest {
 protected:
  virtual ScheduledFault fault() const = 0;

  std::string adjust_config(std::string text) const override {
    const ScheduledFault f = fault();
    char entry[256];
    std::snprintf(entry, sizeof entry, "plant:\n  faults:\n    - {at: %.2f, kind: drive_fault, drive: %d, value: %s}\n",
                  f.at, f.drive, f.value);
    return replace_once(std::move(text), "plant:\n", entry);
  }
  std::string drive_name() const { return std::to_string(fault().drive + 1); }

  static double machine_time(const json& s) { return static_cast<double>(s.value("cycles", 0ULL)) / kRate; }

  // The telemetry rows (record CSV) with state faulted: all currents zero?
  static void expect_faulted_rows_have_zero_current(const std::string& csv_path) {
    std::istringstream in(read_file(csv_path));
    std::string header, line;
    ASSERT_TRUE(std::getline(in, header)) << csv_path;
    std::vector<std::string> cols;
    {
      std::istringstream h(header);
      for (std::string c; std::getline(h, c, ',');) cols.push_back(c);
    }
    const auto i1 = std::find(cols.begin(), cols.end(), "i1_A") - cols.begin();
    const auto st = std::find(cols.begin(), cols.end(), "state") - cols.begin();
    const auto fresh = std::find(cols.begin(), cols.end(), "fresh") - cols.begin();
    ASSERT_LT(static_cast<std::size_t>(i1 + 5), cols.size()) << header;
    ASSERT_LT(static_cast<std::size_t>(fresh), cols.size()) << header;
    int faulted_rows = 0, controlled_rows = 0;
    while (std::getline(in, line)) {
      std::vector<std::string> f;
      std::istringstream l(line);
      for (std::string c; std::getline(l, c, ',');) f.push_back(c);
      if (f.size() != cols.size()) continue;
      const std::string& state = f[static_cast<std::size_t>(st)];
      if (state == "holding" || state == "moving") {
        // The in-process plant is lockstep: every drive's TPDO is in time (bits 0..5 set).
        ++controlled_rows;
        EXPECT_EQ(f[static_cast<std::size_t>(fresh)], "63") << line;
      }
      if (state != "faulted") continue;
      ++faulted_rows;
      for (int j = 0; j < 6; ++j)
        ASSERT_EQ(std::stod(f[static_cast<std::size_t>(i1 + j)]), 0.0) << "current " << j + 1 << " in: " << line;
    }
    EXPECT_GT(faulted_rows, 0) << "no faulted rows recorded in " << csv_path;
    EXPECT_GT(controlled_rows, 0) << "no holding or moving rows recorded in " << csv_path;
  }

  void expect_faulted(const json& s, const std::string& drive) {
    EXPECT_EQ(s.value("state", ""), "faulted") << s.dump() << "\n" << log_excerpt();
    ASSERT_TRUE(s["fault"].is_object()) << s.dump();
    EXPECT_EQ(s["fault"].value("code", ""), "drive_fault") << s.dump();
    EXPECT_EQ(s["fault"].value("stop", ""), "immediate") << s.dump();  // stop category 0
    EXPECT_NE(s["fault"].value("message", "").find("drive " + drive), std::string::npos) << s.dump();
    const std::string emcy = std::string("EMCY 0x") + (fault().value + 2);  // the injected code
    EXPECT_NE(s["fault"].value("message", "").find(emcy), std::string::npos) << s.dump();
    EXPECT_TRUE(s["motion"].is_null()) << s.dump();
  }

  void expect_motions_refused_faulted() {
    for (const char* args : {"run benchmark", "move 0 0 0.8 0 0 0", "home"}) {
      const CtlResult r = ctl(args, 15);
      EXPECT_EQ(r.exit_code, 1) << args << ": " << r.describe();
      EXPECT_NE(r.err.find("[faulted]"), std::string::npos) << args << ": " << r.describe();
    }
  }

  // Latched: still faulted a while later with the same fault; `enable` resets it (the
  // injected fault was one-shot) and the machine moves normally again.
  void expect_latched_then_enable_clears(const json& faulted) {
    std::this_thread::sleep_for(500ms);
    json s = raw_status();
    EXPECT_EQ(s.value("state", ""), "faulted") << s.dump();
    // The same fault; its flight record is named once written (0.3 s after it).
    json now = s["fault"], then = faulted["fault"];
    for (json* f : {&now, &then})
      if (f->is_object()) f->erase("flight_record");
    EXPECT_EQ(now, then) << s.dump();
    EXPECT_NE(pkmd_->log().find("FAULT: drive fault (drive " + drive_name() + ": node "), std::string::npos)
        << log_excerpt();
    // The log line carries the drive's EMCY code, as the status does.
    EXPECT_NE(pkmd_->log().find("): EMCY 0x" + std::string(fault().value + 2)), std::string::npos) << log_excerpt();
    EXPECT_NE(pkmd_->log().find("drives disabled at once; latched until enable"), std::string::npos) << log_excerpt();
    ASSERT_NO_FATAL_FAILURE(enable());
    s = raw_status();
    EXPECT_TRUE(s["fault"].is_null()) << s.dump();
    const CtlResult again = ctl("run benchmark --wait", 60);
    EXPECT_EQ(again.exit_code, 0) << again.describe() << "\n" << log_excerpt();
    s = raw_status();
    EXPECT_EQ(s.value("last_motion", json::object()).value("outcome", ""), "completed") << s.dump();
    EXPECT_TRUE(s["fault"].is_null()) << s.dump();
    EXPECT_EQ(s.value("state", ""), "enabled") << s.dump();
  }
};

class PkmdFaultHolding : public PkmdFault {
 protected:
  ScheduledFault fault() const override { return {4.0, 2, "0x2310"}; }
};

class PkmdFaultMoving : public PkmdFault {
 protected:
  ScheduledFault fault() const override { return {4.0, 4, "0x3210"}; }
};

TEST_F(PkmdFaultHolding, DriveFaultLatchesDisablesAndEnableClearsIt) {
  const double at = fault().at;
  ASSERT_NO_FATAL_FAILURE(enable());
  json s = raw_status();
  ASSERT_LT(machine_time(s), at - 0.5) << "enabled only at machine time " << machine_time(s)
                                       << " s: too late for the scheduled fault";
  const std::string csv = dir_.file("telemetry.csv");
  ASSERT_EQ(ctl("record start " + csv, 15).exit_code, 0);

  s = wait_status([](const json& j) { return is_state(j, "faulted"); }, 30s);
  ASSERT_NO_FATAL_FAILURE(expect_faulted(s, drive_name()));
  EXPECT_GE(machine_time(s), at) << s.dump();
  EXPECT_TRUE(s["last_motion"].is_null()) << s.dump();
  std::this_thread::sleep_for(300ms);  // some faulted telemetry rows
  ASSERT_EQ(ctl("record stop", 15).exit_code, 0);
  ASSERT_NO_FATAL_FAILURE(expect_faulted_rows_have_zero_current(csv));
  ASSERT_NO_FATAL_FAILURE(expect_motions_refused_faulted());
  ASSERT_NO_FATAL_FAILURE(expect_latched_then_enable_clears(s));
}

TEST_F(PkmdFaultMoving, DriveFaultMidBenchmarkLatchesDisablesAndEnableClearsIt) {
  const double at = fault().at;
  ASSERT_NO_FATAL_FAILURE(enable());
  const std::string csv = dir_.file("telemetry.csv");
  ASSERT_EQ(ctl("record start " + csv, 15).exit_code, 0);
  // The benchmark started ~1.5 s of machine time before the fault (over a raw connection: a
  // process spawn per request is slow on a loaded machine).
  json s = wait_status([&](const json& j) { return machine_time(j) >= at - 1.5; }, 30s);
  ASSERT_GE(machine_time(s), at - 1.5) << s.dump();
  ASSERT_LT(machine_time(s), at - 0.5) << "too late to start the motion before the fault: " << s.dump();
  RawClient c(socket_);
  const json accepted = c.request(R"({"cmd":"run","trajectory":"benchmark"})");
  ASSERT_TRUE(accepted.value("ok", false)) << accepted.dump();
  const double t_request = machine_time(raw_status());
  const auto motion_id = accepted["motion"].value("id", 0ULL);
  const double duration = accepted["motion"].value("duration", 0.0);
  ASSERT_LT(t_request, at - 0.1) << "too late to start the motion before the fault";
  ASSERT_GT(t_request + duration, at + 0.1) << "the motion would end before the fault";

  s = wait_status([](const json& j) { return is_state(j, "faulted"); }, 30s);
  ASSERT_NO_FATAL_FAILURE(expect_faulted(s, drive_name()));
  EXPECT_GE(machine_time(s), at) << s.dump();
  ASSERT_TRUE(s["last_motion"].is_object()) << s.dump();
  EXPECT_EQ(s["last_motion"].value("id", 0ULL), motion_id) << s.dump();
  EXPECT_EQ(s["last_motion"].value("outcome", ""), "faulted") << s.dump();
  EXPECT_EQ(s["last_motion"].value("name", ""), "benchmark") << s.dump();
  EXPECT_GT(s["last_motion"].value("t", 0.0), 0.0) << s.dump();
  EXPECT_LT(s["last_motion"].value("t", 1e9), duration) << s.dump();
  std::this_thread::sleep_for(300ms);
  ASSERT_EQ(ctl("record stop", 15).exit_code, 0);
  ASSERT_NO_FATAL_FAILURE(expect_faulted_rows_have_zero_current(csv));
  ASSERT_NO_FATAL_FAILURE(expect_motions_refused_faulted());
  ASSERT_NO_FATAL_FAILURE(expect_latched_then_enable_clears(s));
}

}  // namespace
}  // namespace pkmd::process_test
