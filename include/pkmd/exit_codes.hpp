// SPDX-License-Identifier: Apache-2.0
#pragma once
// The exit codes of every pkmd executable (docs/exit-codes.md): 0, 1 and 2 as every Unix tool
// uses them, and for the causes they name the BSD sysexits codes, which systemd prints by
// name (status=78/CONFIG), so that `systemctl status pkmd` reads right. The same code for the
// same cause in every tool; pkmd.service's RestartPreventExitStatus= lists those a restart
// cannot fix.
#include <fcntl.h>
#include <sys/stat.h>
#include <sysexits.h>
#include <unistd.h>

#include <initializer_list>
#include <string>

namespace pkmd::exit_code {

inline constexpr int ok = 0;
inline constexpr int failed = 1;                    // the operation ran and failed (a check, a refusal, a fault)
inline constexpr int usage = 2;                     // unknown option, bad option value, missing argument
inline constexpr int no_input = EX_NOINPUT;         // 66: the config or another named input missing/unreadable
inline constexpr int unavailable = EX_UNAVAILABLE;  // 69: buses or drives not brought up; pkmd not reachable
inline constexpr int software = EX_SOFTWARE;        // 70: an internal error (an exception nothing expected)
inline constexpr int os_error = EX_OSERR;           // 71: an OS call failed
inline constexpr int cant_create = EX_CANTCREAT;    // 73: an output file, socket or directory not created
inline constexpr int no_permission = EX_NOPERM;     // 77: real-time set-up refused, socket permission
inline constexpr int config = EX_CONFIG;            // 78: invalid config, CAN bus budget exceeded
inline constexpr int interrupted = 128 + 2;         // pkmctl: Ctrl-C while waiting (the shell's SIGINT)

static_assert(no_input == 66 && unavailable == 69 && software == 70 && os_error == 71 && cant_create == 73 &&
              no_permission == 77 && config == 78);

// Whether `path` can be opened for reading as a regular file, now. The same test as the
// config reader's (a FIFO must not block it).
inline bool readable_regular_file(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) return false;
  struct stat st {};
  const bool regular = ::fstat(fd, &st) == 0 && S_ISREG(st.st_mode);
  ::close(fd);
  return regular;
}

// The code for a configuration that was refused: no_input when one of the files it was read
// from cannot be read as a regular file, else config (the text is invalid). Judged after the
// refusal, on the files themselves, so the loader's messages need not carry a kind.
// `inputs`: the files in play, the overlay last where the tool takes one ({e.file(), config,
// overlay}). An empty name names no file: the option that gave it (`--config ""`) was
// misused, a usage error, as the tools' option checks (tools::a_path) say before any loading;
// only the last entry may be empty, as the overlay is when none was given.
inline int for_config_error(std::initializer_list<std::string> inputs) {
  const std::string* const last = inputs.size() > 0 ? inputs.end() - 1 : nullptr;
  for (const std::string& p : inputs)
    if (p.empty() && &p != last) return usage;
  for (const std::string& p : inputs)
    if (!p.empty() && !readable_regular_file(p)) return no_input;
  return config;
}

// The words every tool puts before a refused configuration's message (ConfigError::what(),
// which names the file), for `code` from for_config_error and the file the error names: an
// overlay that cannot be read is the overlay's failure, not the config's.
inline const char* config_error_words(int code, const std::string& error_file, const std::string& overlay) {
  if (code == config) return "invalid config";
  return !overlay.empty() && error_file == overlay ? "cannot read the overlay" : "cannot read the config";
}

}  // namespace pkmd::exit_code
