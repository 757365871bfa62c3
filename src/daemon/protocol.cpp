// SPDX-License-Identifier: Apache-2.0
// The control-socket protocol: request parsing and validation, reply building. See
// protocol.hpp for the wire format; this file only enforces it.
#include "pkmd/daemon/protocol.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <initializer_list>
#include <new>
#include <numbers>
#include <set>
#include <vector>

namespace pkmd::daemon {

using nlohmann::json;

namespace {

struct ErrorName {
  ErrorCode code;
  const char* name;
};
constexpr ErrorName kErrorNames[] = {
    {ErrorCode::bad_request, "bad_request"},
    {ErrorCode::unknown_command, "unknown_command"},
    {ErrorCode::line_too_long, "line_too_long"},
    {ErrorCode::not_enabled, "not_enabled"},
    {ErrorCode::faulted, "faulted"},
    {ErrorCode::busy, "busy"},
    {ErrorCode::not_at_standstill, "not_at_standstill"},
    {ErrorCode::refused, "refused"},
    {ErrorCode::config_error, "config_error"},
    {ErrorCode::io_error, "io_error"},
    {ErrorCode::permission_denied, "permission_denied"},
    {ErrorCode::internal, "internal"},
};

// Messages quote parts of the input; bounded so that a 64 KiB key cannot make a 64 KiB reply.
constexpr std::size_t kMaxQuote = 64;
std::string quote(std::string_view s) {
  std::string q = "'";
  if (s.size() > kMaxQuote) {
    q.append(s.substr(0, kMaxQuote));
    q += "...";  // may cut a UTF-8 sequence: serialize_line replaces it
  } else {
    q.append(s);
  }
  q += "'";
  return q;
}

RequestError bad(std::string message, const json& id) {
  return RequestError{ErrorCode::bad_request, std::move(message), id};
}

const char* type_name(const json& j) {
  // nlohmann's type_name() says "number" for all three number kinds, which is what we want.
  return j.type_name();
}

bool is_json_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

// Upper bound of the nesting depth of the text, counting brackets outside strings. For valid
// JSON it is exact; for invalid JSON the parser reports the error anyway. Done before parsing
// so that the DOM never holds a deep structure (its destructor, dump and our own walks stay
// shallow whatever nlohmann's internals do).
int max_depth(std::string_view s) {
  int depth = 0, max = 0;
  bool in_string = false, escaped = false;
  for (char c : s) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      max = std::max(max, ++depth);
      if (max > kMaxDepth) return max;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return max;
}

struct Parsed {
  json value;
  std::string duplicate_key;  // non-empty: the first key seen twice in one object
  std::string syntax_error;   // non-empty: nlohmann's parse error
};

Parsed parse_json(std::string_view line) {
  Parsed p;
  // One key set per open object; the callback sees every key before its value.
  std::vector<std::set<std::string, std::less<>>> open;
  bool duplicate = false;
  auto cb = [&](int /*depth*/, json::parse_event_t ev, json& parsed) -> bool {
    switch (ev) {
      case json::parse_event_t::object_start: open.emplace_back(); break;
      case json::parse_event_t::object_end:
        if (!open.empty()) open.pop_back();
        break;
      case json::parse_event_t::key:
        if (!open.empty() && !duplicate && parsed.is_string()) {
          const auto& k = parsed.get_ref<const std::string&>();
          if (!open.back().insert(k).second) {
            duplicate = true;
            p.duplicate_key = k.empty() ? std::string("\"\"") : k;
          }
        }
        break;
      default: break;
    }
    return true;
  };
  try {
    p.value = json::parse(line.begin(), line.end(), cb, /*allow_exceptions=*/true, /*ignore_comments=*/false);
  } catch (const json::exception& e) {
    // parse_error ("[json.exception.parse_error.101] parse error at line 1, column 5: ...")
    // or out_of_range.406 for a number overflowing a double (1e400). Either quotes the last
    // token read, which may be long or binary: bounded here, replaced at serialisation.
    std::string m = e.what();
    if (m.size() > 240) m = m.substr(0, 240) + "...";
    p.syntax_error = m.empty() ? std::string("malformed JSON") : std::move(m);
  }
  return p;
}

// A number that is finite (nlohmann yields inf for 1e400, and a double for integers beyond
// 64 bits), as a double.
std::optional<double> finite_number(const json& j) {
  if (!j.is_number()) return std::nullopt;
  const double v = j.get<double>();
  if (!std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<std::string> check_path(const json& j, const char* key, std::string& why) {
  if (!j.is_string()) {
    why = std::string("\"") + key + "\" must be a string (an absolute path); got " + type_name(j);
    return std::nullopt;
  }
  const auto& s = j.get_ref<const std::string&>();
  if (s.empty() || s.front() != '/') {
    why = std::string("\"") + key + "\" must be an absolute path (starting with '/'); got " + quote(s);
    return std::nullopt;
  }
  if (s.size() > kMaxPathBytes) {
    why = std::string("\"") + key + "\" is " + std::to_string(s.size()) + " bytes long; at most " +
          std::to_string(kMaxPathBytes);
    return std::nullopt;
  }
  if (s.find('\0') != std::string::npos) {
    why = std::string("\"") + key + "\" contains a NUL byte";
    return std::nullopt;
  }
  return s;
}

struct CommandSpec {
  const char* name;
  std::initializer_list<const char*> args;
};
// The arguments each command takes; "cmd" and "id" are allowed everywhere.
constexpr CommandSpec kCommands[] = {
    {"status", {}},
    {"enable", {}},
    {"disable", {}},
    {"home", {}},
    {"stop", {}},
    {"stats", {}},
    {"reload", {}},
    {"move", {"pose", "speed_scale"}},
    {"run", {"trajectory", "file"}},
    {"mode", {"mode"}},
    {"record", {"action", "file"}},
    {"drives", {}},
    {"subscribe", {"rate_hz"}},
    {"unsubscribe", {}},
    {"geometry", {}},
};

std::string allowed_list(const CommandSpec& spec) {
  if (spec.args.size() == 0) return "none";
  std::string s;
  for (const char* a : spec.args) {
    if (!s.empty()) s += ", ";
    s += a;
  }
  return s;
}

ParseResult parse_move(const json& j, const json& id) {
  cmd::Move m;
  const auto it = j.find("pose");
  if (it == j.end()) return bad("move needs \"pose\": [x, y, z, a, b, c] (m, rad)", id);
  if (!it->is_array()) return bad(std::string("\"pose\" must be an array of 6 numbers; got ") + type_name(*it), id);
  if (it->size() != 6)
    return bad("\"pose\" must have exactly 6 elements [x, y, z, a, b, c]; got " + std::to_string(it->size()), id);
  for (std::size_t i = 0; i < 6; ++i) {
    const auto v = finite_number((*it)[i]);
    if (!v)
      return bad("pose[" + std::to_string(i) + "] must be a finite number; got " +
                     (*it)[i].dump(-1, ' ', false, json::error_handler_t::replace),
                 id);
    const bool angle = i >= 3;
    const double limit = angle ? std::numbers::pi : kMaxPositionM;
    if (std::abs(*v) > limit) {
      return bad("pose[" + std::to_string(i) + "] = " + (*it)[i].dump() +
                     (angle ? " rad is outside [-pi, pi]" : " m is outside [-10, 10] m (units are metres)"),
                 id);
    }
    m.pose[i] = *v;
  }
  if (const auto s = j.find("speed_scale"); s != j.end()) {
    const auto v = finite_number(*s);
    if (!v) return bad(std::string("\"speed_scale\" must be a finite number; got ") + type_name(*s), id);
    if (!(*v > 0.0 && *v <= 1.0)) return bad("\"speed_scale\" must be in (0, 1]; got " + s->dump(), id);
    m.speed_scale = *v;
  }
  return Request{m, id};
}

ParseResult parse_run(const json& j, const json& id) {
  const auto t = j.find("trajectory");
  const auto f = j.find("file");
  if ((t == j.end()) == (f == j.end()))
    return bad("run needs exactly one of \"trajectory\": \"benchmark\" or \"file\": \"/abs/path.csv\"", id);
  cmd::Run r;
  if (t != j.end()) {
    if (!t->is_string()) return bad(std::string("\"trajectory\" must be a string; got ") + type_name(*t), id);
    if (t->get_ref<const std::string&>() != "benchmark")
      return bad("unknown trajectory " + quote(t->get_ref<const std::string&>()) + " (known: benchmark)", id);
    r.source = cmd::Run::Source::benchmark;
  } else {
    std::string why;
    auto p = check_path(*f, "file", why);
    if (!p) return bad(why, id);
    r.source = cmd::Run::Source::file;
    r.file = std::move(*p);
  }
  return Request{r, id};
}

// "\"pid\" | \"feedforward\" | ...": the modes as JSON strings.
std::string quoted_mode_list(std::string_view separator) {
  std::string s;
  for (const ControlModeRow& r : kControlModes) s += (s.empty() ? "" : std::string(separator)) + '"' + r.name + '"';
  return s;
}

ParseResult parse_mode(const json& j, const json& id) {
  const auto m = j.find("mode");
  if (m == j.end()) return bad("mode needs \"mode\": " + quoted_mode_list(" | "), id);
  if (!m->is_string()) return bad(std::string("\"mode\" must be a string; got ") + type_name(*m), id);
  const auto mode = mode_from_string(m->get_ref<const std::string&>());
  if (!mode)
    return bad("unknown mode " + quote(m->get_ref<const std::string&>()) + " (" + control_mode_list() + ")", id);
  return Request{cmd::Mode{*mode}, id};
}

ParseResult parse_record(const json& j, const json& id) {
  const auto a = j.find("action");
  const auto f = j.find("file");
  if (a == j.end()) return bad("record needs \"action\": \"start\" (with \"file\") or \"stop\"", id);
  if (!a->is_string()) return bad(std::string("\"action\" must be a string; got ") + type_name(*a), id);
  const auto& action = a->get_ref<const std::string&>();
  cmd::Record r;
  if (action == "start") {
    if (f == j.end()) return bad("record start needs \"file\": \"/abs/path.csv\"", id);
    std::string why;
    auto p = check_path(*f, "file", why);
    if (!p) return bad(why, id);
    r.action = cmd::Record::Action::start;
    r.file = std::move(*p);
  } else if (action == "stop") {
    if (f != j.end()) return bad("record stop takes no \"file\"", id);
    r.action = cmd::Record::Action::stop;
  } else {
    return bad("unknown record action " + quote(action) + " (start, stop)", id);
  }
  return Request{r, id};
}

ParseResult parse_subscribe(const json& j, const json& id) {
  cmd::Subscribe s;
  if (const auto r = j.find("rate_hz"); r != j.end()) {
    const auto v = finite_number(*r);
    if (!v) return bad(std::string("\"rate_hz\" must be a finite number; got ") + type_name(*r), id);
    // The daemon bounds it by its cycle rate; here only what no machine runs at.
    if (!(*v > 0.0 && *v <= kMaxStreamRateHz))
      return bad(
          "\"rate_hz\" must be in (0, " + std::to_string(static_cast<int>(kMaxStreamRateHz)) + "] Hz; got " + r->dump(),
          id);
    s.rate_hz = *v;
  }
  return Request{s, id};
}

ParseResult parse_impl(std::string_view line) {
  if (line.size() > kMaxLineBytes) {
    return RequestError{
        ErrorCode::line_too_long,
        "request line of " + std::to_string(line.size()) + " bytes; at most " + std::to_string(kMaxLineBytes), nullptr};
  }
  if (std::all_of(line.begin(), line.end(), is_json_space)) return bad("empty request line", nullptr);
  // A raw NUL is never valid JSON (inside a string it must be \u0000), and nlohmann's lexer
  // takes it for the end of the input: '{"cmd":"stop"}\0garbage' would otherwise pass.
  if (line.find('\0') != std::string_view::npos) return bad("NUL byte in the request line", nullptr);
  if (max_depth(line) > kMaxDepth)
    return bad("JSON nested deeper than " + std::to_string(kMaxDepth) + " levels", nullptr);

  Parsed p = parse_json(line);
  if (!p.syntax_error.empty()) return bad("malformed JSON: " + p.syntax_error, nullptr);
  const json& j = p.value;
  if (!j.is_object()) return bad(std::string("a request is a JSON object; got ") + type_name(j), nullptr);

  // The id first, so that every later error can echo it.
  json id = nullptr;
  if (const auto it = j.find("id"); it != j.end()) {
    const bool valid = it->is_null() || it->is_number_integer() ||
                       (it->is_string() && it->get_ref<const std::string&>().size() <= kMaxIdBytes);
    if (!valid) {
      return bad(std::string("\"id\" must be a string of at most ") + std::to_string(kMaxIdBytes) +
                     " bytes, an integer or null; got " + type_name(*it),
                 nullptr);
    }
    id = *it;
  }
  if (!p.duplicate_key.empty()) return bad("duplicate key " + quote(p.duplicate_key), id);

  const auto c = j.find("cmd");
  if (c == j.end()) return bad("missing \"cmd\"", id);
  if (!c->is_string()) return bad(std::string("\"cmd\" must be a string; got ") + type_name(*c), id);
  const auto& name = c->get_ref<const std::string&>();
  const CommandSpec* spec = nullptr;
  for (const auto& s : kCommands) {
    if (name == s.name) spec = &s;
  }
  if (!spec) return RequestError{ErrorCode::unknown_command, "unknown command " + quote(name), id};

  for (const auto& item : j.items()) {
    // Not a structured binding: clang 14 (the fuzz build) cannot capture one in a lambda.
    const std::string& key = item.key();
    if (key == "cmd" || key == "id") continue;
    const bool known = std::any_of(spec->args.begin(), spec->args.end(), [&](const char* a) { return key == a; });
    if (!known) {
      return bad(
          "unknown key " + quote(key) + " for command '" + spec->name + "' (arguments: " + allowed_list(*spec) + ")",
          id);
    }
  }

  const std::string_view n = spec->name;
  if (n == "status") return Request{cmd::Status{}, id};
  if (n == "enable") return Request{cmd::Enable{}, id};
  if (n == "disable") return Request{cmd::Disable{}, id};
  if (n == "home") return Request{cmd::Home{}, id};
  if (n == "stop") return Request{cmd::Stop{}, id};
  if (n == "stats") return Request{cmd::Stats{}, id};
  if (n == "reload") return Request{cmd::Reload{}, id};
  if (n == "drives") return Request{cmd::Drives{}, id};
  if (n == "unsubscribe") return Request{cmd::Unsubscribe{}, id};
  if (n == "geometry") return Request{cmd::Geometry{}, id};
  if (n == "subscribe") return parse_subscribe(j, id);
  if (n == "move") return parse_move(j, id);
  if (n == "run") return parse_run(j, id);
  if (n == "mode") return parse_mode(j, id);
  return parse_record(j, id);
}

// Tolerant readers for replies.
double num_or(const json& j, const char* key, double def) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return def;
  return it->get<double>();
}
std::uint64_t uint_or(const json& j, const char* key, std::uint64_t def) {
  const auto it = j.find(key);
  if (it == j.end()) return def;
  if (it->is_number_unsigned()) return it->get<std::uint64_t>();
  if (it->is_number_integer() && it->get<std::int64_t>() >= 0)
    return static_cast<std::uint64_t>(it->get<std::int64_t>());
  return def;
}
std::string str_or(const json& j, const char* key, std::string def) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_string()) return def;
  return it->get<std::string>();
}
bool bool_or(const json& j, const char* key, bool def) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_boolean()) return def;
  return it->get<bool>();
}
const json* object_at(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_object()) return nullptr;
  return &*it;
}

}  // namespace

const char* to_string(ErrorCode c) noexcept {
  for (const auto& e : kErrorNames) {
    if (e.code == c) return e.name;
  }
  return "internal";
}

std::optional<ErrorCode> error_code_from_string(std::string_view s) noexcept {
  for (const auto& e : kErrorNames) {
    if (s == e.name) return e.code;
  }
  return std::nullopt;
}

const char* mode_name(ControlMode m) noexcept { return to_string(m); }

std::optional<ControlMode> mode_from_string(std::string_view s) noexcept { return parse_control_mode(s); }

const char* command_name(const Command& c) noexcept {
  struct V {
    const char* operator()(const cmd::Status&) const { return "status"; }
    const char* operator()(const cmd::Enable&) const { return "enable"; }
    const char* operator()(const cmd::Disable&) const { return "disable"; }
    const char* operator()(const cmd::Home&) const { return "home"; }
    const char* operator()(const cmd::Stop&) const { return "stop"; }
    const char* operator()(const cmd::Stats&) const { return "stats"; }
    const char* operator()(const cmd::Reload&) const { return "reload"; }
    const char* operator()(const cmd::Move&) const { return "move"; }
    const char* operator()(const cmd::Run&) const { return "run"; }
    const char* operator()(const cmd::Mode&) const { return "mode"; }
    const char* operator()(const cmd::Record&) const { return "record"; }
    const char* operator()(const cmd::Drives&) const { return "drives"; }
    const char* operator()(const cmd::Subscribe&) const { return "subscribe"; }
    const char* operator()(const cmd::Unsubscribe&) const { return "unsubscribe"; }
    const char* operator()(const cmd::Geometry&) const { return "geometry"; }
  };
  return std::visit(V{}, c);
}

ParseResult parse_request(std::string_view line) noexcept {
  // Every message below fits the small-string buffer, so building the error cannot throw again.
  try {
    return parse_impl(line);
  } catch (const std::bad_alloc&) {
    return RequestError{ErrorCode::internal, "out of memory", nullptr};
  } catch (...) {
    return RequestError{ErrorCode::internal, "parser failed", nullptr};
  }
}

json to_json(const Request& r) {
  json j = json::object();
  j["cmd"] = command_name(r.command);
  if (!r.id.is_null()) j["id"] = r.id;
  if (const auto* m = std::get_if<cmd::Move>(&r.command)) {
    j["pose"] = m->pose;
    if (m->speed_scale != 1.0) j["speed_scale"] = m->speed_scale;
  } else if (const auto* run = std::get_if<cmd::Run>(&r.command)) {
    if (run->source == cmd::Run::Source::benchmark) {
      j["trajectory"] = "benchmark";
    } else {
      j["file"] = run->file;
    }
  } else if (const auto* mode = std::get_if<cmd::Mode>(&r.command)) {
    j["mode"] = mode_name(mode->mode);
  } else if (const auto* sub = std::get_if<cmd::Subscribe>(&r.command)) {
    j["rate_hz"] = sub->rate_hz;
  } else if (const auto* rec = std::get_if<cmd::Record>(&r.command)) {
    if (rec->action == cmd::Record::Action::start) {
      j["action"] = "start";
      j["file"] = rec->file;
    } else {
      j["action"] = "stop";
    }
  }
  return j;
}

json ok_reply(json data, json id) {
  json r = json::object();
  if (data.is_object()) {
    r = std::move(data);
  } else if (!data.is_null()) {
    r["data"] = std::move(data);
  }
  r["ok"] = true;
  r["id"] = std::move(id);
  return r;
}

json error_reply(ErrorCode code, std::string_view message, json id) {
  json r = json::object();
  r["ok"] = false;
  r["id"] = std::move(id);
  r["error"] = {{"code", to_string(code)}, {"message", std::string(message)}};
  return r;
}

json error_reply(const RequestError& e) { return error_reply(e.code, e.message, e.id); }

std::string serialize_line(const json& reply) {
  std::string s = reply.dump(-1, ' ', false, json::error_handler_t::replace);
  s += '\n';
  return s;
}

Reply read_reply(const json& j) {
  Reply r;
  r.data = j;
  if (!j.is_object()) {
    r.code_name = "internal";
    r.message = "reply is not a JSON object";
    return r;
  }
  if (const auto it = j.find("id"); it != j.end()) r.id = *it;
  const auto ok = j.find("ok");
  if (ok == j.end() || !ok->is_boolean()) {
    r.code_name = "internal";
    r.message = "reply has no boolean \"ok\"";
    return r;
  }
  r.ok = ok->get<bool>();
  if (r.ok) {
    r.message = str_or(j, "message", "");
    return r;
  }
  const json* e = object_at(j, "error");
  r.code_name = e ? str_or(*e, "code", "internal") : "internal";
  r.code = error_code_from_string(r.code_name).value_or(ErrorCode::internal);
  r.message = e ? str_or(*e, "message", "") : "error reply without \"error\"";
  return r;
}

json to_json(const StatusReport& s) {
  json j = json::object();
  j["state"] = s.state;
  j["mode"] = s.mode ? mode_name(*s.mode) : "unknown";
  j["standstill"] = s.standstill;
  j["fault"] =
      s.fault ? json{{"code", s.fault->code}, {"message", s.fault->message}, {"stop", s.fault->stop}} : json(nullptr);
  if (s.motion) {
    j["motion"] = {{"id", s.motion->id},
                   {"name", s.motion->name},
                   {"t", s.motion->t},
                   {"duration", s.motion->duration},
                   {"progress", s.motion->progress}};
  } else {
    j["motion"] = nullptr;
  }
  if (s.last_motion) {
    j["last_motion"] = {{"id", s.last_motion->id},
                        {"name", s.last_motion->name},
                        {"outcome", s.last_motion->outcome},
                        {"t", s.last_motion->t},
                        {"duration", s.last_motion->duration},
                        {"max_error_um", s.last_motion->max_error_um}};
  } else {
    j["last_motion"] = nullptr;
  }
  if (s.pose)
    j["pose"] = *s.pose;
  else
    j["pose"] = nullptr;
  j["max_error_um"] = s.max_error_um;
  j["error_um"] = s.error_um;
  j["ripple_um"] = s.ripple_um ? json(*s.ripple_um) : json(nullptr);
  j["cycles"] = s.cycles;
  j["version"] = s.version;
  j["protocol"] = s.protocol;
  return j;
}

StatusReport status_from_json(const json& j) {
  StatusReport s;
  if (!j.is_object()) return s;
  s.state = str_or(j, "state", s.state);
  s.mode = mode_from_string(str_or(j, "mode", ""));
  s.standstill = bool_or(j, "standstill", s.standstill);
  if (const json* f = object_at(j, "fault"))
    s.fault = FaultInfo{str_or(*f, "code", ""), str_or(*f, "message", ""), str_or(*f, "stop", "")};
  if (const json* m = object_at(j, "motion")) {
    s.motion = MotionProgress{uint_or(*m, "id", 0), str_or(*m, "name", ""), num_or(*m, "t", 0.0),
                              num_or(*m, "duration", 0.0), num_or(*m, "progress", 0.0)};
  }
  if (const json* m = object_at(j, "last_motion")) {
    s.last_motion = MotionOutcome{uint_or(*m, "id", 0), str_or(*m, "name", ""),      str_or(*m, "outcome", ""),
                                  num_or(*m, "t", 0.0), num_or(*m, "duration", 0.0), num_or(*m, "max_error_um", 0.0)};
  }
  if (const auto p = j.find("pose"); p != j.end() && p->is_array() && p->size() == 6) {
    std::array<double, 6> pose{};
    for (std::size_t i = 0; i < 6; ++i) pose[i] = (*p)[i].is_number() ? (*p)[i].get<double>() : 0.0;
    s.pose = pose;
  }
  s.max_error_um = num_or(j, "max_error_um", 0.0);
  s.error_um = num_or(j, "error_um", 0.0);
  if (const auto r = j.find("ripple_um"); r != j.end() && r->is_number()) s.ripple_um = r->get<double>();
  s.cycles = uint_or(j, "cycles", 0);
  s.version = str_or(j, "version", "");
  s.protocol = protocol_of(j).value_or(0);
  return s;
}

std::optional<std::int64_t> protocol_of(const json& reply) noexcept {
  if (!reply.is_object()) return std::nullopt;
  const auto it = reply.find("protocol");
  if (it == reply.end() || !it->is_number_integer()) return std::nullopt;
  // An unsigned beyond int64 is no version of ours: the largest, so that it differs.
  if (it->is_number_unsigned() && it->get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX)) return INT64_MAX;
  return it->get<std::int64_t>();
}

json to_json(const MotionAccepted& m) {
  return json{{"motion", {{"id", m.id}, {"name", m.name}, {"duration", m.duration}}}};
}

std::optional<MotionAccepted> motion_accepted_from_json(const json& j) {
  if (!j.is_object()) return std::nullopt;
  const json* m = object_at(j, "motion");
  if (!m) return std::nullopt;
  const auto id = m->find("id");
  if (id == m->end() || !(id->is_number_unsigned() || id->is_number_integer())) return std::nullopt;
  return MotionAccepted{uint_or(*m, "id", 0), str_or(*m, "name", ""), num_or(*m, "duration", 0.0)};
}

}  // namespace pkmd::daemon
