// SPDX-License-Identifier: Apache-2.0
// pkmctl: the command-line client of pkmd's control socket. One connection per invocation,
// one JSON request per line (daemon/protocol.hpp); human-readable output by default, the raw
// replies with --json, a progress line while a motion runs (--wait), and a live view of the
// telemetry stream (watch).
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include "pkmd/common/escaped.hpp"
#include "pkmd/daemon/line_client.hpp"
#include "pkmd/daemon/protocol.hpp"
#include "pkmd/exit_codes.hpp"
#include "tool_support.hpp"
#include "watch_view.hpp"

namespace {

using namespace pkmd;
using namespace pkmd::daemon;
using nlohmann::json;

// Exit codes, stated in --help (docs/exit-codes.md).
constexpr int kExitOk = exit_code::ok;
constexpr int kExitError = exit_code::failed;         // pkmd answered with an error (or the motion did not complete)
constexpr int kExitUsage = exit_code::usage;          // bad command line
constexpr int kExitConnect = exit_code::unavailable;  // cannot connect, or no usable reply
constexpr int kExitPermission = exit_code::no_permission;  // the socket refused us (not in its group)
constexpr int kExitInternal = exit_code::software;         // an exception nothing expected
constexpr int kExitInterrupted = exit_code::interrupted;

constexpr const char* kDefaultSocket = "/run/pkmd/pkmd.sock";
constexpr std::size_t kMaxReplyBytes = 16 * 1024 * 1024;                   // a bogus peer cannot exhaust memory
constexpr std::size_t kMaxSocketPath = sizeof(sockaddr_un::sun_path) - 1;  // [bytes]
constexpr auto kPollInterval = std::chrono::milliseconds(100);

volatile std::sig_atomic_t g_interrupted = 0;
void on_sigint(int) { g_interrupted = 1; }
volatile std::sig_atomic_t g_resized = 0;  // SIGWINCH, SIGCONT: the next frame is drawn whole, for the size now
void on_sigwinch(int) { g_resized = 1; }

// watch on a terminal, Ctrl-Z: the cursor shown before the stop (the shell gets it back as it
// was), hidden again on SIGCONT and the screen redrawn. write(2) and sigaction(2) only: both
// async-signal-safe.
void on_sigtstp(int);
void install(int sig, void (*handler)(int)) {
  struct sigaction sa {};
  sa.sa_handler = handler;
  sigemptyset(&sa.sa_mask);
  ::sigaction(sig, &sa, nullptr);
}
void write_raw(const char* s, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(STDOUT_FILENO, s, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return;
    s += w;
    n -= static_cast<std::size_t>(w);
  }
}
void on_sigtstp(int) {
  const int saved = errno;
  static constexpr char kShow[] = "\x1b[?25h";
  write_raw(kShow, sizeof kShow - 1);
  install(SIGTSTP, SIG_DFL);
  ::raise(SIGTSTP);  // blocked while this handler runs: the stop comes as it returns
  errno = saved;
}
void on_sigcont(int) {
  const int saved = errno;
  static constexpr char kHide[] = "\x1b[?25l";
  write_raw(kHide, sizeof kHide - 1);
  install(SIGTSTP, on_sigtstp);
  g_resized = 1;
  errno = saved;
}

// Failure to talk to pkmd (as opposed to pkmd saying no): exit 69, or 77 when the socket
// refused us.
struct CommError {
  std::string message;
  int code = kExitConnect;
};

constexpr const char* kCheckPath =
    "\n  Is the socket path right (--socket, $PKMD_SOCKET)? pkmd's default is /run/pkmd/pkmd.sock.";

// Why connect() to `path` failed with errno e, from what is (or is not) there: each case
// says what to check.
std::string connect_failure(const std::string& path, int e) {
  const std::string head = "cannot connect to " + path + ": ";
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && !S_ISSOCK(st.st_mode)) {
    // connect() says "connection refused" to anything that is not a socket.
    if (S_ISDIR(st.st_mode)) return head + "is a directory, not a socket" + kCheckPath;
    if (S_ISREG(st.st_mode)) return head + "is a regular file, not a socket" + kCheckPath;
    return head + "is not a socket (a FIFO or a device)" + kCheckPath;
  }
  if (e == ENOENT || e == ENOTDIR) {
    // The nearest ancestor that exists: a file in the way, a missing directory, or only the
    // socket itself is missing.
    std::filesystem::path dir = std::filesystem::path(path).parent_path();
    if (dir.empty()) dir = ".";
    for (std::filesystem::path a = dir; !a.empty(); a = a.parent_path()) {
      if (::stat(a.c_str(), &st) == 0) {
        if (!S_ISDIR(st.st_mode)) return head + a.string() + " is not a directory" + kCheckPath;
        break;
      }
      if (a == a.parent_path()) break;  // the root
    }
    if (::stat(dir.c_str(), &st) != 0)
      return head + "no directory " + dir.string() +
             "\n  Is pkmd installed and running (systemctl status pkmd)? Is the socket path right (--socket, "
             "$PKMD_SOCKET)?";
    return head + "no socket there" +
           "\n  Is pkmd running (systemctl status pkmd)? Is the socket path right (--socket, $PKMD_SOCKET)?";
  }
  std::string m = head + std::generic_category().message(e);
  if (e == ECONNREFUSED) {
    m += "\n  Nothing listens there: pkmd is not running (the socket file is stale).";
  } else if (e == EACCES || e == EPERM) {
    m += "\n  Permission denied: you need to be in the socket's group (ls -l " + path +
         "; then log in again after being added).";
  }
  return m;
}

// A timeout for messages: 3 s, 0.25 s (not 3.000000).
std::string seconds_text(int timeout_ms) { return tools::num(timeout_ms / 1000.0); }

// The peer closed before a whole line: without a byte of it, or in the middle of one (cut off:
// a pkmd that ended while it answered, or not pkmd).
std::string closed_text(const LineClient& c, const std::string& what) {
  if (c.buffered() == 0) return "pkmd closed the connection without " + what;
  return "pkmd closed the connection in the middle of " + what + " (" + std::to_string(c.buffered()) +
         " bytes without the newline that ends a reply)";
}

// The offset of the first byte of `s` that is not part of a valid UTF-8 sequence, or npos.
std::size_t first_invalid_utf8(std::string_view s) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    std::size_t n = 0;
    unsigned char lo = 0x80, hi = 0xBF;  // the range of the second byte
    if (c < 0x80) {
      ++i;
      continue;
    }
    if (c >= 0xC2 && c <= 0xDF) {
      n = 1;
    } else if (c >= 0xE0 && c <= 0xEF) {
      n = 2;
      if (c == 0xE0) lo = 0xA0;  // overlong
      if (c == 0xED) hi = 0x9F;  // surrogates
    } else if (c >= 0xF0 && c <= 0xF4) {
      n = 3;
      if (c == 0xF0) lo = 0x90;  // overlong
      if (c == 0xF4) hi = 0x8F;  // beyond U+10FFFF
    } else {
      return i;
    }
    if (i + n >= s.size()) return i;  // cut short
    for (std::size_t k = 1; k <= n; ++k) {
      const auto b = static_cast<unsigned char>(s[i + k]);
      if (b < (k == 1 ? lo : 0x80) || b > (k == 1 ? hi : 0xBF)) return i;
    }
    i += n + 1;
  }
  return std::string_view::npos;
}

// The reply line as JSON, or why it is none, said of what a reply must be: JSON text is
// UTF-8, and pkmd's replies are objects.
json parse_reply(const std::string& line) {
  if (const std::size_t bad = first_invalid_utf8(line); bad != std::string_view::npos) {
    char b[8];
    std::snprintf(b, sizeof b, "0x%02X", static_cast<unsigned>(static_cast<unsigned char>(line[bad])));
    throw CommError{"pkmd sent a reply that is not valid UTF-8 (byte " + std::string(b) + " at offset " +
                    std::to_string(bad) + "; JSON text is UTF-8): not pkmd?"};
  }
  json j = json::parse(line, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) throw CommError{"pkmd sent a reply that is not JSON: '" + escaped(line.substr(0, 80)) + "'"};
  if (!j.is_object())
    throw CommError{std::string("pkmd sent a reply that is JSON but not an object (") + j.type_name() + ")"};
  return j;
}

// One connection to pkmd; the framing is daemon::LineClient's, the messages say what to check.
class Connection {
 public:
  // Connects or throws CommError with a message that says what to check.
  explicit Connection(const std::string& path) {
    client_.set_max_line_bytes(kMaxReplyBytes);
    client_.set_interrupt_flag(&g_interrupted);
    const int e = client_.connect(path);
    if (e == ENAMETOOLONG) {
      throw CommError{"socket path '" + path + "' is empty or longer than " + std::to_string(kMaxSocketPath) +
                      " bytes"};
    }
    if (e != 0) throw CommError{connect_failure(path, e), e == EACCES || e == EPERM ? kExitPermission : kExitConnect};
  }

  // The connection's line client, for the stream (watch), which reads lines with no request.
  LineClient& client() { return client_; }

  // Sends one request, returns the reply line; throws CommError.
  std::string exchange(const json& request, int timeout_ms) {
    // A failed send is not reported on its own: a server that refused us and closed has
    // usually said why, and the read below returns that line.
    if (client_.send_all(serialize_line(request)) == EINTR) throw CommError{"interrupted"};
    std::string line;
    switch (client_.read_line(line, std::chrono::milliseconds(timeout_ms))) {
      case LineClient::Read::line: return line;
      case LineClient::Read::timeout: throw CommError{"no reply from pkmd within " + seconds_text(timeout_ms) + " s"};
      case LineClient::Read::closed: throw CommError{closed_text(client_, "a reply")};
      case LineClient::Read::too_long: throw CommError{"reply longer than 16 MiB; not pkmd?"};
      case LineClient::Read::interrupted: throw CommError{"interrupted"};
      case LineClient::Read::error: break;
    }
    const int e = client_.last_errno();
    throw CommError{"reading the reply: " + std::generic_category().message(e)};
  }

 private:
  LineClient client_;
};

// Once per run, on stderr, when pkmd speaks another protocol than this pkmctl: from any reply
// that says it, and from a status reply without one (a pkmd before protocol 1). pkmctl goes
// on: what both versions know still works, and the warning says what to update.
void check_protocol(const json& reply, bool is_status) {
  static bool warned = false;
  std::optional<std::int64_t> theirs = protocol_of(reply);
  if (!theirs && is_status) theirs = 0;
  if (!theirs || *theirs == kProtocolVersion || warned) return;
  warned = true;
  std::fprintf(stderr, "pkmctl: pkmd speaks protocol %lld, this pkmctl %lld: %s\n", static_cast<long long>(*theirs),
               static_cast<long long>(kProtocolVersion),
               *theirs < kProtocolVersion
                   ? "pkmd is older (restart it after an upgrade, or install the pkmctl of its version); what it "
                     "does not know is refused or missing from its replies"
                   : "pkmd is newer (update pkmctl); what this pkmctl does not know of its replies is shown raw or "
                     "not at all");
}

struct Session {
  Connection conn;
  int timeout_ms;
  long next_id = 1;

  // The reply to `request` (id set here) as JSON and as the raw line; throws CommError.
  std::pair<json, std::string> call(json request) {
    const long id = next_id++;
    request["id"] = id;
    std::string line = conn.exchange(request, timeout_ms);
    json j = parse_reply(line);
    const auto ok = j.find("ok");
    check_protocol(j, request["cmd"] == "status" && ok != j.end() && ok->is_boolean() && ok->get<bool>());
    // A reply to someone else's request would mean a broken server; do not act on it.
    const auto it = j.find("id");
    const bool echoed = it != j.end() && it->is_number_integer() && it->get<long>() == id;
    if (it != j.end() && !it->is_null() && !echoed)
      throw CommError{"reply id " + tools::json_line(*it) + " does not match request id " + std::to_string(id)};
    return {std::move(j), std::move(line)};
  }
};

// ---- formatting --------------------------------------------------------------------------

// v with `prec` decimals (and a sign when `sign`): literal formats only (-Wformat-nonliteral).
std::string fixed(double v, int prec, bool sign = false) {
  char b[64];
  if (sign) {
    std::snprintf(b, sizeof b, "%+.*f", prec, v);
  } else {
    std::snprintf(b, sizeof b, "%.*f", prec, v);
  }
  return b;
}

std::string label_of(std::string key) {
  for (char& c : key) c = c == '_' ? ' ' : c;
  return key;
}

std::string scalar_text(const json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_boolean()) return v.get<bool>() ? "yes" : "no";
  if (v.is_number_integer()) return v.dump();
  if (v.is_number()) {
    char b[64];
    std::snprintf(b, sizeof b, "%.6g", v.get<double>());
    return b;
  }
  if (v.is_null()) return "-";
  return tools::json_line(v);
}

// Text from the reply is pkmd's (or a stand-in's): control bytes as \xNN, never to the terminal.
void row(const std::string& label, const std::string& value, int width = 16) {
  std::printf("%-*s %s\n", width, escaped(label).c_str(), escaped(value).c_str());
}

std::string motion_text(const MotionProgress& m) {
  return m.name + "  " + fixed(100.0 * m.progress, 0) + " %  t=" + fixed(m.t, 2) + "/" + fixed(m.duration, 2) + " s";
}

std::string pose_text(const std::array<double, 6>& p) {
  const double deg = 180.0 / std::numbers::pi;
  return "x " + fixed(p[0], 4, true) + "  y " + fixed(p[1], 4, true) + "  z " + fixed(p[2], 4, true) + " m   a " +
         fixed(p[3] * deg, 3, true) + "  b " + fixed(p[4] * deg, 3, true) + "  c " + fixed(p[5] * deg, 3, true) +
         " deg";
}

// Why `reply` lacks `key` as a value of its kind (status_from_json fills in a default, which
// must not be shown as pkmd's: "state disabled" for no state at all), or empty.
std::string lacks(const json& reply, const char* key, bool (json::*is)() const noexcept) {
  const auto it = reply.find(key);
  if (it == reply.end()) return "(not in pkmd's reply)";
  if (!((*it).*is)())
    return std::string("(not a ") +
           (is == &json::is_string    ? "string"
            : is == &json::is_boolean ? "boolean"
                                      : "number") +
           " in pkmd's reply: " + tools::json_line(*it) + ")";
  return {};
}

// The status reply as a report, with the one field every decision reads, "state", checked
// to be there: without it the reply is not pkmd's.
StatusReport checked_status(const json& reply) {
  if (const std::string why = lacks(reply, "state", &json::is_string); !why.empty())
    throw CommError{"pkmd's status reply has no state " + why};
  return status_from_json(reply);
}

// The status table; false when the reply lacks "state" (said in its row).
bool print_status(const json& reply) {
  const StatusReport s = status_from_json(reply);
  const std::string no_state = lacks(reply, "state", &json::is_string);
  row("state", no_state.empty() ? s.state : no_state);
  const std::string no_mode = lacks(reply, "mode", &json::is_string);
  row("mode", !no_mode.empty() ? no_mode : s.mode ? mode_name(*s.mode) : "unknown (not a mode this pkmctl knows)");
  const std::string no_standstill = lacks(reply, "standstill", &json::is_boolean);
  row("standstill", !no_standstill.empty() ? no_standstill : s.standstill ? "yes" : "no");
  row("fault", s.fault ? s.fault->code + ": " + s.fault->message + " (stop: " + s.fault->stop + ")" : "none");
  row("motion", s.motion ? motion_text(*s.motion) : "none");
  if (s.last_motion) {
    const auto& l = *s.last_motion;
    row("last motion", l.name + ": " + l.outcome + "  t=" + fixed(l.t, 2) + "/" + fixed(l.duration, 2) +
                           " s  e_max=" + fixed(l.max_error_um, 0) + " um");
  }
  row("pose", s.pose ? pose_text(*s.pose) : "not measured yet (forward kinematics runs from the first enable on)");
  const std::string no_max = lacks(reply, "max_error_um", &json::is_number);
  row("max error", no_max.empty() ? fixed(s.max_error_um, 1) + " um" : no_max);
  const std::string no_error = lacks(reply, "error_um", &json::is_number);
  row("error now", (no_error.empty() ? fixed(s.error_um, 1) + " um" : no_error) + ", ripple over 0.1 s " +
                       (s.ripple_um ? fixed(*s.ripple_um, 1) + " um" : std::string("not known yet")));
  const std::string no_cycles = lacks(reply, "cycles", &json::is_number_unsigned);
  row("cycles", no_cycles.empty() ? std::to_string(s.cycles) : no_cycles);
  row("pkmd", (s.version.empty() ? std::string("version not stated") : s.version) +
                  (s.protocol > 0 ? ", protocol " + std::to_string(s.protocol) : std::string(", protocol not stated")));
  // Fields of a newer daemon: shown, not interpreted.
  static const char* known[] = {"ok",     "id",          "state",   "mode",         "standstill", "fault",
                                "motion", "last_motion", "pose",    "max_error_um", "error_um",   "ripple_um",
                                "cycles", "message",     "version", "protocol"};
  for (const auto& item : reply.items()) {
    // Not a structured binding: clang 14 cannot capture one in a lambda.
    const std::string& k = item.key();
    if (std::find_if(std::begin(known), std::end(known), [&](const char* n) { return k == n; }) != std::end(known))
      continue;
    row(label_of(k), scalar_text(item.value()));
  }
  return no_state.empty();
}

bool is_duration(const json& v) { return v.is_object() && (v.contains("mean_us") || v.contains("max_us")); }

// Generic on purpose: the stats reply is rt::TimingReport's keys plus whatever counters the
// daemon adds; scalars are rows (a `_us` suffix becomes the unit), {count, min_us, mean_us,
// max_us} objects are rows of one table.
void print_stats(const json& reply, bool histogram) {
  auto scalar = [](const std::string& k, const json& v) {
    return k != "ok" && k != "id" && k != "message" && !v.is_array() && !v.is_object();
  };
  int width = 16;
  for (const auto& [k, v] : reply.items()) {
    if (scalar(k, v)) width = std::max(width, static_cast<int>(k.size()));
  }
  auto print_scalar = [&](const std::string& k, const json& v) {
    const bool us = k.size() > 3 && k.compare(k.size() - 3, 3, "_us") == 0;
    const std::string label = label_of(us ? k.substr(0, k.size() - 3) : k);
    row(label, us && v.is_number() ? fixed(v.get<double>(), 1) + " us" : scalar_text(v), width);
  };
  // What a reader looks for first, then the rest alphabetically (nlohmann's object order).
  static const char* first[] = {"period_us", "cycles"};
  for (const char* k : first) {
    if (reply.contains(k) && scalar(k, reply[k])) print_scalar(k, reply[k]);
  }
  for (const auto& [k, v] : reply.items()) {
    if (!scalar(k, v) || k == first[0] || k == first[1]) continue;
    print_scalar(k, v);
  }
  bool header = false;
  for (const auto& item : reply.items()) {
    const std::string& k = item.key();
    const json& v = item.value();
    if (!is_duration(v)) continue;
    if (!header) {
      std::printf("\n%-*s %12s %10s %10s %10s\n", width, "[us]", "count", "min", "mean", "max");
      header = true;
    }
    auto num = [&](const char* key) { return v.contains(key) && v[key].is_number() ? v[key].get<double>() : 0.0; };
    std::printf("%-*s %12.0f %10.1f %10.1f %10.1f\n", width, escaped(label_of(k)).c_str(), num("count"), num("min_us"),
                num("mean_us"), num("max_us"));
  }
  for (const auto& [k, v] : reply.items()) {
    if (!v.is_array()) continue;
    // Lines of text (the CAN interfaces as the kernel has them): printed as they are.
    if (!v.empty() && v.front().is_string()) {
      std::printf("\n%s\n", escaped(label_of(k)).c_str());
      for (const auto& line : v) std::printf("  %s\n", escaped(scalar_text(line)).c_str());
      continue;
    }
    if (!histogram) {
      std::printf("\n%s: %zu rows (--histogram shows them)\n", escaped(label_of(k)).c_str(), v.size());
      continue;
    }
    std::printf("\n%s\n", escaped(label_of(k)).c_str());
    for (const auto& bin : v) {
      if (bin.is_object() && bin.contains("lower_us") && bin.contains("upper_us") && bin.contains("count")) {
        std::printf("  [%7.1f, %7.1f) us  %s\n", bin["lower_us"].is_number() ? bin["lower_us"].get<double>() : 0.0,
                    bin["upper_us"].is_number() ? bin["upper_us"].get<double>() : 0.0,
                    escaped(scalar_text(bin["count"])).c_str());
      } else {
        std::printf("  %s\n", escaped(scalar_text(bin)).c_str());
      }
    }
  }
}

// ---- drives -------------------------------------------------------------------------------

// One column of the drives table: its header, how a drive's object fills it, its alignment.
struct DriveColumn {
  const char* header;
  std::string (*cell)(const json& d);
  bool right = false;  // numbers
};

std::string field(const json& d, const char* key) {
  const auto it = d.find(key);
  return it == d.end() ? "-" : scalar_text(*it);
}

// Columns as in docs/can.md ("pkmctl drives"); a key the daemon did not send shows "-".
const DriveColumn kDriveColumns[] = {
    {"drive", [](const json& d) { return field(d, "drive"); }, true},
    {"node", [](const json& d) { return field(d, "node_id"); }, true},
    {"bus", [](const json& d) { return field(d, "bus"); }},
    {"vendor", [](const json& d) { return field(d, "vendor_id"); }},
    {"product", [](const json& d) { return field(d, "product_code"); }},
    {"startup", [](const json& d) { return field(d, "startup"); }},
    {"state", [](const json& d) { return field(d, "state"); }},
    {"statusword", [](const json& d) { return field(d, "statusword"); }},
    {"nmt", [](const json& d) { return field(d, "nmt"); }},
    {"heartbeat", [](const json& d) { return field(d, "heartbeat"); }},
    {"age ms",
     [](const json& d) {
       const auto it = d.find("heartbeat_age_ms");
       return it != d.end() && it->is_number() ? fixed(it->get<double>(), 1) : std::string("-");
     },
     true},
    {"err reg", [](const json& d) { return field(d, "error_register"); }},
    {"last emcy",
     [](const json& d) {
       const auto it = d.find("last_emcy");
       return it != d.end() && it->is_object() ? field(*it, "code") : std::string("-");
     }},
    {"latched", [](const json& d) { return field(d, "emcy_latched"); }},
    {"emcy", [](const json& d) { return field(d, "emcy_count"); }, true},
    {"info", [](const json& d) { return field(d, "emcy_informational"); }, true},
    {"boot-ups", [](const json& d) { return field(d, "boot_ups"); }, true},
    {"recomm", [](const json& d) { return field(d, "recommissioned"); }, true},
    {"sdo", [](const json& d) { return field(d, "sdo_exchanges"); }, true},
    {"missed", [](const json& d) { return field(d, "tpdo_missed"); }, true},
    {"late", [](const json& d) { return field(d, "tpdo_late"); }, true},
    {"malformed", [](const json& d) { return field(d, "malformed"); }, true},
    {"eds", [](const json& d) { return field(d, "eds"); }},
};

// The drives reply: a line on the publication, one aligned line per drive, then a line per
// drive on what the table only names by code (its last EMCY, a start-up error).
void print_drives(const json& reply) {
  const auto num = [&](const char* k) { return reply.contains(k) ? scalar_text(reply[k]) : std::string("-"); };
  std::string head = "bus " + num("bus_phase") + ", cycle " + num("cycle");
  if (reply.contains("time_s") && reply["time_s"].is_number())
    head += " (machine time " + fixed(reply["time_s"].get<double>(), 3) + " s)";
  if (reply.contains("published_every_ms") && reply["published_every_ms"].is_number())
    head += ", published every " + fixed(reply["published_every_ms"].get<double>(), 0) + " ms";
  std::printf("%s\n", escaped(head).c_str());
  const json none = json::array();
  const auto it = reply.find("drives");
  const json& drives = it != reply.end() && it->is_array() ? *it : none;
  constexpr std::size_t kColumns = std::size(kDriveColumns);
  std::vector<std::array<std::string, kColumns>> rows;
  std::array<std::size_t, kColumns> width{};
  for (std::size_t c = 0; c < kColumns; ++c) width[c] = std::strlen(kDriveColumns[c].header);
  for (const json& d : drives) {
    if (!d.is_object()) continue;
    auto& r = rows.emplace_back();
    for (std::size_t c = 0; c < kColumns; ++c) {
      r[c] = escaped(kDriveColumns[c].cell(d));
      width[c] = std::max(width[c], r[c].size());
    }
  }
  const auto print_row = [&](const auto& cell_of) {
    std::string line;
    for (std::size_t c = 0; c < kColumns; ++c) {
      const std::string text = cell_of(c);
      const std::string pad(width[c] - std::min(width[c], text.size()), ' ');
      if (c != 0) line += "  ";
      line += kDriveColumns[c].right ? pad + text : (c + 1 == kColumns ? text : text + pad);
    }
    std::printf("%s\n", line.c_str());
  };
  print_row([](std::size_t c) { return std::string(kDriveColumns[c].header); });
  for (const auto& r : rows) print_row([&](std::size_t c) { return r[c]; });
  for (const json& d : drives) {
    if (!d.is_object()) continue;
    const std::string who =
        "drive " + field(d, "drive") + " (node " + field(d, "node_id") + " on " + field(d, "bus") + ")";
    if (const auto e = d.find("startup_error"); e != d.end() && e->is_string())
      std::printf("%s: start-up error: %s\n", escaped(who).c_str(), escaped(e->get<std::string>()).c_str());
    if (const auto e = d.find("last_emcy"); e != d.end() && e->is_object()) {
      std::string line = who + ": last EMCY " + field(*e, "code") + " " + field(*e, "meaning");
      if (e->value("informational", false)) line += " (a bus condition, ridden through)";
      if (d.value("emcy_latched", false)) line += "; latched " + field(d, "emcy_latched_code") + " until enable";
      std::printf("%s\n", escaped(line).c_str());
    }
  }
}

void print_ok(const std::string& what, const json& reply) {
  if (const auto m = motion_accepted_from_json(reply)) {
    std::printf("%s: accepted as motion %llu '%s' (%.2f s)\n", escaped(what).c_str(),
                static_cast<unsigned long long>(m->id), escaped(m->name).c_str(), m->duration);
    return;
  }
  const Reply r = read_reply(reply);
  std::printf("%s: %s\n", escaped(what).c_str(), r.message.empty() ? "ok" : escaped(r.message).c_str());
}

int print_error(const std::string& what, const Reply& r) {
  std::fprintf(stderr, "pkmctl: %s: %s [%s]\n", escaped(what).c_str(), escaped(r.message).c_str(),
               escaped(r.code_name).c_str());
  return kExitError;
}

// ---- --wait --------------------------------------------------------------------------------

// Polls status until the motion ends; prints a progress line ('\r' on a TTY, a line per 10 %
// otherwise). Exit 0 if it completed, 1 if it was stopped or faulted.
int wait_for_motion(Session& s, const std::string& label, const json& accepted_reply, bool raw) {
  const auto accepted = motion_accepted_from_json(accepted_reply);
  const bool tty = ::isatty(STDOUT_FILENO) == 1;
  std::size_t shown = 0;  // length of the '\r' line, to blank it when it shrinks
  int decile = -1;
  auto show = [&](const std::string& shown_text, bool final) {
    if (raw) return;
    const std::string text = escaped(shown_text);
    if (tty) {
      std::string padded = text;
      if (padded.size() < shown) padded.append(shown - padded.size(), ' ');
      std::printf("\r%s%s", padded.c_str(), final ? "\n" : "");
      std::fflush(stdout);
      shown = text.size();
    } else {
      std::printf("%s\n", text.c_str());
      std::fflush(stdout);
    }
  };
  auto stopped_waiting = [&] {
    if (tty && !raw) std::printf("\n");
    std::fprintf(stderr, "pkmctl: stopped waiting; the motion goes on (pkmctl stop stops it)\n");
    return kExitInterrupted;
  };
  bool seen = false;
  for (;;) {
    if (g_interrupted) return stopped_waiting();
    std::this_thread::sleep_for(kPollInterval);
    // A Ctrl-C in the pause or in the request ends the request at once (the line client
    // watches the flag); say what happens to the motion rather than a bare "interrupted".
    std::pair<json, std::string> got;
    try {
      got = s.call(to_json(Request{cmd::Status{}, nullptr}));
    } catch (const CommError&) {
      if (g_interrupted) return stopped_waiting();
      throw;
    }
    auto& [reply, line] = got;
    const Reply r = read_reply(reply);
    if (!r.ok) return print_error("status", r);
    const StatusReport st = checked_status(reply);
    const bool ours_running = st.motion && (!accepted || st.motion->id == accepted->id);
    const bool ours_done = accepted ? (st.last_motion && st.last_motion->id >= accepted->id)
                                    : (!st.motion && (seen || st.state != "moving"));
    if (ours_running && !ours_done) {
      seen = true;
      const auto& m = *st.motion;
      const std::string text = label + "  " + fixed(100.0 * m.progress, 0) + " %  t=" + fixed(m.t, 2) + "/" +
                               fixed(m.duration, 2) + " s  e_max=" + fixed(st.max_error_um, 0) + " um";
      const int d = static_cast<int>(std::floor(10.0 * std::clamp(m.progress, 0.0, 1.0)));
      if (tty || d != decile) show(text, false);
      decile = d;
      continue;
    }
    if (!ours_done && st.state != "faulted") continue;  // accepted, not started yet, or another motion first
    if (raw) std::printf("%s\n", line.c_str());
    // Ended: how, from last_motion when it is ours, else from the state.
    std::string outcome = "completed";
    double t = 0, duration = 0, emax = st.max_error_um;
    if (st.last_motion && (!accepted || st.last_motion->id == accepted->id)) {
      outcome = st.last_motion->outcome.empty() ? "completed" : st.last_motion->outcome;
      t = st.last_motion->t;
      duration = st.last_motion->duration;
      emax = st.last_motion->max_error_um;
    }
    if (st.state == "faulted" && !(st.last_motion && accepted && st.last_motion->id == accepted->id))
      outcome = "faulted";
    // Ours ended unseen, and a later motion after it: status keeps the last outcome only.
    if (accepted && st.last_motion && st.last_motion->id > accepted->id) {
      if (!raw) show(label + "  outcome unknown", true);
      std::fprintf(stderr,
                   "pkmctl: %s: outcome unknown: it ended while pkmctl was not looking, and motion %llu "
                   "ended after it (the daemon's log says how it ended)\n",
                   escaped(label).c_str(), static_cast<unsigned long long>(st.last_motion->id));
      return kExitError;
    }
    show(label + "  " + outcome + "  t=" + fixed(t, 2) + "/" + fixed(duration, 2) + " s  e_max=" + fixed(emax, 0) +
             " um",
         true);
    if (outcome == "completed") return kExitOk;
    std::string why = label + " did not complete: " + outcome;
    if (st.fault) why += " (" + st.fault->code + ": " + st.fault->message + ")";
    std::fprintf(stderr, "pkmctl: %s\n", escaped(why).c_str());
    return kExitError;
  }
}

// ---- watch ---------------------------------------------------------------------------------

constexpr auto kFramePeriod = std::chrono::milliseconds(100);  // about ten frames a second, whatever the rate
constexpr auto kFirstSampleWait = std::chrono::seconds(1);     // --plain: frames wait this long for a sample

struct WatchOptions {
  double rate_hz = 100.0;  // [Hz] asked of the stream
  long long count = 0;     // frames (stream lines with --json), then exit 0; 0: until Ctrl-C
  bool plain = false;      // one line per frame even on a terminal
  bool raw = false;        // --json: the stream lines as they come
  std::string socket;
};

void write_out(const std::string& s) {
  std::fwrite(s.data(), 1, s.size(), stdout);
  std::fflush(stdout);
}

// The terminal while watch draws on it: the cursor hidden, and shown again however watch ends
// (its return, an exception unwinding; SIGINT and SIGTERM only set a flag, so the loop ends
// and this runs). Each frame: cursor home, the lines each cleared to their end, the rest of
// the screen cleared; one write, so the terminal never shows half a frame.
class Screen {
 public:
  explicit Screen(bool tty) : tty_(tty) {
    if (tty_) write_out("\x1b[?25l\x1b[H\x1b[2J");
  }
  ~Screen() {
    if (tty_) write_out("\x1b[?25h");
  }
  Screen(const Screen&) = delete;
  Screen& operator=(const Screen&) = delete;

  // Columns and rows of the terminal now (100 x 40 when it does not say).
  static std::pair<int, int> size() {
    winsize ws{};
    if (::ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) != 0 || ws.ws_col == 0 || ws.ws_row == 0) return {100, 40};
    return {ws.ws_col, ws.ws_row};
  }

  void frame(const std::vector<std::string>& lines, int rows, bool resized) {
    std::string f = resized ? "\x1b[H\x1b[2J" : "\x1b[H";
    // One row fewer than the terminal has: the last '\n' must not scroll the frame away.
    const std::size_t n = std::min(lines.size(), static_cast<std::size_t>(std::max(1, rows - 1)));
    for (std::size_t i = 0; i < n; ++i) f += lines[i] + "\x1b[K\n";
    f += "\x1b[J";
    write_out(f);
  }

 private:
  bool tty_;
};

// The stream ended under watch: said on stderr, below the last frame; exit 1.
int stream_ended(bool tty, const tools::watch::View& v, const std::string& why) {
  if (tty) write_out("\n");
  std::fprintf(stderr, "pkmctl: watch: %s, after %llu samples\n", escaped(why).c_str(),
               static_cast<unsigned long long>(v.samples));
  return kExitError;
}

// `pkmctl watch`: status (what the first frame shows before a sample: the motion's name, the
// fault's message), subscribe, then the stream folded into the view and drawn every 0.1 s.
// Exit 0 after --count frames or on Ctrl-C / SIGTERM, 1 when pkmd ends the stream or refuses
// the subscription.
int watch(Session& s, const WatchOptions& o) {
  namespace w = tools::watch;
  using Clock = std::chrono::steady_clock;
  LineClient& c = s.conn.client();
  w::View v;
  v.socket = o.socket;
  {
    auto [reply, line] = s.call(to_json(Request{cmd::Status{}, nullptr}));
    const Reply r = read_reply(reply);
    if (!r.ok) return print_error("watch: status", r);
    w::apply_status(v, reply);
  }
  // Subscribe; stream lines that come before its reply are folded in like any other (pkmd's
  // cycle rate bounds rate_hz further: a rate above it is refused in the reply).
  const long id = s.next_id++;
  if (c.send_all(serialize_line(to_json(Request{cmd::Subscribe{o.rate_hz}, id}))) == EINTR) return kExitOk;
  const auto reply_by = Clock::now() + std::chrono::milliseconds(s.timeout_ms);
  std::string line;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(reply_by - Clock::now());
    switch (c.read_line(line, std::max(left, std::chrono::milliseconds(0)))) {
      case LineClient::Read::line: break;
      case LineClient::Read::timeout:
        throw CommError{"no reply to subscribe from pkmd within " + seconds_text(s.timeout_ms) + " s"};
      case LineClient::Read::closed: throw CommError{closed_text(c, "a reply to subscribe")};
      case LineClient::Read::too_long: throw CommError{"reply longer than 16 MiB; not pkmd?"};
      case LineClient::Read::interrupted: return kExitOk;
      case LineClient::Read::error:
        throw CommError{"reading the reply: " + std::generic_category().message(c.last_errno())};
    }
    if (w::apply(v, line) != w::Line::reply) continue;
    const json j = json::parse(line, nullptr, false);
    const Reply r = read_reply(j);
    if (!r.ok) {
      if (r.code == ErrorCode::unknown_command)
        std::fprintf(stderr, "pkmctl: watch: this pkmd has no telemetry stream (older than this pkmctl)\n");
      return print_error("watch: subscribe", r);
    }
    const json* sub = j.contains("subscribed") && j["subscribed"].is_object() ? &j["subscribed"] : nullptr;
    if (sub && sub->contains("rate_hz") && (*sub)["rate_hz"].is_number()) v.rate_hz = (*sub)["rate_hz"].get<double>();
    break;
  }

  const bool tty = !o.plain && !o.raw && ::isatty(STDOUT_FILENO) == 1;
  Screen screen(tty);
  if (tty) {
    install(SIGTSTP, on_sigtstp);
    install(SIGCONT, on_sigcont);
  }
  const auto start = Clock::now();
  auto next_frame = start + kFramePeriod;
  auto last_sample = start;
  long long frames = 0, raw_lines = 0;
  bool resized = false;
  for (;;) {
    if (g_interrupted) return kExitOk;
    const auto now = Clock::now();
    if (!o.raw && now >= next_frame) {
      v.sample_age_s = std::chrono::duration<double>(now - last_sample).count();
      if (g_resized) {
        g_resized = 0;
        resized = true;
      }
      if (tty) {
        const auto [cols, rows] = Screen::size();
        screen.frame(w::render(v, cols), rows, resized);
        resized = false;
        ++frames;
      } else if (v.have_sample || now - start >= kFirstSampleWait) {
        write_out(w::render_line(v) + "\n");
        ++frames;
      }
      if (o.count > 0 && frames >= o.count) return kExitOk;
      next_frame += kFramePeriod;
      if (next_frame <= now) next_frame = now + kFramePeriod;  // fell behind (a stopped terminal): no burst
    }
    const auto wait = o.raw ? std::chrono::milliseconds(1000)
                            : std::chrono::duration_cast<std::chrono::milliseconds>(next_frame - Clock::now());
    switch (c.read_line(line, std::max(wait, std::chrono::milliseconds(0)))) {
      case LineClient::Read::line: {
        const w::Line kind = w::apply(v, line);
        if (kind == w::Line::sample) last_sample = Clock::now();
        if (o.raw && kind != w::Line::reply) {
          write_out(line + "\n");
          if (o.count > 0 && ++raw_lines >= o.count) return kExitOk;
        }
        break;
      }
      case LineClient::Read::timeout: break;
      case LineClient::Read::interrupted: return kExitOk;
      case LineClient::Read::closed: return stream_ended(tty, v, "pkmd closed the connection (stopped or restarted?)");
      case LineClient::Read::too_long: return stream_ended(tty, v, "pkmd sent a line longer than 16 MiB (not pkmd?)");
      case LineClient::Read::error:
        return stream_ended(tty, v, "reading the stream: " + std::generic_category().message(c.last_errno()));
    }
  }
}

// ---- settle --------------------------------------------------------------------------------

// Polls status until the machine is enabled, at rest and has stopped ringing: every drive's
// following error moved less than `within_um` peak to peak over the last 0.1 s. Exit 0 then,
// 1 if it is not enabled or faults, or did not settle within `max_wait_s`.
int wait_settled(Session& s, double within_um, double max_wait_s, bool raw) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto until = t0 + std::chrono::duration<double>(max_wait_s);
  StatusReport st;
  std::string line;
  for (;;) {
    if (g_interrupted) return kExitInterrupted;
    auto got = s.call(to_json(Request{cmd::Status{}, nullptr}));
    line = got.second;
    const Reply r = read_reply(got.first);
    if (!r.ok) return print_error("status", r);
    st = checked_status(got.first);
    const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (st.state != "enabled" && st.state != "enabling" && st.state != "moving" && st.state != "stopping") {
      if (raw) std::printf("%s\n", line.c_str());
      std::fprintf(stderr, "pkmctl: settle: the drives are not enabled (state %s)%s\n", escaped(st.state).c_str(),
                   st.fault ? escaped(": " + st.fault->code + ": " + st.fault->message).c_str() : "");
      return kExitError;
    }
    if (st.state == "enabled" && !st.motion && st.ripple_um && *st.ripple_um <= within_um) {
      if (raw)
        std::printf("%s\n", line.c_str());
      else
        std::printf("settled after %s s: error ripple %s um over 0.1 s (bound %s um), error %s um\n",
                    fixed(waited, 2).c_str(), fixed(*st.ripple_um, 1).c_str(), fixed(within_um, 1).c_str(),
                    fixed(st.error_um, 1).c_str());
      return kExitOk;
    }
    if (std::chrono::steady_clock::now() >= until) {
      if (raw) std::printf("%s\n", line.c_str());
      std::fprintf(stderr, "pkmctl: settle: not settled within %s s: %s\n", fixed(max_wait_s, 1).c_str(),
                   st.motion      ? "a motion is running"
                   : st.ripple_um ? ("error ripple " + fixed(*st.ripple_um, 1) + " um over 0.1 s, bound " +
                                     fixed(within_um, 1) + " um")
                                        .c_str()
                                  : "no error ripple known yet");
      return kExitError;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

// p made absolute (pkmd reads and writes it itself), and checked to be UTF-8: the protocol
// carries JSON text, so any other bytes would reach pkmd as another name. `option` names it.
std::string absolute_path(const std::string& p, const std::string& option) {
  std::error_code ec;
  const auto a = std::filesystem::absolute(p, ec);
  std::string abs = ec ? p : a.lexically_normal().string();
  if (!tools::is_utf8(abs))
    throw CLI::ValidationError(option, "the path " + abs +
                                           " is not valid UTF-8, and pkmd's protocol carries UTF-8 text only: "
                                           "rename the file (or the directory on its path)");
  return abs;
}

}  // namespace

int ctl(int argc, char** argv) {
  CLI::App app{"pkmctl: control the pkmd hexapod daemon over its Unix socket."};
  tools::add_version_flag(app, "pkmctl");
  tools::set_footer(
      app,
      "--wait (home, move, run) polls status until the motion ends: a progress line on a terminal, a line per\n"
      "10 % otherwise. Ctrl-C stops waiting, not the machine: 'pkmctl stop' does that.\n"
      "Relative paths (run --file, record start) are made absolute here: pkmd reads and writes them itself.\n"
      "A pkmd of another protocol version is named in a warning on stderr; pkmctl goes on.",
      {{kExitOk, "ok"},
       {kExitError, "pkmd refused (its code and message on stderr), or the motion waited for did not complete"},
       {kExitUsage, "usage: an unknown command or option, a bad value"},
       {kExitConnect, "pkmd not reachable: cannot connect, no reply in time, or no usable reply"},
       {kExitInternal, "internal error"},
       {kExitPermission, "permission denied on the socket (not in its group)"},
       {kExitInterrupted, "Ctrl-C while waiting (--wait, settle; the motion goes on)"}});
  app.fallthrough();  // --json, --socket also after the subcommand
  app.require_subcommand(1);

  const char* env = std::getenv("PKMD_SOCKET");
  std::string socket_path = env && *env ? env : kDefaultSocket;
  bool raw = false;
  double timeout_s = 5.0;
  app.add_option("--socket", socket_path, "control socket (default $PKMD_SOCKET or /run/pkmd/pkmd.sock)")
      ->capture_default_str()
      ->check(tools::a_path(kMaxSocketPath));
  app.add_flag("--json", raw, "print the raw JSON replies, one per line");
  app.add_option("--timeout", timeout_s, "seconds to wait for each reply, up to a day")
      ->check(tools::finite_in(1e-3, 86400.0, "s"))
      ->capture_default_str();

  Request req;
  std::string label;
  bool wait = false, histogram = false, mm = false, deg = false;
  std::vector<double> pose;
  double speed_scale = 1.0;
  std::string trajectory, file, mode, record_file;

  auto simple = [&](const char* name, const char* help, Command c) {
    app.add_subcommand(name, help)->callback([&, name, c] {
      req.command = c;
      label = name;
    });
  };
  simple("status", "state, mode, fault, motion, pose (a table)", cmd::Status{});
  simple("enable", "enable the drives (also resets a fault whose cause is gone)", cmd::Enable{});
  simple("disable", "disable the drives", cmd::Disable{});
  simple("stop", "controlled stop: decelerate on the path and hold", cmd::Stop{});
  simple("reload", "re-read the config file; gains change at standstill", cmd::Reload{});
  auto* stats = app.add_subcommand("stats", "RT loop timing statistics");
  stats->add_flag("--histogram", histogram, "show the wake-up latency histogram");
  stats->callback([&] {
    req.command = cmd::Stats{};
    label = "stats";
  });

  auto* drives = app.add_subcommand(
      "drives", "each drive's identity, EDS, CiA 402 and NMT state, heartbeat age, last EMCY (a table)");
  drives->footer(
      "One line per drive, as the RT side last published it (every 10 ms):\n"
      "  drive, node, bus    drive 1..6, its CANopen node id and bus\n"
      "  vendor, product     identity 0x1018:1/2 as read at start-up\n"
      "  startup             start-up phase (waiting for boot-up, commissioning, ready, failed)\n"
      "  state, statusword   CiA 402 state and the last statusword 0x6041\n"
      "  nmt, heartbeat      NMT state of its last heartbeat; not-seen, alive or timed-out\n"
      "  age ms              since its last heartbeat [ms, machine time]\n"
      "  err reg             error register 0x1001 as its last EMCY reported it\n"
      "  last emcy, latched  its last EMCY's code (its meaning below the table); a fault latched until enable\n"
      "  emcy, info          EMCYs received; of them bus conditions ridden through\n"
      "  boot-ups, recomm    resets while running; of them commissioned again\n"
      "  sdo                 SDO exchanges of its start-ups\n"
      "  missed, late        cycles without its position TPDO; TPDOs after their cycle\n"
      "  malformed           frames on its identifiers that did not decode\n"
      "  eds                 its configured EDS file, or the built-in one\n"
      "\n--json prints the reply (daemon/protocol.hpp, \"drives\").");
  drives->callback([&] {
    req.command = cmd::Drives{};
    label = "drives";
  });

  auto* home = app.add_subcommand("home", "move to the home pose");
  home->add_flag("--wait", wait, "wait for the end of the motion, showing progress");
  home->callback([&] {
    req.command = cmd::Home{};
    label = "home";
  });

  auto* move = app.add_subcommand("move", "jerk-limited move to a pose X Y Z A B C (m, rad)");
  auto* pose_opt =
      move->add_option("pose", pose,
                       "absolute TCP pose in the base frame: X Y Z [m] A B C [rad] (R = Rz(C) Ry(B) Rx(A)); "
                       "the default machine's home is 0 0 0.8 0 0 0")
          ->expected(6)
          ->required();
  move->add_option("--speed-scale", speed_scale, "fraction of the configured limits, (0, 1]")
      ->check(tools::finite_in(1e-6, 1.0))
      ->capture_default_str();
  move->add_flag("--mm", mm, "X Y Z are in mm");
  move->add_flag("--deg", deg, "A B C are in degrees");
  move->add_flag("--wait", wait, "wait for the end of the motion, showing progress");
  move->callback([&] {
    cmd::Move m;
    // Checked here, in the units given, before anything is sent: NaN would reach pkmd as a
    // JSON null, and the limits are pkmd's.
    const auto& typed = pose_opt->results();
    for (std::size_t i = 0; i < 6; ++i) {
      const double unit = i < 3 ? (mm ? 1e-3 : 1.0) : (deg ? std::numbers::pi / 180.0 : 1.0);
      const char* unit_name = i < 3 ? (mm ? "mm" : "m") : (deg ? "deg" : "rad");
      const double limit = tools::kPoseLimits[i] / unit;
      const std::string what =
          std::string(tools::kPoseNames[i]) + " = " + (i < typed.size() ? typed[i] : tools::num(pose[i]));
      if (std::string why =
              tools::range_error(what, pose[i], -limit, limit, unit_name, i < typed.size() ? typed[i] : "");
          !why.empty())
        throw CLI::ValidationError("pose", why);
      m.pose[i] = pose[i] * unit;
    }
    m.speed_scale = speed_scale;
    req.command = m;
    label = "move";
  });

  auto* run = app.add_subcommand("run", "run a trajectory: 'run benchmark' or 'run --file F.csv'");
  auto* traj_opt =
      run->add_option("trajectory", trajectory, "built-in trajectory")->check(CLI::IsMember({"benchmark"}));
  auto* file_opt = run->add_option("--file", file,
                                   "trajectory CSV file (made absolute): rows t,x,y,z,a,b,c (time [s] from 0, "
                                   "absolute TCP pose [m, rad]); # comments; an optional header row; it is "
                                   "interpolated C2 and checked before it starts")
                       ->check(tools::a_path());
  traj_opt->excludes(file_opt);
  run->add_flag("--wait", wait, "wait for the end of the motion, showing progress");
  run->callback([&] {
    if (trajectory.empty() == file.empty())
      throw CLI::ValidationError("run", "give 'benchmark' or --file F, one of them");
    cmd::Run r;
    if (!file.empty()) {
      r.source = cmd::Run::Source::file;
      r.file = absolute_path(file, "--file");
      label = "run " + r.file;
    } else {
      label = "run benchmark";
    }
    req.command = r;
  });

  double settle_within_um = 2.0, settle_max_wait_s = 10.0;
  auto* settle = app.add_subcommand("settle",
                                    "wait until the machine is enabled and at rest: every drive's following error "
                                    "moved less than --within um peak to peak over the last 0.1 s");
  settle->add_option("--within", settle_within_um, "bound on the error's peak-to-peak over 0.1 s [um]")
      ->check(tools::finite_in(0.0, 1e6, "um"))
      ->capture_default_str();
  settle->add_option("--max-wait", settle_max_wait_s, "give up after this long [s]")
      ->check(tools::finite_in(0.0, 3600.0, "s"))
      ->capture_default_str();
  settle->callback([&] {
    req.command = cmd::Status{};
    label = "settle";
  });

  auto* mode_cmd = app.add_subcommand("mode", "controller mode (taken at standstill)");
  mode_cmd->add_option("mode", mode, control_mode_list(" | "))->required()->check(CLI::IsMember(control_mode_names()));
  mode_cmd->callback([&] {
    req.command = cmd::Mode{*mode_from_string(mode)};
    label = "mode " + mode;
  });

  auto* record = app.add_subcommand("record", "telemetry to CSV: 'record start FILE' or 'record stop'");
  record->require_subcommand(1);
  auto* rstart = record->add_subcommand("start", "start recording to FILE (made absolute; written by pkmd)");
  rstart->add_option("file", record_file, "CSV file")->required()->check(tools::a_path());
  rstart->callback([&] {
    req.command = cmd::Record{cmd::Record::Action::start, absolute_path(record_file, "file")};
    label = "record start";
  });
  record->add_subcommand("stop", "stop recording")->callback([&] {
    req.command = cmd::Record{cmd::Record::Action::stop, ""};
    label = "record stop";
  });

  WatchOptions watch_opts;
  auto* watch_cmd = app.add_subcommand(
      "watch", "a live view of the telemetry stream: state, fault, motion, pose, per drive error and current, timing");
  watch_cmd
      ->add_option("--rate", watch_opts.rate_hz,
                   "stream rate asked of pkmd [Hz]; it sends every d-th cycle, d = round(cycle rate / rate)")
      ->check(tools::finite_in(1e-3, kMaxStreamRateHz, "Hz"))
      ->capture_default_str();
  watch_cmd
      ->add_option("--count", watch_opts.count,
                   "draw this many frames (with --json: print this many lines), then exit 0")
      ->check(CLI::Range(1LL, 1'000'000'000LL));
  watch_cmd->add_flag("--plain", watch_opts.plain, "one line per frame, also on a terminal (the default without one)");
  watch_cmd->footer(
      "On a terminal the view is redrawn in place about ten times a second (Ctrl-C ends it, exit 0); without one, or\n"
      "with --plain, each frame is one line of key=value. --json prints the stream lines as they come.\n"
      "Lines pkmctl does not understand are skipped and counted (\"skipped\"); \"lost\" counts the samples pkmd\n"
      "dropped because this client read too slowly. Exit codes: 0 after --count or Ctrl-C, 1 when pkmd ends the\n"
      "stream (or refuses it), 2 usage, 69 cannot connect, 77 permission denied on the socket.");
  watch_cmd->callback([&] {
    req.command = cmd::Status{};
    label = "watch";
  });

  if (const auto rc = tools::parse_command_line(app, argc, argv)) return *rc;
  // The default from the environment is not an option value CLI11 checks: the same bound.
  if (app.count("--socket") == 0 && socket_path.size() > kMaxSocketPath) {
    std::fprintf(stderr, "pkmctl: $PKMD_SOCKET: the path has %zu bytes, more than the %zu a socket's address holds\n",
                 socket_path.size(), kMaxSocketPath);
    return kExitUsage;
  }
  // watch --plain draws frames; --json prints the stream lines instead: one was ignored.
  if (watch_cmd->parsed() && watch_opts.plain && raw) {
    std::fprintf(stderr,
                 "pkmctl: watch: --plain does nothing with --json, which prints the stream lines as they come "
                 "(leave out one of them)\n");
    return kExitUsage;
  }

  // Ctrl-C during --wait stops waiting (and says the motion goes on); no SA_RESTART, so a
  // blocking poll returns at once.
  struct sigaction sa {};
  sa.sa_handler = on_sigint;
  sigemptyset(&sa.sa_mask);
  ::sigaction(SIGINT, &sa, nullptr);
  if (watch_cmd->parsed()) {
    // watch ends on SIGTERM as on Ctrl-C (the terminal restored); SIGWINCH redraws.
    ::sigaction(SIGTERM, &sa, nullptr);
    struct sigaction winch {};
    winch.sa_handler = on_sigwinch;
    sigemptyset(&winch.sa_mask);
    ::sigaction(SIGWINCH, &winch, nullptr);
  }

  try {
    Session s{Connection(socket_path), static_cast<int>(std::lround(timeout_s * 1000.0))};
    if (settle->parsed()) return wait_settled(s, settle_within_um, settle_max_wait_s, raw);
    if (watch_cmd->parsed()) {
      watch_opts.raw = raw;
      watch_opts.socket = socket_path;
      return watch(s, watch_opts);
    }
    auto [reply, line] = s.call(to_json(req));
    if (raw) std::printf("%s\n", line.c_str());
    const Reply r = read_reply(reply);
    if (!r.ok) return print_error(label, r);
    if (!raw) {
      if (std::holds_alternative<cmd::Status>(req.command)) {
        if (!print_status(reply)) {
          std::fprintf(stderr, "pkmctl: status: pkmd's reply has no \"state\" (not pkmd?)\n");
          return kExitConnect;
        }
      } else if (std::holds_alternative<cmd::Stats>(req.command)) {
        print_stats(reply, histogram);
      } else if (std::holds_alternative<cmd::Drives>(req.command)) {
        print_drives(reply);
      } else {
        print_ok(label, reply);
      }
    }
    const bool motion = std::holds_alternative<cmd::Move>(req.command) ||
                        std::holds_alternative<cmd::Run>(req.command) || std::holds_alternative<cmd::Home>(req.command);
    if (wait && motion) return wait_for_motion(s, label, reply, raw);
    return kExitOk;
  } catch (const CommError& e) {
    std::fprintf(stderr, "pkmctl: %s\n", escaped(e.message).c_str());
    return g_interrupted ? kExitInterrupted : e.code;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pkmctl: %s\n", e.what());
    return kExitInternal;
  }
}

int main(int argc, char** argv) {
  return pkmd::tools::guarded_main("pkmctl", [&] { return ctl(argc, argv); });
}
