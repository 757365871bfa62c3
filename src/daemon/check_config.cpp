// SPDX-License-Identifier: Apache-2.0
// `pkmd --check`: what start-up does with a config, short of opening the hardware. A config it
// passes starts and runs its benchmark motion; otherwise it says why not.
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "pkmd/canopen/bus_budget.hpp"
#include "pkmd/canopen/commissioning.hpp"
#include "pkmd/canopen/eds.hpp"
#include "pkmd/common/escaped.hpp"
#include "pkmd/control/motion_check.hpp"
#include "pkmd/daemon/bus_setup.hpp"
#include "pkmd/daemon/command_line.hpp"
#include "pkmd/daemon/control_server.hpp"
#include "pkmd/daemon/daemon.hpp"
#include "pkmd/daemon/record_requests.hpp"
#include "pkmd/exit_codes.hpp"
#include "pkmd/rt/rt_setup.hpp"
#include "pkmd/system/system_config.hpp"

namespace pkmd::daemon {
namespace {

using nlohmann::json;

constexpr int kExitConfig = 2, kExitBudget = 5;
constexpr int kExitOption = 7;  // an option refused against the config (run_check's `refused` says how)

// File names and config text are bytes, not necessarily UTF-8; the JSON library throws on
// invalid UTF-8 (and that aborted pkmd), so such bytes are printed as U+FFFD.
std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

json budget_json(const canopen::BudgetReport& r) {
  json buses = json::array();
  for (const auto& b : r.buses)
    buses.push_back({{"name", b.name},
                     {"frames_per_cycle", b.frames_per_cycle},
                     {"bits_per_cycle", b.bits_per_cycle},
                     {"load", b.load},
                     {"load_limit", b.load_limit},
                     {"within_limit", b.within_limit}});
  return {{"rate_hz", r.rate_hz}, {"ok", r.ok}, {"buses", buses}};
}

std::string fixed(double v, int digits) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

// The daemon runs all buses on loopback (its in-process plant, lockstep) or none (the load
// refuses a mix, can.buses); each bus is named with its transport, and what --check did with it.
std::string check_transports(const canopen::BusLayout& layout, std::string& summary) {
  std::vector<std::string> loopback, socketcan;
  for (const auto& b : layout.buses) {
    const drivers::BusSpec spec = drivers::parse_bus_spec(b.spec).spec;
    if (spec.kind == drivers::BusKind::loopback)
      loopback.push_back(escaped(b.name));
    else
      socketcan.push_back(escaped(b.name) + " on " + escaped(spec.name));
  }
  const auto list = [](const std::vector<std::string>& v) {
    std::string s;
    for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
    return s;
  };
  const std::string lb = std::to_string(loopback.size()) + " loopback (" + list(loopback) +
                         ": the in-process emulated drives and plant, lockstep)";
  const std::string sc =
      std::to_string(socketcan.size()) + " socketcan (" + list(socketcan) + "; interfaces not opened by --check)";
  summary = socketcan.empty() ? lb : loopback.empty() ? sc : sc + " and " + lb;
  if (!loopback.empty() && !socketcan.empty())
    return "can.buses mix loopback and socketcan: the in-process plant needs all buses on loopback";
  return {};
}

// Longest run of cycles with some drive's current at its limit, in seconds: what the core's
// max_saturation_time supervises (the simulation clips but does not supervise it).
double longest_saturation(const sim::SimResult& r, double current_limit, double period) {
  int run = 0, longest = 0;
  for (const sim::SimTracePoint& p : r.trace) {
    run = p.current.cwiseAbs().maxCoeff() >= current_limit * (1.0 - 1e-12) ? run + 1 : 0;
    longest = std::max(longest, run);
  }
  return longest * period;
}

std::string hex(std::uint32_t v, int digits) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%0*X", digits, v);
  return b;
}

// "0x181 [0x6064:00 32] [dummy 16]": a PDO as start-up maps it.
std::string describe_pdo(const canopen::PdoMapping& m) {
  if (!m.used()) return "not used";
  std::string s = hex(m.cob_id, 3);
  for (const canopen::PdoEntry& e : m.view())
    s += e.is_dummy()
             ? " [dummy " + std::to_string(e.bits) + "]"
             : " [" + hex(e.index, 4) + ":" + hex(e.subindex, 2).substr(2) + " " + std::to_string(e.bits) + "]";
  return s;
}

json pdo_json(const canopen::PdoMapping& m) {
  json entries = json::array();
  for (const canopen::PdoEntry& e : m.view())
    entries.push_back({{"index", e.index}, {"subindex", e.subindex}, {"bits", e.bits}, {"dummy", e.is_dummy()}});
  return {{"cob_id", m.cob_id}, {"used", m.used()}, {"length", m.length_bytes()}, {"entries", entries}};
}

// Per drive: the device description, the SDO sequence start-up will run (commissioning.hpp)
// and the PDO layout it leaves the drive in.
json commissioning_json(const SystemConfig& cfg, std::vector<std::string>& lines) {
  json drives = json::array();
  lines.push_back("commissioning (each write read back; the order start-up runs):");
  for (std::size_t j = 0; j < cfg.can.drives.size(); ++j) {
    const canopen::DriveConfig& d = cfg.can.drives[j];
    const canopen::CommissioningPlan plan = canopen::build_commissioning_plan(cfg.can, j);
    const std::string eds = j < cfg.can.commissioning.size() && !cfg.can.commissioning[j].eds.empty()
                                ? cfg.can.commissioning[j].eds
                                : "none configured (a CiA 402 drive with family A's objects is assumed)";
    std::size_t writes = 0;
    json steps = json::array();
    for (const canopen::CommissioningStep& st : plan.steps) {
      writes += st.kind == canopen::StepKind::write ? 1 : 0;
      steps.push_back({{"kind", canopen::to_string(st.kind)},
                       {"index", st.index},
                       {"subindex", st.sub},
                       {"size", st.size},
                       {"value", st.value},
                       {"mask", st.mask},
                       {"what", st.what},
                       {"source", st.source}});
    }
    lines.push_back("  drive " + std::to_string(j) + " (node " + std::to_string(d.node_id) + ", bus " +
                    cfg.can.buses[d.bus].name + "), EDS " + eds + ": " + std::to_string(plan.steps.size()) +
                    " steps, " + std::to_string(writes) + " writes");
    for (const canopen::CommissioningStep& st : plan.steps) lines.push_back("    " + canopen::describe(st));
    for (const std::string& n : plan.notes) lines.push_back("    note: " + n);
    lines.push_back("    PDOs: TPDO1 " + describe_pdo(d.tpdo) + "; TPDO2 " + describe_pdo(d.status_tpdo) + "; RPDO1 " +
                    describe_pdo(d.rpdo) + "; RPDO2 " + describe_pdo(d.control_rpdo));
    drives.push_back({{"drive", j},
                      {"node_id", d.node_id},
                      {"bus", cfg.can.buses[d.bus].name},
                      {"eds", eds},
                      {"steps", steps},
                      {"notes", plan.notes},
                      {"pdos",
                       {{"tpdo1", pdo_json(d.tpdo)},
                        {"tpdo2", pdo_json(d.status_tpdo)},
                        {"rpdo1", pdo_json(d.rpdo)},
                        {"rpdo2", pdo_json(d.control_rpdo)}}}});
  }
  lines.push_back("master: node " + std::to_string(cfg.can.master.node_id) + ", heartbeat every " +
                  std::to_string(cfg.can.master.heartbeat_period_ms) + " ms on every bus");
  return drives;
}

struct Report {
  json out = json::object();
  std::vector<std::string> problems;  // each makes the config invalid
  std::vector<std::string> lines;     // what was checked, for the text output
};

// The benchmark motion as `pkmctl run benchmark` from home builds and checks it.
bool check_benchmark_motion(const SystemConfig& cfg, const Model& model, Report& rep) {
  const auto motion = make_benchmark_motion(model, cfg.base.machine.home_pose, cfg.benchmark);
  std::string why;
  double duration = 0;
  if (!motion) {
    why = motion.error();
  } else {
    duration = motion->duration();
    const MotionCheckResult chk = check_motion(model, *motion, motion_limits_for(model));
    if (!chk.ok()) why = chk.message;
  }
  rep.out["motion"] = {{"name", "benchmark"}, {"ok", why.empty()}, {"duration", duration}};
  if (!why.empty()) {
    rep.out["motion"]["error"] = why;
    rep.problems.push_back("the benchmark motion (motion.benchmark) would be refused: " + why);
    return false;
  }
  rep.lines.push_back("benchmark motion from home: " + fixed(duration, 2) +
                      " s, strut-space check passed (stroke, cardan and Jacobian conditioning, strut speed, "
                      "acceleration and force)");
  return true;
}

// The benchmark in simulated time with the configured controller, limits and plant: a fault in
// the configured mode is a fault on the machine, and refuses the config. The other modes
// (`pkmctl mode` switches at run time) are run too; a fault there is a warning, since a
// config may be tuned for one mode only (the qemu test's 250 Hz one is).
void check_closed_loop(const SystemConfig& cfg, Report& rep) {
  const double period = 1.0 / cfg.base.control.rate_hz;
  const double current_limit = cfg.base.machine.drives.current_limit;
  const double max_saturation = cfg.supervision.core.max_saturation_time;
  json runs = json::array();
  rep.lines.push_back("benchmark in closed loop, simulated time (configured gains, limits and plant, " +
                      fixed(cfg.base.control.rate_hz, 0) + " Hz):");
  for (const ControlModeRow& row : kControlModes) {
    const ControlMode mode = row.mode;
    sim::SimOptions o = closed_loop_options(cfg, mode);
    o.record = true;
    const sim::SimResult r = sim::run_benchmark(cfg.base.machine, o);
    std::string fault = !r.setup_error.empty() ? r.setup_error : r.faults.empty() ? "" : r.faults.front();
    const double saturated = longest_saturation(r, current_limit, period);
    if (fault.empty() && saturated > max_saturation)
      fault = "current saturated for " + fixed(saturated * 1e3, 1) +
              " ms, more than supervision.max_saturation_time (" + fixed(max_saturation * 1e3, 1) + " ms)";
    const double max_error_um = r.max_error.maxCoeff() * 1e6, max_current = r.max_current.maxCoeff();
    json j{{"mode", to_string(mode)},
           {"ok", fault.empty()},
           {"max_error_um", max_error_um},
           {"max_current_a", max_current}};
    if (!fault.empty()) j["fault"] = fault;
    runs.push_back(j);
    const std::string name = to_string(mode);
    const bool configured = mode == cfg.controller.mode;
    j["configured"] = configured;
    if (fault.empty()) {
      rep.lines.push_back("  " + name + ": fault-free, max error " + fixed(max_error_um, 1) + " um, max current " +
                          fixed(max_current, 2) + " A");
    } else if (configured) {
      rep.lines.push_back("  " + name + " (the configured mode): FAULT: " + fault);
      rep.problems.push_back("the benchmark faults in closed loop in mode " + name + " (controller.mode): " + fault);
    } else {
      rep.lines.push_back("  " + name + ": FAULT: " + fault + " (warning: not the configured mode; `pkmctl mode " +
                          name + "` would fault this motion)");
    }
  }
  rep.out["closed_loop"] = runs;
}

}  // namespace

namespace {

void say_refused(const OptionRefusal& r, bool as_json) {
  std::cerr << "pkmd: " << r.message << "\n";
  if (as_json) std::cout << dump({{"ok", false}, {"error", r.message}, {"exit_code", r.exit_code}}) << "\n";
}

// check_config's work; with `o`, the options judged against the config too (a refusal in
// *refused, kExitOption returned) before the motions are checked.
int run_check(const std::string& path, bool as_json, const std::string& overlay, const DaemonOptions* o,
              OptionRefusal* refused) {
  SystemConfig cfg;
  try {
    cfg = load_system_config(path, overlay);
  } catch (const ConfigError& e) {
    if (as_json)
      std::cout << dump({{"ok", false}, {"error", e.what()}, {"file", e.file()}, {"line", e.line()}, {"key", e.key()}})
                << "\n";
    else
      std::cerr << "pkmd: "
                << exit_code::config_error_words(exit_code::for_config_error({e.file(), path, overlay}), e.file(),
                                                 overlay)
                << ": " << e.what() << "\n";
    return kExitConfig;
  }
  if (o != nullptr) {
    OptionRefusal r;
    if (o->receive_deadline_us > 0) r = check_receive_deadline(o->receive_deadline_us, cfg.base.control.rate_hz);
    if (!r) r = check_real_time(*o);
    if (r) {
      *refused = std::move(r);
      return kExitOption;
    }
  }
  Report rep;
  std::string transports;
  if (std::string why = check_transports(cfg.can, transports); !why.empty()) rep.problems.push_back(std::move(why));
  const canopen::BudgetReport budget = canopen::compute_budget(cfg.can, cfg.base.control.rate_hz);
  const std::vector<std::string> interfaces = describe_can_interfaces(cfg);
  for (const std::string& l : interfaces) rep.lines.push_back("interface " + l);
  rep.out["interfaces"] = interfaces;
  rep.out["drives"] = commissioning_json(cfg, rep.lines);
  rep.out["master"] = {{"node_id", cfg.can.master.node_id},
                       {"heartbeat_period_ms", cfg.can.master.heartbeat_period_ms}};
  const Model model = make_model(cfg.base.machine);
  if (check_benchmark_motion(cfg, model, rep)) check_closed_loop(cfg, rep);

  const bool ok = rep.problems.empty() && budget.ok;
  if (as_json) {
    json out = budget_json(budget);
    out.update(rep.out);
    out["file"] = path;
    out["transports"] = transports;
    out["ok"] = ok;
    if (!rep.problems.empty()) {
      out["error"] = rep.problems.front();
      out["problems"] = rep.problems;
    }
    std::cout << dump(out) << "\n";
  } else {
    std::cout << "config " << path << ": " << (rep.problems.empty() ? "valid" : "loaded") << " ("
              << cfg.can.drives.size() << " drives, " << cfg.can.buses.size() << " buses, " << cfg.base.control.rate_hz
              << " Hz, mode " << to_string(cfg.controller.mode) << ")\n"
              << "checked: every key, its type and range; buses: " << transports << "\n"
              << canopen::format_budget(budget);
    for (const std::string& l : rep.lines) std::cout << l << "\n";
    if (!budget.ok) std::cout << "REFUSED: a bus is over its load limit\n";
    for (const std::string& p : rep.problems) std::cout << "REFUSED: " << p << "\n";
  }
  if (!rep.problems.empty()) return kExitConfig;
  return budget.ok ? 0 : kExitBudget;
}

// "Permission denied" etc.; errno as it was.
std::string errno_words(int e) { return std::strerror(e); }

}  // namespace

int check_config(const std::string& path, bool as_json, const std::string& overlay) {
  return run_check(path, as_json, overlay, nullptr, nullptr);
}

OptionRefusal check_receive_deadline(double receive_deadline_us, double rate_hz) {
  const double most = 0.9 * 1e6 / rate_hz;
  if (!(receive_deadline_us > most)) return {};
  char b[160];
  std::snprintf(b, sizeof b, "--receive-deadline-us %.10g: must be at most 90 %% of the period (%.0f us at %.10g Hz)",
                receive_deadline_us, most, rate_hz);
  return {exit_code::usage, b};
}

OptionRefusal check_command_line(const DaemonOptions& o) {
  if (!o.socket_group.empty())
    if (auto g = resolve_group(o.socket_group); !g) return {exit_code::usage, "--socket-group: " + escaped(g.error())};
  for (const std::string& d : o.record_dirs)
    if (auto r = open_recorder({d}, 1000.0); !r) return {exit_code::cant_create, escaped(r.error())};
  if (!o.socket_path.empty()) {
    const std::string& p = o.socket_path;
    const std::string shown = escaped(p);
    if (p.size() >= sizeof(sockaddr_un{}.sun_path))
      return {exit_code::cant_create, "control socket path '" + shown + "' must be non-empty and shorter than " +
                                          std::to_string(sizeof(sockaddr_un{}.sun_path)) + " bytes"};
    const std::string dir = std::filesystem::path(p).parent_path().string();
    const std::string at = dir.empty() ? "." : dir;
    const std::string hint =
        " (the socket's directory must exist and be writable: under systemd RuntimeDirectory= makes it; otherwise "
        "choose one with --socket PATH)";
    struct stat st {};
    if (::stat(at.c_str(), &st) != 0) {
      const int e = errno;
      return {e == EACCES ? exit_code::no_permission : exit_code::cant_create,
              "control socket " + shown + ": its directory " + escaped(at) + ": " + errno_words(e) + hint};
    }
    if (!S_ISDIR(st.st_mode))
      return {exit_code::cant_create, "control socket " + shown + ": " + escaped(at) + " is not a directory" + hint};
    if (::access(at.c_str(), W_OK | X_OK) != 0) {
      const int e = errno;
      return {e == EACCES ? exit_code::no_permission : exit_code::cant_create,
              "control socket " + shown + ": its directory " + escaped(at) + ": " + errno_words(e)};
    }
    if (::lstat(p.c_str(), &st) == 0 && !S_ISSOCK(st.st_mode))
      return {exit_code::cant_create, "control socket path " + shown + " exists and is not a socket; not replacing it"};
  }
  return {};
}

OptionRefusal check_real_time(const DaemonOptions& o) {
  if (!o.require_rt) return {};
  bool refuse = false;
  std::string summary;
  // The RT thread's own set-up, as start-up runs it, on a thread of its own that ends here.
  std::thread probe([&] {
    rt::CpuDmaLatency dma;
    rt::RtSetupOptions ro;
    ro.require_rt = true;
    ro.cpu = o.rt_cpu;
    ro.fifo_priority = o.rt_priority;
    const rt::RtSetupReport rep = rt::setup_this_thread_for_rt(ro, dma);
    refuse = rep.refuse_start();
    summary = rep.summary();
  });
  probe.join();
  // mlockall is the process's: undone, so that what follows a check allocates as before (a
  // failure leaves the memory locked until the check exits, moments later).
  (void)::munlockall();
  if (!refuse) return {};
  return {exit_code::no_permission, "real-time set-up refused (--require-rt):\n" + summary};
}

int check_startup(const DaemonOptions& o, bool as_json) {
  if (OptionRefusal r = check_command_line(o)) {
    say_refused(r, as_json);
    return r.exit_code;
  }
  OptionRefusal refused;
  const int rc = run_check(o.config_path, as_json, o.overlay_path, &o, &refused);
  if (rc == kExitOption) {
    say_refused(refused, as_json);
    return refused.exit_code;
  }
  if (rc != 0) return exit_code::for_config_error({o.config_path, o.overlay_path});
  return exit_code::ok;
}

}  // namespace pkmd::daemon
