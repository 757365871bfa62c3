#pragma once
// Expedited SDO (CiA 301 §7.2.4.3): read (upload) or write (download) one object of 1..4 bytes
// in a single request/response pair, 8 bytes each way, request on 0x600 + node, response on
// 0x580 + node. Segmented and block transfers are not needed at start-up and are refused.
// The codec is pure; SdoClient is the master's one-transfer-at-a-time state machine: it hands
// frames to the caller instead of sending them, so it is testable without any bus.
#include <cstdint>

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
  segmented,      // a segmented upload was offered: not supported by this client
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

// Server side: a request on 0x600 + node. Client-sent aborts decode as kBadValue with
// `aborted` set, so a server can drop its (expedited: non-existent) transfer state.
DecodeResult decode_sdo_request(const Frame& f, std::uint8_t& node, SdoRequest& out, bool* aborted = nullptr) noexcept;
// Client side: a response on 0x580 + node.
DecodeResult decode_sdo_response(const Frame& f, std::uint8_t& node, SdoResponse& out) noexcept;

enum class SdoStatus : std::uint8_t {
  idle,      // nothing requested yet (or reset)
  pending,   // request handed out, waiting for the response
  done,      // response received; value()/size() valid for an upload
  aborted,   // the server aborted; abort_code() says why
  timeout,   // no response within the timeout; the client sent (handed out) an abort 0x05040000
  protocol,  // a response that does not fit the request (other object, segmented, wrong service)
};

const char* to_string(SdoStatus s) noexcept;

class SdoClient {
 public:
  // timeout_ns: how long a request may stay unanswered [ns].
  explicit SdoClient(std::uint8_t node = 1, std::int64_t timeout_ns = 100'000'000) noexcept
      : node_(node), timeout_ns_(timeout_ns) {}

  // Start a transfer; `out` receives the request frame for the caller to send. False (and
  // `out` untouched) while another transfer is pending or when size is not 1..4.
  bool upload(std::uint16_t index, std::uint8_t subindex, std::int64_t now_ns, Frame& out) noexcept;
  bool download(std::uint16_t index, std::uint8_t subindex, std::uint32_t value, std::uint8_t size, std::int64_t now_ns,
                Frame& out) noexcept;

  // Offer a received frame; true if it was this client's response (0x580 + node) and consumed.
  bool on_frame(const Frame& f) noexcept;

  // Check the timeout. On expiry the status becomes kTimeout and, once, `abort_out` receives
  // the abort frame (0x05040000) for the server; the return value says whether it did.
  bool poll(std::int64_t now_ns, Frame& abort_out) noexcept;

  void reset() noexcept { status_ = SdoStatus::idle; }

  SdoStatus status() const noexcept { return status_; }
  bool busy() const noexcept { return status_ == SdoStatus::pending; }
  std::uint32_t value() const noexcept { return value_; }  // uploaded value (zero-extended)
  std::uint8_t size() const noexcept { return size_; }     // [bytes] uploaded, 4 if not indicated
  std::uint32_t abort_code() const noexcept { return abort_code_; }
  std::uint16_t index() const noexcept { return request_.index; }
  std::uint8_t subindex() const noexcept { return request_.subindex; }
  std::uint8_t node() const noexcept { return node_; }
  std::uint32_t unexpected() const noexcept { return unexpected_; }  // stray/malformed responses

 private:
  bool start(const SdoRequest& r, std::int64_t now_ns, Frame& out) noexcept;

  std::uint8_t node_;
  std::int64_t timeout_ns_;
  SdoRequest request_{};
  SdoStatus status_ = SdoStatus::idle;
  std::int64_t sent_ns_ = 0;
  std::uint32_t value_ = 0;
  std::uint8_t size_ = 0;
  std::uint32_t abort_code_ = 0;
  std::uint32_t unexpected_ = 0;
};

}  // namespace pkmd::canopen
