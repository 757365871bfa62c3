// SPDX-License-Identifier: Apache-2.0
#include "pkmd/identification/recording.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "pkmd/common/escaped.hpp"
#include "pkmd/control/recording_format.hpp"
#include "pkmd/model/regular_file.hpp"

namespace pkmd::ident {

namespace {

constexpr std::size_t kMaxNames = 32;

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

// A field for a message: escaped (it is the file's bytes), cut at 40 characters.
std::string shown(std::string_view f) {
  // append() rather than operator+ chains: GCC 12 -O2 warns falsely (-Wrestrict) on those.
  std::string s = "'";
  s.append(escaped(f.substr(0, 40), true));
  s.append(f.size() > 40 ? "...'" : "'");
  return s;
}

using ColumnNames = std::array<std::string, recording::kColumns>;

ColumnNames split_header(const std::string& h) {
  ColumnNames n;
  std::size_t k = 0, start = 0;
  for (std::size_t i = 0; i <= h.size(); ++i)
    if (i == h.size() || h[i] == ',') {
      n[k++] = h.substr(start, i - start);
      start = i + 1;
    }
  return n;
}

// The column names of the header a file has: today's (units in the names) or the legacy one
// (recordings of earlier versions; the same columns, order and units). Messages name a column
// as the file does.
const ColumnNames& column_names(bool legacy) {
  static const ColumnNames current = split_header(recording::header());
  static const ColumnNames old = split_header(recording::legacy_header());
  return legacy ? old : current;
}

class RowParser {
 public:
  RowParser(const std::string& name, int line, const ColumnNames& columns)
      : name_(name), line_(line), columns_(columns) {}

  [[noreturn]] void refuse(const std::string& why) const {
    throw Refusal(name_ + ":" + std::to_string(line_) + ": " + why);
  }
  double number(std::string_view f, int column) const {
    double v = 0;
    const auto r = std::from_chars(f.data(), f.data() + f.size(), v);
    if (f.empty() || r.ec != std::errc() || r.ptr != f.data() + f.size())
      refuse("column " + columns_[static_cast<std::size_t>(column)] + ": " + shown(f) + " is not a number");
    if (!std::isfinite(v))
      refuse("column " + columns_[static_cast<std::size_t>(column)] + ": " + shown(f) + " is not finite");
    return v;
  }
  std::uint64_t integer(std::string_view f, int column, std::uint64_t max) const {
    std::uint64_t v = 0;
    const auto r = std::from_chars(f.data(), f.data() + f.size(), v);
    if (f.empty() || r.ec != std::errc() || r.ptr != f.data() + f.size() || v > max)
      refuse("column " + columns_[static_cast<std::size_t>(column)] + ": " + shown(f) + " is not an integer in [0, " +
             std::to_string(max) + "]");
    return v;
  }

 private:
  const std::string& name_;
  int line_;
  const ColumnNames& columns_;
};

std::uint8_t name_index(std::vector<std::string>& names, std::string_view f, const RowParser& p, const char* what) {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == f) return static_cast<std::uint8_t>(i);
  if (f.empty()) p.refuse(std::string("column ") + what + " is empty");
  for (const char c : f)
    if (!((c >= 'a' && c <= 'z') || c == '_' || (c >= '0' && c <= '9')))
      p.refuse(std::string("column ") + what + ": " + shown(f) + " is not a name");
  if (names.size() >= kMaxNames)
    p.refuse(std::string("more than ") + std::to_string(kMaxNames) + " distinct " + what + " names");
  names.emplace_back(f);
  return static_cast<std::uint8_t>(names.size() - 1);
}

}  // namespace

bool Recording::usable(std::size_t row) const {
  const std::string& s = state_names[state[row]];
  return s == "holding" || s == "moving";
}

std::string Recording::where(std::size_t row) const { return source + ":" + std::to_string(line(row)); }

Recording parse_recording(std::string_view text, const std::string& name, const RecordingOptions& options) {
  if (!(options.period > 0) || !std::isfinite(options.period))
    throw Refusal(name + ": the control period " + num(options.period) + " s is not positive");
  Recording rec;
  rec.source = name;
  rec.period = options.period;
  const std::size_t rows_max = text.size() / 64 + 1;  // a row is longer than 64 bytes
  rec.t.reserve(rows_max);
  rec.q.reserve(rows_max);
  rec.q_d.reserve(rows_max);
  rec.current.reserve(rows_max);

  std::size_t pos = 0;
  int line = 0;
  std::array<std::string_view, recording::kColumns> f;
  bool legacy = false;
  while (pos < text.size()) {
    ++line;
    const std::size_t nl = text.find('\n', pos);
    const RowParser p(name, line, column_names(legacy));
    if (nl == std::string_view::npos) p.refuse("truncated: the last line has no newline (the recording was cut short)");
    std::string_view l = text.substr(pos, nl - pos);
    pos = nl + 1;
    if (l.size() > options.max_line)
      p.refuse("line of " + std::to_string(l.size()) + " bytes, longer than " + std::to_string(options.max_line));
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    if (line == 1) {
      legacy = l == recording::legacy_header();
      if (l != recording::header() && !legacy)
        p.refuse("not a pkmd recording: the header is " + shown(l) + ", expected '" + recording::header() +
                 "' (or the layout of earlier versions, without the units)");
      continue;
    }
    std::size_t n = 0, start = 0;
    for (std::size_t i = 0; i <= l.size(); ++i)
      if (i == l.size() || l[i] == ',') {
        if (n < f.size()) f[n] = l.substr(start, i - start);
        ++n;
        start = i + 1;
      }
    if (n != f.size())
      p.refuse(std::to_string(n) + " fields, expected " + std::to_string(f.size()) +
               (l.empty() ? " (empty line)" : ""));
    const double t = p.number(f[0], 0);
    const std::uint8_t st = name_index(rec.state_names, f[1], p, "state");
    const std::uint8_t md = name_index(rec.mode_names, f[2], p, "mode");
    StrutVec qd, q, i;
    for (int j = 0; j < kNumStruts; ++j) {
      qd(j) = p.number(f[3 + j], 3 + j);
      q(j) = p.number(f[9 + j], 9 + j);
      (void)p.number(f[15 + j], 15 + j);  // e = qd - q: checked, not kept (q_d and q are)
      i(j) = p.number(f[21 + j], 21 + j);
    }
    const auto fresh = static_cast<std::uint8_t>(p.integer(f[27], 27, 63));
    const std::uint64_t cycle = p.integer(f[28], 28, UINT64_MAX);
    if (!rec.t.empty()) {
      const double dt = t - rec.t.back();
      if (!(dt > 0)) p.refuse("t = " + num(t) + " s does not increase (previous row " + num(rec.t.back()) + " s)");
      if (cycle != rec.cycle.back() + 1)
        p.refuse("gap: cycle " + std::to_string(cycle) + " follows cycle " + std::to_string(rec.cycle.back()) +
                 " (samples missing or out of order)");
      if (dt > 1.5 * options.period)
        p.refuse("gap: t steps by " + num(dt * 1e3) + " ms, more than 1.5 periods (" + num(options.period * 1e3) +
                 " ms)");
      if (dt < 0.5 * options.period)
        p.refuse("t steps by " + num(dt * 1e3) + " ms, less than half the config's period (" +
                 num(options.period * 1e3) + " ms): recorded at another rate?");
    }
    rec.t.push_back(t);
    rec.state.push_back(st);
    rec.mode.push_back(md);
    rec.q_d.push_back(qd);
    rec.q.push_back(q);
    rec.current.push_back(i);
    rec.fresh.push_back(fresh);
    rec.cycle.push_back(cycle);
  }
  if (line == 0) throw Refusal(name + ":1: empty file (no header)");
  if (rec.t.empty()) throw Refusal(name + ":" + std::to_string(line + 1) + ": no rows after the header");
  return rec;
}

Recording read_recording(const std::string& path, const RecordingOptions& options) {
  const RegularFileRead r = read_regular_file(path, options.max_bytes);
  const std::string name = escaped(path);
  switch (r.status) {
    case RegularFileRead::Status::ok: break;
    case RegularFileRead::Status::cannot_open: throw Refusal(name + ": cannot open: " + std::strerror(r.err));
    case RegularFileRead::Status::not_regular:
      throw Refusal(name + ": not a regular file but " + file_kind(r.mode) + " (a recording is a file)");
    case RegularFileRead::Status::too_big:
    case RegularFileRead::Status::grew:
      throw Refusal(name + ": " + describe_size(r.size) + ", more than the " + describe_size(options.max_bytes) +
                    " a recording may have");
    case RegularFileRead::Status::read_error: throw Refusal(name + ": read error: " + std::strerror(r.err));
  }
  return parse_recording(r.text, name, options);
}

RowRange usable_rows(const Recording& rec) {
  RowRange best;
  std::size_t start = 0;
  for (std::size_t k = 0; k <= rec.size(); ++k) {
    if (k < rec.size() && rec.usable(k)) continue;
    if (k - start > best.end - best.begin) {
      best.begin = start;
      best.end = k;
    }
    start = k + 1;
  }
  best.dropped = rec.size() - (best.end - best.begin);
  return best;
}

std::string recording_csv(const Recording& rec) {
  std::string out = recording::header() + "\n";
  out.reserve(rec.size() * 420 + out.size());
  for (std::size_t k = 0; k < rec.size(); ++k) {
    recording::Six qd, q, e, i;
    for (int j = 0; j < kNumStruts; ++j) {
      const auto u = static_cast<std::size_t>(j);
      qd[u] = rec.q_d[k](j);
      q[u] = rec.q[k](j);
      e[u] = qd[u] - q[u];
      i[u] = rec.current[k](j);
    }
    recording::append_row(out, rec.t[k], rec.state_names[rec.state[k]], rec.mode_names[rec.mode[k]], qd, q, e, i,
                          rec.fresh[k], rec.cycle[k]);
    out += '\n';
  }
  return out;
}

void append_row(Recording& rec, double t, const std::string& state, const std::string& mode, const StrutVec& q_d,
                const StrutVec& q, const StrutVec& current, std::uint8_t fresh, std::uint64_t cycle) {
  auto index = [](std::vector<std::string>& names, const std::string& n) {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == n) return static_cast<std::uint8_t>(i);
    names.push_back(n);
    return static_cast<std::uint8_t>(names.size() - 1);
  };
  rec.t.push_back(t);
  rec.state.push_back(index(rec.state_names, state));
  rec.mode.push_back(index(rec.mode_names, mode));
  rec.q_d.push_back(q_d);
  rec.q.push_back(q);
  rec.current.push_back(current);
  rec.fresh.push_back(fresh);
  rec.cycle.push_back(cycle);
}

}  // namespace pkmd::ident
