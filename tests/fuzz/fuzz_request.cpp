// SPDX-License-Identifier: Apache-2.0
// Hostile input on the control socket: any byte string as one request line.
// parse_request is total and noexcept (an escaping exception would terminate: a crash here).
// When it accepts, to_json(request) must parse back to an equal Request (what pkmctl sends is
// what the daemon reads), and the error replies must serialise for any input.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_bytes.hpp"
#include "pkmd/daemon/protocol.hpp"

using namespace pkmd::daemon;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  const ParseResult r = parse_request(line);
  if (!r.ok()) {
    const RequestError& e = r.error();
    // The id echoed is one the protocol allows (null, integer or string).
    PKMD_FUZZ_CHECK(e.id.is_null() || e.id.is_number_integer() || e.id.is_string());
    PKMD_FUZZ_CHECK(error_code_from_string(to_string(e.code)) == e.code);
    // The reply for it serialises (messages quote input: invalid UTF-8 must be replaced).
    const std::string reply = serialize_line(error_reply(e));
    PKMD_FUZZ_CHECK(!reply.empty() && reply.back() == '\n');
    PKMD_FUZZ_CHECK(reply.find('\n') == reply.size() - 1);  // one line, whatever the input
    const Reply back = read_reply(nlohmann::json::parse(reply));
    PKMD_FUZZ_CHECK(!back.ok && back.code == e.code);
    return 0;
  }
  const Request& req = r.value();
  PKMD_FUZZ_CHECK(size <= kMaxLineBytes);
  // Round trip: what pkmctl would send for this request reads back as the same request.
  const std::string text = to_json(req).dump();
  const ParseResult again = parse_request(text);
  PKMD_FUZZ_CHECK(again.ok());
  PKMD_FUZZ_CHECK(again.value() == req);
  PKMD_FUZZ_CHECK(std::string_view(command_name(again.value().command)) == command_name(req.command));
  // The ok reply for it (with the echoed id) is one line.
  const std::string reply = serialize_line(ok_reply(nullptr, req.id));
  PKMD_FUZZ_CHECK(reply.find('\n') == reply.size() - 1);
  return 0;
}
