// SPDX-License-Identifier: Apache-2.0
#pragma once
// The rows of a CSV text split at ',' (no quoting: pkmd's recordings have none), for tests
// that read recordings back.
#include <sstream>
#include <string>
#include <vector>

namespace pkmd::test_support {

inline std::vector<std::vector<std::string>> csv_rows(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::vector<std::string>> rows;
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cells;
    std::istringstream l(line);
    for (std::string c; std::getline(l, c, ',');) cells.push_back(c);
    rows.push_back(cells);
  }
  return rows;
}

}  // namespace pkmd::test_support
