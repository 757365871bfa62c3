// SPDX-License-Identifier: Apache-2.0
// pkm-plant: the emulated CiA 402 drives and the hexapod plant as a process of their own, on
// the configured buses (normally SocketCAN: vcan for tests, or a bench's real bus), for a pkmd
// running elsewhere. The core is sim::PlantRig, the same rig pkmd embeds for loopback buses.
//
// Loop: ppoll() on the drives' sockets until a frame arrives or the rig's next due time (a
// drive's watchdog, heartbeat or status timer, a scheduled fault, with the wall clock the next
// period boundary; rig.next_due_ns()), then rig.step(monotonic now). No busy polling: an
// emulated CPU (the qemu test) is not spent on idle wake-ups.
// Clocks: lockstep (the plant advances one period per SYNC received: a late or lost SYNC
// stretches simulated time) or wall (the plant advances with the monotonic clock, one period
// per period elapsed, SYNC or not). Faults from the config's plant.faults and from --fault.
// SIGTERM/SIGINT end the run; the summary goes to stdout (text) and --summary-json.
#include <poll.h>
#include <signal.h>
#include <time.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pkmd/canopen/canopen_drive_bus.hpp"
#include "pkmd/canopen/master.hpp"
#include "pkmd/core/motion_core.hpp"
#include "pkmd/drivers/transport_factory.hpp"
#include "pkmd/sim/plant_rig.hpp"
#include "pkmd/system/system_config.hpp"
#include "pkmd/sim/lockstep.hpp"
#include "pkmd/exit_codes.hpp"
#include "pkmd/common/escaped.hpp"
#include "plot.hpp"
#include "tool_support.hpp"

namespace {

using namespace pkmd;
using nlohmann::json;

// Exit codes, stated in --help: pkmd's for the same causes (docs/exit-codes.md).
constexpr int kExitOk = exit_code::ok;
constexpr int kExitSelfTest = exit_code::failed;  // --self-test: the in-process master did not get the drives going
constexpr int kExitUsage =
    exit_code::usage;  // bad command line (options, --bus, --fault, loopback without --self-test)
constexpr int kExitConfig = exit_code::config;    // the config file is invalid (message names file, line, key)
constexpr int kExitBus = exit_code::unavailable;  // a bus could not be opened (no kernel SocketCAN, no interface, ...)
constexpr int kExitSummary = exit_code::cant_create;  // --summary-json could not be written

volatile sig_atomic_t g_stop = 0;
extern "C" void on_signal(int) { g_stop = 1; }

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

struct Options {
  std::string config;
  std::vector<std::string> buses;
  std::string clock = "lockstep";
  std::vector<std::string> faults;
  double duration = 0.0;
  std::string summary_json;
  bool self_test = false;
  std::uint32_t sync_timeout_periods = 10;
};

const char* kHelpFooter = R"(Clocks:
  lockstep  the plant advances one control period per SYNC the drives receive: simulated time
            is SYNC count x period, deterministic whatever the host's timing (the default;
            what tests and pkmd's in-process plant use). No SYNC, no motion.
  wall      the plant advances with the monotonic clock, one period for every period elapsed
            since power-on, SYNC or not, with the currents the drives last applied; the drives
            still latch encoders and answer on SYNC. For a master with its own real-time clock.
Faults (--fault KIND[:DRIVE][=VALUE]@T, T in seconds since the drives powered on; DRIVE 0..5,
  omitted = every drive; also plant.faults: in the config, keys at, kind, drive, value):
  drive_fault=CODE  EMCY CODE (e.g. 0x2310), CiA 402 fault, output off (the master resets it)
  stuck_encoder     the encoder repeats its last count
  encoder_jump=N    N counts added to the encoder, once
  drop_tx=N         the drive drops every N-th frame it sends
  delay_tx=US       every frame sent US microseconds late
  corrupt_tx=N      every N-th frame sent with a wrong length
  silence           the drive sends nothing
  bus_off           the drive's bus goes bus-off (loopback buses only)
  block             the platform is clamped (a collision), no DRIVE
  safe_torque_off   the drive's STO input: power stage off, switch on disabled, no fault, no EMCY
  clear[=KIND]      undo KIND (or every kind) on the drive(s)
  e.g. --fault drive_fault:3=0x2310@1.5 --fault silence:2@0.8 --fault clear:2=silence@1.2
Buses: --bus overrides can.buses[i].spec in order (socketcan:IFNAME, loopback[:NAME]). Loopback
  buses live inside one process: they are refused here unless --self-test, which runs a
  CANopen master and the motion core in this process (lockstep, simulated time; --duration
  default 2 s) and checks that the drives start and enable.
Without --config: the built-in machine and the default three-bus layout (can0..can2).)";

// ---- summary --------------------------------------------------------------------------

// A name from the config as the text shows it: control bytes as \xNN, and every byte above
// ASCII too when it is not UTF-8 (the project's escaping; a terminal gets no stray bytes).
std::string shown_name(const std::string& name) { return pkmd::escaped(name, !pkmd::tools::is_utf8(name)); }

// rx_dropped: frames the kernel dropped because this drive's socket queue was full (SO_RXQ_OVFL):
// a plant process starved of CPU loses SYNCs and RPDOs there, not in the drive's logic.
json drive_json(const sim::PlantRig& rig, const canopen::BusLayout& layout, std::size_t j, std::uint64_t rx_dropped) {
  const auto& d = const_cast<sim::PlantRig&>(rig).drive(j);
  const auto& c = d.counters();
  const auto& f = rig.axis_faults(j);
  char emcy[8];
  std::snprintf(emcy, sizeof emcy, "0x%04X", d.last_emcy_code());
  return {{"drive", j},
          {"node_id", d.node_id()},
          {"bus", layout.buses[layout.drives[j].bus].name},
          {"state", canopen::to_string(d.state())},
          {"nmt", canopen::to_string(d.nmt_state())},
          {"output_enabled", d.output_enabled()},
          {"current_a", d.commanded_current()},
          {"position_counts", d.latched_position()},
          {"last_emcy", emcy},
          {"syncs", c.syncs},
          {"rpdos", c.rpdos},
          {"sync_timeouts", c.sync_timeouts},
          {"rpdo_timeouts", c.rpdo_timeouts},
          {"emcy_sent", c.emcy_sent},
          {"tx_dropped", c.tx_dropped},
          {"tx_corrupted", c.tx_corrupted},
          {"tx_delayed", c.tx_delayed},
          {"tx_failed", c.tx_failed},
          {"malformed", c.malformed},
          {"rx_dropped", rx_dropped},
          {"faults",
           {{"silent", f.silent},
            {"encoder_stuck", f.encoder_stuck},
            {"encoder_offset", f.encoder_offset},
            {"drop_every", f.tx.drop_every},
            {"corrupt_every", f.tx.corrupt_every},
            {"delay_us", f.tx.delay_ns / 1000}}}};
}

json summary_json(const sim::PlantRig& rig, const canopen::BusLayout& layout,
                  const std::vector<std::unique_ptr<drivers::Transport>>& ports, const std::string& clock,
                  double wall_s, const std::string& ended_by) {
  json drives = json::array();
  for (std::size_t j = 0; j < rig.drive_count(); ++j)
    drives.push_back(drive_json(rig, layout, j, j < ports.size() ? ports[j]->counters().rx_dropped : 0));
  const auto& rc = rig.counters();
  json applied = json::array(), pending = json::array();
  for (std::size_t i = 0; i < rig.faults().size(); ++i)
    (i < rig.faults_fired() ? applied : pending).push_back(sim::format_fault(rig.faults()[i]));
  json by_kind = json::object();
  for (std::size_t k = 0; k < sim::kFaultKindCount; ++k)
    if (rc.faults_by_kind[k]) by_kind[sim::to_string(static_cast<sim::FaultKind>(k))] = rc.faults_by_kind[k];
  const sim::Plant& p = rig.plant();
  json pose = json::array();
  for (int i = 0; i < 6; ++i) pose.push_back(p.pose()(i));
  return {{"clock", clock},
          {"ended_by", ended_by},
          {"wall_time_s", wall_s},
          {"simulated_time_s", p.time()},
          {"periods", rc.syncs},
          {"periods_skipped", rc.periods_skipped},
          {"plant",
           {{"status", to_string(p.status())}, {"blocked", p.blocked()}, {"faults", rc.plant_faults}, {"pose", pose}}},
          {"faults",
           {{"applied", applied},
            {"pending", pending},
            {"applied_count", rc.faults_applied},
            {"unsupported", rc.faults_unsupported},
            {"by_kind", by_kind}}},
          {"drives", drives}};
}

void print_summary(const json& s, std::FILE* out) {
  std::fprintf(out, "pkm-plant summary (%s, clock %s): wall %.3f s, simulated %.4f s, %llu periods (%llu skipped)\n",
               s["ended_by"].get<std::string>().c_str(), s["clock"].get<std::string>().c_str(),
               s["wall_time_s"].get<double>(), s["simulated_time_s"].get<double>(),
               static_cast<unsigned long long>(s["periods"].get<std::uint64_t>()),
               static_cast<unsigned long long>(s["periods_skipped"].get<std::uint64_t>()));
  const json& p = s["plant"];
  std::fprintf(out, "plant: %s%s, %llu advance faults\n", p["status"].get<std::string>().c_str(),
               p["blocked"].get<bool>() ? ", blocked" : "",
               static_cast<unsigned long long>(p["faults"].get<std::uint64_t>()));
  std::fprintf(out, "%-5s %-4s %-5s %-24s %-15s %8s %8s %5s %5s %5s %7s %7s %7s %6s %6s\n", "drive", "node", "bus",
               "state", "nmt", "syncs", "rpdos", "sto", "rto", "emcy", "last", "dropped", "corrupt", "txfail",
               "rxdrop");
  for (const json& d : s["drives"]) {
    std::fprintf(out, "%-5d %-4d %-5s %-24s %-15s %8llu %8llu %5llu %5llu %5llu %7s %7llu %7llu %6llu %6llu\n",
                 d["drive"].get<int>(), d["node_id"].get<int>(), shown_name(d["bus"].get<std::string>()).c_str(),
                 d["state"].get<std::string>().c_str(), d["nmt"].get<std::string>().c_str(),
                 static_cast<unsigned long long>(d["syncs"].get<std::uint64_t>()),
                 static_cast<unsigned long long>(d["rpdos"].get<std::uint64_t>()),
                 static_cast<unsigned long long>(d["sync_timeouts"].get<std::uint64_t>()),
                 static_cast<unsigned long long>(d["rpdo_timeouts"].get<std::uint64_t>()),
                 static_cast<unsigned long long>(d["emcy_sent"].get<std::uint64_t>()),
                 d["last_emcy"].get<std::string>().c_str(),
                 static_cast<unsigned long long>(d["tx_dropped"].get<std::uint64_t>()),
                 static_cast<unsigned long long>(d["tx_corrupted"].get<std::uint64_t>()),
                 static_cast<unsigned long long>(d["tx_failed"].get<std::uint64_t>()),
                 static_cast<unsigned long long>(d["rx_dropped"].get<std::uint64_t>()));
  }
  const json& f = s["faults"];
  std::fprintf(out, "faults: %llu applied, %llu could not act, %zu pending\n",
               static_cast<unsigned long long>(f["applied_count"].get<std::uint64_t>()),
               static_cast<unsigned long long>(f["unsupported"].get<std::uint64_t>()), f["pending"].size());
  for (const json& a : f["applied"]) std::fprintf(out, "  applied %s\n", a.get<std::string>().c_str());
  for (const json& a : f["pending"]) std::fprintf(out, "  pending %s\n", a.get<std::string>().c_str());
}

// ---- the run ---------------------------------------------------------------------------

struct Opened {
  drivers::LoopbackRegistry registry;
  std::vector<std::unique_ptr<drivers::Transport>> drive_ports, master_ports;
  std::vector<pollfd> fds;
};

int run(const Options& o) {
  // The summary's file, before the run (which may last hours): a path that cannot be written,
  // or the config's own file, is refused now, not at the end.
  if (!o.summary_json.empty()) {
    pkmd::tools::note_input(o.config, "--config");
    if (std::string why = pkmd::tools::check_output_file(o.summary_json); !why.empty()) {
      std::fprintf(stderr, "pkm-plant: cannot write --summary-json %s: %s\n", pkmd::escaped(o.summary_json).c_str(),
                   why.c_str());
      return kExitSummary;
    }
    if (std::string why = pkmd::tools::planned_outputs_error({{o.summary_json, "--summary-json"}}); !why.empty()) {
      std::fprintf(stderr, "pkm-plant: %s\n", why.c_str());
      return kExitSummary;
    }
  }
  // Config.
  SystemConfig cfg;
  try {
    if (!o.config.empty()) {
      cfg = load_system_config(o.config);
    } else {
      cfg.base.machine = default_machine();
      cfg.plant_nominal = cfg.base.machine;
      cfg.can = canopen::default_bus_layout();
    }
  } catch (const ConfigError& e) {
    // As pkmd: 66 when the file cannot be read, 78 when its text is invalid.
    const int rc = exit_code::for_config_error({e.file(), o.config});
    std::fprintf(stderr, "pkm-plant: %s: %s\n", rc == exit_code::no_input ? "cannot read the config" : "invalid config",
                 e.what());
    return rc;
  }
  canopen::BusLayout& layout = cfg.can;
  if (o.buses.size() > layout.buses.size()) {
    std::fprintf(stderr,
                 "pkm-plant: %zu --bus given, but the layout has %zu buses (--bus overrides can.buses in order)\n",
                 o.buses.size(), layout.buses.size());
    return kExitUsage;
  }
  for (std::size_t b = 0; b < o.buses.size(); ++b) layout.buses[b].spec = o.buses[b];
  std::size_t loopback = 0;
  for (const auto& b : layout.buses) {
    const auto spec = drivers::parse_bus_spec(b.spec);
    if (!spec.ok) {
      std::fprintf(stderr, "pkm-plant: bus '%s': %s\n", shown_name(b.name).c_str(), pkmd::escaped(spec.error).c_str());
      return kExitUsage;
    }
    if (spec.spec.kind == drivers::BusKind::loopback) ++loopback;
  }
  if (o.self_test && loopback != layout.buses.size()) {
    std::fprintf(stderr, "pkm-plant: --self-test runs on loopback buses only (every bus)\n");
    return kExitUsage;
  }
  // Faults: the config's, then the command line's.
  sim::RigOptions ro;
  ro.period = 1.0 / cfg.base.control.rate_hz;
  ro.faults = cfg.faults;
  ro.sync_timeout_periods = o.sync_timeout_periods;
  for (const auto& spec : o.faults) {
    const auto f = sim::parse_fault_spec(spec);
    if (!f.ok) {
      std::fprintf(stderr, "pkm-plant: %s\n", pkmd::escaped(f.error).c_str());
      return kExitUsage;
    }
    if (f.entry.kind == sim::FaultKind::bus_off && loopback != layout.buses.size()) {
      std::fprintf(
          stderr,
          "pkm-plant: fault '%s': bus_off needs loopback buses (a kernel CAN bus cannot be switched off from here)\n",
          pkmd::escaped(spec).c_str());
      return kExitUsage;
    }
    if (!ro.faults.add(f.entry)) {
      std::fprintf(stderr, "pkm-plant: more than %zu faults scheduled\n", sim::FaultSchedule::kCapacity);
      return kExitUsage;
    }
  }
  if (o.clock == "wall") ro.clock = sim::RigClock::wall;
  if (o.self_test) ro.clock = sim::RigClock::lockstep;  // simulated time (--clock refused with it)

  // Buses: one endpoint (socket) per drive, with the drive's receive filters.
  Opened io;
  std::vector<drivers::Transport*> dt;
  for (std::size_t j = 0; j < layout.drives.size(); ++j) {
    const auto& d = layout.drives[j];
    auto opened = drivers::open_configured_bus(layout.buses[d.bus].name, layout.buses[d.bus].spec,
                                               layout.buses[d.bus].fd, sim::drive_receive_filters(d), io.registry);
    if (!opened.transport) {
      std::fprintf(stderr, "pkm-plant: drive %zu (node %u): %s\n", j, d.node_id, opened.error.c_str());
      return kExitBus;
    }
    if (auto* s = dynamic_cast<drivers::SocketCanTransport*>(opened.transport.get()))
      io.fds.push_back({s->fd(), POLLIN, 0});
    dt.push_back(opened.transport.get());
    io.drive_ports.push_back(std::move(opened.transport));
  }
  if (loopback != 0 && !o.self_test) {
    std::fprintf(stderr,
                 "pkm-plant: %zu of the %zu buses are loopback: a loopback bus lives inside one process, so no master "
                 "elsewhere could reach these drives; give socketcan buses (--bus socketcan:vcan0 ...) or run "
                 "--self-test\n",
                 loopback, layout.buses.size());
    return kExitUsage;
  }
  // The physical machine (plant_nominal), not the controller's possibly identified model.
  sim::PlantRig rig(cfg.plant_nominal, cfg.plant, layout, dt, ro);
  if (rig.plant().status() != sim::PlantStatus::ok) {
    std::fprintf(stderr, "pkm-plant: the plant refuses the config: %s\n", to_string(rig.plant().status()));
    return kExitConfig;
  }

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);

  const std::int64_t wall0 = monotonic_ns();
  std::string ended_by = "duration";
  int rc = kExitOk;
  if (o.self_test) {
    // Master + motion core + rig in one thread, lockstep in simulated time (as pkmd's
    // in-process plant and tests/support/bus_machine.hpp do).
    std::vector<drivers::Transport*> mt;
    for (std::size_t b = 0; b < layout.buses.size(); ++b) {
      auto opened = drivers::open_configured_bus(layout.buses[b].name, layout.buses[b].spec, layout.buses[b].fd,
                                                 canopen::master_receive_filters(layout, b), io.registry);
      if (!opened.transport) {
        std::fprintf(stderr, "pkm-plant: master: %s\n", opened.error.c_str());
        return kExitBus;
      }
      mt.push_back(opened.transport.get());
      io.master_ports.push_back(std::move(opened.transport));
    }
    canopen::MasterOptions mo;
    mo.sdo_timeout_ns = cfg.supervision.sdo_timeout_ns;
    canopen::Master master(layout, mt, mo);
    core::CoreOptions co = cfg.supervision.core;
    co.period = ro.period;
    canopen::CanopenDriveBus drive_bus(master);
    core::MotionCore mc(drive_bus, make_model(cfg.base.machine), cfg.controller, co);
    const auto period = static_cast<std::int64_t>(std::llround(ro.period * 1e9));
    const double duration = o.duration > 0 ? o.duration : 2.0;
    const auto cycles = static_cast<std::int64_t>(std::llround(duration / ro.period));
    std::int64_t now = 0;
    rig.power_on(now);
    master.start(now);
    bool enable_sent = false, operational = false, enabled = false;
    for (std::int64_t k = 0; k < cycles && !g_stop; ++k) {
      sim::lockstep_cycle(rig, mc, now);
      now += period;
      if (master.phase() == canopen::MasterPhase::operational) operational = true;
      if (operational && !enable_sent) {
        core::Command c;
        c.kind = core::Command::Kind::enable;
        mc.handle(c);
        enable_sent = true;
      }
      if (mc.state() == core::MachineState::holding) enabled = true;
    }
    if (g_stop) ended_by = "signal";
    std::printf("self-test: master %s, drives %s, machine %s at the end\n",
                operational ? "operational" : "NOT operational", enabled ? "enabled" : "NOT enabled",
                core::to_string(mc.state()));
    if (!operational || !enabled) rc = kExitSelfTest;
  } else {
    rig.power_on(monotonic_ns());
    const std::int64_t end_ns = o.duration > 0 ? wall0 + static_cast<std::int64_t>(o.duration * 1e9) : 0;
    for (;;) {
      if (g_stop) {
        ended_by = "signal";
        break;
      }
      const std::int64_t now = monotonic_ns();
      if (end_ns && now >= end_ns) break;
      // Until the next due time or a frame; at most 100 ms (SIGTERM also ends the wait).
      constexpr std::int64_t kMaxWaitNs = 100'000'000;
      const std::int64_t due = rig.next_due_ns();
      std::int64_t wait = due == INT64_MAX ? kMaxWaitNs : std::clamp<std::int64_t>(due - now, 0, kMaxWaitNs);
      if (end_ns) wait = std::min(wait, std::max<std::int64_t>(end_ns - now, 0));
      timespec to{static_cast<time_t>(wait / 1'000'000'000), static_cast<long>(wait % 1'000'000'000)};
      const int n = ppoll(io.fds.data(), io.fds.size(), &to, nullptr);
      if (n < 0 && errno != EINTR) {
        std::fprintf(stderr, "pkm-plant: ppoll: %s\n", std::strerror(errno));
        break;
      }
      rig.step(monotonic_ns());
    }
  }

  const double wall_s = static_cast<double>(monotonic_ns() - wall0) * 1e-9;
  const json s = summary_json(rig, layout, io.drive_ports, sim::to_string(ro.clock), wall_s, ended_by);
  print_summary(s, stdout);
  std::fflush(stdout);
  if (!o.summary_json.empty()) {
    // A new regular file (an earlier run's replaced; a planted symlink refused, never followed).
    // Names from the config are bytes, not necessarily UTF-8 (a bus name "c\xffn0" passes
    // pkmd --check): U+FFFD for an invalid sequence, never an exception after the whole run.
    const std::string text = s.dump(2, ' ', false, json::error_handler_t::replace) + "\n";
    if (const std::string why = pkmd::tools::write_output_file(o.summary_json, text); !why.empty()) {
      std::fprintf(stderr, "pkm-plant: cannot write --summary-json %s: %s\n", pkmd::escaped(o.summary_json).c_str(),
                   why.c_str());
      return kExitSummary;
    }
  }
  return rc;
}

int plant_main(int argc, char** argv) {
  CLI::App app{
      "pkm-plant: six emulated CiA 402 drives and the hexapod plant on the configured CAN buses, "
      "with fault injection and a summary at exit."};
  pkmd::tools::add_version_flag(app, "pkm-plant");
  pkmd::tools::set_footer(
      app, kHelpFooter,
      {{kExitOk, "ok: --duration reached, or SIGTERM/SIGINT"},
       {kExitSelfTest, "--self-test failed: the drives did not start or enable"},
       {kExitUsage, "usage: an unknown option, a bad value (--bus, --fault), loopback buses without --self-test"},
       {pkmd::exit_code::no_input, "the config does not exist or cannot be read"},
       {kExitBus, "a bus could not be opened (no interface; no kernel SocketCAN: EAFNOSUPPORT)"},
       {pkmd::exit_code::software, "internal error"},
       {kExitSummary, "the --summary-json file cannot be written (checked before the run), or is the config"},
       {kExitConfig, "invalid config (file, line and key named), or a config the plant refuses"}});
  Options o;
  app.add_option("--config", o.config, "config YAML (SystemConfig: machine, plant incl. plant.faults, can)")
      ->check(pkmd::tools::a_path());
  app.add_option("--bus", o.buses, "bus spec overriding can.buses[i].spec, in order (repeat)");
  CLI::Option* clock =
      app.add_option("--clock", o.clock, "lockstep (plant advances per SYNC) or wall (per elapsed period)")
          ->check(CLI::IsMember({"lockstep", "wall"}))
          ->capture_default_str();
  app.add_option("--fault", o.faults, "KIND[:DRIVE][=VALUE]@T (repeat); see below");
  app.add_option("--duration", o.duration, "exit after S seconds (0: until SIGTERM/SIGINT)")
      ->check(pkmd::tools::finite_in(0, 1e7, "s"));
  app.add_option("--summary-json", o.summary_json,
                 "also write the summary as JSON to FILE (checked before the run); an existing regular file of\n"
                 "the name is replaced (never the config, a symbolic link or anything but a regular file)")
      ->check(pkmd::tools::a_path());
  app.add_option("--sync-timeout-periods", o.sync_timeout_periods,
                 "the drives' watchdog: SYNC periods without a SYNC (or SYNCs without an RPDO) before a drive "
                 "disables its output; 0: off")
      ->check(CLI::Range(0u, 100000u))
      ->capture_default_str();
  // --self-test runs in simulated time: a --clock given with it was accepted and ignored.
  app.add_flag("--self-test", o.self_test,
               "loopback buses, with a master and the motion core in this process (lockstep: no --clock)")
      ->excludes(clock);
  if (const auto rc = pkmd::tools::parse_command_line(app, argc, argv)) return *rc;
  return run(o);
}

}  // namespace

int main(int argc, char** argv) {
  return pkmd::tools::guarded_main("pkm-plant", [&] { return plant_main(argc, argv); });
}
