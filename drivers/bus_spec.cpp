// SPDX-License-Identifier: Apache-2.0
#include "pkmd/drivers/bus_spec.hpp"

#include <net/if.h>

#include <cctype>

namespace pkmd::drivers {
namespace {

constexpr std::string_view kForms = "expected \"loopback\", \"loopback:NAME\" or \"socketcan:IFNAME\"";

bool valid_name_chars(std::string_view s) {
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (std::isspace(u) != 0 || c == '/' || c == ':' || std::iscntrl(u) != 0) return false;
  }
  return true;
}

BusSpecParse spec_error(std::string_view text, const std::string& why) {
  BusSpecParse p;
  p.error = "bus spec \"" + std::string(text) + "\": " + why;
  return p;
}

}  // namespace

BusSpecParse parse_bus_spec(std::string_view text) {
  const std::size_t colon = text.find(':');
  const std::string_view kind = text.substr(0, colon);
  const bool has_arg = colon != std::string_view::npos;
  const std::string_view arg = has_arg ? text.substr(colon + 1) : std::string_view{};
  BusSpecParse p;
  if (kind == "loopback") {
    if (has_arg && arg.empty()) return spec_error(text, "empty loopback bus name; " + std::string(kForms));
    if (!valid_name_chars(arg)) return spec_error(text, "bus name may not contain spaces, '/' or ':'");
    p.ok = true;
    p.spec = {BusKind::loopback, has_arg ? std::string(arg) : std::string("default")};
    return p;
  }
  if (kind == "socketcan") {
    if (arg.empty()) return spec_error(text, "missing interface name, e.g. \"socketcan:can0\"");
    if (arg.size() >= IFNAMSIZ) {
      return spec_error(text, "interface name longer than " + std::to_string(IFNAMSIZ - 1) + " characters");
    }
    if (!valid_name_chars(arg)) return spec_error(text, "interface name may not contain spaces, '/' or ':'");
    p.ok = true;
    p.spec = {BusKind::socket_can, std::string(arg)};
    return p;
  }
  if (text.empty()) return spec_error(text, "empty; " + std::string(kForms));
  return spec_error(text, "unknown bus kind \"" + std::string(kind) + "\"; " + std::string(kForms));
}

}  // namespace pkmd::drivers
