// SPDX-License-Identifier: Apache-2.0
#pragma once
// The server side of SDO (CiA 301 §7.2.4.3) for an emulated drive, independent of any object
// dictionary: it runs the protocol (expedited and segmented upload and download, toggle bits,
// sizes, aborts, a timeout) and leaves existence, access, length and range checks of objects
// to the dictionary behind SdoObjectAccess.
// Segmented transfer exists here for what does not fit in 4 bytes: strings such as 0x1008
// manufacturer device name and 0x100A software version, and commissioning values longer than
// 4 bytes; objects are limited to kSdoMaxData bytes. NOT supported: block transfer (CiA 301
// §7.2.4.3.9 ff.; block upload/download requests are answered with abort 0x05040001,
// command specifier not valid) and SDO over CAN FD (frames other than 8 bytes get no answer).
// RT-safe: no allocation, no exceptions, no locks, a fixed buffer, every loop bounded; one
// request in, at most one response out, handed to the caller (testable without a bus).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/canopen/sdo.hpp"

namespace pkmd::canopen {

// Implemented by the drive's object dictionary.
class SdoObjectAccess {
 public:
  virtual ~SdoObjectAccess() = default;
  // Read (index, sub) into out; set len [bytes]. Return 0 or a CiA 301 abort code. An object
  // longer than out: return 0x05040005, or set len to its length (> out.size()) without
  // writing past out; the server aborts with 0x05040005 either way.
  virtual std::uint32_t sdo_read(std::uint16_t index, std::uint8_t sub, std::span<std::uint8_t> out,
                                 std::size_t& len) noexcept = 0;
  // Write data to (index, sub). Return 0 or an abort code (checks of existence, access, length,
  // range are the dictionary's). A segmented download calls it once, with all the data.
  virtual std::uint32_t sdo_write(std::uint16_t index, std::uint8_t sub,
                                  std::span<const std::uint8_t> data) noexcept = 0;
};

struct SdoServerCounters {
  std::uint32_t requests = 0;       // well-formed request frames (8 bytes on 0x600 + node), aborts included
  std::uint32_t aborts_sent = 0;    // abort frames handed out, timeouts included
  std::uint32_t malformed = 0;      // frames on 0x600 + node not 8 bytes long (or FD): no answer
  std::uint32_t client_aborts = 0;  // aborts received from the client
  std::uint32_t timeouts = 0;       // segmented transfers dropped by poll()
  std::uint32_t uploads = 0;        // completed uploads (expedited or segmented)
  std::uint32_t downloads = 0;      // completed downloads (written to the dictionary)
};

class SdoServer {
 public:
  // timeout_ns: how long an unfinished segmented transfer may wait for the client's next
  // request [ns] (poll()); keep it longer than the client's.
  explicit SdoServer(std::uint8_t node, std::int64_t timeout_ns = 1'000'000'000) noexcept
      : node_(node), timeout_ns_(timeout_ns) {}

  // One request frame (0x600 + node) in; at most one response frame (0x580 + node) out: returns
  // whether `response` holds one. Frames on other identifiers are not looked at (false).
  //  - initiate download: expedited -> sdo_write, ack or abort; segmented -> ack, the data is
  //    buffered and written once the last segment is in (size checked against the
  //    initiate's: mismatch -> 0x06070010; more than kSdoMaxData -> 0x05040005).
  //  - initiate upload: sdo_read; 1..4 bytes expedited, otherwise (0 or 5..kSdoMaxData)
  //    segmented from a snapshot taken at the initiate.
  //  - segments: toggle error -> 0x05030000; a segment with no transfer of its kind open ->
  //    0x05040001.
  //  - block upload/download, unknown specifier -> 0x05040001.
  //  - client abort: the transfer is dropped, no answer.
  //  - a new initiate while a transfer is open starts afresh; every abort sent ends the transfer.
  //  - not 8 bytes (or FD): no answer, counted malformed, an open transfer stays.
  bool on_request(const Frame& f, SdoObjectAccess& od, std::int64_t now_ns, Frame& response) noexcept;

  // Server-side timeout of an unfinished segmented transfer: once it expires the transfer is
  // dropped and `abort_out` receives the abort (0x05040000) for the client (returns true).
  bool poll(std::int64_t now_ns, Frame& abort_out) noexcept;

  // Drops any open transfer (no frame); counters stay.
  void reset() noexcept { phase_ = Phase::idle; }

  bool busy() const noexcept { return phase_ != Phase::idle; }  // a segmented transfer is open
  std::uint8_t node() const noexcept { return node_; }
  const SdoServerCounters& counters() const noexcept { return counters_; }
  std::uint32_t requests() const noexcept { return counters_.requests; }
  std::uint32_t aborts_sent() const noexcept { return counters_.aborts_sent; }
  std::uint32_t malformed() const noexcept { return counters_.malformed; }

 private:
  enum class Phase : std::uint8_t { idle, upload, download };

  Frame abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code) noexcept;
  Frame initiate_download(const Frame& f, SdoObjectAccess& od, std::int64_t now_ns) noexcept;
  Frame download_segment(const Frame& f, SdoObjectAccess& od, std::int64_t now_ns) noexcept;
  Frame initiate_upload(const Frame& f, SdoObjectAccess& od, std::int64_t now_ns) noexcept;
  Frame upload_segment(const Frame& f, std::int64_t now_ns) noexcept;

  std::uint8_t node_;
  std::int64_t timeout_ns_;
  Phase phase_ = Phase::idle;
  std::uint16_t index_ = 0;  // of the open transfer
  std::uint8_t sub_ = 0;
  bool toggle_ = false;          // expected toggle bit of the next segment request
  bool size_indicated_ = false;  // segmented download: the client announced the size
  std::uint32_t announced_ = 0;  // [bytes]
  std::size_t length_ = 0;       // upload: object length; download: bytes received
  std::size_t offset_ = 0;       // upload: bytes sent
  std::int64_t last_ns_ = 0;     // last request of the open transfer
  SdoServerCounters counters_{};
  std::array<std::uint8_t, kSdoMaxData> buffer_{};
};

}  // namespace pkmd::canopen
