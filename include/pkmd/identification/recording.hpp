// SPDX-License-Identifier: Apache-2.0
#pragma once
// The recording reader of pkm-identify: the CSV of control/recording_format.hpp (pkmctl
// record, pkm-sim --record) read into columns, every row checked, nothing guessed. A file
// that is not exactly that layout, or whose samples are not consecutive, is refused with
// "file:line: reason": an estimate from a recording with a hole would differentiate across
// it and see accelerations that never happened.
//
// Also the writer of the same layout (tests, the benchmark, synthetic recordings), so that
// reader and writer are tested against each other.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "pkmd/common/types.hpp"

namespace pkmd::ident {

// A refusal of the input (the recording, the data it gives): what pkm-identify prints and
// exits 1 on. The message already names the file (and the line where there is one).
class Refusal : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RecordingOptions {
  double period = 5e-4;  // the config's control period [s] (> 0)
  std::size_t max_bytes = std::size_t{256}
                          << 20;  // larger files are refused [bytes] (about 9.5 min at 2 kHz, ~450 bytes a row)
  std::size_t max_line = 4096;    // longest accepted line [bytes] (a row is ~400)
};

struct Recording {
  std::string source;  // the file as named (for messages)
  double period = 0;   // [s] the period it was checked against
  // One entry per row, row k on line k + 2 of the file (line 1 is the header).
  std::vector<double> t;                             // machine time [s], strictly increasing
  std::vector<std::uint8_t> state;                   // index into state_names
  std::vector<std::uint8_t> mode;                    // index into mode_names
  std::vector<StrutVec> q_d;                         // desired strut lengths [m]
  std::vector<StrutVec> q;                           // measured strut lengths [m] (encoders)
  std::vector<StrutVec> current;                     // current commanded this cycle [A]; acts from the next SYNC
  std::vector<std::uint8_t> fresh;                   // bit j: drive j's position arrived this cycle
  std::vector<std::uint64_t> cycle;                  // RT cycle, consecutive
  std::vector<std::string> state_names, mode_names;  // at most 32 distinct names each

  std::size_t size() const { return t.size(); }
  static int line(std::size_t row) { return static_cast<int>(row) + 2; }
  // Whether row k's state is one the estimate uses: holding or moving (the loop closed, the
  // drives enabled; "disabled", "enabling", "stopping", "faulted" are not).
  bool usable(std::size_t row) const;
  // "file:line" of row k, for messages.
  std::string where(std::size_t row) const;
};

// Reads and checks the whole file: a regular file (not a FIFO, device or a link to one; judged
// on the opened descriptor), at most max_bytes, the header of recording::header() (or legacy_header(), before the
// units) on line 1, every row 29 fields, every number finite, the last line ended by a newline (a missing one is a
// truncated file), t strictly increasing, cycle + 1 from row to row and t steps at most 1.5 periods (a gap), at least
// 0.5 periods (a recording at another rate than the config's). Throws Refusal ("file:line: reason").
Recording read_recording(const std::string& path, const RecordingOptions& options = {});
// The same from text in memory; `name` stands for the file in messages.
Recording parse_recording(std::string_view text, const std::string& name, const RecordingOptions& options = {});

// The rows an estimate may use: the longest contiguous run of holding/moving rows
// [begin, end). `dropped`: the rows outside it (other states, and usable rows of shorter runs).
struct RowRange {
  std::size_t begin = 0, end = 0;
  std::size_t dropped = 0;
};
RowRange usable_rows(const Recording& rec);

// The CSV text of rec (header, one row a line, each ended by '\n'), as the recorder writes it.
std::string recording_csv(const Recording& rec);

// Appends one row to rec (the state and mode names are added to the tables as needed).
void append_row(Recording& rec, double t, const std::string& state, const std::string& mode, const StrutVec& q_d,
                const StrutVec& q, const StrutVec& current, std::uint8_t fresh, std::uint64_t cycle);

}  // namespace pkmd::ident
