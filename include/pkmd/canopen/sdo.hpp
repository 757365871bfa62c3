// SPDX-License-Identifier: Apache-2.0
#pragma once
// SDO (CiA 301 §7.2.4.3): read (upload) or write (download) one object of the server's object
// dictionary, request on 0x600 + node, response on 0x580 + node, 8 bytes each way.
//  - Expedited: 1..4 bytes in a single request/response pair. Every start-up object the master
//    writes or reads (identity, heartbeat producer time, modes of operation) is of this kind.
//  - Segmented: longer objects, 7 bytes per segment after an initiate exchange that announces
//    the size. It exists here for what does not fit in 4 bytes: the strings a commissioning
//    tool or the start-up log reads (0x1008 manufacturer device name, 0x1009 hardware version,
//    0x100A software version) and commissioning values longer than 4 bytes (64-bit values,
//    records and domains written in one piece). Objects are limited to kSdoMaxData bytes.
//  - Block transfer (CiA 301 §7.2.4.3.9 ff.) and SDO over CAN FD (CiA 1301) are NOT supported:
//    the client never starts one, the client aborts a block response (0x05040001) and
//    SdoServer (sdo_server.hpp) answers block requests with the same abort.
// The codec is pure; SdoClient is the master's one-transfer-at-a-time state machine: it hands
// frames to the caller instead of sending them, so it is testable without any bus. RT-safe:
// no allocation, no exceptions, no locks, fixed-size buffers, every loop bounded.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/drivers/frame.hpp"

namespace pkmd::canopen {

// Abort codes (CiA 301 Table 22).
namespace sdo_abort {
inline constexpr std::uint32_t kToggleBit = 0x05030000;
inline constexpr std::uint32_t kTimeout = 0x05040000;
inline constexpr std::uint32_t kCommandSpecifier = 0x05040001;
inline constexpr std::uint32_t kOutOfMemory = 0x05040005;
inline constexpr std::uint32_t kUnsupportedAccess = 0x06010000;
inline constexpr std::uint32_t kWriteOnly = 0x06010001;
inline constexpr std::uint32_t kReadOnly = 0x06010002;
inline constexpr std::uint32_t kNoObject = 0x06020000;
inline constexpr std::uint32_t kNotMappable = 0x06040041;
inline constexpr std::uint32_t kPdoLength = 0x06040042;
inline constexpr std::uint32_t kParameterIncompatible = 0x06040043;
inline constexpr std::uint32_t kInternalIncompatible = 0x06040047;
inline constexpr std::uint32_t kHardware = 0x06060000;
inline constexpr std::uint32_t kTypeLength = 0x06070010;
inline constexpr std::uint32_t kTypeLengthHigh = 0x06070012;
inline constexpr std::uint32_t kTypeLengthLow = 0x06070013;
inline constexpr std::uint32_t kNoSubindex = 0x06090011;
inline constexpr std::uint32_t kInvalidValue = 0x06090030;
inline constexpr std::uint32_t kValueTooHigh = 0x06090031;
inline constexpr std::uint32_t kValueTooLow = 0x06090032;
inline constexpr std::uint32_t kMaxLessThanMin = 0x06090036;
inline constexpr std::uint32_t kNoResource = 0x060A0023;
inline constexpr std::uint32_t kGeneral = 0x08000000;
inline constexpr std::uint32_t kCannotStore = 0x08000020;
inline constexpr std::uint32_t kLocalControl = 0x08000021;
inline constexpr std::uint32_t kDeviceState = 0x08000022;
inline constexpr std::uint32_t kNoDictionary = 0x08000023;
inline constexpr std::uint32_t kNoData = 0x08000024;
}  // namespace sdo_abort

// The largest object a segmented transfer carries [bytes], in SdoClient's and SdoServer's
// fixed buffers: longer uploads are aborted with 0x05040005 (out of memory).
inline constexpr std::size_t kSdoMaxData = 256;

// Byte 0 of an SDO frame (CiA 301 §7.2.4.3.3 ff.): bits 7..5 the command specifier, then per
// service: initiate  x n n e s  (n: bytes of 4..7 carrying no data, e expedited, s size indicated)
//           segment   t n n n c  (t toggle, n: bytes of 1..7 carrying no data, c last segment)
namespace sdo_command {
inline constexpr std::uint8_t kSpecifierMask = 0xE0;
// Client -> server (ccs).
inline constexpr std::uint8_t kDownloadSegment = 0U << 5;
inline constexpr std::uint8_t kInitiateDownload = 1U << 5;
inline constexpr std::uint8_t kInitiateUpload = 2U << 5;
inline constexpr std::uint8_t kUploadSegment = 3U << 5;
inline constexpr std::uint8_t kBlockUpload = 5U << 5;    // not supported
inline constexpr std::uint8_t kBlockDownload = 6U << 5;  // not supported
// Server -> client (scs).
inline constexpr std::uint8_t kUploadSegmentResponse = 0U << 5;
inline constexpr std::uint8_t kDownloadSegmentResponse = 1U << 5;
inline constexpr std::uint8_t kInitiateUploadResponse = 2U << 5;
inline constexpr std::uint8_t kInitiateDownloadResponse = 3U << 5;
// Both directions.
inline constexpr std::uint8_t kAbort = 4U << 5;
// Flags.
inline constexpr std::uint8_t kToggle = 0x10;         // segments and their requests/responses
inline constexpr std::uint8_t kExpedited = 0x02;      // initiate
inline constexpr std::uint8_t kSizeIndicated = 0x01;  // initiate
inline constexpr std::uint8_t kLastSegment = 0x01;    // segment
// Data bytes of a segment (7 - n).
constexpr std::uint8_t segment_length(std::uint8_t command) noexcept {
  return static_cast<std::uint8_t>(7U - ((command >> 1) & 0x07U));
}
}  // namespace sdo_command

// The abort code's meaning, e.g. "object does not exist in the object dictionary";
// "unknown abort code" for codes outside the table. Static storage, safe anywhere.
const char* sdo_abort_name(std::uint32_t code) noexcept;

enum class SdoService : std::uint8_t { upload, download };

// Client -> server.
struct SdoRequest {
  SdoService service = SdoService::upload;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t size = 0;    // [bytes] 1..4 for a download; ignored for an upload
  std::uint32_t value = 0;  // download data, little-endian in the frame
};

enum class SdoResponseKind : std::uint8_t {
  upload_data,    // expedited upload response carrying the value
  download_done,  // download acknowledged
  abort,          // transfer aborted, abort_code says why
  segmented,      // initiate response of a segmented upload: value = its size (if s = 1)
};

// Server -> client (an abort may also travel client -> server).
struct SdoResponse {
  SdoResponseKind kind = SdoResponseKind::download_done;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t size = 0;  // [bytes] of value, 1..4; 0 = "size not indicated" (take 4)
  std::uint32_t value = 0;
  std::uint32_t abort_code = 0;
};

Frame encode_sdo_request(std::uint8_t node, const SdoRequest& r) noexcept;
Frame encode_sdo_response(std::uint8_t node, const SdoResponse& r) noexcept;
// An abort frame on `cob_id` (0x580 + node from a server, 0x600 + node from a client).
Frame encode_sdo_abort(std::uint32_t cob_id, std::uint16_t index, std::uint8_t subindex, std::uint32_t code) noexcept;

// Segmented transfer frames (CiA 301 §7.2.4.3.4 ff.). encode_sdo_request/decode_sdo_request
// stay expedited only (a segmented initiate decodes as kBadValue there); SdoClient and
// SdoServer read the command byte themselves (sdo_command).
// Initiate segmented download (client): e = 0, s = 1, bytes 4..7 the total size [bytes].
Frame encode_sdo_download_initiate(std::uint8_t node, std::uint16_t index, std::uint8_t subindex,
                                   std::uint32_t size) noexcept;
// One segment, command specifier 0 in both directions: a download segment request (cob_id
// 0x600 + node) or an upload segment response (0x580 + node). At most 7 bytes of data (more
// are left out); n = 7 - data.size(); `last` sets c.
Frame encode_sdo_segment(std::uint32_t cob_id, bool toggle, std::span<const std::uint8_t> data, bool last) noexcept;
// Upload segment request (client, ccs 3) and download segment response (server, scs 1).
Frame encode_sdo_upload_segment_request(std::uint8_t node, bool toggle) noexcept;
Frame encode_sdo_download_segment_response(std::uint8_t node, bool toggle) noexcept;

// Server side: a request on 0x600 + node. Client-sent aborts decode as kBadValue with
// `aborted` set, so a server can drop its (expedited: non-existent) transfer state.
DecodeResult decode_sdo_request(const Frame& f, std::uint8_t& node, SdoRequest& out, bool* aborted = nullptr) noexcept;
// Client side: a response on 0x580 + node.
DecodeResult decode_sdo_response(const Frame& f, std::uint8_t& node, SdoResponse& out) noexcept;

enum class SdoStatus : std::uint8_t {
  idle,      // nothing requested yet (or reset)
  pending,   // transfer in progress: waiting for the server's next response
  done,      // transfer complete; for an upload value()/size()/data() are valid
  aborted,   // the server aborted; abort_code() says why
  timeout,   // no response within the timeout; the client sent (handed out) an abort 0x05040000
  protocol,  // the client aborted a transfer that went wrong: abort_code() says why and
             // take_frame() hands out the abort frame: a response about another object
             // (0x06040043), an unexpected command specifier (0x05040001, block transfer
             // responses included), a wrong toggle bit (0x05030000), more or fewer bytes than
             // announced (0x06070010), an upload longer than kSdoMaxData (0x05040005)
};

const char* to_string(SdoStatus s) noexcept;

// The master's SDO client: one transfer at a time, expedited or segmented, both directions.
//  - upload() reads any object up to kSdoMaxData bytes: when the server answers with a
//    segmented initiate, the client follows it by itself (segment requests via take_frame).
//  - download() writes 1..4 bytes expedited; download_bytes() writes 0..kSdoMaxData bytes,
//    expedited when 1..4, segmented otherwise.
//  - After every on_frame() (and poll()) the caller drains take_frame() and sends what it
//    gives: the next segment request/segment of a segmented transfer, or the client's abort
//    when a response does not fit (status protocol). At most one frame waits at a time.
//  - Timeout: per frame exchange. Each request the client hands out (the initiate, then every
//    segment request or segment) restarts it; a response has to arrive within timeout_ns.
//    on_frame(f, now_ns) restarts it at now_ns; on_frame(f) (no clock) at the next poll().
class SdoClient {
 public:
  // timeout_ns: how long one request may stay unanswered [ns].
  explicit SdoClient(std::uint8_t node = 1, std::int64_t timeout_ns = 100'000'000) noexcept
      : node_(node), timeout_ns_(timeout_ns) {}

  // Start a transfer; `out` receives the (initiate) request frame for the caller to send. False
  // (and `out` untouched) while another transfer is pending, when size is not 1..4 (download)
  // or data is longer than kSdoMaxData (download_bytes). Starting drops an undrained frame.
  bool upload(std::uint16_t index, std::uint8_t subindex, std::int64_t now_ns, Frame& out) noexcept;
  bool download(std::uint16_t index, std::uint8_t subindex, std::uint32_t value, std::uint8_t size, std::int64_t now_ns,
                Frame& out) noexcept;
  // Write data (copied: the span need not outlive the call). 1..4 bytes: expedited; 0 or
  // 5..kSdoMaxData bytes: segmented (initiate with the size, then 7-byte segments).
  bool download_bytes(std::uint16_t index, std::uint8_t subindex, std::span<const std::uint8_t> data,
                      std::int64_t now_ns, Frame& out) noexcept;

  // Offer a received frame; true if it was this client's response (0x580 + node) and consumed.
  // Afterwards take_frame() may hold the next request or an abort. The first form restarts
  // the timeout of a continued transfer at now_ns, the second at the next poll().
  bool on_frame(const Frame& f, std::int64_t now_ns) noexcept;
  bool on_frame(const Frame& f) noexcept;

  // The frame the client must send next (a segment request or segment, or its abort), once.
  bool take_frame(Frame& out) noexcept;
  bool has_frame() const noexcept { return has_outbox_; }

  // Check the timeout. On expiry the status becomes kTimeout and, once, `abort_out` receives
  // the abort frame (0x05040000) for the server; the return value says whether it did.
  bool poll(std::int64_t now_ns, Frame& abort_out) noexcept;

  // Give up the pending transfer: `abort_out` receives the abort frame (`code`, e.g.
  // sdo_abort::kGeneral) for the server, the status goes back to idle. False if none pending.
  bool cancel(std::uint32_t code, Frame& abort_out) noexcept;

  // Back to idle; drops the transfer and an undrained frame (sends nothing).
  void reset() noexcept;

  SdoStatus status() const noexcept { return status_; }
  bool busy() const noexcept { return status_ == SdoStatus::pending; }
  // Uploaded value: the first (up to) 4 bytes of the object, little-endian, zero-extended.
  std::uint32_t value() const noexcept { return value_; }
  // [bytes] of value(): 1..4 (4 for an expedited upload whose size is not indicated); for a
  // segmented upload min(length, 4). data().size() is the object's length.
  std::uint8_t size() const noexcept { return size_; }
  // The uploaded bytes (expedited or segmented) once status() == done after an upload; empty
  // otherwise. Valid until the next transfer starts or reset().
  std::span<const std::uint8_t> data() const noexcept;
  std::uint32_t abort_code() const noexcept { return abort_code_; }
  std::uint16_t index() const noexcept { return request_.index; }
  std::uint8_t subindex() const noexcept { return request_.subindex; }
  std::uint8_t node() const noexcept { return node_; }
  // Stray (nothing pending), malformed (not 8 bytes) and other-object responses.
  std::uint32_t unexpected() const noexcept { return unexpected_; }
  // The transfer in progress (or the last one) is segmented; an upload only once the server
  // answered with a segmented initiate.
  bool segmented() const noexcept { return phase_ != Phase::initiate || segmented_download_; }

 private:
  enum class Phase : std::uint8_t { initiate, upload_segments, download_segments };

  bool begin(const SdoRequest& r, std::int64_t now_ns) noexcept;
  bool consume(const Frame& f, bool& continued) noexcept;  // on_frame's body
  void fail(std::uint32_t code) noexcept;                  // abort: status protocol, frame queued
  void finish_upload() noexcept;
  void queue(const Frame& f) noexcept {
    outbox_ = f;
    has_outbox_ = true;
  }
  void queue_download_segment() noexcept;

  std::uint8_t node_;
  std::int64_t timeout_ns_;
  SdoRequest request_{};
  SdoStatus status_ = SdoStatus::idle;
  Phase phase_ = Phase::initiate;
  bool segmented_download_ = false;  // the download in progress is segmented
  bool toggle_ = false;              // toggle bit of the segment exchange in progress
  bool size_indicated_ = false;      // segmented upload: the server announced the size
  bool restart_timer_ = false;       // on_frame(f) continued a transfer: restart at the next poll
  bool has_outbox_ = false;
  std::int64_t sent_ns_ = 0;
  std::uint32_t value_ = 0;
  std::uint8_t size_ = 0;
  std::uint32_t abort_code_ = 0;
  std::uint32_t unexpected_ = 0;
  std::uint32_t announced_ = 0;  // segmented upload: size announced by the server [bytes]
  std::size_t length_ = 0;       // upload: bytes received; download: bytes to send
  std::size_t offset_ = 0;       // segmented download: bytes handed out in segments
  Frame outbox_{};
  std::array<std::uint8_t, kSdoMaxData> buffer_{};
};

}  // namespace pkmd::canopen
