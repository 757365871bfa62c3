// SPDX-License-Identifier: Apache-2.0
// The stream's lines (telemetry_stream.hpp): what a client parses, checked against the sample
// it was built from (every double back exactly), the decimation rule, events and geometry.
#include "pkmd/daemon/telemetry_stream.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "pkmd/model/machine.hpp"

using namespace pkmd;
using namespace pkmd::daemon;
using nlohmann::json;

namespace {

core::Telemetry random_sample(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  core::Telemetry t;
  t.cycle = rng() % 100000000;
  t.t = static_cast<double>(t.cycle) / 2000.0;
  t.state = core::MachineState::moving;
  t.mode = ControlMode::feedforward;
  for (core::Six* v : {&t.q_d, &t.q, &t.error, &t.current, &t.inertia, &t.pose, &t.pose_d})
    for (double& x : *v) x = u(rng) * std::pow(10.0, static_cast<int>(rng() % 12) - 9);
  t.pose_measured = true;
  t.fresh_mask = 0x3f;
  t.saturated = 0x04;
  t.motion_id = 7;
  t.motion_t = 1.25;
  t.motion_duration = 13.6;
  return t;
}

void expect_six(const json& j, const core::Six& v, const char* key) {
  ASSERT_TRUE(j.is_array()) << key;
  ASSERT_EQ(j.size(), 6u) << key;
  for (std::size_t i = 0; i < 6; ++i) EXPECT_EQ(j[i].get<double>(), v[i]) << key << "[" << i << "]";
}

}  // namespace

TEST(TelemetryStream, SampleLineCarriesEveryValueExactly) {
  std::mt19937_64 rng(19);
  std::string line;
  for (int k = 0; k < 200; ++k) {
    const core::Telemetry t = random_sample(rng);
    sample_line(line, t);
    ASSERT_EQ(line.back(), '\n');
    ASSERT_EQ(line.find('\n'), line.size() - 1) << "one line";
    const json j = json::parse(line);
    EXPECT_EQ(j["stream"], "sample");
    EXPECT_EQ(j["cycle"].get<std::uint64_t>(), t.cycle);
    EXPECT_EQ(j["t"].get<double>(), t.t);
    EXPECT_EQ(j["state"], "moving");
    EXPECT_EQ(j["mode"], "feedforward");
    expect_six(j["q_d"], t.q_d, "q_d");
    expect_six(j["q"], t.q, "q");
    expect_six(j["error"], t.error, "error");
    expect_six(j["current"], t.current, "current");
    expect_six(j["inertia"], t.inertia, "inertia");
    expect_six(j["pose"], t.pose, "pose");
    expect_six(j["pose_d"], t.pose_d, "pose_d");
    EXPECT_EQ(j["fresh"], 63);
    EXPECT_EQ(j["saturated"], 4);
    EXPECT_EQ(j["motion"]["id"], 7);
    EXPECT_EQ(j["motion"]["t"].get<double>(), 1.25);
    EXPECT_EQ(j["motion"]["duration"].get<double>(), 13.6);
    EXPECT_TRUE(j["fault"].is_null());
  }
}

TEST(TelemetryStream, SampleLineNullsWhatIsNotThere) {
  core::Telemetry t;  // disabled, never enabled: no pose, no motion
  t.state = core::MachineState::holding;
  t.fault = core::FaultCause::tpdo_missing;
  t.current[2] = std::numeric_limits<double>::quiet_NaN();
  t.current[3] = std::numeric_limits<double>::infinity();
  std::string line;
  sample_line(line, t);
  const json j = json::parse(line);  // a non-finite number is not JSON: it must be null
  EXPECT_EQ(j["state"], "enabled") << "the status's wire names";
  EXPECT_TRUE(j["pose"].is_null());
  EXPECT_TRUE(j["motion"].is_null());
  EXPECT_TRUE(j["current"][2].is_null());
  EXPECT_TRUE(j["current"][3].is_null());
  EXPECT_EQ(j["fault"], core::fault_wire_code(core::FaultCause::tpdo_missing, ControllerStatus::ok));
}

TEST(TelemetryStream, DecimationIsTheNearestWholeNumberOfCycles) {
  EXPECT_EQ(stream_decimation(2000, 2000), 1u);
  EXPECT_EQ(stream_decimation(2000, 100), 20u);
  EXPECT_EQ(stream_decimation(2000, 300), 7u);   // 6.67
  EXPECT_EQ(stream_decimation(2000, 1500), 1u);  // 1.33
  EXPECT_EQ(stream_decimation(2000, 0.001), 2000000u);
  EXPECT_EQ(stream_decimation(2000, 5000), 1u);  // never 0: every cycle at most
  EXPECT_EQ(stream_decimation(2000, 0), 1u);
  EXPECT_EQ(stream_decimation(2000, std::numeric_limits<double>::quiet_NaN()), 1u);
  EXPECT_EQ(stream_decimation(2000, 1e-300), 1000000000u) << "bounded, not an overflow";
}

TEST(TelemetryStream, EventAndTimingLines) {
  const json e = json::parse(event_line("fault", 4400, 2.2, {{"code", "drive_fault"}, {"stop", "immediate"}}));
  EXPECT_EQ(e["stream"], "event");
  EXPECT_EQ(e["event"], "fault");
  EXPECT_EQ(e["cycle"], 4400);
  EXPECT_EQ(e["t"], 2.2);
  EXPECT_EQ(e["code"], "drive_fault");
  // A field cannot forge the line's kind or its time.
  const json f = json::parse(event_line("state", 1, 0.5, {{"stream", "sample"}, {"event", "x"}, {"cycle", 9}}));
  EXPECT_EQ(f["stream"], "event");
  EXPECT_EQ(f["event"], "state");
  EXPECT_EQ(f["cycle"], 1);
  const json bad_text = json::parse(event_line("reload", 1, 0.5, {{"message", "\xff\xfe config"}}));
  EXPECT_TRUE(bad_text["message"].is_string()) << "text that is not UTF-8 is replaced, never an abort";
  const json t = json::parse(timing_line({{"cycles", 10}, {"stream", "forged"}}));
  EXPECT_EQ(t["stream"], "timing");
  EXPECT_EQ(t["cycles"], 10);
}

TEST(TelemetryStream, GeometryIsTheMachines) {
  const Machine m = default_machine();
  const json g = geometry_json(m)["geometry"];
  for (int j = 0; j < kNumStruts; ++j)
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(g["base_joints"][j][k].get<double>(), m.base_joints[static_cast<std::size_t>(j)][k]);
      EXPECT_EQ(g["platform_joints"][j][k].get<double>(), m.platform_joints[static_cast<std::size_t>(j)][k]);
    }
  for (int i = 0; i < 6; ++i) EXPECT_EQ(g["home_pose"][i].get<double>(), m.home_pose[i]);
  EXPECT_EQ(g["stroke"][0].get<double>(), m.stroke_min);
  EXPECT_EQ(g["stroke"][1].get<double>(), m.stroke_max);
  EXPECT_EQ(g["orientation"], "R = Rz(c) Ry(b) Rx(a)");
}
