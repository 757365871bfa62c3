// SPDX-License-Identifier: Apache-2.0
// Hostile input to the config loader: any byte string as the YAML text of the config file.
// parse_system_config throws only pkmd::ConfigError (naming file, line and key); anything
// else escaping (YAML::Exception, std::out_of_range, std::bad_variant_access, ...) is a bug
// and reaches libFuzzer as an uncaught exception, i.e. a crash. A config it accepts must be
// usable: its CAN layout validates.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_bytes.hpp"
#include "pkmd/model/config_error.hpp"
#include "pkmd/system/system_config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // Bound the work per input: a real config is ~6 KiB; megabyte inputs only slow the search.
  if (size > 64 * 1024) return 0;
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const pkmd::SystemConfig c = pkmd::parse_system_config(text, "fuzz.yaml");
    PKMD_FUZZ_CHECK(pkmd::canopen::validate_layout(c.can).empty());
    PKMD_FUZZ_CHECK(std::isfinite(c.base.control.rate_hz) && c.base.control.rate_hz > 0.0);
  } catch (const pkmd::ConfigError& e) {
    PKMD_FUZZ_CHECK(e.what() != nullptr && e.what()[0] != '\0');
    // One line of printable ASCII, whatever bytes the file had (ConfigError escapes them).
    for (const char* p = e.what(); *p != '\0'; ++p) PKMD_FUZZ_CHECK(*p >= 0x20 && *p < 0x7f);
  }
  return 0;
}
