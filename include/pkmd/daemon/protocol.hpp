// SPDX-License-Identifier: Apache-2.0
#pragma once
// The control-socket protocol of pkmd: one JSON object per line, each way.
//
// This header is the contract between the daemon (which fills the replies), the socket
// server (which frames lines and answers malformed ones itself) and pkmctl (which reads the
// replies back). Everything here runs off the RT thread and may allocate.
//
// A connection may carry any number of requests; the server serves 16 sessions at once and
// closes one that sent no complete request for 60 s (ControlServerConfig::idle_timeout): a
// client that stays connected between operator actions reconnects when it finds the socket
// closed. With every session taken, a few more connections get one request each: stop,
// disable and status are answered, anything else is told busy.
//
// ## Requests
//
//   {"cmd": "<name>", "id": <optional>, ...arguments}
//
// `id`, when present, is echoed verbatim in the reply: a string (at most 256 bytes), an
// integer, or null. Keys other than `cmd`, `id` and the command's own arguments are errors, as
// are duplicate keys (nlohmann would silently keep the last one: ambiguous on a machine that
// moves). Nesting deeper than kMaxDepth is refused before the DOM is built.
//
//   status | enable | disable | home | stop | stats | reload | drives     no arguments
//   move    "pose": [x, y, z, a, b, c]  [m, rad], finite, |x|,|y|,|z| <= 10 m (catches a pose
//                  typed in mm), |a|,|b|,|c| <= pi (cardan angles; beyond is ambiguous);
//           "speed_scale": optional, in (0, 1], default 1 (fraction of the configured limits)
//   run     exactly one of "trajectory": "benchmark" or "file": "/abs/path.csv"
//   mode    "mode": "pid" | "feedforward" | "decoupled" (taken at standstill only)
//   record  "action": "start" with "file": "/abs/path.csv", or "action": "stop"
//   subscribe   "rate_hz": optional, (0, cycle rate], default 100: the telemetry stream
//   unsubscribe | geometry                                             no arguments
//
// Paths must be absolute (the daemon's working directory is not the caller's; pkmctl makes
// them absolute), at most 4095 bytes, without NUL bytes.
//
// ## Replies
//
//   {"ok": true,  "id": <echo or null>, ...data}
//   {"ok": false, "id": <echo or null>, "error": {"code": "<ErrorCode>", "message": "..."}}
//
// `id` is always present (null when the request had none or it could not be read). An ok
// reply may carry "message": a human sentence pkmctl prints (e.g. what `reload` changed).
// Every reply carries "protocol": kProtocolVersion below (the server's own answers too, to a
// line it could not read or a connection beyond its sessions); a client of another version
// warns and goes on (pkmctl does, once). A reply line is at most kMaxReplyBytes: messages quote
// at most a few dozen bytes of a client's or a file's text (escaped), file names at most 200.
//
// Order: the replies on one connection come in the order of its requests. While the daemon
// works on a long request (a trajectory file checked for a second), stop, disable and status
// from OTHER connections are answered (and stop and disable taken to the machine) at once; a
// motion request being checked when a stop or disable arrives is then refused, never started.
//
// Data of the ok replies (the daemon fills them; pkmctl reads them):
//
//   status   the StatusReport below (to_json(StatusReport)).
//   stats    rt::TimingReport's keys (rt/timing_report.hpp); pkmctl renders any object of
//            {count, min_us, mean_us, max_us} as a table row and scalars as rows, so extra
//            counters the daemon adds are shown without a change here.
//   drives   each drive's field-bus status, as the RT side last published it (every 10 ms;
//            daemon/drive_diagnostics.hpp): "cycle", "time_s" (its machine time), "bus_phase" (the
//            master's: "idle" | "starting" | "operational" | "failed"; these three null before the
//            first publication), "published_every_ms", and "drives": one object per configured
//            drive with "index" (0-based, strut j), "drive" (1-based, as messages name it),
//            "node_id", "bus" (its name), "eds" (as configured: a path or "builtin:NAME"; "built-in
//            (family A)" where none is named), and its status: "vendor_id", "product_code" (as
//            read, "0x%08X"), "startup" (phase), "startup_error" (null or its kind), "state" (CiA
//            402, "operation-enabled", ...), "statusword" ("0x%04X"), "nmt" (from the last
//            heartbeat, "operational", ...; null before the first), "heartbeat" ("not-seen" |
//            "alive" | "timed-out"), "heartbeat_age_ms" (machine time; null before the first),
//            "error_register" ("0x%02X", as the last EMCY reported it), "last_emcy" (null, or
//            {"code", "meaning", "informational"}), "emcy_latched", "emcy_latched_code" (null or
//            "0x%04X"), "emcy_count", "emcy_informational", "boot_ups", "recommissioned",
//            "sdo_exchanges", "tpdo_missed", "tpdo_late", "malformed", "faulted". The status keys
//            are all present, null while nothing is published of the drive.
//   move, run, home
//            "motion": {"id": <uint>, "name": <string>, "duration": <s>} (MotionAccepted):
//            the motion's id as it will appear in status.motion.id and later in
//            status.last_motion.id. pkmctl --wait polls status until last_motion.id reaches
//            it, so the daemon must assign the id before replying; without an id pkmctl waits
//            until status.motion is null, which requires the daemon to report an accepted
//            motion in status from the moment it replies.
//   record   start: "file". stop: "file", "rows", "gaps", "missing_cycles", "longest_gap_cycles",
//            "dropped_samples" and a "message" saying them; a write error during the
//            recording, or its file removed meanwhile, makes it an io_error reply (the same
//            counts under "recording"); a file moved meanwhile is named where it is now.
//            start: "file" is where the file really is. Refused with the reason: `busy` while
//            a recording runs; `refused` unless the file is new, beneath an allowed directory
//            (pkmd --record-dir), reached without a symlink and named without control bytes;
//            `io_error` when the file system says no (a missing directory, permissions, space).
//   unsubscribe  "message": "unsubscribed", or that there was no subscription (ok either way).
//   subscribe  "subscribed": {"rate_hz" (delivered), "decimation", "cycle_rate_hz",
//            "buffer_bytes"}; from then on the connection also carries stream lines (objects
//            with "stream" instead of "ok"; docs/telemetry.md).
//   geometry "geometry": {"base_joints", "platform_joints", "home_pose", "stroke", "orientation"}
//   others   no data required; "message" optional.
//
// ## Status (the contract for pkmctl status and its --wait progress line)
//
//   state        "disabled" | "enabling" | "enabled" | "moving" | "stopping" | "faulted"
//                ("enabled": drives on, at standstill, ready for a motion). pkmctl shows an
//                unknown state verbatim.
//   mode         "pid" | "feedforward" | "decoupled"
//   standstill   bool
//   fault        null, or {"code": "<kind, e.g. following_error>", "message": "<why>"}:
//                the latched fault, kept until `enable` after its cause is gone
//   motion       null, or {"id", "name", "t" [s], "duration" [s], "progress" [0..1]}: the
//                motion running now ("home", "move", "benchmark" or the file's path)
//   last_motion  null, or {"id", "name", "outcome": "completed" | "stopped" | "faulted",
//                "t" [s] reached, "duration" [s], "max_error_um"}
//   pose         [x, y, z, a, b, c] measured [m, rad]; null until the drives have been enabled
//                once (the pose comes from forward kinematics, which runs from then on)
//   max_error_um max |q_d - q| over the six drives since the current motion started, or over
//                the last one when none runs [um]
//   checking     null, or {"name"}: the motion request being checked now (a file's check takes
//                up to a second; a stop or disable meanwhile keeps it from starting)
//   cycles       RT cycles since start
//   version      what `pkmd --version` says after the name: "0.1.0 (git 1a2b3c4)"
//   protocol     the daemon's kProtocolVersion (an integer); absent from a daemon before
//                protocol 1
//
// Extra keys are allowed in replies (pkmctl prints the ones it does not know), never in
// requests.
#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>

#include "pkmd/control/control_mode.hpp"

namespace pkmd::daemon {

// ---- version ---------------------------------------------------------------------------

// The protocol's version, in every reply of the daemon ("protocol") and compared by its
// clients: raised when a request or a reply changes so that a client of the previous version
// would misread it (a key's meaning, a removed key or command), not for an added key or
// command. 1: the first that states it.
inline constexpr std::int64_t kProtocolVersion = 1;

// ---- limits --------------------------------------------------------------------------

inline constexpr std::size_t kMaxLineBytes = 64 * 1024;  // a request line without its '\n'
inline constexpr int kMaxDepth = 8;                      // JSON nesting; a valid request has 2
inline constexpr std::size_t kMaxIdBytes = 256;          // a string id
inline constexpr std::size_t kMaxPathBytes = 4095;       // PATH_MAX - 1
inline constexpr double kMaxPositionM = 10.0;            // |x|, |y|, |z| of a move [m]
inline constexpr double kMaxStreamRateHz = 100e3;        // subscribe's rate_hz; the daemon's cycle rate bounds it
// A reply line with its '\n' at most; one the daemon built longer is replaced by `internal`.
inline constexpr std::size_t kMaxReplyBytes = 64 * 1024;

// ---- error codes ---------------------------------------------------------------------

enum class ErrorCode {
  bad_request,        // malformed JSON, wrong types, out of range, unknown or duplicate keys
  unknown_command,    // "cmd" is a string naming no command
  line_too_long,      // a line over the server's limit; the connection is closed after it
  not_enabled,        // a motion requested while the drives are disabled
  faulted,            // a motion or enable refused while a fault is latched (message says why)
  busy,               // a motion is running, a recording runs; or the server has too many clients
  not_at_standstill,  // e.g. mode change while moving, or while the drives are enabling or disabling
  refused,            // a check or a policy said no (workspace, singularity, trajectory file, where a recording
                      // may go, a stop or disable during the motion's check); message says why
  config_error,       // reload: the file is invalid (message names file, line, key)
  io_error,           // a file could not be read or written
  permission_denied,  // the peer is not allowed on this socket
  internal            // a bug: the handler threw or returned a malformed reply
};

// The wire name ("bad_request", ...); never null.
const char* to_string(ErrorCode c) noexcept;
std::optional<ErrorCode> error_code_from_string(std::string_view s) noexcept;

// Wire names of the controller modes: control_mode.hpp's table (header-only, so the protocol
// library still links nothing but nlohmann-json: it is what the fuzz target builds).
// mode_name gives "unknown" for a value outside the enum, never another mode's name.
const char* mode_name(ControlMode m) noexcept;
std::optional<ControlMode> mode_from_string(std::string_view s) noexcept;

// ---- requests ------------------------------------------------------------------------

namespace cmd {
// Defaulted == everywhere so that Request (a variant of these) compares, for the tests.
struct Status {
  bool operator==(const Status&) const = default;
};
struct Enable {
  bool operator==(const Enable&) const = default;
};
struct Disable {
  bool operator==(const Disable&) const = default;
};
struct Home {
  bool operator==(const Home&) const = default;
};
struct Stop {  // controlled: decelerate on the path, hold
  bool operator==(const Stop&) const = default;
};
struct Stats {
  bool operator==(const Stats&) const = default;
};
struct Reload {
  bool operator==(const Reload&) const = default;
};
struct Drives {  // each drive's field-bus status
  bool operator==(const Drives&) const = default;
};
struct Move {
  std::array<double, 6> pose{};  // [x, y, z, a, b, c] target [m, rad]
  double speed_scale = 1.0;      // (0, 1] of the configured velocity/acceleration/jerk limits
  bool operator==(const Move&) const = default;
};
struct Run {
  enum class Source { benchmark, file };
  Source source = Source::benchmark;
  std::string file;  // absolute path when source == file, else empty
  bool operator==(const Run&) const = default;
};
struct Mode {
  ControlMode mode = ControlMode::pid;
  bool operator==(const Mode&) const = default;
};
// The telemetry stream on this connection (docs/telemetry.md): every d-th cycle's sample,
// d = max(1, round(cycle rate / rate_hz)), and every event, until unsubscribe or the end of
// the connection. A second subscribe changes the rate.
struct Subscribe {
  double rate_hz = 100.0;  // [Hz] in (0, the daemon's cycle rate]
  bool operator==(const Subscribe&) const = default;
};
struct Unsubscribe {
  bool operator==(const Unsubscribe&) const = default;
};
struct Geometry {  // the joints and limits a view draws the machine from
  bool operator==(const Geometry&) const = default;
};
struct Record {
  enum class Action { start, stop };
  Action action = Action::stop;
  std::string file;  // absolute path when action == start, else empty
  bool operator==(const Record&) const = default;
};
}  // namespace cmd

using Command =
    std::variant<cmd::Status, cmd::Enable, cmd::Disable, cmd::Home, cmd::Stop, cmd::Stats, cmd::Reload, cmd::Move,
                 cmd::Run, cmd::Mode, cmd::Record, cmd::Drives, cmd::Subscribe, cmd::Unsubscribe, cmd::Geometry>;

struct Request {
  Command command;
  nlohmann::json id;  // null when absent
  bool operator==(const Request&) const = default;
};

// "status", "move", ...: the wire name of the command.
const char* command_name(const Command& c) noexcept;

// A request that could not be read, with the id when it could be read (for the echo).
struct RequestError {
  ErrorCode code = ErrorCode::bad_request;
  std::string message;
  nlohmann::json id;  // null unless a valid id was found
};

// A value or an error: the subset of C++23 std::expected the protocol needs (C++20 here).
template <class T, class E>
class Result {
 public:
  Result(T v) : v_(std::in_place_index<0>, std::move(v)) {}  // NOLINT: implicit, like expected
  Result(E e) : v_(std::in_place_index<1>, std::move(e)) {}  // NOLINT
  bool ok() const noexcept { return v_.index() == 0; }
  explicit operator bool() const noexcept { return ok(); }
  const T& value() const& { return std::get<0>(v_); }
  T&& value() && { return std::get<0>(std::move(v_)); }
  const E& error() const& { return std::get<1>(v_); }

 private:
  std::variant<T, E> v_;
};

using ParseResult = Result<Request, RequestError>;

// Parses one line (without its '\n'; surrounding JSON whitespace, including a trailing '\r',
// is accepted). Total: any byte sequence gives a Request or a RequestError; nothing throws
// (even std::bad_alloc is reported, as `internal`). Lines longer than kMaxLineBytes are
// refused with line_too_long without being parsed.
ParseResult parse_request(std::string_view line) noexcept;

// The request as JSON (what pkmctl sends); parse_request(to_json(r).dump()) == r.
nlohmann::json to_json(const Request& r);

// ---- replies -------------------------------------------------------------------------

// {"ok": true, "id": id, ...data}; `data` must be an object or null (a non-object is put
// under "data"). Keys "ok" and "id" in `data` are overwritten.
nlohmann::json ok_reply(nlohmann::json data = nullptr, nlohmann::json id = nullptr);
// {"ok": false, "id": id, "error": {"code": ..., "message": ...}}
nlohmann::json error_reply(ErrorCode code, std::string_view message, nlohmann::json id = nullptr);
nlohmann::json error_reply(const RequestError& e);

// One reply line, '\n'-terminated. Never throws on content: invalid UTF-8 in a string is
// replaced (U+FFFD), NaN/inf become null (nlohmann's dump); only std::bad_alloc can escape.
std::string serialize_line(const nlohmann::json& reply);

// A reply as a client sees it; read_reply is tolerant (pkmctl must not crash on a newer
// daemon): a missing/ill-typed "ok" is an error reply with code internal.
struct Reply {
  bool ok = false;
  nlohmann::json id;
  ErrorCode code = ErrorCode::internal;  // when !ok
  std::string code_name;                 // the wire name as received (an unknown code is kept)
  std::string message;                   // error message, or the ok reply's "message"
  nlohmann::json data;                   // the whole object
};
Reply read_reply(const nlohmann::json& j);
// A reply's "protocol", or none (absent, or not an integer).
std::optional<std::int64_t> protocol_of(const nlohmann::json& reply) noexcept;

// ---- status and motion data ------------------------------------------------------------

struct MotionProgress {
  std::uint64_t id = 0;
  std::string name;
  double t = 0.0;         // [s] since the motion started
  double duration = 0.0;  // [s] planned
  double progress = 0.0;  // [0..1]
};

struct MotionOutcome {
  std::uint64_t id = 0;
  std::string name;
  std::string outcome;  // "completed" | "stopped" | "faulted"
  double t = 0.0;       // [s] reached
  double duration = 0.0;
  double max_error_um = 0.0;
};

struct FaultInfo {
  std::string code;  // the kind, e.g. "following_error"
  std::string message;
  std::string
      stop;  // its stop category: "immediate" (torque off at once) or "controlled" (braked on the path, then off)
};

struct StatusReport {
  std::string state = "disabled";
  // None when a reply names no mode this client knows (a newer daemon's, or none): shown as
  // unknown, never as another mode.
  std::optional<ControlMode> mode = ControlMode::pid;
  bool standstill = true;
  std::optional<FaultInfo> fault;
  std::optional<MotionProgress> motion;
  std::optional<MotionOutcome> last_motion;
  std::optional<std::array<double, 6>> pose;  // measured [m, rad]; none before the first enable
  double max_error_um = 0.0;
  // Following error now: the largest |q_d - q| of the drives in the last sample [um]; and
  // the largest peak-to-peak of any drive's error over the last 0.1 s [um] (none until that
  // much has been seen): near the encoder's resolution once the machine is at rest
  // (`pkmctl settle` waits on it).
  double error_um = 0.0;
  std::optional<double> ripple_um;
  std::uint64_t cycles = 0;
  std::string version;                       // the daemon's ("0.1.0 (git 1a2b3c4)"); empty: not stated
  std::int64_t protocol = kProtocolVersion;  // the daemon's; read as 0 from a reply without one
};

// The data part of a status reply (wrap with ok_reply).
nlohmann::json to_json(const StatusReport& s);
// Tolerant: a missing or ill-typed field keeps its default. Never throws on content.
StatusReport status_from_json(const nlohmann::json& j);

struct MotionAccepted {
  std::uint64_t id = 0;
  std::string name;
  double duration = 0.0;  // [s]
};
// {"motion": {...}}: the data part of a move/run/home reply.
nlohmann::json to_json(const MotionAccepted& m);
std::optional<MotionAccepted> motion_accepted_from_json(const nlohmann::json& j);

}  // namespace pkmd::daemon
