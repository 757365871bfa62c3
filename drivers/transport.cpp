// SPDX-License-Identifier: Apache-2.0
#include "pkmd/drivers/transport.hpp"

namespace pkmd::drivers {

const char* to_string(IoResult r) noexcept {
  switch (r) {
    case IoResult::ok: return "ok";
    case IoResult::would_block: return "would block";
    case IoResult::invalid_frame: return "invalid frame for this bus";
    case IoResult::bus_off: return "bus-off or interface down";
    case IoResult::error: return "system error";
  }
  return "?";
}

}  // namespace pkmd::drivers
