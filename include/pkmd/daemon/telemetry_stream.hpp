// SPDX-License-Identifier: Apache-2.0
#pragma once
// The telemetry stream's lines (docs/telemetry.md), built on the supervisor from the samples and
// events it drains: pure functions, so that the wire format is tested without a daemon. Every
// line is one JSON object with "stream" and ends in '\n'; numbers in the shortest form that
// reads back to the same double, a non-finite one as null.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "pkmd/core/motion_core.hpp"
#include "pkmd/model/machine.hpp"

namespace pkmd::daemon {

// d = max(1, round(cycle_rate_hz / rate_hz)): every d-th cycle's sample (cycle % d == 0).
std::uint32_t stream_decimation(double cycle_rate_hz, double rate_hz) noexcept;

// {"stream":"sample", "cycle", "t", "state", "mode", "q_d", "q", "error", "current", "inertia",
//  "pose" (null until measured), "pose_d", "fresh", "saturated", "motion" (null or {"id", "t",
//  "duration"}), "fault" (null or its wire code)}. Appended to `out` (cleared first).
void sample_line(std::string& out, const core::Telemetry& t);

// {"stream":"event", "event": kind, "cycle", "t", ...fields}: `fields` must be an object (its
// keys are merged in).
std::string event_line(std::string_view kind, std::uint64_t cycle, double t, nlohmann::json fields);

// {"stream":"timing", ...the stats reply's keys}.
std::string timing_line(nlohmann::json stats);

// The geometry reply's data: {"geometry": {"base_joints", "platform_joints", "home_pose",
// "stroke", "orientation"}} (docs/telemetry.md).
nlohmann::json geometry_json(const Machine& m);

}  // namespace pkmd::daemon
