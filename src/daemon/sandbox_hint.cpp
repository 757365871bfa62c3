// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/sandbox_hint.hpp"

#include <cstdlib>

namespace pkmd::daemon {

namespace {
// What pkmd.service does not share with the operator: home directories (ProtectHome=) and
// /tmp, /var/tmp, which it has of its own (PrivateTmp=).
struct HiddenDir {
  const char* prefix;
  bool private_tmp;
};
constexpr HiddenDir kHidden[] = {
    {"/home/", false}, {"/root/", false}, {"/tmp/", true}, {"/var/tmp/", true}, {"/run/user/", false}};

const HiddenDir* hidden_dir(const std::string& path) noexcept {
  for (const HiddenDir& h : kHidden)
    if (path.rfind(h.prefix, 0) == 0) return &h;
  return nullptr;
}
}  // namespace

bool in_private_tmp(const std::string& path) noexcept {
  const HiddenDir* h = hidden_dir(path);
  return h != nullptr && h->private_tmp;
}

std::string sandbox_hint(const std::string& path, FileUse use, bool under_service, const char* what, const char* dir) {
  if (!under_service) return {};
  if (const HiddenDir* h = hidden_dir(path))
    return std::string(" (pkmd runs as a service that does not share ") + h->prefix + " with you: put " + what +
           " in " + dir + ")";
  if (use == FileUse::write)
    return std::string(" (as a service pkmd writes only to its own directories: put ") + what + " in " + dir + ")";
  return {};
}

bool running_as_service() noexcept { return std::getenv("LOGS_DIRECTORY") != nullptr; }

}  // namespace pkmd::daemon
