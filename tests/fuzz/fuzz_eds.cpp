// SPDX-License-Identifier: Apache-2.0
// Hostile input to the EDS parser: any byte string as a drive's EDS. parse_eds throws only
// pkmd::canopen::EdsError (naming file and line); anything else escaping is a bug and reaches
// libFuzzer as an uncaught exception. A file it accepts is usable: every entry has a data
// type, and the mandatory objects are there.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz_bytes.hpp"
#include "pkmd/canopen/eds.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 256 * 1024) return 0;  // a real EDS is some 100 KiB; larger inputs only slow the search
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const pkmd::canopen::Eds eds = pkmd::canopen::parse_eds(text, "fuzz.eds");
    for (const auto& [key, e] : eds.entries) {
      PKMD_FUZZ_CHECK(e.type != nullptr);
      PKMD_FUZZ_CHECK(e.index == key.first && e.sub == key.second);
    }
    PKMD_FUZZ_CHECK(eds.find(0x1000, 0) != nullptr && eds.find(0x1018, 0) != nullptr);
  } catch (const pkmd::canopen::EdsError& e) {
    PKMD_FUZZ_CHECK(e.what() != nullptr && e.what()[0] != '\0');
  }
  return 0;
}
