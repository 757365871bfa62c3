// SPDX-License-Identifier: Apache-2.0
#pragma once
// pkmctl watch: the view of pkmd's telemetry stream (docs/telemetry.md, "The stream") and its
// rendering as text. apply() folds one stream line into a View; render() draws a View as the
// lines of a terminal frame, render_line() as one line for a log. Pure functions of their
// arguments (no I/O, no clock): pkmctl feeds them and writes the text, the tests call them.
//
// Nothing a stream line holds can break the view: a line that is not JSON, too deeply nested,
// of an unknown kind or with a field of the wrong type is skipped whole and counted
// (View::skipped), never half applied; text from the stream (names, messages) reaches the
// terminal as printable ASCII only, so no byte of it acts on the terminal; every line drawn
// is at most the width asked for (at most kMaxWidth).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <initializer_list>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace pkmd::tools::watch {

inline constexpr int kMaxWidth = 100;              // [columns] of a frame, whatever the terminal's
inline constexpr int kMinWidth = 1;                // [columns] a line never wraps, however narrow the terminal
inline constexpr std::size_t kEventsShown = 5;     // the last events in the frame
inline constexpr std::size_t kMotionNames = 16;    // motion id -> name, the latest kept
inline constexpr std::size_t kMaxTextBytes = 200;  // of a name or message kept from the stream
inline constexpr int kMaxDepth = 8;                // JSON nesting of a stream line (pkmd's deepest, timing: 3)
inline constexpr int kDrives = 6;

struct Drive {
  double error_m = 0;    // following error q_d - q [m]
  double current_A = 0;  // commanded current [A]
  bool fresh = true;     // its position arrived in the sample's cycle
  bool saturated = false;
};

struct Motion {
  std::uint64_t id = 0;
  std::string name;     // empty when not known (started before pkmctl looked, status had none)
  double t = 0;         // [s] into it
  double duration = 0;  // [s]
};

struct Fault {
  std::string code;     // "following_error"
  std::string message;  // from the fault event or status; empty when not seen
  std::string stop;     // "immediate" | "controlled"; empty when not seen
};

struct Timing {
  std::optional<double> p99_us, max_us;  // wake-up latency: 99th percentile bound, maximum [us]
  std::optional<std::uint64_t> overruns, deadline_misses, missed_cycles;
};

struct Event {
  double t = 0;  // machine time [s] (NaN when the line had none)
  std::string text;
};

struct View {
  // From the samples (and, before the first, from status).
  bool have_sample = false;
  std::uint64_t cycle = 0;
  double t = 0;  // machine time of the last sample [s]
  std::string state = "?", mode = "?";
  std::optional<std::array<double, 6>> pose;  // measured [m, rad]
  std::array<Drive, kDrives> drives{};
  std::optional<Motion> motion;
  std::optional<Fault> fault;
  // From the other lines.
  std::optional<Timing> timing;
  std::deque<Event> events;                         // the last kEventsShown, oldest first
  std::uint64_t lost_samples = 0, lost_events = 0;  // the daemon dropped for this client (its buffer was full)
  std::uint64_t samples = 0;                        // sample lines applied
  std::uint64_t skipped = 0;                        // lines not understood (malformed, unknown kind)
  std::map<std::uint64_t, std::string> motion_names;
  // Set by the caller before drawing.
  std::string socket;
  double rate_hz = 0;       // delivered stream rate (subscribe's reply) [Hz]; 0: not known
  double sample_age_s = 0;  // wall-clock time since the last sample arrived [s]
};

// What a line was.
enum class Line { sample, event, timing, lost, reply, skipped };

// ---- helpers -----------------------------------------------------------------------------

// Printable ASCII of `s` (anything else '?'), at most kMaxTextBytes: what the stream says
// reaches the terminal as text, never as a control sequence.
inline std::string printable(std::string_view s) {
  std::string out;
  for (const char c : s.substr(0, kMaxTextBytes)) {
    const auto u = static_cast<unsigned char>(c);
    out += u >= 0x20 && u < 0x7f ? c : '?';
  }
  if (s.size() > kMaxTextBytes) out += "...";
  return out;
}

// Whether `line` nests JSON deeper than `max` (brackets outside strings): refused before it is
// parsed, so that a hostile line costs neither stack nor memory in the parser.
inline bool too_deep(std::string_view line, int max) {
  int depth = 0;
  bool in_string = false, escape = false;
  for (const char c : line) {
    if (in_string) {
      if (escape)
        escape = false;
      else if (c == '\\')
        escape = true;
      else if (c == '"')
        in_string = false;
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > max) return true;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return false;
}

// `v` with `prec` decimals in at most `width` characters: in exponent form when the fixed form
// is longer (1e308 m of error fits its column), "nan" / "inf" as such.
inline std::string cell(double v, int width, int prec, bool sign = false) {
  char b[400];
  if (!std::isfinite(v)) return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
  if (sign)
    std::snprintf(b, sizeof b, "%+.*f", prec, v);
  else
    std::snprintf(b, sizeof b, "%.*f", prec, v);
  // A value that rounds to zero is shown without a minus (-0.000 reads as a sign of something).
  if (b[0] == '-' && std::string_view(b + 1).find_first_not_of("0.") == std::string_view::npos) b[0] = sign ? '+' : ' ';
  const std::string_view f = b[0] == ' ' ? std::string_view(b + 1) : std::string_view(b);
  if (static_cast<int>(f.size()) <= width) return std::string(f);
  std::snprintf(b, sizeof b, "%.1e", v);
  return b;
}

inline std::string pad_left(const std::string& s, std::size_t w) {
  return s.size() >= w ? s : std::string(w - s.size(), ' ') + s;
}

inline std::string pad_right(const std::string& s, std::size_t w) {
  return s.size() >= w ? s : s + std::string(w - s.size(), ' ');
}

// The parts one after the other. (Appended, not "text" + std::string chains: GCC 12 at -O3
// warns falsely, -Wrestrict, on those once inlined.)
inline std::string cat(std::initializer_list<std::string_view> parts) {
  std::string out;
  for (const std::string_view p : parts) out.append(p);
  return out;
}

namespace detail {

using nlohmann::json;

// The value of `key` when it is there and of the type; a key that is there with another type
// makes `bad` true (the line is skipped).
inline const json* field(const json& j, const char* key, bool& bad, bool (json::*is)() const noexcept,
                         bool null_ok = false) {
  const auto it = j.find(key);
  if (it == j.end()) return nullptr;
  if (null_ok && it->is_null()) return nullptr;
  if (!((*it).*is)()) {
    bad = true;
    return nullptr;
  }
  return &*it;
}

inline std::optional<std::array<double, 6>> six(const json* a, bool& bad) {
  if (a == nullptr) return std::nullopt;
  if (a->size() != 6) {
    bad = true;
    return std::nullopt;
  }
  std::array<double, 6> v{};
  for (std::size_t i = 0; i < 6; ++i) {
    // null: a value that was not finite (the daemon writes NaN and inf so); shown as nan.
    if ((*a)[i].is_null()) {
      v[i] = std::nan("");
      continue;
    }
    if (!(*a)[i].is_number()) {
      bad = true;
      return std::nullopt;
    }
    v[i] = (*a)[i].get<double>();
  }
  return v;
}

inline std::uint64_t uint_of(const json& j) {
  return j.is_number_unsigned() ? j.get<std::uint64_t>()
                                : static_cast<std::uint64_t>(std::max<std::int64_t>(0, j.get<std::int64_t>()));
}

inline std::string text(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || it->is_null()) return {};
  if (it->is_string()) return printable(it->get<std::string>());
  if (it->is_number_integer()) return it->dump();
  if (it->is_number()) return cell(it->get<double>(), 12, 2);
  return printable(it->dump(-1, ' ', false, json::error_handler_t::replace));
}

inline Line apply_sample(View& v, const json& j) {
  bool bad = false;
  const json* t = field(j, "t", bad, &json::is_number);
  const json* cycle = field(j, "cycle", bad, &json::is_number_integer);
  const json* state = field(j, "state", bad, &json::is_string);
  const json* mode = field(j, "mode", bad, &json::is_string);
  const auto error = six(field(j, "error", bad, &json::is_array), bad);
  const auto current = six(field(j, "current", bad, &json::is_array), bad);
  const auto pose = six(field(j, "pose", bad, &json::is_array, true), bad);
  const json* fresh = field(j, "fresh", bad, &json::is_number_integer);
  const json* saturated = field(j, "saturated", bad, &json::is_number_integer);
  const json* motion = field(j, "motion", bad, &json::is_object, true);
  const json* fault = field(j, "fault", bad, &json::is_string, true);
  std::optional<Motion> m;
  if (motion != nullptr) {
    const json* id = field(*motion, "id", bad, &json::is_number_integer);
    const json* mt = field(*motion, "t", bad, &json::is_number);
    const json* md = field(*motion, "duration", bad, &json::is_number);
    if (!bad) {
      m = Motion{};
      if (id) m->id = uint_of(*id);
      if (mt) m->t = mt->get<double>();
      if (md) m->duration = md->get<double>();
      const auto name = v.motion_names.find(m->id);
      if (name != v.motion_names.end()) m->name = name->second;
    }
  }
  // What makes a sample: its time, state and the drives' error and current.
  if (bad || t == nullptr || state == nullptr || !error || !current) {
    ++v.skipped;
    return Line::skipped;
  }
  v.have_sample = true;
  ++v.samples;
  v.t = t->get<double>();
  if (cycle) v.cycle = uint_of(*cycle);
  v.state = printable(state->get<std::string>());
  if (mode) v.mode = printable(mode->get<std::string>());
  if (j.contains("pose")) v.pose = pose;  // null before the first enable
  const std::uint64_t fresh_bits = fresh ? uint_of(*fresh) : 0x3f, sat_bits = saturated ? uint_of(*saturated) : 0;
  for (std::size_t d = 0; d < kDrives; ++d) {
    v.drives[d].error_m = (*error)[d];
    v.drives[d].current_A = (*current)[d];
    v.drives[d].fresh = (fresh_bits >> d) & 1U;
    v.drives[d].saturated = (sat_bits >> d) & 1U;
  }
  if (j.contains("motion")) v.motion = m;
  if (j.contains("fault")) {
    if (fault == nullptr) {
      v.fault.reset();
    } else {
      const std::string code = printable(fault->get<std::string>());
      if (!v.fault || v.fault->code != code) v.fault = Fault{code, "", ""};
    }
  }
  return Line::sample;
}

inline Line apply_event(View& v, const json& j) {
  bool bad = false;
  const json* kind = field(j, "event", bad, &json::is_string);
  const json* t = field(j, "t", bad, &json::is_number);
  if (bad || kind == nullptr) {
    ++v.skipped;
    return Line::skipped;
  }
  const std::string k = kind->get<std::string>();
  Event e{t ? t->get<double>() : std::nan(""), {}};
  if (k == "state") {
    e.text = cat({"state ", text(j, "state")});
    if (j.contains("state") && j["state"].is_string()) v.state = text(j, "state");
  } else if (k == "fault") {
    Fault f{text(j, "code"), text(j, "message"), text(j, "stop")};
    e.text = cat({"FAULT ", f.code, f.message.empty() ? "" : ": ", f.message, f.stop.empty() ? "" : " (stop: ", f.stop,
                  f.stop.empty() ? "" : ")"});
    if (!f.code.empty()) v.fault = f;
  } else if (k == "motion_started") {
    const std::string name = text(j, "name");
    e.text = cat({"motion ", text(j, "id"), " '", name, "' started (", text(j, "duration"), " s)"});
    if (j.contains("id") && j["id"].is_number_integer()) {
      v.motion_names[uint_of(j["id"])] = name;
      while (v.motion_names.size() > kMotionNames) v.motion_names.erase(v.motion_names.begin());
      if (v.motion && v.motion->id == uint_of(j["id"])) v.motion->name = name;
    }
  } else if (k == "motion_ended") {
    // The motion's own time reached is "motion_t" ("t" of an event is its machine time).
    const std::string reached = j.contains("motion_t") ? cat({" at ", text(j, "motion_t"), " s"}) : std::string();
    e.text = cat({"motion ", text(j, "id"), " '", text(j, "name"), "' ", text(j, "outcome"), reached, ", e_max ",
                  text(j, "max_error_um"), " um"});
  } else if (k == "mode") {
    e.text = cat({"mode ", text(j, "mode")});
    if (j.contains("mode") && j["mode"].is_string()) v.mode = text(j, "mode");
  } else if (k == "gains" || k == "reload") {
    e.text = cat({k, ": ", text(j, "message")});
  } else if (k == "bus") {
    e.text = cat({"bus ", text(j, "bus"), ": ", text(j, "link")});
  } else if (k == "flight_record") {
    e.text = j.contains("error") ? cat({"flight record not written: ", text(j, "error")})
                                 : cat({"flight record ", text(j, "file")});
  } else {
    e.text = printable(k);  // a newer daemon's kind: shown by its name
  }
  v.events.push_back(std::move(e));
  while (v.events.size() > kEventsShown) v.events.pop_front();
  return Line::event;
}

inline Line apply_timing(View& v, const json& j) {
  bool bad = false;
  Timing t;
  if (const json* p = field(j, "latency_p99_us", bad, &json::is_number)) t.p99_us = p->get<double>();
  if (const json* w = field(j, "wake_latency", bad, &json::is_object))
    if (const json* m = field(*w, "max_us", bad, &json::is_number)) t.max_us = m->get<double>();
  if (const json* o = field(j, "overruns", bad, &json::is_number_integer)) t.overruns = uint_of(*o);
  if (const json* d = field(j, "receive_deadline_misses", bad, &json::is_number_integer))
    t.deadline_misses = uint_of(*d);
  if (const json* c = field(j, "missed_cycles", bad, &json::is_number_integer)) t.missed_cycles = uint_of(*c);
  if (bad || (!t.p99_us && !t.max_us && !t.overruns)) {
    ++v.skipped;
    return Line::skipped;
  }
  v.timing = t;
  return Line::timing;
}

inline Line apply_lost(View& v, const json& j) {
  bool bad = false;
  const json* s = field(j, "samples", bad, &json::is_number_integer);
  const json* e = field(j, "events", bad, &json::is_number_integer);
  const json* ts = field(j, "total_samples", bad, &json::is_number_integer);
  const json* te = field(j, "total_events", bad, &json::is_number_integer);
  if (bad || (!s && !e && !ts && !te)) {
    ++v.skipped;
    return Line::skipped;
  }
  // The totals when the daemon says them (they survive a lost "lost" line), else the sum.
  v.lost_samples = ts ? uint_of(*ts) : v.lost_samples + (s ? uint_of(*s) : 0);
  v.lost_events = te ? uint_of(*te) : v.lost_events + (e ? uint_of(*e) : 0);
  return Line::lost;
}

}  // namespace detail

// Folds one line of the connection into `v`: a stream line updates it, a reply ("ok", no
// "stream") is left to the caller, anything else is skipped and counted.
inline Line apply(View& v, std::string_view line) {
  using nlohmann::json;
  if (too_deep(line, kMaxDepth)) {
    ++v.skipped;
    return Line::skipped;
  }
  const json j = json::parse(line, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    ++v.skipped;
    return Line::skipped;
  }
  const auto kind = j.find("stream");
  if (kind == j.end()) {
    if (j.contains("ok")) return Line::reply;
    ++v.skipped;
    return Line::skipped;
  }
  if (!kind->is_string()) {
    ++v.skipped;
    return Line::skipped;
  }
  const std::string k = kind->get<std::string>();
  if (k == "sample") return detail::apply_sample(v, j);
  if (k == "event") return detail::apply_event(v, j);
  if (k == "timing") return detail::apply_timing(v, j);
  if (k == "lost") return detail::apply_lost(v, j);
  ++v.skipped;
  return Line::skipped;
}

// The view from a `status` reply (before the first sample): state, mode, fault, motion, pose.
inline void apply_status(View& v, const nlohmann::json& s) {
  if (!s.is_object()) return;
  if (s.contains("state") && s["state"].is_string()) v.state = printable(s["state"].get<std::string>());
  if (s.contains("mode") && s["mode"].is_string()) v.mode = printable(s["mode"].get<std::string>());
  if (s.contains("fault") && s["fault"].is_object())
    v.fault =
        Fault{detail::text(s["fault"], "code"), detail::text(s["fault"], "message"), detail::text(s["fault"], "stop")};
  if (s.contains("motion") && s["motion"].is_object()) {
    const auto& m = s["motion"];
    Motion mo;
    if (m.contains("id") && m["id"].is_number_integer()) mo.id = detail::uint_of(m["id"]);
    mo.name = detail::text(m, "name");
    if (m.contains("t") && m["t"].is_number()) mo.t = m["t"].get<double>();
    if (m.contains("duration") && m["duration"].is_number()) mo.duration = m["duration"].get<double>();
    v.motion_names[mo.id] = mo.name;
    v.motion = mo;
  }
  if (s.contains("pose")) {
    bool bad = false;
    const auto p = detail::six(s["pose"].is_array() ? &s["pose"] : nullptr, bad);
    if (!bad) v.pose = p;
  }
}

// ---- rendering -----------------------------------------------------------------------------

namespace detail {

inline std::string motion_text(const Motion& m) {
  const double progress = m.duration > 0 ? std::clamp(m.t / m.duration, 0.0, 1.0) : 0.0;
  const auto filled = static_cast<std::size_t>(std::isfinite(progress) ? std::lround(progress * 20) : 0);
  return cat({"motion ", std::to_string(m.id), m.name.empty() ? "" : " ", m.name, "  ", cell(100.0 * progress, 4, 0),
              " %  ", cell(m.t, 9, 2), " / ", cell(m.duration, 9, 2), " s  [", std::string(filled, '#'),
              std::string(20 - filled, '.'), "]"});
}

inline std::string pose_text(const std::array<double, 6>& p) {
  const double deg = 180.0 / std::numbers::pi;
  return cat({"pose   x ", cell(p[0] * 1e3, 9, 3, true), "  y ", cell(p[1] * 1e3, 9, 3, true), "  z ",
              cell(p[2] * 1e3, 9, 3, true), " mm    a ", cell(p[3] * deg, 8, 3, true), "  b ",
              cell(p[4] * deg, 8, 3, true), "  c ", cell(p[5] * deg, 8, 3, true), " deg"});
}

inline std::string timing_text(const Timing& t) {
  std::string s = "loop   wake-up latency";
  s += t.p99_us ? cat({" p99 <= ", cell(*t.p99_us, 9, 1), " us"}) : std::string(" p99 -");
  s += t.max_us ? cat({", max ", cell(*t.max_us, 9, 1), " us"}) : std::string(", max -");
  s += "; overruns ";
  s += t.overruns ? std::to_string(*t.overruns) : std::string("-");
  if (t.deadline_misses) s += cat({"; receive deadline missed ", std::to_string(*t.deadline_misses)});
  return s;
}

}  // namespace detail

// The frame: at most kMaxWidth (and at most `width`) columns a line, printable ASCII only.
inline std::vector<std::string> render(const View& v, int width) {
  const auto w = static_cast<std::size_t>(std::clamp(width, kMinWidth, kMaxWidth));
  std::vector<std::string> out;
  std::string head = "pkmctl watch";
  if (!v.socket.empty()) head += cat({"  ", printable(v.socket)});
  if (v.rate_hz > 0) head += cat({"  ", cell(v.rate_hz, 8, 1), " Hz"});
  if (v.have_sample) head += cat({"  cycle ", std::to_string(v.cycle), "  t ", cell(v.t, 12, 3), " s"});
  out.push_back(head);
  std::string st = cat({"state  ", v.state, "   mode ", v.mode});
  if (!v.have_sample)
    st += "   (waiting for the first sample)";
  else if (v.sample_age_s > 1.0)
    st += cat({"   (no sample for ", cell(v.sample_age_s, 7, 1), " s)"});
  out.push_back(st);
  if (v.fault) {
    const Fault& f = *v.fault;
    out.push_back(cat({"*** FAULT ", f.code, f.message.empty() ? "" : ": ", f.message,
                       f.stop.empty() ? "" : " (stop: ", f.stop, f.stop.empty() ? "" : ")", " ***"}));
  } else {
    out.push_back("fault  none");
  }
  out.push_back(v.motion ? detail::motion_text(*v.motion) : "motion none");
  out.push_back(v.pose ? detail::pose_text(*v.pose) : "pose   not measured yet");
  constexpr std::size_t kLabel = 12, kColumn = 11;
  std::string h = pad_right("drive", kLabel), e = pad_right("error um", kLabel), c = pad_right("current A", kLabel),
              marks = pad_right("", kLabel);
  bool any_mark = false;
  for (std::size_t d = 0; d < kDrives; ++d) {
    const Drive& dr = v.drives[d];
    h += pad_left(std::to_string(d + 1), kColumn);
    e += pad_left(v.have_sample ? cell(dr.error_m * 1e6, 10, 1) : "-", kColumn);
    c += pad_left(v.have_sample ? cell(dr.current_A, 10, 3) : "-", kColumn);
    const std::string m = !v.have_sample              ? ""
                          : !dr.fresh && dr.saturated ? "STALE,SAT"
                          : !dr.fresh                 ? "STALE"
                          : dr.saturated              ? "SAT"
                                                      : "";
    any_mark = any_mark || !m.empty();
    marks += pad_left(m, kColumn);
  }
  out.push_back(h);
  out.push_back(e);
  out.push_back(c);
  out.push_back(any_mark ? marks : cat({pad_right("", kLabel), "(every position fresh, no current saturated)"}));
  out.push_back(v.timing ? detail::timing_text(*v.timing) : "loop   (timing once a second)");
  out.push_back(
      cat({"stream ", std::to_string(v.samples), " samples; lost ", std::to_string(v.lost_samples), " samples, ",
           std::to_string(v.lost_events), " events; skipped ", std::to_string(v.skipped), " lines"}));
  out.push_back("events");
  if (v.events.empty()) out.push_back("  none yet");
  for (const Event& ev : v.events)
    out.push_back(cat({"  ", pad_left(std::isnan(ev.t) ? "-" : cell(ev.t, 12, 3), 12), " s  ", ev.text}));
  for (std::string& line : out) {
    if (line.size() > w) line.resize(w);
    while (!line.empty() && line.back() == ' ') line.pop_back();
  }
  return out;
}

// One line of a frame for a log (no terminal): the same facts, key=value, no width bound.
inline std::string render_line(const View& v) {
  std::string s = cat({"t=", v.have_sample ? cell(v.t, 14, 4) : std::string("-"), " cycle=", std::to_string(v.cycle),
                       " state=", v.state, " mode=", v.mode, " fault=", v.fault ? v.fault->code : std::string("-")});
  if (v.motion)
    s += cat({" motion=", std::to_string(v.motion->id), v.motion->name.empty() ? "" : ":", v.motion->name, "@",
              cell(v.motion->t, 10, 2), "/", cell(v.motion->duration, 10, 2), "s"});
  else
    s += " motion=-";
  if (v.pose) {
    s += " pose_mm_deg=";
    for (std::size_t i = 0; i < 6; ++i) {
      if (i) s += ',';
      s += cell((*v.pose)[i] * (i < 3 ? 1e3 : 180.0 / std::numbers::pi), 12, 3);
    }
  }
  std::string e, c, stale, sat;
  for (std::size_t d = 0; d < kDrives; ++d) {
    if (d) {
      e += ',';
      c += ',';
    }
    e += cell(v.drives[d].error_m * 1e6, 10, 1);
    c += cell(v.drives[d].current_A, 10, 3);
    if (!v.drives[d].fresh) stale += cat({stale.empty() ? "" : ",", std::to_string(d + 1)});
    if (v.drives[d].saturated) sat += cat({sat.empty() ? "" : ",", std::to_string(d + 1)});
  }
  if (v.have_sample)
    s += cat({" e_um=", e, " i_A=", c, " stale=", stale.empty() ? "-" : stale, " sat=", sat.empty() ? "-" : sat});
  if (v.timing) {
    if (v.timing->p99_us) s += cat({" p99_us=", cell(*v.timing->p99_us, 10, 1)});
    if (v.timing->max_us) s += cat({" max_us=", cell(*v.timing->max_us, 10, 1)});
    if (v.timing->overruns) s += cat({" overruns=", std::to_string(*v.timing->overruns)});
  }
  s += cat({" lost=", std::to_string(v.lost_samples), " skipped=", std::to_string(v.skipped)});
  if (!v.events.empty()) s += cat({" last_event=\"", v.events.back().text, "\""});
  return s;
}

}  // namespace pkmd::tools::watch
