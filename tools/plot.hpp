#pragma once
// PNG figures through gnuplot (Debian's gnuplot-nox): the tools write CSV, gnuplot draws it.
// Plotting is an offline convenience, never part of the daemon.
#include <string>
#include <utility>
#include <vector>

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

// Makes `dir` (and its parents) ready for output files: empty, or why not (it or a parent
// is a file, it cannot be created, it is not writable). Called before the work whose results
// it will hold, so a bad path costs nothing.
std::string prepare_output_dir(const std::string& dir);

// Whether a file can be written at `path`: empty, or why not (a directory; no such directory;
// not writable). Checks only; creates nothing.
std::string check_output_file(const std::string& path);

// Draws the figure. Returns an empty string on success, else what went wrong (e.g.
// gnuplot missing), so callers can still keep the CSV and say where it is.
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
