// SPDX-License-Identifier: Apache-2.0
#pragma once
// A fresh directory of the test's own under $TMPDIR (mkdtemp: mode 0700, a name no other run
// shares), removed with everything in it when the object goes. Throws when it cannot be made:
// a test must not fall back to a shared directory it would then delete.
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <system_error>

namespace pkmd::test {

class TempDir {
 public:
  // `prefix`: the start of the directory's name, so a leftover says which test made it.
  explicit TempDir(const std::string& prefix = "pkmd-test") {
    std::string tmpl = (std::filesystem::temp_directory_path() / (prefix + "-XXXXXX")).string();
    if (::mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed for " + tmpl);
    path_ = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  // The path of `name` inside the directory (not created).
  std::string file(const std::string& name) const { return path_ + "/" + name; }
  // Writes `text` (bytes as they are) to `name` inside the directory; returns its path.
  std::string write(const std::string& name, const std::string& text) const {
    const std::string p = file(name);
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out << text;
    if (!out) throw std::runtime_error("cannot write " + p);
    return p;
  }

 private:
  std::string path_;
};

}  // namespace pkmd::test
