#include "pkmd/daemon/sandbox_hint.hpp"

#include <cstdlib>

namespace pkmd::daemon {

std::string sandbox_hint(const std::string& path, FileUse use, bool under_service, const char* what, const char* dir) {
  if (!under_service) return {};
  for (const char* hidden : {"/home/", "/root/", "/tmp/", "/var/tmp/", "/run/user/"})
    if (path.rfind(hidden, 0) == 0)
      return std::string(" (pkmd runs as a service that does not share ") + hidden + " with you: put " + what +
             " in " + dir + ")";
  if (use == FileUse::write)
    return std::string(" (as a service pkmd writes only to its own directories: put ") + what + " in " + dir + ")";
  return {};
}

bool running_as_service() noexcept { return std::getenv("LOGS_DIRECTORY") != nullptr; }

}  // namespace pkmd::daemon
