// SPDX-License-Identifier: Apache-2.0
// The `drives` reply from the RT side's published snapshot of the drives' CANopen status
// (drive_diagnostics.hpp). Off the RT path.
#include "pkmd/daemon/drive_diagnostics.hpp"

#include <cstdio>
#include <nlohmann/json.hpp>

#include "pkmd/canopen/emcy.hpp"
#include "pkmd/system/system_config.hpp"

namespace pkmd::daemon {
namespace {

using nlohmann::json;

struct CodeName {
  std::uint16_t code;
  const char* meaning;
};

// The codes this project sends or acts on (canopen/emcy.hpp), then CiA 301 Table 21's other
// named codes of the communication classes.
constexpr CodeName kCodes[] = {
    {canopen::emcy_code::kNoError, "error reset or no error"},
    {canopen::emcy_code::kGeneric, "generic error"},
    {canopen::emcy_code::kCurrent, "current, device output side"},
    {canopen::emcy_code::kVoltage, "voltage inside the device (DC link)"},
    {canopen::emcy_code::kTemperature, "device temperature"},
    {canopen::emcy_code::kPositionSensor, "position sensor (encoder)"},
    {canopen::emcy_code::kCommunication, "communication (SYNC lost)"},
    {canopen::emcy_code::kCanOverrun, "CAN overrun: a frame was lost"},
    {canopen::emcy_code::kErrorPassive, "CAN controller error-passive"},
    {canopen::emcy_code::kHeartbeat, "life guard or heartbeat error"},
    {canopen::emcy_code::kBusOffRecovered, "recovered from bus-off"},
    {0x8150, "CAN-ID collision"},
    {canopen::emcy_code::kPdoLength, "PDO not processed: length error"},
    {0x8220, "PDO length exceeded"},
    {0x8240, "unexpected SYNC data length"},
    {canopen::emcy_code::kRpdoTimeout, "RPDO timeout"},
};

// Classes by the code's high byte (CiA 301 Table 21; 0x73, 0x86 from CiA 402).
constexpr CodeName kClasses[] = {
    {0x21, "current, device input side"},
    {0x22, "current inside the device"},
    {0x23, "current, device output side"},
    {0x31, "mains voltage"},
    {0x32, "voltage inside the device"},
    {0x33, "output voltage"},
    {0x41, "ambient temperature"},
    {0x42, "device temperature"},
    {0x61, "internal software"},
    {0x62, "user software"},
    {0x63, "data set"},
    {0x73, "sensor"},
    {0x81, "communication"},
    {0x82, "protocol error"},
    {0x86, "control (e.g. following error)"},
};

// By the high nibble: the generic class.
constexpr CodeName kGroups[] = {
    {0x0, "error reset or no error"},
    {0x1, "generic error"},
    {0x2, "current"},
    {0x3, "voltage"},
    {0x4, "temperature"},
    {0x5, "device hardware"},
    {0x6, "device software"},
    {0x7, "additional modules"},
    {0x8, "monitoring"},
    {0x9, "external error"},
    {0xF, "additional functions / device specific"},
};

std::string bus_of(const SystemConfig& cfg, std::size_t b) {
  return b < cfg.can.buses.size() ? cfg.can.buses[b].name : std::to_string(b);
}

std::string eds_of(const SystemConfig& cfg, std::size_t j) {
  if (j < cfg.can.commissioning.size() && !cfg.can.commissioning[j].eds.empty()) return cfg.can.commissioning[j].eds;
  return "built-in (family A)";
}

json emcy_json(std::uint16_t code) { return json{{"code", hex(code, 4)}, {"meaning", emcy_meaning(code)}}; }

// What the RT side published of one drive, under the reply's keys.
void add_status(json& d, const canopen::DriveStatus& s) {
  d["vendor_id"] = hex(s.vendor_id, 8);
  d["product_code"] = hex(s.product_code, 8);
  d["startup"] = canopen::to_string(s.startup);
  d["startup_error"] =
      s.startup_error == canopen::StartupError::none ? json(nullptr) : json(canopen::to_string(s.startup_error));
  d["state"] = canopen::to_string(s.state);
  d["statusword"] = hex(s.statusword, 4);
  const bool heard = s.heartbeat_age_ns >= 0;  // a heartbeat (or the boot-up) came in
  d["nmt"] = heard ? json(canopen::to_string(s.nmt)) : json(nullptr);
  d["heartbeat"] = heartbeat_name(s.heartbeat);
  d["heartbeat_age_ms"] = heard ? json(static_cast<double>(s.heartbeat_age_ns) / 1e6) : json(nullptr);
  d["error_register"] = hex(s.error_register, 2);
  if (s.emcy_count != 0) {
    json e = emcy_json(s.last_emcy_code);
    e["informational"] = canopen::emcy_is_informational(s.last_emcy_code);
    d["last_emcy"] = std::move(e);
  } else {
    d["last_emcy"] = nullptr;
  }
  d["emcy_latched"] = s.emcy_latched;
  d["emcy_latched_code"] = s.emcy_latched ? json(hex(s.emcy_code, 4)) : json(nullptr);
  d["emcy_count"] = s.emcy_count;
  d["emcy_informational"] = s.emcy_informational;
  d["boot_ups"] = s.boot_ups;
  d["recommissioned"] = s.recommissioned;
  d["sdo_exchanges"] = s.sdo_exchanges;
  d["tpdo_missed"] = s.tpdo_missed;
  d["tpdo_late"] = s.tpdo_late;
  d["malformed"] = s.malformed;
  d["faulted"] = s.faulted();
}

// The same keys, null: no status published of this drive (yet).
void add_no_status(json& d) {
  for (const char* k : {"vendor_id",
                        "product_code",
                        "startup",
                        "startup_error",
                        "state",
                        "statusword",
                        "nmt",
                        "heartbeat",
                        "heartbeat_age_ms",
                        "error_register",
                        "last_emcy",
                        "emcy_latched",
                        "emcy_latched_code",
                        "emcy_count",
                        "emcy_informational",
                        "boot_ups",
                        "recommissioned",
                        "sdo_exchanges",
                        "tpdo_missed",
                        "tpdo_late",
                        "malformed",
                        "faulted"})
    d[k] = nullptr;
}

}  // namespace

const char* emcy_meaning(std::uint16_t code) noexcept {
  for (const CodeName& c : kCodes)
    if (c.code == code) return c.meaning;
  const auto cls = static_cast<std::uint16_t>(code >> 8);
  for (const CodeName& c : kClasses)
    if (c.code == cls) return c.meaning;
  const auto group = static_cast<std::uint16_t>(code >> 12);
  for (const CodeName& c : kGroups)
    if (c.code == group) return c.meaning;
  return "unknown class";
}

const char* heartbeat_name(canopen::HeartbeatStatus s) noexcept {
  switch (s) {
    case canopen::HeartbeatStatus::not_seen: return "not-seen";
    case canopen::HeartbeatStatus::alive: return "alive";
    case canopen::HeartbeatStatus::timed_out: return "timed-out";
  }
  return "?";
}

std::string hex(std::uint32_t value, int digits) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%0*X", digits, static_cast<unsigned>(value));
  return b;
}

json drives_report(const DriveDiagnosticsSnapshot& snap, const SystemConfig& cfg) {
  const bool published = snap.publications != 0;
  json r = json::object();
  r["cycle"] = published ? json(snap.cycle) : json(nullptr);
  r["time_s"] = published ? json(static_cast<double>(snap.time_ns) / 1e9) : json(nullptr);
  r["bus_phase"] = published ? json(canopen::to_string(snap.phase)) : json(nullptr);
  r["published_every_ms"] = static_cast<double>(kDiagnosticsEveryCycles) * 1e3 / cfg.base.control.rate_hz;
  json drives = json::array();
  for (std::size_t j = 0; j < cfg.can.drives.size(); ++j) {
    const canopen::DriveConfig& c = cfg.can.drives[j];
    json d = json::object();
    d["index"] = j;
    d["drive"] = j + 1;
    d["node_id"] = c.node_id;
    d["bus"] = bus_of(cfg, c.bus);
    d["eds"] = eds_of(cfg, j);
    if (published && j < snap.count)
      add_status(d, snap.drives[j]);
    else
      add_no_status(d);
    drives.push_back(std::move(d));
  }
  r["drives"] = std::move(drives);
  return r;
}

}  // namespace pkmd::daemon
