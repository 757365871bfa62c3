// SPDX-License-Identifier: Apache-2.0
// pkm-report: the comparison table (RMS and maximum tracking error per drive) and figures from
// telemetry recordings of pkmd (`pkmctl record start FILE` around each run), and the figure of
// a fault's flight record (fault-<UTC time>-<cause>.csv: the seconds around the fault).
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "plot.hpp"
#include "tool_support.hpp"

#include "pkmd/common/escaped.hpp"
#include "pkmd/control/control_mode.hpp"
#include "pkmd/control/recording_format.hpp"
#include "pkmd/model/regular_file.hpp"

namespace {

namespace rec = pkmd::recording;
using Six = std::array<double, 6>;

struct Run {
  std::string file, mode;
  Six sum_sq{}, max{};
  std::size_t n = 0;
  std::vector<std::array<double, 7>> trace;  // t, e1..e6 [s, um] while moving
};

// A flight record: every row, for the figure around the fault.
struct Flight {
  std::string file, stem;  // as given; the base name without ".csv" (names the figure)
  std::string cause, utc;  // from the name fault-<UTC time>-<cause>.csv; empty when it is not so named
  std::vector<double> t;   // [s] machine time, strictly increasing
  std::vector<std::uint8_t> state;
  std::vector<std::string> state_names;
  std::vector<Six> e_um, i_A;  // following error [um], commanded current [A]
  std::string mode;            // of the last row
  // The rows marked: the first in state faulted; the start of the stopping run right before it
  // (a controlled stop: the fault latched there, braked on the path, then disabled).
  std::optional<std::size_t> faulted, stopping;
  std::size_t reference = 0;  // t = 0 of the figure: faulted, else stopping, else the last row
};

// The bounds of any recording pkm-report reads (its --help states them): a line of at most
// 16 KiB (a row of pkmd's recorder has about 450 bytes; columns it may add fit many times over)
// and a file of at most 4 GiB (2.6 h at 2 kHz). A longer line or a NUL byte is no recording
// (a sparse or binary file would otherwise be read until memory runs out).
constexpr std::size_t kMaxLineBytes = 16 * 1024;
constexpr std::uint64_t kMaxRecordingBytes = std::uint64_t{4} << 30;
constexpr std::string_view kUtf8Bom = "\xEF\xBB\xBF";

// A recording's lines, read through a fixed buffer with the bounds above: never a line longer
// than kMaxLineBytes in memory, never more than kMaxRecordingBytes read.
class LineReader {
 public:
  LineReader() = default;
  ~LineReader() {
    if (fd_ >= 0) ::close(fd_);
  }
  LineReader(const LineReader&) = delete;
  LineReader& operator=(const LineReader&) = delete;

  // Opens `path` (O_NONBLOCK: a FIFO must not block; judged on the descriptor): "" or why not.
  std::string open(const std::string& path) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
    if (fd_ < 0) return "cannot read: " + std::generic_category().message(errno);
    struct stat st {};
    if (::fstat(fd_, &st) != 0) return "cannot read: " + std::generic_category().message(errno);
    // A FIFO or /dev/zero would never end; a directory is no recording.
    if (!S_ISREG(st.st_mode)) return "not a regular file";
    if (static_cast<std::uint64_t>(st.st_size) > kMaxRecordingBytes)
      return pkmd::describe_size(static_cast<std::uintmax_t>(st.st_size)) + ", more than the " +
             pkmd::describe_size(kMaxRecordingBytes) + " a recording may have";
    return {};
  }

  enum class Next { line, end, refused };
  // The next line (without '\n'; a last line without one is returned too), the end, or a
  // refusal in `why` (without the location: line() is the line it concerns).
  Next next(std::string& out, std::string& why) {
    out.clear();
    ++line_;
    for (;;) {
      if (pos_ == len_) {
        if (eof_) return out.empty() ? Next::end : Next::line;
        const ssize_t n = ::read(fd_, buf_.data(), buf_.size());
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) {
          why = "read error: " + std::generic_category().message(errno);
          return Next::refused;
        }
        total_ += static_cast<std::uint64_t>(n);
        if (total_ > kMaxRecordingBytes) {
          why = "the file grew past the " + pkmd::describe_size(kMaxRecordingBytes) + " a recording may have";
          return Next::refused;
        }
        pos_ = 0;
        len_ = static_cast<std::size_t>(n);
        eof_ = n == 0;
        continue;
      }
      const char* begin = buf_.data() + pos_;
      const auto* nl = static_cast<const char*>(std::memchr(begin, '\n', len_ - pos_));
      const std::size_t take = nl ? static_cast<std::size_t>(nl - begin) : len_ - pos_;
      if (const void* nul = std::memchr(begin, '\0', take)) {
        why = "a NUL byte at byte " +
              std::to_string(out.size() + static_cast<std::size_t>(static_cast<const char*>(nul) - begin) + 1) +
              " of the line: not a text file";
        return Next::refused;
      }
      if (out.size() + take > kMaxLineBytes) {
        why = "a line longer than " + pkmd::describe_size(kMaxLineBytes) + " (" + std::to_string(kMaxLineBytes) +
              " bytes), the most a recording's line may have";
        return Next::refused;
      }
      out.append(begin, take);
      pos_ += take + (nl ? 1 : 0);
      if (nl) return Next::line;
    }
  }
  std::size_t line() const { return line_; }

 private:
  int fd_ = -1;
  std::array<char, 64 * 1024> buf_{};
  std::size_t pos_ = 0, len_ = 0, line_ = 0;
  std::uint64_t total_ = 0;
  bool eof_ = false;
};

// The drives of the error figures (as the paper's Figs. 6-7): errors-drive<d>.png.
constexpr std::array<int, 3> kFigureDrives = {1, 3, 6};

// At most this many rows in a flight record (the flight recorder writes at most 70 s, 140,000
// rows at 2 kHz): a longer file is no flight record, and would be held in memory whole.
constexpr std::size_t kMaxFlightRows = 1'000'000;
constexpr std::size_t kMaxStateNames = 32;

// Where each column the report needs is, by its header name: the recorder may reorder or add
// columns. Numeric columns it knows (t_s, qd, q, e, i) are checked in every row. A column is
// found by today's name (e1_m, i1_A) or by that of earlier versions (e1, i1).
struct Layout {
  std::vector<std::string> names;
  std::size_t t = 0, state = 0, mode = 0;
  std::array<std::size_t, 6> e{}, i{};
  bool has_current = false;
  std::vector<std::size_t> numeric;
};

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> cells;
  for (;;) {
    const std::size_t comma = line.find(',');
    cells.push_back(line.substr(0, comma));
    if (comma == std::string_view::npos) return cells;
    line.remove_prefix(comma + 1);
  }
}

bool known_numeric(const std::string& name) {
  if (name == "t_s") return true;
  for (const rec::Family& f : rec::kFamilies)
    for (int j = 1; j <= 6; ++j)
      if (name == rec::column(f, j) || name == rec::legacy_column(f, j)) return true;
  return false;
}

// The recording's header: the columns needed, or why not (message without the location).
// `need_current`: the i columns too (a flight record's figure shows them).
std::string read_layout(std::string_view header, Layout& l, bool need_current) {
  std::map<std::string, std::size_t> at;
  for (std::string_view c : split(header)) {
    const std::string name(c);
    if (!at.emplace(name, l.names.size()).second)
      return "column '" + pkmd::escaped(name, true) + "' twice in the header";
    if (known_numeric(name)) l.numeric.push_back(l.names.size());
    l.names.push_back(name);
  }
  auto find = [&](const std::string& name, std::size_t& where) {
    const auto it = at.find(name);
    if (it == at.end()) return false;
    where = it->second;
    return true;
  };
  if (!find("t_s", l.t)) return "no column 't_s' in the header (not a pkmd recording?)";
  if (!find("state", l.state)) return "no column 'state' in the header (not a pkmd recording?)";
  if (!find("mode", l.mode)) return "no column 'mode' in the header (not a pkmd recording?)";
  // Today's name first; the legacy name where a file of an earlier version has it.
  auto drive_column = [&](const rec::Family& f, int j, std::size_t& where) {
    return find(rec::column(f, j), where) || find(rec::legacy_column(f, j), where);
  };
  const rec::Family& e = rec::kFamilies[2];
  const rec::Family& i = rec::kFamilies[3];
  for (int j = 1; j <= 6; ++j) {
    const auto k = static_cast<std::size_t>(j - 1);
    if (!drive_column(e, j, l.e[k]))
      return "no column '" + rec::column(e, j) + "' (or '" + rec::legacy_column(e, j) + "') in the header";
  }
  l.has_current = true;
  for (int j = 1; j <= 6; ++j) {
    const auto k = static_cast<std::size_t>(j - 1);
    if (drive_column(i, j, l.i[k])) continue;
    l.has_current = false;
    if (need_current)
      return "no column '" + rec::column(i, j) + "' (or '" + rec::legacy_column(i, j) +
             "') in the header (a flight record's figure shows the currents)";
  }
  return {};
}

// A whole cell as a finite number, or why not.
std::string parse_finite(std::string_view cell, double& v) {
  const std::string quoted = "'" + pkmd::escaped(cell, true) + "'";
  std::string_view digits = cell;
  if (!digits.empty() && digits.front() == '+') digits.remove_prefix(1);  // from_chars takes no '+'
  const char* end = digits.data() + digits.size();
  const auto r = std::from_chars(digits.data(), end, v);
  if (r.ec == std::errc::result_out_of_range) return "out of the range of a double: " + quoted;
  if (r.ec != std::errc() || r.ptr != end || digits.empty()) return "not a number: " + quoted;
  if (!std::isfinite(v)) return "not finite: " + quoted;
  return {};
}

// One row of a recording as the report uses it.
struct Row {
  std::size_t line = 0;  // 1-based, in the file
  double t = 0;          // [s]
  std::string_view state, mode;
  Six e{}, i{};  // [m], [A] (i zero without the columns)
};

// Reads pkmd's recording (columns by name: t_s, state, mode, e1..e6, i1..i6 with
// need_current), calling `each` on every row; `each` returns an error (without the location)
// or empty. A bad cell, a row of the wrong length or a missing column refuses the file,
// naming file, line and column.
bool scan(const std::string& path, bool need_current, const std::function<std::string(const Row&)>& each,
          std::string& err) {
  const std::string name = pkmd::escaped(path);
  LineReader in;
  if (std::string why = in.open(path); !why.empty()) {
    err = name + ": " + why;
    return false;
  }
  const auto at = [&](std::size_t line, const std::string& what) {
    err = name + ":" + std::to_string(line) + ": " + what;
    return false;
  };
  const auto strip_cr = [](std::string& s) {
    if (!s.empty() && s.back() == '\r') s.pop_back();
  };
  std::string line, why;
  LineReader::Next got = in.next(line, why);
  if (got == LineReader::Next::refused) return at(1, why);
  if (got == LineReader::Next::end) return at(1, "empty file (no header)");
  // A UTF-8 byte order mark (an editor's) before the header: read past, as pkmd and pkm-sim
  // read trajectory files.
  if (std::string_view(line).starts_with(kUtf8Bom)) line.erase(0, kUtf8Bom.size());
  strip_cr(line);
  Layout l;
  if (std::string bad = read_layout(line, l, need_current); !bad.empty()) return at(1, bad);
  std::vector<double> v;
  while ((got = in.next(line, why)) == LineReader::Next::line) {
    const std::size_t line_no = in.line();
    strip_cr(line);
    const std::vector<std::string_view> c = split(line);
    if (c.size() != l.names.size())
      return at(line_no, std::to_string(c.size()) + " cells; the header has " + std::to_string(l.names.size()));
    const auto cell_error = [&](std::size_t k, const std::string& bad) {
      return at(line_no, "column " + std::to_string(k + 1) + " (" + pkmd::escaped(l.names[k], true) + "): " + bad);
    };
    v.assign(c.size(), 0.0);
    for (std::size_t k : l.numeric)
      if (std::string bad = parse_finite(c[k], v[k]); !bad.empty()) return cell_error(k, bad);
    if (!pkmd::parse_control_mode(c[l.mode]))
      return cell_error(
          l.mode, "unknown mode '" + pkmd::escaped(c[l.mode], true) + "' (" + pkmd::control_mode_list(", ") + ")");
    Row r;
    r.line = line_no;
    r.t = v[l.t];
    r.state = c[l.state];
    r.mode = c[l.mode];
    for (std::size_t j = 0; j < 6; ++j) {
      r.e[j] = v[l.e[j]];
      r.i[j] = l.has_current ? v[l.i[j]] : 0.0;
    }
    if (std::string bad = each(r); !bad.empty()) return at(line_no, bad);
  }
  if (got == LineReader::Next::refused) return at(in.line(), why);
  return true;
}

// Only cycles in state "moving" count: the motion itself, as pkm-sim measures it. The trace
// (for the figures) is kept only when `keep_trace`.
bool read_run(const std::string& path, Run& r, bool keep_trace, std::string& err) {
  double t0 = -1;
  const bool ok = scan(
      path, false,
      [&](const Row& row) {
        if (row.state != "moving") return std::string();
        r.mode = std::string(row.mode);
        if (t0 < 0) t0 = row.t;
        std::array<double, 7> tr{row.t - t0};
        for (std::size_t j = 0; j < 6; ++j) {
          const double e = row.e[j] * 1e6;  // e_j [um]
          r.sum_sq[j] += e * e;
          r.max[j] = std::max(r.max[j], std::abs(e));
          tr[j + 1] = e;
        }
        if (keep_trace) r.trace.push_back(tr);
        ++r.n;
        return std::string();
      },
      err);
  if (!ok) return false;
  if (r.n == 0) {
    err = pkmd::escaped(path) + ": no cycle in state moving";
    return false;
  }
  r.file = path;
  return true;
}

std::string base_name(const std::string& path) {
  const std::size_t slash = path.rfind('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

// Whether `path` is named as the flight recorder names its files: fault-<UTC time>-<cause>.csv.
bool is_flight_record_name(const std::string& path) {
  const std::string b = base_name(path);
  return b.size() > 10 && b.starts_with("fault-") && b.ends_with(".csv");
}

// The cause and the time from fault-<UTC time>-<cause>.csv, or fault-<UTC time>-<cause>-<k>.csv
// (the flight recorder's k-th file of one millisecond and cause). The cause is the part after
// the last '-' (fault codes have none, a UTC time may); one that is no fault code's spelling
// (lower case, digits, '_') is left empty.
void name_parts(const std::string& stem, std::string& utc, std::string& cause) {
  if (!stem.starts_with("fault-")) return;
  std::string rest = stem.substr(6);
  if (const std::size_t k = rest.rfind('-');
      k != std::string::npos && k + 1 < rest.size() && rest.find_first_not_of("0123456789", k + 1) == std::string::npos)
    rest.resize(k);
  const std::size_t dash = rest.rfind('-');
  if (dash == std::string::npos || dash == 0 || dash + 1 == rest.size()) return;
  const std::string c = rest.substr(dash + 1);
  for (const char ch : c)
    if (!((ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') || ch == '_')) return;
  cause = c;
  utc = rest.substr(0, dash);
}

bool read_flight(const std::string& path, Flight& fr, std::string& err) {
  const bool ok = scan(
      path, true,
      [&](const Row& row) {
        if (fr.t.size() >= kMaxFlightRows)
          return "more than " + std::to_string(kMaxFlightRows) +
                 " rows: longer than a flight record can be (a recording? leave out --flight)";
        if (!fr.t.empty() && !(row.t > fr.t.back()))
          return "t = " + pkmd::tools::num(row.t) + " s does not increase (previous row " +
                 pkmd::tools::num(fr.t.back()) + " s)";
        std::size_t s = 0;
        while (s < fr.state_names.size() && fr.state_names[s] != row.state) ++s;
        if (s == fr.state_names.size()) {
          if (s >= kMaxStateNames) return "more than " + std::to_string(kMaxStateNames) + " distinct states";
          fr.state_names.emplace_back(row.state);
        }
        fr.t.push_back(row.t);
        fr.state.push_back(static_cast<std::uint8_t>(s));
        Six e{};
        for (std::size_t j = 0; j < 6; ++j) e[j] = row.e[j] * 1e6;
        fr.e_um.push_back(e);
        fr.i_A.push_back(row.i);
        fr.mode = std::string(row.mode);
        return std::string();
      },
      err);
  if (!ok) return false;
  if (fr.t.empty()) {
    err = pkmd::escaped(path) + ": no rows after the header";
    return false;
  }
  fr.file = path;
  fr.stem = base_name(path);
  if (fr.stem.ends_with(".csv")) fr.stem.resize(fr.stem.size() - 4);
  name_parts(fr.stem, fr.utc, fr.cause);
  auto named = [&](std::size_t k, const char* n) { return fr.state_names[fr.state[k]] == n; };
  for (std::size_t k = 0; k < fr.t.size() && !fr.faulted; ++k)
    if (named(k, "faulted")) fr.faulted = k;
  // The stopping run right before faulted; without a faulted row, the last stopping run (the
  // window ended while a controlled stop was braking).
  std::optional<std::size_t> end = fr.faulted;
  if (!end) {
    for (std::size_t k = fr.t.size(); k-- > 0;)
      if (named(k, "stopping")) {
        end = k + 1;
        break;
      }
  }
  if (end && *end > 0 && named(*end - 1, "stopping")) {
    std::size_t k = *end - 1;
    while (k > 0 && named(k - 1, "stopping")) --k;
    fr.stopping = k;
  }
  fr.reference = fr.faulted ? *fr.faulted : fr.stopping ? *fr.stopping : fr.t.size() - 1;
  return true;
}

// ---- flight records -----------------------------------------------------------------------

// What row fr.reference is, in words and in the JSON.
const char* reference_kind(const Flight& fr) { return fr.faulted ? "faulted" : fr.stopping ? "stopping" : "end"; }

double rel(const Flight& fr, std::size_t k) { return fr.t[k] - fr.t[fr.reference]; }

// The state changes: (row, state), the first row included; at most `max` of them.
std::vector<std::pair<std::size_t, std::uint8_t>> state_changes(const Flight& fr, std::size_t max, std::size_t& more) {
  std::vector<std::pair<std::size_t, std::uint8_t>> out;
  more = 0;
  for (std::size_t k = 0; k < fr.t.size(); ++k) {
    if (k > 0 && fr.state[k] == fr.state[k - 1]) continue;
    if (out.size() < max)
      out.emplace_back(k, fr.state[k]);
    else
      ++more;
  }
  return out;
}

struct FlightFigures {
  // Up to t = 0: the largest |e| [um]; the whole window: the largest |i| [A]; the last cycle
  // before t = 0 (at a fault the faulted rows have the loop open: e and i published as 0).
  Six e_max_before{}, e_last{}, i_max{}, i_last{};  // [um], [um], [A], [A]
  double e_span = 0, i_span = 0;                    // largest |e| [um], |i| [A] in the window
};

FlightFigures figures_of(const Flight& fr) {
  FlightFigures f;
  for (std::size_t k = 0; k < fr.t.size(); ++k)
    for (std::size_t j = 0; j < 6; ++j) {
      if (k <= fr.reference) f.e_max_before[j] = std::max(f.e_max_before[j], std::abs(fr.e_um[k][j]));
      f.i_max[j] = std::max(f.i_max[j], std::abs(fr.i_A[k][j]));
      f.e_span = std::max(f.e_span, std::abs(fr.e_um[k][j]));
      f.i_span = std::max(f.i_span, std::abs(fr.i_A[k][j]));
    }
  const std::size_t last = fr.reference > 0 ? fr.reference - 1 : 0;
  f.e_last = fr.e_um[last];
  f.i_last = fr.i_A[last];
  return f;
}

std::string fixed(double v, int prec) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", prec, v);
  return b;
}

std::string cause_text(const Flight& fr) { return fr.cause.empty() ? std::string("unknown") : fr.cause; }

void print_flight(const Flight& fr) {
  const FlightFigures f = figures_of(fr);
  const std::size_t r = fr.reference;
  std::printf("flight record %s\n", pkmd::escaped(fr.file).c_str());
  if (fr.cause.empty())
    std::printf("  cause not in the file name (the flight recorder names it fault-<UTC time>-<cause>.csv)\n");
  else
    std::printf("  cause %s, written %s (UTC, from the file name)\n", fr.cause.c_str(), pkmd::escaped(fr.utc).c_str());
  const std::string at = "t = " + fixed(fr.t[r], 4) + " s (line " + std::to_string(r + 2) + ")";
  if (fr.faulted)
    std::printf("  state faulted at %s: t = 0 below\n", at.c_str());
  else if (fr.stopping)
    std::printf("  no row in state faulted; the controlled stop from %s: t = 0 below\n", at.c_str());
  else
    std::printf("  no row in state faulted or stopping: t = 0 below is the last row, %s\n", at.c_str());
  std::printf("  %s s before, %s s after, %zu rows, mode %s\n", fixed(fr.t[r] - fr.t.front(), 3).c_str(),
              fixed(fr.t.back() - fr.t[r], 3).c_str(), fr.t.size(), fr.mode.c_str());
  std::size_t more = 0;
  std::string states;
  for (const auto& [k, s] : state_changes(fr, 12, more))
    states += (states.empty() ? "" : ", ") + pkmd::escaped(fr.state_names[s]) + " at " + fixed(rel(fr, k), 4) + " s";
  if (more) states += ", ... (" + std::to_string(more) + " more changes)";
  std::printf("  states: %s\n", states.c_str());
  std::printf("  %-22s", "");
  for (int j = 1; j <= 6; ++j) std::printf("  drive %d", j);
  std::printf("\n");
  auto line = [](const char* label, const Six& v, int prec) {
    std::printf("  %-22s", label);
    for (const double x : v) std::printf(" %8.*f", prec, x);
    std::printf("\n");
  };
  line("|e| max to t = 0 um", f.e_max_before, 1);
  line("e before t = 0 um", f.e_last, 1);  // the last cycle before it
  line("|i| max A", f.i_max, 3);
  line("i before t = 0 A", f.i_last, 3);
}

nlohmann::json flight_json(const Flight& fr) {
  const FlightFigures f = figures_of(fr);
  const std::size_t r = fr.reference;
  std::size_t more = 0;
  nlohmann::json states = nlohmann::json::array();
  for (const auto& [k, s] : state_changes(fr, 1000, more))
    states.push_back({{"state", fr.state_names[s]}, {"t_rel_s", rel(fr, k)}, {"line", k + 2}});
  return {{"file", fr.file},
          {"cause", fr.cause.empty() ? nlohmann::json(nullptr) : nlohmann::json(fr.cause)},
          {"utc", fr.utc.empty() ? nlohmann::json(nullptr) : nlohmann::json(fr.utc)},
          {"reference", reference_kind(fr)},
          {"t_s", fr.t[r]},
          {"line", r + 2},
          {"before_s", fr.t[r] - fr.t.front()},
          {"after_s", fr.t.back() - fr.t[r]},
          {"rows", fr.t.size()},
          {"mode", fr.mode},
          {"states", states},
          {"states_not_listed", more},
          {"max_error_before_um", f.e_max_before},
          {"error_before_um", f.e_last},
          {"max_current_A", f.i_max},
          {"current_before_A", f.i_last}};
}

// The figure's data: t relative to the reference, e [um], i [A], then the markers' columns
// (NaN except on their row: drawn as impulses up and down, a vertical line across each panel).
std::string flight_csv(const Flight& fr, const FlightFigures& f) {
  std::string out = "t_rel_s";
  for (int j = 1; j <= 6; ++j) out += ",e" + std::to_string(j) + "_um";
  for (int j = 1; j <= 6; ++j) out += ",i" + std::to_string(j) + "_A";
  out +=
      ",faulted_e_hi,faulted_e_lo,faulted_i_hi,faulted_i_lo,stopping_e_hi,stopping_e_lo,stopping_i_hi,stopping_i_lo\n";
  const double eh = std::max(1.0, 1.05 * f.e_span), ih = std::max(0.01, 1.05 * f.i_span);
  out.reserve(fr.t.size() * 260);
  for (std::size_t k = 0; k < fr.t.size(); ++k) {
    rec::append(out, rel(fr, k));
    for (const Six* v : {&fr.e_um[k], &fr.i_A[k]})
      for (const double x : *v) {
        out += ',';
        rec::append(out, x);
      }
    for (const std::optional<std::size_t>& m : {fr.faulted, fr.stopping}) {
      const bool here = m && *m == k;
      for (const double x : {eh, -eh, ih, -ih}) {
        out += ',';
        if (here)
          rec::append(out, x);
        else
          out += "NaN";
      }
    }
    out += '\n';
  }
  return out;
}

std::string plot_flight(const Flight& fr, const std::string& csv, const std::string& png) {
  const FlightFigures f = figures_of(fr);
  if (std::string why = pkmd::tools::write_output_file(csv, flight_csv(fr, f)); !why.empty()) return csv + ": " + why;
  const std::string cause = cause_text(fr);
  std::string when = fr.faulted    ? "faulted at t = " + fixed(fr.t[fr.reference], 4) + " s"
                     : fr.stopping ? "stop from t = " + fixed(fr.t[fr.reference], 4) + " s, not faulted yet"
                                   : "no fault in it";
  const std::string head = "flight record " + cause + ", " + when + (fr.utc.empty() ? "" : " (" + fr.utc + ")");
  const std::string xlabel = std::string("t [s] relative to ") + (fr.faulted    ? "the fault (state faulted)"
                                                                  : fr.stopping ? "the stop"
                                                                                : "the last row");
  auto panel = [&](const std::string& title, const std::string& ylabel, int first, int marker) {
    pkmd::tools::Figure p;
    p.csv = csv;
    p.title = title;
    p.xlabel = xlabel;
    p.ylabel = ylabel;
    for (int j = 0; j < 6; ++j) p.series.push_back({"drive " + std::to_string(j + 1), first + j, "lines lw 1.5"});
    // Column 14 on: faulted e hi/lo, i hi/lo, then stopping's (flight_csv).
    if (fr.faulted) {
      p.series.push_back({"faulted: " + cause, 14 + marker, "impulses lw 2 lc rgb 'red'"});
      p.series.push_back({"", 15 + marker, "impulses lw 2 lc rgb 'red'"});
    }
    if (fr.stopping) {
      p.series.push_back({"stopping (controlled stop)", 18 + marker, "impulses lw 2 dt 2 lc rgb 'dark-orange'"});
      p.series.push_back({"", 19 + marker, "impulses lw 2 dt 2 lc rgb 'dark-orange'"});
    }
    return p;
  };
  const std::vector<pkmd::tools::Figure> panels = {panel(head, "following error q_d - q [um]", 2, 0),
                                                   panel("commanded current per drive", "current [A]", 8, 2)};
  return pkmd::tools::draw_stacked(png, panels, 1100, 380);
}

}  // namespace

int report(int argc, char** argv) {
  CLI::App app{
      "pkm-report: tracking-error table and figures from pkmd telemetry recordings (pkmctl record), and the\n"
      "figure of a fault's flight record (fault-<UTC time>-<cause>.csv: the error and current per drive around\n"
      "the fault, its moment marked)."};
  namespace ec = pkmd::exit_code;
  pkmd::tools::add_version_flag(app, "pkm-report");
  pkmd::tools::set_footer(
      app, "",
      {{ec::ok, "ok"},
       {ec::failed, "a recording refused (its file, line and column named), or no figure drawn"},
       {ec::usage, "usage: an unknown option, no recording given"},
       {ec::no_input, "a recording does not exist or cannot be read"},
       {ec::software, "internal error"},
       {ec::cant_create, "the --plot directory or a file in it cannot be created, or would replace a recording"}});
  std::vector<std::string> files;
  std::string plot_dir;
  bool as_json = false, flight = false;
  app.add_option("recordings", files,
                 "CSV recordings, one per run (e.g. pid, feedforward, decoupled); files named fault-*.csv are\n"
                 "flight records. A recording may have at most 4 GiB and lines of at most 16 KiB (a NUL byte:\n"
                 "not a recording); a UTF-8 byte order mark before its header is read past")
      ->required()
      ->check(pkmd::tools::a_path());
  app.add_option("--plot", plot_dir,
                 "write error figures (drives 1, 3, 6, as the paper's Figs. 6-7) and their data (errors-<mode>.csv)\n"
                 "here, and one figure per flight record (flight-<name>.png, .csv); earlier files of these names\n"
                 "are replaced, never a recording of this run")
      ->check(pkmd::tools::a_path());
  app.add_flag("--flight", flight, "read every file as a flight record, whatever its name");
  app.add_flag("--json", as_json, "JSON output");
  if (const auto rc = pkmd::tools::parse_command_line(app, argc, argv)) return *rc;

  // No figure or data file replaces a recording of this run (one in the --plot directory
  // named as an output, errors-pid.csv, was replaced by the derived trace).
  for (const auto& f : files) pkmd::tools::note_input(f, "recording");
  std::vector<Run> runs;
  std::vector<Flight> flights;
  for (const auto& f : files) {
    std::string err;
    if (flight || is_flight_record_name(f)) {
      Flight fr;
      if (!read_flight(f, fr, err)) {
        std::cerr << "pkm-report: " << err << "\n";
        return pkmd::exit_code::readable_regular_file(f) ? ec::failed : ec::no_input;
      }
      flights.push_back(std::move(fr));
      continue;
    }
    Run r;
    if (!read_run(f, r, !plot_dir.empty(), err)) {
      std::cerr << "pkm-report: " << err << "\n";
      return pkmd::exit_code::readable_regular_file(f) ? ec::failed : ec::no_input;
    }
    runs.push_back(std::move(r));
  }
  // Before anything is printed, after the input is known good (a bad recording creates
  // nothing): a bad output path is an error, not half a report.
  // The outputs' names, each taken once: two runs in one mode, two flight records of one name
  // (from two directories), a stem that is another's name with its number (fault-1 twice, and
  // fault-1-2) each get their own.
  std::vector<std::string> run_data, flight_base;
  std::vector<pkmd::tools::PlannedOutput> outputs;
  if (!plot_dir.empty()) {
    if (std::string why = pkmd::tools::prepare_output_dir(plot_dir); !why.empty()) {
      std::cerr << "pkm-report: --plot " << pkmd::escaped(plot_dir) << ": " << why << "\n";
      return ec::cant_create;
    }
    std::set<std::string> taken;
    const auto unique = [&](const std::string& base) {
      std::string name = base;
      for (std::size_t k = 2; !taken.insert(name).second; ++k) name = base + "-" + std::to_string(k);
      return plot_dir + "/" + name;
    };
    const std::string label = "--plot " + plot_dir + ":";
    if (!runs.empty())
      for (int d : kFigureDrives) outputs.push_back({unique("errors-drive" + std::to_string(d)) + ".png", label});
    for (const Run& r : runs) {
      run_data.push_back(unique("errors-" + r.mode) + ".csv");
      outputs.push_back({run_data.back(), label});
    }
    for (const Flight& fr : flights) {
      flight_base.push_back(unique("flight-" + fr.stem));
      outputs.push_back({flight_base.back() + ".csv", label});
      outputs.push_back({flight_base.back() + ".png", label});
    }
    for (const auto& o : outputs)
      if (std::string why = pkmd::tools::check_output_file(o.path); !why.empty()) {
        std::cerr << "pkm-report: --plot " << pkmd::escaped(plot_dir) << ": " << pkmd::escaped(o.path) << ": " << why
                  << "\n";
        return ec::cant_create;
      }
    if (std::string why = pkmd::tools::planned_outputs_error(outputs); !why.empty()) {
      std::cerr << "pkm-report: " << why << "\n";
      return ec::cant_create;
    }
  }
  if (as_json) {
    nlohmann::json arr = nlohmann::json::array(), fl = nlohmann::json::array();
    for (const auto& r : runs) {
      nlohmann::json rms = nlohmann::json::array(), mx = nlohmann::json::array();
      for (std::size_t j = 0; j < 6; ++j) {
        rms.push_back(std::sqrt(r.sum_sq[j] / static_cast<double>(r.n)));
        mx.push_back(r.max[j]);
      }
      arr.push_back({{"file", r.file}, {"mode", r.mode}, {"cycles", r.n}, {"rms_error_um", rms}, {"max_error_um", mx}});
    }
    for (const auto& fr : flights) fl.push_back(flight_json(fr));
    std::cout << pkmd::tools::json_line(nlohmann::json{{"runs", arr}, {"flight_records", fl}}) << "\n";
  } else {
    if (!runs.empty()) {
      std::printf("Tracking error per drive while moving (from pkmd's telemetry):\n%-12s %-7s", "mode", "");
      for (int j = 1; j <= 6; ++j) std::printf("  drive %d", j);
      std::printf("  sum|max\n");  // RMS rows: the sum over the drives; max rows: the largest
    }
    for (const auto& r : runs) {
      double srms = 0, smax = 0;
      std::printf("%-12s %-7s", r.mode.c_str(), "RMS um");
      for (std::size_t j = 0; j < 6; ++j) {
        const double v = std::sqrt(r.sum_sq[j] / static_cast<double>(r.n));
        srms += v;
        std::printf(" %8.1f", v);
      }
      std::printf(" %8.1f\n%-12s %-7s", srms, "", "max um");
      for (std::size_t j = 0; j < 6; ++j) {
        smax = std::max(smax, r.max[j]);
        std::printf(" %8.1f", r.max[j]);
      }
      std::printf(" %8.1f\n", smax);
    }
    for (std::size_t k = 0; k < flights.size(); ++k) {
      if (k > 0 || !runs.empty()) std::printf("\n");
      print_flight(flights[k]);
    }
  }
  if (!plot_dir.empty() && !runs.empty()) {
    for (std::size_t k = 0; k < runs.size(); ++k) {
      // Built in memory, written as a new file (a planted symlink is refused, never followed).
      std::ostringstream f;
      f << "t_s,e1_um,e2_um,e3_um,e4_um,e5_um,e6_um\n";
      for (const auto& row : runs[k].trace) {
        for (std::size_t c = 0; c < row.size(); ++c) f << (c ? "," : "") << row[c];
        f << "\n";
      }
      if (const std::string why = pkmd::tools::write_output_file(run_data[k], f.str()); !why.empty()) {
        std::cerr << "pkm-report: " << pkmd::escaped(run_data[k]) << ": " << why << "\n";
        return ec::cant_create;
      }
    }
    std::vector<std::pair<std::string, std::string>> series;
    for (std::size_t r = 0; r < runs.size(); ++r) series.emplace_back(run_data[r], runs[r].mode);
    for (std::size_t k = 0; k < kFigureDrives.size(); ++k) {
      const int d = kFigureDrives[k];
      const std::string title = "drive " + std::to_string(d) + ": tracking error, pkmd over CANopen (loopback plant)";
      if (std::string err =
              pkmd::tools::draw_files(outputs[k].path, title, "t [s] into the motion", "error [um]", series, d + 1);
          !err.empty()) {
        std::cerr << "pkm-report: no plot: " << err << "\n";
        return 1;
      }
    }
    if (!as_json) std::printf("figures in %s (errors-drive1/3/6.png)\n", pkmd::escaped(plot_dir).c_str());
  }
  if (!plot_dir.empty()) {
    for (std::size_t k = 0; k < flights.size(); ++k) {
      const std::string png = flight_base[k] + ".png";
      if (std::string err = plot_flight(flights[k], flight_base[k] + ".csv", png); !err.empty()) {
        std::cerr << "pkm-report: no plot: " << err << "\n";
        return 1;
      }
      if (!as_json) std::printf("figure %s\n", pkmd::escaped(png).c_str());
    }
  }
  return 0;
}

int main(int argc, char** argv) {
  return pkmd::tools::guarded_main("pkm-report", [&] { return report(argc, argv); });
}
