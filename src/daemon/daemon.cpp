// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/daemon.hpp"

#include <signal.h>
#include <sys/signalfd.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <memory>
#include <nlohmann/json.hpp>
#include <spdlog/async.h>
#include <spdlog/spdlog.h>
#include <system_error>
#include <thread>

#include "pkmd/common/escaped.hpp"
#include "pkmd/common/quoted_text.hpp"
#include "pkmd/core/motion_core.hpp"
#include "pkmd/daemon/bus_setup.hpp"
#include "pkmd/daemon/command_line.hpp"
#include "pkmd/daemon/control_server.hpp"
#include "pkmd/daemon/drive_diagnostics.hpp"
#include "pkmd/daemon/error_window.hpp"
#include "pkmd/daemon/flight_recorder.hpp"
#include "pkmd/daemon/journal_sink.hpp"
#include "pkmd/daemon/motion_plan.hpp"
#include "pkmd/daemon/protocol.hpp"
#include "pkmd/daemon/record_requests.hpp"
#include "pkmd/daemon/recorder.hpp"
#include "pkmd/daemon/request_policy.hpp"
#include "pkmd/daemon/rt_side.hpp"
#include "pkmd/daemon/sandbox_hint.hpp"
#include "pkmd/daemon/sd_notify.hpp"
#include "pkmd/daemon/telemetry_stream.hpp"
#include "pkmd/exit_codes.hpp"
#include "pkmd/rt/cyclic_timer.hpp"
#include "pkmd/rt/rt_setup.hpp"
#include "pkmd/rt/spsc_ring.hpp"
#include "pkmd/rt/timing_report.hpp"
#include "pkmd/rt/timing_stats.hpp"
#include "pkmd/model/yaml_diff.hpp"
#include "pkmd/model/yaml_reader.hpp"
#include "pkmd/system/system_config.hpp"

namespace pkmd::daemon {
namespace {

using core::MachineState;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

// Start-up's exit codes (docs/exit-codes.md): the sysexits names systemd shows.
constexpr int kExitUsage = exit_code::usage;         // an option's value refused (it names it)
constexpr int kExitConfig = exit_code::config;       // invalid config, CAN bus budget exceeded
constexpr int kExitBus = exit_code::unavailable;     // buses or drives not brought up
constexpr int kExitCreate = exit_code::cant_create;  // control socket, recording directory
constexpr int kExitRt = exit_code::no_permission;    // real-time set-up refused (--require-rt)

// Text a client chose (a file name, a motion named after it), as it goes into a log line:
// a name with a newline cannot forge a line of its own.
std::string log_text(std::string_view s) { return escaped(s); }
// The same, bounded: a file name (a client's: up to 4095 bytes).
std::string log_path(std::string_view s) { return shown_path(s); }

// What a motion request is called while it is checked (status "checking") and once booked.
std::string motion_request_name(const cmd::Home&) { return "home"; }
std::string motion_request_name(const cmd::Move&) { return "move"; }
std::string motion_request_name(const cmd::Run& r) {
  return r.source == cmd::Run::Source::file ? r.file : std::string("benchmark");
}

core::Command command(core::Command::Kind k) {
  core::Command c;
  c.kind = k;
  return c;
}

// The stable wire code (pkmctl and scripts match it): core/faults.hpp's tables; a value
// outside the enums is reported as unknown with its number, never as no fault.
std::string fault_code(const core::Telemetry& t) { return core::fault_wire_code(t.fault, t.controller_status); }

// A bus by its configured name ("can1"), or its index where the layout has none.
std::string bus_name(const BusNames& names, std::size_t b) {
  return b < names.links.size() ? names.links[b] : std::to_string(b);
}

// Drives are named 1..6 as on the machine, with their node and bus: what the person at the
// cabinet looks for. (Fault injection, plant.faults / pkm-plant --fault, counts them 0..5.)
std::string fault_message(const core::Telemetry& t, const BusNames& names) {
  std::string m = t.fault == core::FaultCause::controller ? to_string(t.controller_status) : core::to_string(t.fault);
  if (t.fault_drive >= 0) {
    const auto j = static_cast<std::size_t>(t.fault_drive);
    m += " (drive " + std::to_string(t.fault_drive + 1);
    if (j < names.drives.size()) m += ": " + names.drives[j];
    m += ")";
  }
  if (t.fault_bus >= 0) m += " (bus " + bus_name(names, static_cast<std::size_t>(t.fault_bus)) + ")";
  if (t.fault_drive_code != 0) {
    char code[32];
    std::snprintf(code, sizeof code, ": EMCY 0x%04X", static_cast<unsigned>(t.fault_drive_code));
    m += code;
  }
  if (t.fault_drive_silent) m += ": no heartbeat";
  return m;
}

// A fault's journal fields (journal_sink.hpp): the cause's wire code, the drive 1..6 and the bus
// as the message names them (left out when the fault has none), the stop category.
std::string fault_fields(const core::Telemetry& t, const BusNames& names, core::StopCategory stop) {
  const std::string drive = t.fault_drive >= 0 ? std::to_string(t.fault_drive + 1) : "";
  const std::string bus = t.fault_bus >= 0 ? bus_name(names, static_cast<std::size_t>(t.fault_bus)) : "";
  return journal_fields({{"PKMD_EVENT", "fault"},
                         {"PKMD_FAULT", fault_code(t)},
                         {"PKMD_DRIVE", drive},
                         {"PKMD_BUS", bus},
                         {"PKMD_STOP", core::to_string(stop)}});
}

// The config file read and parsed once: the configuration, and the document it came from
// (kept to name, at reload, what a new file changes). Throws ConfigError.
struct LoadedConfig {
  SystemConfig cfg;
  YAML::Node doc;
};
LoadedConfig load_config(const std::string& path, const std::string& overlay) {
  LoadedConfig l;
  const std::string text = yaml::read_text_file(path);
  if (overlay.empty()) {
    l.doc = yaml::parse_text(text, path);
    l.cfg = read_system_config(l.doc, path);
  } else {
    l.cfg = read_system_config(text, path, yaml::read_text_file(overlay, "the overlay"), overlay, &l.doc);
  }
  return l;
}

// The dynamic parameters a reload applies with the gains (at standstill): the bodies.
bool body_key(const std::string& k) { return k.rfind("machine.bodies.", 0) == 0; }

bool same_bodies(const Machine& a, const Machine& b) {
  auto eq = [](const auto& x, const auto& y) { return std::memcmp(&x, &y, sizeof x) == 0; };
  return eq(a.platform, b.platform) && eq(a.ring, b.ring) && eq(a.stator, b.stator) && eq(a.slider, b.slider);
}

// Supervisor-side view of motions: names, ids, the trajectories' ownership, outcomes.
struct MotionBook {
  std::map<const Trajectory*, std::unique_ptr<const Trajectory>> owned;
  std::uint32_t next_id = 1;
  std::optional<MotionProgress> current;
  std::optional<MotionOutcome> last;
  double max_error_um = 0;
  // Samples in a row (with every command taken) that do not show `current` running: the
  // reconciliation against lost motion_done events.
  std::uint32_t unseen_samples = 0;
};

class Daemon {
 public:
  explicit Daemon(const DaemonOptions& o) : opt_(o) {}
  int run();

 private:
  // Start-up, in order. The first two cannot fail (without a signalfd the daemon runs on,
  // deaf to signals); each later step returns 0, or the exit code to end with.
  using Step = int (Daemon::*)();
  void install_signals();
  void open_log();
  int load_configuration();
  int check_bus_budget();
  int open_buses();
  int create_core();
  int start_drives();
  int open_recorder();
  int open_control_socket();
  int start_rt_thread();
  bool supervise();      // true: the drives' start-up failed
  bool serve_signals();  // true: SIGTERM/SIGINT, the controlled stop is done
  int shut_down(bool startup_failed);
  void log_line(const LogLine& l);

  // Requests: judged by request_policy, then carried out here.
  json handle(const Request& r);
  json answer(const Request& r);
  MachineSnapshot snapshot() const;
  json perform(const cmd::Enable& c, const Decision& d);
  json perform(const cmd::Disable& c, const Decision& d);
  json perform(const cmd::Stop& c, const Decision& d);
  json perform(const cmd::Stats& c, const Decision& d);
  json perform(const cmd::Drives& c, const Decision& d);
  json perform(const cmd::Reload& c, const Decision& d);
  json perform(const cmd::Mode& c, const Decision& d);
  json perform(const cmd::Record& c, const Decision& d);
  json perform(const cmd::Subscribe& c, const Decision& d);
  json perform(const cmd::Unsubscribe& c, const Decision& d);
  json perform(const cmd::Geometry& c, const Decision& d);
  json perform(const cmd::Home& c, const Decision&) { return plan_and_start(c); }
  json perform(const cmd::Move& c, const Decision&) { return plan_and_start(c); }
  json perform(const cmd::Run& c, const Decision&) { return plan_and_start(c); }
  template <class MotionRequest>
  json plan_and_start(const MotionRequest& c);
  json start_motion(PlannedMotion m);
  json do_reload(const std::string& why);
  void drain();
  void on_event(const core::Event& e);
  // An event line to the subscribers (none: nothing is built).
  void publish(std::string_view kind, std::uint64_t cycle, json fields);
  void publish_timing();
  void write_flight_record(bool at_shutdown);
  bool send(const core::Command& c) {
    if (!rt_.sendFromSupervisor(c)) return false;
    ++commands_sent_;
    return true;
  }
  void send_always(core::Command::Kind k) {
    if (rt_.sendAlwaysFromSupervisor(k)) ++commands_sent_;
  }
  void await_rt();
  bool commands_pending() const { return last_.commands_taken < commands_sent_; }
  bool motion_running() const;
  void end_motion(const std::string& outcome);
  void reconcile_motion(const core::Telemetry& t);
  StatusReport status() const;
  void controlled_shutdown();
  void service_watchdog();
  // For the long work of a request (a file checked, a flight record written), which runs on
  // this thread: the watchdog and the telemetry stay served, and stop, disable and status from
  // other connections are answered and taken to the machine meanwhile (serve_urgent), never
  // left to wait behind it.
  KeepAlive keep_alive() {
    return [this] {
      service_watchdog();
      drain();
      if (server_) {
        server_->serve_urgent();
        server_->flush();
      }
    };
  }

  DaemonOptions opt_;
  RtSide rt_;
  BusNames bus_names_;  // drives and links as messages name them (from the configuration)
  std::shared_ptr<spdlog::logger> log_;
  core::Telemetry last_{};
  double last_motion_t_ = 0;  // [s] into the running motion, from its last sample
  MotionBook motions_;
  ErrorWindow errors_{200};             // the last 0.1 s of following error (sized for the rate in run())
  std::unique_ptr<Recorder> recorder_;  // `pkmctl record`; set up before the control socket opens
  // The fault flight recorder: its ring, and the writer of its files (a Recorder allowed only
  // the first recording directory); null when off or nowhere to write.
  std::unique_ptr<FlightRecorder> flight_;
  std::unique_ptr<Recorder> flight_writer_;
  std::string flight_dir_;
  std::string last_flight_record_;  // the newest fault file written ("" none)
  std::uint64_t last_flight_fault_cycle_ = 0;
  std::uint64_t fault_cycle_ = 0;                      // the cycle the latched fault came in
  std::string sample_line_;                            // the stream's sample line, reused
  std::set<pid_t> announced_subscribers_;              // whose subscription the log has told (bounded)
  Clock::time_point last_timing_{};                    // the stream's last timing line
  std::optional<std::chrono::microseconds> watchdog_;  // WATCHDOG=1 period, if systemd asks for one
  Clock::time_point last_ping_{};
  std::uint64_t last_ping_cycles_ = 0;
  std::uint64_t commands_sent_ = 0;  // through the queue (compared with Telemetry::commands_taken)
  // The socketcan interfaces as rtnetlink last described them (stats): read at most once a
  // second, so that clients asking in a loop cannot keep the supervisor in netlink.
  std::vector<std::string> interfaces_;
  std::optional<Clock::time_point> interfaces_at_;
  ControllerGains active_gains_{};               // what the RT side runs (after gains_applied)
  std::string active_overlay_;                   // the overlay of the parameters in effect ("" none)
  double active_platform_mass_ = 0;              // [kg] of the model in effect (the status shows it)
  std::optional<double> pending_platform_mass_;  // sent with gains, waiting for standstill
  std::string pending_overlay_;
  ControllerGains pending_gains_{};  // sent, waiting for standstill
  bool gains_pending_ = false;
  YAML::Node running_doc_;  // the file as the daemon started with it (for reload)
  // Models sent with gains, kept until the RT side has taken their command (it copies them):
  // (commands_sent_ after the send, the model).
  std::deque<std::pair<std::uint64_t, std::unique_ptr<Model>>> models_sent_;
  int sfd_ = -1;  // signalfd of SIGTERM, SIGINT, SIGHUP (-1: none could be made)
  std::unique_ptr<ControlServer> server_;
  // The motion request being checked now (its name; status shows it), and the stop or disable
  // answered meanwhile that keeps it from starting ("" none).
  std::optional<std::string> checking_;
  std::string check_cancelled_by_;
  // The RT thread's own set-up, handed back before its loop starts.
  std::thread rt_thread_;
  std::atomic<int> setup_state_{0};  // 0 pending, 1 ok, 2 refused, 3 ok without full guarantees
  std::string setup_summary_;
};

int Daemon::open_buses() {
  std::string info;
  if (std::string err = open_rt_buses(rt_, info); !err.empty()) {
    log_->error("{}", log_text(err));
    return kExitBus;
  }
  if (!info.empty()) log_->info("{}", log_text(info));
  return 0;
}

// Until the RT side has taken every command sent so far and its sample shows that: a request
// is judged against the state the requests before it leave, e.g. an enable after a disable
// in the same write. One cycle or two; bounded (a stalled loop is answered from the last
// sample) far above what a loaded host delays the RT thread by.
void Daemon::await_rt() {
  const auto until = Clock::now() + std::chrono::seconds(1);
  while (commands_pending() && Clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::microseconds(200));
    drain();
  }
}

// The book's motion as the RT side runs it: shown in the last sample, or not taken yet.
bool Daemon::motion_running() const {
  return motions_.current && (last_.motion_id == motions_.current->id || commands_pending());
}

void Daemon::end_motion(const std::string& outcome) {
  const MotionProgress& m = *motions_.current;
  const double t = outcome == "completed" ? m.duration : outcome == "refused" ? 0.0 : last_motion_t_;
  motions_.last = MotionOutcome{m.id, m.name, outcome, t, m.duration, motions_.max_error_um};
  log_->info("motion {} '{}' {}: t {:.2f}/{:.2f} s, max error {:.1f} um", m.id, log_path(m.name), outcome, t,
             m.duration, motions_.max_error_um);
  publish(
      "motion_ended", last_.cycle,
      {{"id", m.id}, {"name", m.name}, {"outcome", outcome}, {"motion_t", t}, {"max_error_um", motions_.max_error_um}});
  motions_.current.reset();
  motions_.unseen_samples = 0;
}

// Second line of defence: a motion that the samples stop showing (every command taken, so it
// is not waiting in the queue) without its motion_done event, e.g. the event ring was full,
// is taken as ended after 0.2 s of machine time rather than kept "running" for ever.
void Daemon::reconcile_motion(const core::Telemetry& t) {
  constexpr std::uint32_t kUnseenSamples = 400;
  if (!motions_.current || t.commands_taken < commands_sent_ || t.motion_id == motions_.current->id) {
    motions_.unseen_samples = 0;
    return;
  }
  if (++motions_.unseen_samples < kUnseenSamples) return;
  log_->warn("motion {} '{}': the RT side no longer runs it and reported no end; taken as ended", motions_.current->id,
             log_path(motions_.current->name));
  end_motion("unknown");
}

StatusReport Daemon::status() const {
  StatusReport s;
  s.state = wire_state(last_.state);
  s.mode = last_.mode;
  s.standstill = last_.state != MachineState::moving && last_.state != MachineState::stopping;
  // Also while a fault's controlled stop is still braking (state "stopping").
  if (last_.fault != core::FaultCause::none)
    s.fault = FaultInfo{fault_code(last_), fault_message(last_, bus_names_), core::to_string(last_.stop)};
  if (motion_running()) {
    MotionProgress m = *motions_.current;
    m.t = last_.motion_t;
    m.progress = m.duration > 0 ? std::min(1.0, m.t / m.duration) : 0.0;
    s.motion = m;
  }
  s.last_motion = motions_.last;
  if (last_.pose_measured) s.pose = last_.pose;
  s.max_error_um = motions_.max_error_um;
  s.error_um = errors_.newest_abs_max() * 1e6;
  if (const auto r = errors_.ripple()) s.ripple_um = *r * 1e6;
  s.cycles = last_.cycle;
  s.version = opt_.version;
  return s;
}

// Sends a checked motion and books it: its id is assigned before the reply (protocol.hpp).
json Daemon::start_motion(PlannedMotion m) {
  std::unique_ptr<const Trajectory>& t = m.trajectory;
  const std::string& name = m.name;
  core::Command c;
  c.kind = core::Command::Kind::motion;
  c.trajectory = t.get();
  c.motion_id = motions_.next_id++;
  const double duration = t->duration();
  if (!send(c)) return error_reply(ErrorCode::internal, "command queue full");
  motions_.owned.emplace(t.get(), std::move(t));
  motions_.current = MotionProgress{c.motion_id, name, 0.0, duration, 0.0};
  last_motion_t_ = 0;
  motions_.max_error_um = 0;
  log_->info("motion {} '{}' accepted: {:.3f} s", c.motion_id, log_path(name), duration);
  publish("motion_started", last_.cycle, {{"id", c.motion_id}, {"name", name}, {"duration", duration}});
  return ok_reply(to_json(MotionAccepted{c.motion_id, name, duration}));
}

json Daemon::do_reload(const std::string& why) {
  try {
    const LoadedConfig loaded = load_config(opt_.config_path, opt_.overlay_path);
    const SystemConfig& fresh = loaded.cfg;
    // Only the gains are applied; every other changed key is named, so that "reloaded" never
    // hides a stroke limit or a bus that still runs with the value the daemon started with.
    std::vector<std::string> not_applied;
    for (std::string& k : yaml::changed_keys(running_doc_, loaded.doc))
      if (!reloadable_key(k) && !body_key(k)) not_applied.push_back(std::move(k));
    core::Command c;
    c.kind = core::Command::Kind::gains;
    c.gains = fresh.controller.gains;
    // New bodies (an identified overlay, or the file's own): a new model for the controller,
    // with the same geometry (a geometry change is not applied: it is named below).
    const bool bodies = !same_bodies(fresh.base.machine, rt_.cfg.base.machine);
    std::unique_ptr<Model> model;
    if (bodies) {
      Machine m = rt_.cfg.base.machine;
      m.platform = fresh.base.machine.platform;
      m.ring = fresh.base.machine.ring;
      m.stator = fresh.base.machine.stator;
      m.slider = fresh.base.machine.slider;
      model = std::make_unique<Model>(make_model(m));
      c.model = model.get();
    }
    if (!send(c)) return error_reply(ErrorCode::internal, "command queue full");
    if (model) {
      rt_.cfg.base.machine = model->machine;
      rt_.model = *model;  // motions are planned and checked on it from now on
      while (!models_sent_.empty() && models_sent_.front().first <= last_.commands_taken) models_sent_.pop_front();
      models_sent_.emplace_back(commands_sent_, std::move(model));
      pending_platform_mass_ = rt_.model.machine.platform.mass;
      pending_overlay_ = opt_.overlay_path;
    }
    rt_.cfg.controller.gains = fresh.controller.gains;
    rt_.cfg.controller.design = fresh.controller.design;
    pending_gains_ = fresh.controller.gains;
    gains_pending_ = true;
    const MachineState st = last_.state;
    const char* when = st == MachineState::holding ? "in effect"
                       : st == MachineState::moving || st == MachineState::stopping
                           ? "they take effect when the motion has ended (standstill)"
                           : "they take effect when the drives are next enabled";
    std::string msg = std::string(bodies ? "gains and body parameters" : "gains") + " reloaded from " +
                      log_path(opt_.config_path) +
                      (opt_.overlay_path.empty() ? "" : " with " + log_path(opt_.overlay_path)) + "; " + when;
    if (!not_applied.empty()) {
      // Keys are the file's text: escaped, and the list bounded (the reply stays a few KiB).
      constexpr std::size_t kKeysNamed = 40;
      std::string keys;
      for (std::size_t i = 0; i < not_applied.size() && i < kKeysNamed; ++i)
        keys += (keys.empty() ? "" : ", ") + quoted_text(not_applied[i], 120);
      if (not_applied.size() > kKeysNamed) keys += " and " + std::to_string(not_applied.size() - kKeysNamed) + " more";
      msg +=
          "; changed but NOT applied (a reload applies controller gains and machine.bodies only; restart pkmd "
          "for these";
      msg += std::find(not_applied.begin(), not_applied.end(), "controller.mode") != not_applied.end()
                 ? ", or `pkmctl mode` for the mode): "
                 : "): ";
      msg += keys;
      log_->warn("reload ({}): {}", why, log_text(msg));
    } else {
      log_->info("reload ({}): {}", why, log_text(msg));
    }
    publish("reload", last_.cycle, {{"ok", true}, {"message", msg}});
    json reply{{"message", msg}};
    if (!not_applied.empty()) {
      // At most 100 keys listed (bounded reply); the count says how many there were.
      constexpr std::size_t kKeysListed = 100;
      json keys = json::array();
      for (std::size_t i = 0; i < not_applied.size() && i < kKeysListed; ++i)
        keys.push_back(quoted_text(not_applied[i], 200));
      reply["not_applied"] = std::move(keys);
      reply["not_applied_count"] = not_applied.size();
    }
    return ok_reply(reply);
  } catch (const ConfigError& e) {
    // what() of a ConfigError is printable ASCII already; escaped and bounded all the same, as
    // every text the daemon did not write itself.
    const std::string what = quoted_text(e.what(), 8000);
    log_->error("reload ({}) refused, nothing changed: {}", why, what);
    publish("reload", last_.cycle, {{"ok", false}, {"message", "nothing changed: " + what}});
    return error_reply(ErrorCode::config_error, "nothing changed: " + what);
  } catch (const std::exception& e) {  // never out of the supervisor's loop: that would abort mid-motion
    const std::string what = quoted_text(e.what(), 8000);
    log_->error("reload ({}) failed, nothing changed: {}", why, what);
    return error_reply(ErrorCode::internal, "nothing changed: " + what);
  }
}

// Every reply says the protocol it speaks (protocol.hpp), so that a client of another version
// can tell whatever it asked.
json Daemon::handle(const Request& r) {
  json reply = answer(r);
  if (reply.is_object()) reply["protocol"] = kProtocolVersion;
  return reply;
}

// Each request is judged against the state the requests before it leave (await_rt), by the
// policy; what it allows is carried out by the request's own perform() (status, a pure read
// with the gains in effect, is answered in place).
json Daemon::answer(const Request& r) {
  await_rt();
  const Decision d = decide(request_kind(r.command), snapshot());
  switch (d.verdict) {
    case Decision::Verdict::refuse: return error_reply(d.code, d.message);
    case Decision::Verdict::answer: return ok_reply({{"message", d.message}});
    case Decision::Verdict::act: break;
  }
  return std::visit(
      [&](const auto& c) -> json {
        using T = std::decay_t<decltype(c)>;
        if constexpr (std::is_same_v<T, cmd::Status>) {
          json j = to_json(status());
          // Extra keys (the protocol allows them): the gains in effect, and whether new ones
          // wait for standstill.
          auto g = [](const PidGains& p) { return json{{"kp", p.kp}, {"ki", p.ki}, {"kd", p.kd}}; };
          json gains = {{"nominal_inertia", active_gains_.nominal_inertia}, {"pending", gains_pending_}};
          for (const ControlModeRow& m : kControlModes)
            if (const PidGains* p = active_gains_.of(m.mode)) gains[m.name] = g(*p);
          j["gains"] = std::move(gains);
          // The dynamic parameters in effect: from the config alone or with an overlay.
          j["parameters"] = {{"config", opt_.config_path},
                             {"overlay", active_overlay_},
                             {"platform_mass", active_platform_mass_},
                             {"pending", pending_platform_mass_.has_value()}};
          // The newest fault file; on the latched fault too when it is that fault's.
          j["last_flight_record"] = last_flight_record_.empty() ? json(nullptr) : json(last_flight_record_);
          // The motion request being checked now (answered during its check: protocol.hpp).
          j["checking"] = checking_ ? json{{"name", *checking_}} : json(nullptr);
          if (j["fault"].is_object() && !last_flight_record_.empty() && last_flight_fault_cycle_ == fault_cycle_)
            j["fault"]["flight_record"] = last_flight_record_;
          return ok_reply(j);
        } else {
          return perform(c, d);
        }
      },
      r.command);
}

MachineSnapshot Daemon::snapshot() const {
  MachineSnapshot m;
  m.state = last_.state;
  m.fault_latched = last_.fault != core::FaultCause::none;
  m.fault_message = fault_message(last_, bus_names_);
  if (motions_.current) m.motion = BookedMotion{motions_.current->id, motions_.current->name};
  m.motion_running = motion_running();
  m.checking = checking_;
  return m;
}

json Daemon::perform(const cmd::Enable&, const Decision& d) {
  if (!send(command(core::Command::Kind::enable))) return error_reply(ErrorCode::internal, "command queue full");
  log_->info("request: enable{}", last_.state == MachineState::faulted ? " (resets the latched fault)" : "");
  return ok_reply({{"message", d.message}});
}

json Daemon::perform(const cmd::Disable&, const Decision& d) {
  // Always sent: the state is the last telemetry, and an enable queued in the same batch of
  // requests may not show in it yet.
  send_always(core::Command::Kind::disable);
  if (checking_ && check_cancelled_by_.empty()) check_cancelled_by_ = "disable";
  log_->info("request: disable (state {}{})", wire_state(last_.state),
             checking_ ? "; the motion being checked will not start" : "");
  return ok_reply({{"message", d.message}});
}

json Daemon::perform(const cmd::Stop&, const Decision& d) {
  send_always(core::Command::Kind::stop);
  if (checking_ && check_cancelled_by_.empty()) check_cancelled_by_ = "stop";
  log_->info("request: stop (controlled, on the path{})", checking_ ? "; the motion being checked will not start" : "");
  return ok_reply({{"message", d.message}});
}

json Daemon::perform(const cmd::Stats&, const Decision&) {
  json j = rt::make_timing_report(rt_.stats->snapshotFromNonRT());
  j["note"] = rt::kernel_is_preempt_rt() ? "PREEMPT_RT kernel" : "not a PREEMPT_RT kernel: not real-time figures";
  const Clock::time_point now = Clock::now();
  if (!interfaces_at_ || now - *interfaces_at_ >= std::chrono::seconds(1)) {
    interfaces_ = describe_can_interfaces(rt_.cfg);
    interfaces_at_ = now;
  }
  if (!interfaces_.empty()) j["can_interfaces"] = interfaces_;
  // Samples the RT thread could not hand over (the supervisor fell 4 s behind): 0 unless the
  // supervisor stalled. And who streams telemetry, with what each of them lost.
  j["telemetry_dropped"] = rt_.telemetry_dropped.load(std::memory_order_relaxed);
  json subs = json::array();
  for (const SubscriberInfo& s : server_->subscribers())
    subs.push_back({{"pid", s.pid},
                    {"rate_hz", rt_.cfg.base.control.rate_hz / s.decimation},
                    {"lost_samples", s.lost_samples},
                    {"lost_events", s.lost_events},
                    {"queued_bytes", s.queued_bytes}});
  j["subscribers"] = std::move(subs);
  return ok_reply(j);
}

// The drives' status as the RT side last published it (every 10 ms): read from its seqlock,
// never from the master, which the RT thread owns.
json Daemon::perform(const cmd::Drives&, const Decision&) {
  return ok_reply(drives_report(rt_.bus_owner->drive_diagnostics(), rt_.cfg));
}

json Daemon::perform(const cmd::Reload&, const Decision&) { return do_reload("request"); }

json Daemon::perform(const cmd::Mode& c, const Decision&) {
  core::Command k = command(core::Command::Kind::mode);
  k.mode = c.mode;
  if (!send(k)) return error_reply(ErrorCode::internal, "command queue full; the mode is unchanged");
  log_->info("request: mode {} (was {})", mode_name(c.mode), mode_name(last_.mode));
  return ok_reply({{"message", std::string("mode ") + mode_name(c.mode)}});
}

json Daemon::perform(const cmd::Subscribe& c, const Decision&) {
  const double rate = rt_.cfg.base.control.rate_hz;
  if (c.rate_hz > rate * (1 + 1e-9))
    return error_reply(ErrorCode::bad_request,
                       fmt::format("rate_hz {:g} is above the cycle rate ({:g} Hz): every cycle is at most {:g} Hz",
                                   c.rate_hz, rate, rate));
  const std::uint32_t d = stream_decimation(rate, c.rate_hz);
  server_->set_current_subscription(d);
  // Said once per client process: one that resubscribes (or alternates subscribe and
  // unsubscribe) in a loop must not flood the log and push a fault's lines out of the journal.
  if (const Peer* p = server_->current_peer(); p && announced_subscribers_.insert(p->pid).second) {
    if (announced_subscribers_.size() > 1024) announced_subscribers_ = {p->pid};
    log_->info("telemetry stream: pid {} subscribed at {:g} Hz (every {} cycles)", p->pid, rate / d, d);
  }
  return ok_reply({{"subscribed",
                    {{"rate_hz", rate / d},
                     {"decimation", d},
                     {"cycle_rate_hz", rate},
                     {"buffer_bytes", server_->stream_buffer_bytes()}}}});
}

json Daemon::perform(const cmd::Unsubscribe&, const Decision&) {
  if (server_->current_subscription() == 0)
    return ok_reply({{"message", "not subscribed on this connection: nothing to unsubscribe"}});
  server_->set_current_subscription(0);
  return ok_reply({{"message", "unsubscribed"}});
}

json Daemon::perform(const cmd::Geometry&, const Decision&) { return ok_reply(geometry_json(rt_.cfg.base.machine)); }

void Daemon::publish(std::string_view kind, std::uint64_t cycle, json fields) {
  if (!server_ || !server_->has_subscribers()) return;
  server_->publish_event(
      event_line(kind, cycle, static_cast<double>(cycle) / rt_.cfg.base.control.rate_hz, std::move(fields)));
}

// Once a second while anyone subscribes: the loop's timing, as `stats` has it.
void Daemon::publish_timing() {
  if (!server_ || !server_->has_subscribers() || Clock::now() - last_timing_ < std::chrono::seconds(1)) return;
  last_timing_ = Clock::now();
  json j = rt::make_timing_report(rt_.stats->snapshotFromNonRT());
  j["telemetry_dropped"] = rt_.telemetry_dropped.load(std::memory_order_relaxed);
  server_->publish_event(timing_line(std::move(j)));
}

// The flight recorder's window, once complete (or at shutdown, what there is), to a new file.
void Daemon::write_flight_record(bool at_shutdown) {
  auto w = flight_->take(at_shutdown);
  if (!w) return;
  const auto unix_ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count();
  std::string name = flight_record_name(unix_ms, w->cause);
  std::string path = flight_dir_ + "/" + name;
  std::string err = flight_writer_->start(path);
  // The name taken (by a file, a FIFO, a symlink): the next of a few others; a directory that
  // refuses every name fails them all at once.
  for (int k = 2; !err.empty() && k <= 9; ++k) {
    path = flight_dir_ + "/" + name.substr(0, name.size() - 4) + "-" + std::to_string(k) + ".csv";
    err = flight_writer_->start(path);
  }
  if (err.empty()) {
    if (!flight_writer_->notice().empty()) log_->warn("flight record: {}", log_text(flight_writer_->notice()));
    // A long window (up to 35 s at the cycle rate) takes a while: the watchdog, the
    // subscribers, and stop and disable from clients stay served meanwhile.
    const KeepAlive alive = keep_alive();
    std::size_t i = 0;
    for (const core::Telemetry& t : w->samples) {
      if (!flight_writer_->write(t)) break;
      if (++i % 4096 == 0) alive();
    }
    const auto rep = flight_writer_->stop();
    err = rep && !rep->error.empty() ? rep->error : std::string();
    if (err.empty()) {
      // Where the file really is (its directory moved meanwhile: where it went).
      path = rep && !rep->moved_to.empty() ? rep->moved_to : flight_writer_->path();
      last_flight_record_ = path;
      last_flight_fault_cycle_ = w->fault_cycle;
      const double before = static_cast<double>(w->fault_cycle - std::min(w->fault_cycle, w->samples.front().cycle)) /
                            rt_.cfg.base.control.rate_hz;
      log_->warn("flight record: {} ({} samples, {:.2f} s before the fault{})", log_path(path), w->samples.size(),
                 before, at_shutdown ? ", cut short by the shutdown" : "");
      publish("flight_record", last_.cycle, {{"file", path}, {"samples", w->samples.size()}});
      std::vector<std::string> errors;
      const std::string written = std::filesystem::path(path).filename().string();
      const std::string dir = std::filesystem::path(path).parent_path().string();
      // Trimmed through the descriptor the record was written beneath, never by the name.
      for (const std::string& old :
           trim_flight_records(flight_writer_->directory_fd(), dir, flight_->config().max_files, errors, written))
        log_->info("flight record: removed the oldest, {}/{}", log_path(dir), log_text(old));
      for (const std::string& e : errors) log_->warn("flight record: {}", log_text(e));
      return;
    }
  }
  log_->error("flight record: not written: {}", log_text(err));
  publish("flight_record", last_.cycle, {{"error", err}});
}

json Daemon::perform(const cmd::Record& c, const Decision&) {
  RecordReply a = answer_record(*recorder_, c);
  log_line(a.log);
  return std::move(a.reply);
}

// Home, move, run: planned and checked (motion_plan) from the pose being held, then sent. The
// held pose is where the desired motion is now: starting from the measured one instead steps
// the desired motion by the static error (the drives' friction holds the machine a few um
// off) and drops the PD's share of the load in one cycle, a bump at every start (pkmd's
// benchmark peaked 3 um above pkm-sim's from it). Motions are accepted at standstill only.
template <class MotionRequest>
json Daemon::plan_and_start(const MotionRequest& c) {
  const bool holding = last_.pose_measured && last_.state == core::MachineState::holding;
  // A stop or disable answered during the check (keep_alive serves them) keeps the motion from
  // starting: the operator who pressed stop must not see the machine move a second later.
  const MotionPlanContext ctx{rt_.model,
                              rt_.cfg.benchmark,
                              core::as_vec(holding ? last_.pose_d : last_.pose),
                              running_as_service(),
                              keep_alive(),
                              [this] { return !check_cancelled_by_.empty(); }};
  checking_ = motion_request_name(c);
  check_cancelled_by_.clear();
  MotionPlan plan = plan_motion(ctx, c);
  const std::string name = std::move(*checking_);
  const std::string cancelled = std::move(check_cancelled_by_);
  checking_.reset();
  check_cancelled_by_.clear();
  if (!cancelled.empty()) {
    const std::string m =
        "motion '" + shown_path(name) + "' not started: a " + cancelled + " was answered while it was being checked";
    log_->info("{}", log_text(m));
    return error_reply(ErrorCode::refused, m);
  }
  if (!plan) {
    if (!plan.error().log.empty()) log_->warn("{}", plan.error().log);
    return error_reply(ErrorCode::refused, plan.error().message);
  }
  return start_motion(std::move(plan).value());
}

void Daemon::log_line(const LogLine& l) {
  switch (l.level) {
    case RecordAnswer::Level::error: log_->error("{}", l.text); break;
    case RecordAnswer::Level::warn: log_->warn("{}", l.text); break;
    case RecordAnswer::Level::info: log_->info("{}", l.text); break;
  }
}

void Daemon::on_event(const core::Event& e) {
  switch (e.kind) {
    case core::Event::Kind::state:
      // The status reply calls holding "enabled": the log names both.
      log_->info("{}state: {}{}", journal_fields({{"PKMD_EVENT", "state"}, {"PKMD_STATE", wire_state(e.state)}}),
                 core::to_string(e.state), e.state == MachineState::holding ? " (enabled)" : "");
      publish("state", e.cycle, {{"state", wire_state(e.state)}});
      if (e.state == MachineState::holding) notify_status("enabled");
      break;
    case core::Event::Kind::fault: {
      // A motion it ends has its own motion_done (faulted), at once or once braked to rest.
      core::Telemetry t = last_;
      t.fault = e.fault;
      t.controller_status = e.controller_status;
      t.fault_drive = e.drive;
      t.fault_bus = e.bus;
      t.fault_drive_code = e.drive_code;
      t.fault_drive_silent = e.drive_silent;
      // Searchable in the journal: `journalctl -u pkmd PKMD_FAULT=tpdo_missing PKMD_DRIVE=3`.
      const std::string fields = fault_fields(t, bus_names_, e.stop);
      if (e.stop == core::StopCategory::controlled)
        log_->error("{}FAULT: {}; controlled stop on the path, then drives disabled; latched until enable", fields,
                    log_text(fault_message(t, bus_names_)));
      else
        log_->error("{}FAULT: {}; drives disabled at once; latched until enable", fields,
                    log_text(fault_message(t, bus_names_)));
      fault_cycle_ = e.cycle;
      publish("fault", e.cycle,
              {{"code", fault_code(t)}, {"message", fault_message(t, bus_names_)}, {"stop", core::to_string(e.stop)}});
      if (flight_) flight_->trigger(e.cycle, fault_code(t));
      break;
    }
    case core::Event::Kind::motion_done:
      if (e.end == core::MotionEnd::refused && e.state == MachineState::holding)
        log_->warn(
            "motion {} refused by the RT side: it does not start at the pose being held (more than {:.0f} um "
            "off: the hold moved since it was planned); send it again",
            e.motion_id, core::kMotionStartTolerance * 1e6);
      else if (e.end == core::MotionEnd::refused)
        log_->warn("motion {} refused by the RT side (state {})", e.motion_id, core::to_string(e.state));
      if (motions_.current && motions_.current->id == e.motion_id) end_motion(core::to_string(e.end));
      break;
    case core::Event::Kind::gains_applied:
      while (!models_sent_.empty() && models_sent_.front().first <= last_.commands_taken) models_sent_.pop_front();
      if (pending_platform_mass_) {
        active_platform_mass_ = *pending_platform_mass_;
        active_overlay_ = pending_overlay_;
        pending_platform_mass_.reset();
        log_->info("new body parameters in effect (platform {:.4g} kg{}{})", active_platform_mass_,
                   active_overlay_.empty() ? "" : ", overlay ", log_text(active_overlay_));
      }
      active_gains_ = pending_gains_;
      gains_pending_ = false;
      log_->info("new gains in effect (decoupled kp {:.1f}, kd {:.3f})", active_gains_.decoupled.kp,
                 active_gains_.decoupled.kd);
      publish("gains", e.cycle, {{"message", "new gains in effect"}, {"platform_mass", active_platform_mass_}});
      break;
    case core::Event::Kind::mode_changed:
      log_->info("mode changed (in effect from cycle {})", e.cycle);
      publish("mode", e.cycle, {{"mode", mode_name(e.mode)}});
      break;
    case core::Event::Kind::bus_state: {
      const std::string name =
          e.bus >= 0 ? bus_name(bus_names_, static_cast<std::size_t>(e.bus)) : std::to_string(e.bus);
      if (e.bus_state == core::LinkState::ok)
        log_->info("bus {}: {}", log_text(name), bus_names_.link_state(e.bus_state));
      else
        log_->warn("bus {}: {}", log_text(name), bus_names_.link_state(e.bus_state));
      publish("bus", e.cycle, {{"bus", name}, {"link", bus_names_.link_state(e.bus_state)}});
      break;
    }
  }
}

void Daemon::drain() {
  core::Telemetry t;
  bool any = false;
  while (rt_.telemetry.try_pop(t)) {
    any = true;
    // Disk full, I/O error: said now, and again by `record stop`.
    if (recorder_ && !recorder_->write(t)) log_->error("{}", log_text(recorder_->failure()));
    if (flight_) flight_->add(t);
    if (t.state == MachineState::moving || t.state == MachineState::stopping)
      motions_.max_error_um = std::max(motions_.max_error_um, core::as_vec(t.error).cwiseAbs().maxCoeff() * 1e6);
    last_ = t;
    errors_.add(t.cycle, t.error);
    // The motion's time as last seen running: the sample of the cycle that ends it (fault,
    // stop) no longer carries the motion.
    if (t.motion_id != 0) last_motion_t_ = t.motion_t;
    // Every event up to this sample's cycle is in the ring (the RT loop pushes them first).
    core::Event e;
    while (rt_.events.try_pop(e)) on_event(e);
    reconcile_motion(t);
    // After its cycle's events: a subscriber sees a fault's event before the first faulted sample.
    if (server_ && server_->wants_sample(t.cycle)) {
      sample_line(sample_line_, t);
      server_->publish_sample(t.cycle, sample_line_);
    }
    if (flight_ && flight_->triggered()) write_flight_record(false);
  }
  if (!any) {
    core::Event e;
    while (rt_.events.try_pop(e)) on_event(e);
  }
  const Trajectory* done = nullptr;
  while (rt_.retired.try_pop(done)) motions_.owned.erase(done);
}

// WATCHDOG=1 only while the RT loop advances.
void Daemon::service_watchdog() {
  if (!watchdog_ || Clock::now() - last_ping_ < *watchdog_) return;
  const std::uint64_t c = rt_.cycles.load(std::memory_order_acquire);
  if (c != last_ping_cycles_) notify_watchdog();
  last_ping_cycles_ = c;
  last_ping_ = Clock::now();
}

void Daemon::controlled_shutdown() {
  log_->info("shutdown: controlled stop");
  notify_stopping();
  auto wait_for = [&](auto pred, double seconds) {
    const auto until = Clock::now() + std::chrono::duration<double>(seconds);
    while (Clock::now() < until) {
      drain();
      service_watchdog();  // up to 11 s of waiting: the watchdog is served while the loop runs
      if (pred()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return false;
  };
  await_rt();
  if (last_.state == MachineState::moving) {
    send_always(core::Command::Kind::stop);
    if (!wait_for([&] { return last_.state == MachineState::holding || last_.state == MachineState::faulted; }, 5.0))
      log_->warn("controlled stop did not finish in time");
  }
  // A stop already under way (pkmctl stop, a fault's controlled stop) gets the same time.
  if (!wait_for([&] { return last_.state != MachineState::stopping && last_.state != MachineState::moving; }, 5.0))
    log_->warn("shutdown: the machine did not come to rest in time; disabling the drives anyway");
  send_always(core::Command::Kind::disable);
  if (!wait_for([&] { return last_.state == MachineState::disabled || last_.state == MachineState::faulted; }, 1.0))
    log_->error(
        "shutdown: the drives did not report disabled within 1 s (state {}); their own SYNC watchdog "
        "switches them off once the loop stops",
        wire_state(last_.state));
  rt_.stop.store(true, std::memory_order_release);
}

int Daemon::run() {
  install_signals();
  open_log();
  // The first line: which pkmd this is (the journal of a machine keeps it across upgrades).
  log_->info("pkmd {} (protocol {}) starting, config {}", opt_.version.empty() ? "(version unknown)" : opt_.version,
             kProtocolVersion, log_text(opt_.config_path));
  for (const Step step :
       {&Daemon::load_configuration, &Daemon::check_bus_budget, &Daemon::open_buses, &Daemon::create_core,
        &Daemon::start_drives, &Daemon::open_recorder, &Daemon::open_control_socket, &Daemon::start_rt_thread}) {
    if (const int rc = (this->*step)()) {
      log_->flush();
      return rc;
    }
  }
  const bool startup_failed = supervise();
  return shut_down(startup_failed);
}

// Signals go to a signalfd read by this (supervisor) thread. Blocked before any thread
// exists (the logger's, the RT thread), so every thread inherits the mask: a SIGTERM must
// reach the controlled stop, never a thread's default action.
//
// None may end the daemon without that stop: SIGXFSZ (a recording or the log at the file-size
// limit) and SIGPIPE (stderr a pipe whose reader went away) are ignored, so that the write
// fails (EFBIG, EPIPE) and is reported; SIGTTIN and SIGTTOU (a background job reading or
// writing its terminal) are ignored too, or the kernel would stop the process, RT loop and
// all. SIGTSTP, SIGUSR1 and SIGUSR2 (whose default would stop or end it) are read and logged.
void Daemon::install_signals() {
  for (int s : {SIGXFSZ, SIGPIPE, SIGTTIN, SIGTTOU}) ::signal(s, SIG_IGN);
  sigset_t sigs;
  sigemptyset(&sigs);
  for (int s : {SIGTERM, SIGINT, SIGHUP, SIGTSTP, SIGUSR1, SIGUSR2}) sigaddset(&sigs, s);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  sfd_ = signalfd(-1, &sigs, SFD_NONBLOCK | SFD_CLOEXEC);
}

void Daemon::open_log() {
  spdlog::init_thread_pool(8192, 1);
  // Under systemd (stderr is journald's stream) each message goes to the journal as one entry
  // with its priority and fields (journal_sink.hpp: they travel in the message, the logger being
  // asynchronous); otherwise to stderr as it always did.
  log_ = std::make_shared<spdlog::async_logger>("pkmd", make_log_sink(stderr_is_journal()), spdlog::thread_pool(),
                                                spdlog::async_overflow_policy::overrun_oldest);
  log_->set_level(spdlog::level::from_str(opt_.log_level));
  log_->flush_on(spdlog::level::warn);
}

int Daemon::load_configuration() {
  try {
    LoadedConfig loaded = load_config(opt_.config_path, opt_.overlay_path);
    rt_.cfg = std::move(loaded.cfg);
    running_doc_ = loaded.doc;
  } catch (const ConfigError& e) {
    // 66 when the file itself cannot be read (systemd: NOINPUT), 78 when its text is invalid.
    const int rc = exit_code::for_config_error({e.file(), opt_.config_path, opt_.overlay_path});
    log_->error("{}: {}", exit_code::config_error_words(rc, e.file(), opt_.overlay_path), log_text(e.what()));
    return rc;
  }
  rt_.model = make_model(rt_.cfg.base.machine);
  active_platform_mass_ = rt_.cfg.base.machine.platform.mass;
  active_overlay_ = opt_.overlay_path;
  if (!opt_.overlay_path.empty())
    log_->info("parameters: {} with the overlay {} (platform {:.4g} kg)", log_text(opt_.config_path),
               log_text(opt_.overlay_path), active_platform_mass_);
  bus_names_ = describe_buses(rt_.cfg);
  errors_ = ErrorWindow(static_cast<std::uint64_t>(std::llround(0.1 * rt_.cfg.base.control.rate_hz)));
  return 0;
}

int Daemon::check_bus_budget() {
  if (const std::string err = daemon::check_bus_budget(rt_.cfg); !err.empty()) {
    log_->error("{}", log_text(err));
    return kExitConfig;
  }
  return 0;
}

// The motion core over the drive bus, the TPDO window and the timing statistics.
int Daemon::create_core() {
  core::CoreOptions co = rt_.cfg.supervision.core;
  co.period = 1.0 / rt_.cfg.base.control.rate_hz;
  rt_.core = std::make_unique<core::MotionCore>(*rt_.drive_bus, rt_.model, rt_.cfg.controller, co);
  active_gains_ = rt_.cfg.controller.gains;
  rt_.receive_deadline_ns = static_cast<double>(rt_.cfg.supervision.receive_deadline_ns);
  if (opt_.receive_deadline_us > 0) {
    // The rule --check applies too (command_line.hpp).
    if (const OptionRefusal r = check_receive_deadline(opt_.receive_deadline_us, rt_.cfg.base.control.rate_hz)) {
      log_->error("{}", r.message);
      return r.exit_code;
    }
    rt_.receive_deadline_ns = opt_.receive_deadline_us * 1e3;
  }
  rt_.stats =
      std::make_unique<rt::TimingStats>(static_cast<std::int64_t>(std::llround(1e9 / rt_.cfg.base.control.rate_hz)));
  return 0;
}

// Start-up of the drives (SDOs, NMT) runs inside the cycles from here on. Everything the
// RT thread owns is touched here for the last time before it starts.
int Daemon::start_drives() {
  const std::int64_t t0 = rt_.lockstep ? 0 : rt::MonotonicClock{}.now_ns();
  rt_.bus_owner->start(t0);
  return 0;
}

int Daemon::open_recorder() {
  auto rec = daemon::open_recorder(opt_.record_dirs, rt_.cfg.base.control.rate_hz);
  if (!rec) {
    log_->error("{}", log_text(rec.error()));
    return kExitCreate;
  }
  recorder_ = std::move(rec).value();
  log_line(allowed_dirs_line(*recorder_));
  const FlightRecorderConfig& fc = rt_.cfg.flight_recorder;
  if (fc.before_s > 0) {
    const RecorderOptions ro = recorder_options(opt_.record_dirs, rt_.cfg.base.control.rate_hz);
    std::error_code ec;
    // Absolute and without "." or "..": the writer refuses paths with them (--record-dir . is fine).
    std::string dir =
        ro.dirs.empty() ? std::string() : std::filesystem::absolute(ro.dirs.front(), ec).lexically_normal().string();
    while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
    RecorderOptions fo = ro;
    fo.dirs = {dir};
    auto w =
        dir.empty() || ec ? decltype(Recorder::open(fo))(std::string("no recording directory")) : Recorder::open(fo);
    if (!w) {
      log_->warn("flight recorder off: {} (pkmd --record-dir DIR gives it one)", log_text(w.error()));
    } else {
      flight_writer_ = std::move(w).value();
      flight_dir_ = dir;
      flight_ = std::make_unique<FlightRecorder>(fc, rt_.cfg.base.control.rate_hz);
      log_->info("flight recorder: {:g} s before and {:g} s after a fault to {}/fault-*.csv (newest {} kept)",
                 fc.before_s, fc.after_s, log_text(dir), fc.max_files);
    }
  }
  return 0;
}

int Daemon::open_control_socket() {
  ControlServerConfig sc;
  if (!opt_.socket_path.empty()) {
    sc.path = opt_.socket_path;
  } else if (const char* rd = std::getenv("RUNTIME_DIRECTORY")) {
    sc.path = std::string(rd) + "/pkmd.sock";
  }
  if (!opt_.socket_group.empty()) {
    auto g = resolve_group(opt_.socket_group);
    if (!g) {
      log_->error("--socket-group: {}", log_text(g.error()));
      return kExitUsage;
    }
    sc.group = g.value();
  }
  auto server = ControlServer::open(
      sc, [this](const Request& r) { return handle(r); },
      [this](const ServerEvent& e) {
        // Whoever was turned away or dropped is worth a warning; comings and goings are not.
        if (e.kind != ServerEventKind::accepted && e.kind != ServerEventKind::closed)
          log_->warn("control socket: {}", log_text(e.message));
        else
          log_->debug("control socket: {}", log_text(e.message));
      });
  if (!server) {
    log_->error("control socket: {}", log_text(server.error()));
    // No permission to create it in its directory: 77 (systemd: NOPERM); anything else, 73.
    const std::string dir = std::filesystem::path(sc.path).parent_path().string();
    return ::access(dir.empty() ? "." : dir.c_str(), W_OK | X_OK) != 0 && errno == EACCES ? exit_code::no_permission
                                                                                          : kExitCreate;
  }
  server_ = std::move(server).value();
  return 0;
}

// The RT thread: set itself up, then loop. The report is handed back before the loop.
int Daemon::start_rt_thread() {
  rt_thread_ = std::thread([this] {
    rt::CpuDmaLatency dma;
    rt::RtSetupOptions ro;
    ro.require_rt = opt_.require_rt;
    ro.cpu = opt_.rt_cpu;
    ro.fifo_priority = opt_.rt_priority;
    const rt::RtSetupReport rep = rt::setup_this_thread_for_rt(ro, dma);
    setup_summary_ = rep.summary();
    const bool refuse = rep.refuse_start();
    const bool all_ok = rep.all_ok();
    setup_state_.store(refuse ? 2 : (all_ok ? 1 : 3), std::memory_order_release);
    if (refuse) return;
    rt::MonotonicClock clock;
    rt_loop(rt_, clock);
  });
  while (setup_state_.load(std::memory_order_acquire) == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (setup_state_.load() == 2) {
    log_->error("real-time set-up refused (--require-rt):\n{}", setup_summary_);
    rt_thread_.join();
    return kExitRt;
  }
  if (setup_state_.load() == 3)
    log_->warn("running without full real-time guarantees:\n{}", setup_summary_);
  else
    log_->info("real-time set-up:\n{}", setup_summary_);
  return 0;
}

// The supervisor's loop: requests, telemetry, READY=1 once the drives are up, the watchdog,
// signals. Until SIGTERM/SIGINT (false) or the drives' start-up failed (true).
bool Daemon::supervise() {
  log_->info("pkmd: {} drives on {} buses, control socket {}", bus_names_.drives.size(), bus_names_.links.size(),
             log_text(server_->path()));
  bool ready = false;
  watchdog_ = watchdog_interval();
  last_ping_ = Clock::now();
  const auto started = Clock::now();
  bool startup_failed = false;
  while (true) {
    server_->run_once(10);
    drain();
    if (!ready && last_.bus_phase == core::BusPhase::operational) {
      ready = true;
      notify_ready("drives up, disabled");
      log_->info("{}; ready", log_text(bus_names_.up));
    }
    if (!ready && last_.bus_phase == core::BusPhase::failed) {
      startup_failed = true;
      break;
    }
    if (!ready && Clock::now() - started > std::chrono::seconds(10)) {
      startup_failed = true;
      break;
    }
    publish_timing();
    service_watchdog();
    if (serve_signals()) break;
  }
  return startup_failed;
}

// SIGHUP reloads; SIGTERM or SIGINT is the controlled stop, after which the loop ends (true).
bool Daemon::serve_signals() {
  signalfd_siginfo si;
  if (sfd_ < 0 || read(sfd_, &si, sizeof si) != static_cast<ssize_t>(sizeof si)) return false;
  if (si.ssi_signo == SIGHUP) {
    notify_reloading();
    do_reload("SIGHUP");
    notify_ready();
    return false;
  }
  if (si.ssi_signo != SIGTERM && si.ssi_signo != SIGINT) {
    log_->warn("signal {} from pid {} ignored (SIGTERM or SIGINT stops pkmd, SIGHUP reloads)",
               si.ssi_signo == SIGTSTP   ? "SIGTSTP"
               : si.ssi_signo == SIGUSR1 ? "SIGUSR1"
                                         : "SIGUSR2",
               si.ssi_pid);
    return false;
  }
  log_->info("signal {}: stopping", si.ssi_signo == SIGTERM ? "SIGTERM" : "SIGINT");
  controlled_shutdown();
  return true;
}

// The RT thread ended, what is left said (a recording, why the drives did not come up, the
// loop's statistics), the log closed: the exit code.
int Daemon::shut_down(bool startup_failed) {
  rt_.stop.store(true, std::memory_order_release);
  rt_thread_.join();
  drain();
  if (recorder_)
    if (const auto report = end_at_shutdown(*recorder_)) log_->info("at shutdown: {}", *report);
  if (flight_ && flight_->triggered()) write_flight_record(true);
  if (startup_failed) {
    // The RT thread has ended: the bus may be read from here now.
    for (std::size_t j = 0; j < rt_.drive_bus->drive_count(); ++j)
      if (auto why = rt_.bus_owner->startup_error(j); !why.empty()) log_->error("drive {}: {}", j + 1, log_text(why));
    log_->error("{} failed (phase {})", log_text(bus_names_.startup), core::to_string(last_.bus_phase));
  }
  const auto snap = rt_.stats->snapshotFromNonRT();
  log_->info("loop statistics at shutdown{}:\n{}", rt::kernel_is_preempt_rt() ? "" : " (not a PREEMPT_RT kernel)",
             rt::format_timing_text(rt::make_timing_report(snap)));
  if (const std::string plant = rt_.bus_owner->plant_report(); !plant.empty()) log_->info("{}", plant);
  log_->flush();
  spdlog::shutdown();
  if (sfd_ >= 0) close(sfd_);
  return startup_failed ? kExitBus : 0;
}

}  // namespace

int run_daemon(const DaemonOptions& options) {
  Daemon d(options);
  return d.run();
}

}  // namespace pkmd::daemon
