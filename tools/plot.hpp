// SPDX-License-Identifier: Apache-2.0
#pragma once
// PNG figures through gnuplot (Debian's gnuplot-nox): the tools write CSV, gnuplot draws it.
// Plotting is an offline convenience, never part of the daemon.
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "pkmd/model/regular_file.hpp"

namespace pkmd::tools {

struct Series {
  std::string title;
  int column;         // 1-based CSV column of y
  std::string style;  // gnuplot "with ..." style, e.g. "lines lw 2"
};

struct Figure {
  std::string png;  // output path
  std::string csv;  // input data (first line: header)
  std::string title, xlabel, ylabel;
  int x_column = 1;
  std::vector<Series> series;
  int width = 1000, height = 600;  // [px]
};

// Every output file of the tools (figures, their data, traces) goes through the helpers below.
//
// Names: a path with a control character (< 0x20 or 0x7f) is refused before anything is
// written. A newline in a name would end the gnuplot command that quotes it (and run the rest
// as commands); the other control characters only ever come from a mistake or an attack.
//
// Files: an output file is created as a NEW regular file, open(O_WRONLY | O_CREAT | O_EXCL |
// O_NOFOLLOW | O_CLOEXEC), so the tools never write through a symbolic link or into a FIFO or
// device planted at the name. A regular file already there is replaced (unlinked, then created
// anew): the figures have fixed names (force_drive1.png, fig5-..., errors-drive1.png, pkm-model's
// inertia-path.png in the current directory), and running a tool again to refresh its figures
// is how they are used (each tool's --help says which outputs it replaces). Unlinking a name
// never writes to the file it named (a hard link to a victim leaves the victim as it was); a
// symlink, directory or anything else at the name is refused, and a symlink planted between the
// unlink and the open is refused by O_EXCL.
//
// The run's own files: no output replaces an INPUT of the same run (note_input: the config, a
// recording, a trajectory) or another output the run has written, and two outputs of one run
// never name one file (planned_outputs_error, before the work). Files are compared by identity
// (st_dev, st_ino): a symbolic or hard link to an input, or another spelling of its path
// (./x, d/../x), is the same file; a name not there yet by its directory's identity and the
// name in it. Refused as an output that cannot be created (exit 73): the names are fine, the
// file they resolve to is taken; the message names both options.

// Registers `path` as an input of this run; `label` names it in messages ("--config",
// "recording"). A path that does not exist (yet) is skipped: reading it fails on its own.
void note_input(const std::string& path, const std::string& label);

// Registers `fd`, just created at `path` by other means (an O_EXCL file: pkm-sim --record), as
// an output of this run: no later output replaces it.
void note_output(int fd, const std::string& path, const std::string& label);

// One output a run is going to write: its path and the option (or the rule) that names it.
struct PlannedOutput {
  std::string path;
  std::string label;  // "--csv", "--plot out:" (a name the tool chose in the directory)
};

// Why the outputs `planned` cannot all be written, or empty: one of them is (by identity) an
// input of this run or an output it already wrote, or two of them name the same file. The
// message starts with the output's label and path. For before the work (a run that could not
// write its results must not run).
std::string planned_outputs_error(const std::vector<PlannedOutput>& planned);

// What is at an existing name, for messages ("a directory", "a FIFO", ...): pkmd::file_kind of
// pkmd/model/regular_file.hpp, the one every reader uses.

// Why `path` is refused as an output name (a control character), or empty.
std::string output_name_error(const std::string& path);

// Makes `dir` (and its parents) ready for output files: empty, or why not (a control character
// in it; it or a parent is a file; it cannot be created; it is not writable). Called before the
// work whose results it will hold, so a bad path costs nothing.
std::string prepare_output_dir(const std::string& dir);

// Whether a file can be written at `path`: empty, or why not (a control character; a
// directory, a symbolic link or another non-regular file at the name; no such directory; not
// writable). Checks only; creates nothing (create_output_file checks again, atomically).
std::string check_output_file(const std::string& path);

// Creates `path` as a new regular file (see above: an earlier regular file is replaced,
// anything else refused; an input of the run or an output it wrote earlier is never replaced).
// The descriptor (O_CLOEXEC), or -1 with `why` set.
int create_output_file(const std::string& path, std::string& why);

// `text` into a new output file (create_output_file), every write and the close checked:
// empty, or why not (the file is removed again after a failed write).
std::string write_output_file(const std::string& path, std::string_view text);

// Draws the figure. Returns an empty string on success, else what went wrong (e.g. gnuplot
// missing, the PNG's name refused), so callers can still keep the CSV and say where it is.
// The PNG is created by create_output_file and handed to gnuplot as its standard output:
// gnuplot opens no output file by name (there is no `set output` path to follow or inject).
std::string draw(const Figure& f);

// Several figures stacked vertically in one PNG (gnuplot multiplot).
std::string draw_stacked(const std::string& png, const std::vector<Figure>& panels, int width = 1000,
                         int panel_height = 300);

// One panel whose series come from different CSV files, the same column of each
// (series: file, title).
std::string draw_files(const std::string& png, const std::string& title, const std::string& xlabel,
                       const std::string& ylabel, const std::vector<std::pair<std::string, std::string>>& series,
                       int column, int width = 1000, int height = 500);

}  // namespace pkmd::tools
