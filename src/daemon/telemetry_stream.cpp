// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/telemetry_stream.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>

#include "pkmd/daemon/protocol.hpp"
#include "pkmd/daemon/request_policy.hpp"

namespace pkmd::daemon {
namespace {

using nlohmann::json;

// The sample line is built for every streamed cycle (up to the cycle rate): written directly
// rather than through a DOM, in the recordings' number format.
void put(std::string& out, double x) {
  if (!std::isfinite(x)) {
    out += "null";
    return;
  }
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  out.append(buf, r.ptr);
}
void put(std::string& out, std::uint64_t x) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  out.append(buf, r.ptr);
}
void put(std::string& out, const core::Six& v) {
  out += '[';
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i != 0) out += ',';
    put(out, v[i]);
  }
  out += ']';
}
void key(std::string& out, const char* k) {
  out += ",\"";
  out += k;
  out += "\":";
}
// Names from the project's own tables: plain ASCII, nothing to escape.
void text(std::string& out, std::string_view s) {
  out += '"';
  out += s;
  out += '"';
}

json vec3(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }

}  // namespace

using nlohmann::json;

std::uint32_t stream_decimation(double cycle_rate_hz, double rate_hz) noexcept {
  if (!(rate_hz > 0.0) || !(cycle_rate_hz > 0.0)) return 1;
  const double d = std::round(cycle_rate_hz / rate_hz);
  return d < 1.0 ? 1u : d > 1e9 ? 1'000'000'000u : static_cast<std::uint32_t>(d);
}

void sample_line(std::string& out, const core::Telemetry& t) {
  out.clear();
  out += "{\"stream\":\"sample\",\"cycle\":";
  put(out, t.cycle);
  key(out, "t");
  put(out, t.t);
  key(out, "state");
  text(out, wire_state(t.state));
  key(out, "mode");
  text(out, mode_name(t.mode));
  key(out, "q_d");
  put(out, t.q_d);
  key(out, "q");
  put(out, t.q);
  key(out, "error");
  put(out, t.error);
  key(out, "current");
  put(out, t.current);
  key(out, "inertia");
  put(out, t.inertia);
  key(out, "pose");
  if (t.pose_measured)
    put(out, t.pose);
  else
    out += "null";
  key(out, "pose_d");
  put(out, t.pose_d);
  key(out, "fresh");
  put(out, static_cast<std::uint64_t>(t.fresh_mask));
  key(out, "saturated");
  put(out, static_cast<std::uint64_t>(t.saturated));
  key(out, "motion");
  if (t.motion_id != 0) {
    out += "{\"id\":";
    put(out, static_cast<std::uint64_t>(t.motion_id));
    key(out, "t");
    put(out, t.motion_t);
    key(out, "duration");
    put(out, t.motion_duration);
    out += '}';
  } else {
    out += "null";
  }
  key(out, "fault");
  if (t.fault != core::FaultCause::none)
    text(out, core::fault_wire_code(t.fault, t.controller_status));
  else
    out += "null";
  out += "}\n";
}

std::string event_line(std::string_view kind, std::uint64_t cycle, double t, nlohmann::json fields) {
  json j = fields.is_object() ? std::move(fields) : json::object();
  j["stream"] = "event";
  j["event"] = kind;
  j["cycle"] = cycle;
  j["t"] = t;
  return serialize_line(j);
}

std::string timing_line(nlohmann::json stats) {
  json j = stats.is_object() ? std::move(stats) : json::object();
  j["stream"] = "timing";
  return serialize_line(j);
}

nlohmann::json geometry_json(const Machine& m) {
  json base = json::array(), platform = json::array();
  for (const Vec3& a : m.base_joints) base.push_back(vec3(a));
  for (const Vec3& p : m.platform_joints) platform.push_back(vec3(p));
  json home = json::array();
  for (int i = 0; i < 6; ++i) home.push_back(m.home_pose[i]);
  return json{{"geometry",
               {{"base_joints", base},
                {"platform_joints", platform},
                {"home_pose", home},
                {"stroke", json::array({m.stroke_min, m.stroke_max})},
                {"orientation", "R = Rz(c) Ry(b) Rx(a)"}}}};
}

}  // namespace pkmd::daemon
