// SPDX-License-Identifier: Apache-2.0
#pragma once
// What to tell an operator whose file pkmd could not open when it runs as the service:
// pkmd.service hides /home and /root (ProtectHome=), gives pkmd its own /tmp (PrivateTmp=,
// deleted at stop)
// and makes everything read-only but its own directories (ProtectSystem=strict). A path the
// operator sees is then "not found" or "read-only" for pkmd, which reads like a typo.
#include <string>

namespace pkmd::daemon {

enum class FileUse { read, write };

// The hint to append to an open error for `path` (" (...)"), or "" when none applies: outside
// systemd (under_service false), or a read from a place the service sees. `what` names the
// files ("trajectory files"), `dir` where they go ("/var/lib/pkmd").
std::string sandbox_hint(const std::string& path, FileUse use, bool under_service, const char* what, const char* dir);

// Whether `path` lies in /tmp or /var/tmp, which the service has of its own (PrivateTmp=).
bool in_private_tmp(const std::string& path) noexcept;

// Whether this process runs as pkmd.service: systemd sets LOGS_DIRECTORY for a unit with
// LogsDirectory= (INVOCATION_ID would not do: desktop terminals and CI runners inherit it).
bool running_as_service() noexcept;

}  // namespace pkmd::daemon
